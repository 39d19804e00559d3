//! SURF (Park et al. 2022), plugin `surf`: semi-supervised reward learning. Each round adds
//! `unlabelled_per_label`·b unlabelled pairs, drawn from D^cp as the backbone draws its
//! candidates; r̂ trains on temporally cropped labelled pairs plus a pseudo-label term on the
//! unlabelled pairs whose predicted preference is confident. Segments are stored at 60 steps and
//! the teacher judges the middle 50.

pub mod settings;

use pbrl_sim::EnvSpec;
use pbrl_sim::rng::SimRng;
use tch::Device;

use crate::io::checkpoint::{Section, Stateful};
use crate::methods::{Config, Plugin, PluginSpec};
use crate::preference::buffer::{Label, PreferenceBuffer};
use crate::preference::candidates::CandidateStore;
use crate::preference::reward::SemiSupervised;
use settings::SurfConfig;

pub const SPEC: PluginSpec = PluginSpec {
    name: "surf",
    default_backbone: "pebble",
    columns: &[],
    active: None,
    needs_ensemble: false,
    resolve,
    validate,
    build,
    migrate: Some(settings::migrate),
};

fn resolve(c: &mut Config, on: bool, set: &dyn Fn(&str) -> bool) {
    if on && !set("feedback.segment") {
        c.feedback.segment = c.methods.surf.segment;
    }
    if pbrl_sim::is_metaworld(&c.task) {
        // SURF's README on Meta-World: reward_update=20, inv_label_ratio=10.
        if !set("surf.reward_update") {
            c.methods.surf.reward_update = 20;
        }
        if !set("surf.unlabelled_per_label") {
            c.methods.surf.unlabelled_per_label = 10;
        }
    }
}

fn validate(c: &Config, on: bool, errs: &mut Vec<String>) {
    let u = &c.methods.surf;
    let segment = c.feedback.segment;
    let mut need = |ok: bool, key: &str, value: String, allowed: String| {
        crate::error::need(errs, ok, key, value, &allowed)
    };
    need(
        u.crop_min >= 1 && u.crop_min <= u.crop_max,
        "surf.crop_min",
        u.crop_min.to_string(),
        format!("in [1, surf.crop_max ({})]", u.crop_max),
    );
    if on {
        need(
            2 * u.window < segment,
            "surf.window",
            u.window.to_string(),
            format!("less than half of feedback.segment ({segment}): the middle is what is judged"),
        );
        need(
            u.crop_max <= segment,
            "surf.crop_max",
            u.crop_max.to_string(),
            format!("<= feedback.segment ({segment})"),
        );
    }
    need(
        u.threshold > 0.5 && u.threshold <= 1.0,
        "surf.threshold",
        u.threshold.to_string(),
        "in (0.5, 1] (SURF: 0.99)".into(),
    );
    need(
        (0.0..=1000.0).contains(&u.weight),
        "surf.weight",
        u.weight.to_string(),
        "in [0, 1000] (SURF: 1)".into(),
    );
    need(
        u.segment >= 1,
        "surf.segment",
        u.segment.to_string(),
        ">= 1 (SURF: 60)".into(),
    );
    need(
        u.reward_update >= 1,
        "surf.reward_update",
        u.reward_update.to_string(),
        ">= 1 (SURF: 1000)".into(),
    );
}

fn build(c: &Config, _spec: &EnvSpec, _device: Device) -> Box<dyn Plugin> {
    Box::new(Surf {
        config: c.methods.surf,
        unlabelled: PreferenceBuffer::default(),
    })
}

/// SURF's state: its unlabelled pairs (their `label` is unused), grown each round.
pub struct Surf {
    pub config: SurfConfig,
    pub unlabelled: PreferenceBuffer,
}

/// SURF's checkpoint section: its unlabelled pairs D^u (JSON bytes).
impl Stateful for Surf {
    fn save(&self) -> Result<Section, String> {
        Ok(Section {
            bytes: serde_json::to_vec(&self.unlabelled.pairs).map_err(|e| e.to_string())?,
            ..Section::default()
        })
    }

    fn restore(&mut self, section: Section) -> Result<(), String> {
        self.unlabelled.pairs = serde_json::from_slice(&section.bytes)
            .map_err(|e| format!("SURF's unlabelled pairs: {e}"))?;
        Ok(())
    }
}

impl Plugin for Surf {
    fn name(&self) -> &'static str {
        SPEC.name
    }

    fn judged_window(&self, segment: usize) -> Option<(usize, usize)> {
        Some(self.config.pseudo_labels().judged_window(segment))
    }

    fn labels_stored(
        &mut self,
        candidates: &CandidateStore,
        asked: usize,
        segment: usize,
        rng: &mut SimRng,
    ) {
        let n = self.config.unlabelled_per_label * asked;
        for (x, y) in candidates.sample_pairs(n, segment, rng) {
            self.unlabelled.push(x, y, Label::Equal);
        }
    }

    fn semi_supervised(&self) -> Option<SemiSupervised<'_>> {
        Some(SemiSupervised {
            unlabelled: &self.unlabelled,
            config: self.config.pseudo_labels(),
            reward_update: self.config.reward_update,
        })
    }
}
