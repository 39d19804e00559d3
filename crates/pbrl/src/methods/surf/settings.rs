//! SURF's config section, `[surf]` (a field of
//! `methods::settings::MethodSettings`; the plugin is in `mod.rs`).

use serde::{Deserialize, Serialize};

use crate::preference::reward::PseudoLabels;

/// SURF's settings (Table 14 and SURF's README commands): labelled segments stored at 60 steps
/// and cropped to [45, 55], `unlabelled_per_label`·b unlabelled pairs per query, pseudo-labels
/// where max softmax over the central 50 steps ≥ 0.99, loss weight 1, unlabelled minibatch 4 ×
/// the labelled one.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SurfConfig {
    /// Stored segment length (60: the judged 50 plus 5 on each side).
    pub segment: usize,
    /// Crop lengths [crop_min, crop_max] of the temporal augmentation (45-55).
    pub crop_min: usize,
    pub crop_max: usize,
    /// The unlabelled minibatch as a multiple of the labelled one (SURF's `mu`, Table 14: 4).
    pub unlabelled_ratio: usize,
    /// Unlabelled pairs drawn per labelled pair asked (SURF's `inv_label_ratio`: its README runs
    /// 100 on walker-walk, 10 on Meta-World; 10 on Meta-World unless set).
    pub unlabelled_per_label: usize,
    /// Reward-model minibatch steps per labelled pair over the batch: ceil(reward_update ·
    /// labelled / reward.batch) steps after each query, no accuracy stop (SURF's README:
    /// 1000 on walker-walk, 20 on Meta-World; 20 on Meta-World unless set).
    pub reward_update: usize,
    /// Pseudo-label where the larger preference probability is at least this (0.99).
    pub threshold: f64,
    /// Weight of the pseudo-label loss (1).
    pub weight: f64,
    /// Steps left out at each end of a stored segment when the scripted teacher judges it and
    /// when pseudo-labels are taken: SURF's `dataaug_window` (5), so that of 60 stored steps the
    /// middle 50 are judged, and the teacher's thresholds are for 50 steps.
    pub window: usize,
}

impl Default for SurfConfig {
    fn default() -> Self {
        SurfConfig {
            segment: 60,
            crop_min: 45,
            crop_max: 55,
            unlabelled_ratio: 4,
            unlabelled_per_label: 100,
            reward_update: 1000,
            threshold: 0.99,
            weight: 1.0,
            window: 5,
        }
    }
}

impl crate::methods::settings::Settings for SurfConfig {}

impl SurfConfig {
    /// What r̂'s training takes from these settings.
    pub fn pseudo_labels(&self) -> PseudoLabels {
        PseudoLabels {
            crop_min: self.crop_min,
            crop_max: self.crop_max,
            unlabelled_ratio: self.unlabelled_ratio,
            threshold: self.threshold,
            weight: self.weight,
            window: self.window,
        }
    }
}

/// A stored run config's SURF keys that earlier builds wrote, rewritten as today's:
/// `surf.judged` (the steps the teacher judges, which builds before `surf.window` wrote) is
/// `surf.window`, the steps left out at each end of `feedback.segment`.
pub fn migrate(table: &mut toml::Table) {
    let segment = table
        .get("feedback")
        .and_then(|f| f.get("segment"))
        .and_then(toml::Value::as_integer);
    if let Some(toml::Value::Table(surf)) = table.get_mut("surf")
        && let Some(judged) = surf.remove("judged").and_then(|v| v.as_integer())
    {
        // The window around a judged centre of a stored SURF segment (60 steps unless said).
        let stored = surf
            .get("segment")
            .and_then(toml::Value::as_integer)
            .or(segment)
            .unwrap_or(60);
        surf.entry("window")
            .or_insert(toml::Value::Integer(((stored - judged) / 2).max(0)));
    }
}
