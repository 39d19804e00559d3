//! QPA (Hu et al. 2024), backbone `qpa`: PEBBLE's loop with three changes, each its own switch
//! so that any of them can be tried on the PEBBLE backbone too:
//!
//! - **policy-aligned queries**: the candidates D^cp are the last N episodes, sampled uniformly;
//! - **hybrid experience replay**: while feedback is collected, ω of each SAC batch comes from
//!   the last N episodes' transitions;
//! - **reward augmentation** (DMC): each pair of a minibatch cropped τ times afresh per step,
//!   ceil(reward_update·labelled/batch) steps or until the cumulative accuracy reaches 0.98.
//!
//! Defaults follow QPA's `run_QPA.sh` (docs/fidelity.md): one reward network, N = 10 (30–60 on
//! the Meta-World tasks it lists), 200 epochs per round on Meta-World.

pub mod settings;

use pbrl_sim::rng::SimRng;

use crate::agent::replay::ReplayBuffer;
use crate::methods::{Backbone, BackboneSpec, Config, Recent};
use crate::preference::buffer::PreferenceBuffer;
use crate::preference::query::QueryMethod;
use crate::preference::reward::{Augmentation, RewardEnsemble, SemiSupervised};

pub const SPEC: BackboneSpec = BackboneSpec {
    name: "qpa",
    // PEBBLE's loop; the switches this backbone turns on by default wrap it (`Switches`).
    build: |c| Box::new(crate::methods::pebble::Pebble::new(c)),
    resolve,
    validate,
    // run_QPA.sh keeps its default agent (1024x2, batch 1024, lr 1e-4, the paper's Table 12)
    // on Meta-World too.
    bpref_metaworld_agent: false,
};

/// `on`: the run's backbone is QPA. The switches' defaults, run_QPA.sh's one reward network and
/// N, and what a policy-aligned buffer implies for any backbone.
fn resolve(c: &mut Config, on: bool, set: &dyn Fn(&str) -> bool) {
    let metaworld = pbrl_sim::is_metaworld(&c.task);
    c.methods.qpa.policy_aligned.get_or_insert(on);
    c.methods.qpa.hybrid_replay.get_or_insert(on);
    // run_QPA.sh: augmentation on DMC only (its Meta-World runs train by epochs).
    c.methods.qpa.augment.get_or_insert(on && !metaworld);
    if on && !set("reward.members") && !crate::methods::needs_ensemble(c) {
        // run_QPA.sh passes ensemble_size=1 on every task; a plugin that reads the ensemble's
        // std (RUNE) keeps B-Pref's three members.
        c.reward.members = 1;
    }
    if on && !set("qpa.episodes") {
        // run_QPA.sh's max_reward_buffer_size on the Meta-World tasks it lists.
        c.methods.qpa.episodes = match c.task.as_str() {
            "door-open" => 60,
            "drawer-open" | "door-unlock" => 30,
            _ => c.methods.qpa.episodes,
        };
    }
    if on && !set("feedback.reward_epochs") {
        // Where r̂ trains by epochs (Meta-World): QPA's runs take 200 per round.
        c.feedback.reward_epochs = 200;
    }
    if c.policy_aligned() {
        if !set("feedback.candidate_episodes") {
            c.feedback.candidate_episodes = c.methods.qpa.episodes;
        }
        if !set("feedback.method") {
            c.feedback.method = QueryMethod::Uniform;
        }
    }
}

fn validate(c: &Config, _on: bool, errs: &mut Vec<String>) {
    let q = &c.methods.qpa;
    let mut need = |ok: bool, key: &str, value: String, allowed: String| {
        crate::error::need(errs, ok, key, value, &allowed)
    };
    need(
        q.episodes >= 1,
        "qpa.episodes",
        q.episodes.to_string(),
        ">= 1 (QPA: 10)".into(),
    );
    need(
        (0.0..=1.0).contains(&q.omega),
        "qpa.omega",
        q.omega.to_string(),
        "in [0, 1] (QPA: 0.5)".into(),
    );
    need(
        q.tau >= 1,
        "qpa.tau",
        q.tau.to_string(),
        ">= 1 (QPA: 20)".into(),
    );
    need(
        q.reward_update >= 1,
        "qpa.reward_update",
        q.reward_update.to_string(),
        ">= 1 (QPA: 2000)".into(),
    );
    need(
        q.accuracy_stop > 0.0 && q.accuracy_stop <= 1.0,
        "qpa.accuracy_stop",
        q.accuracy_stop.to_string(),
        "in (0, 1] (QPA: 0.98)".into(),
    );
    need(
        q.crop_min >= 1 && q.crop_min <= q.crop_max,
        "qpa.crop_min",
        q.crop_min.to_string(),
        format!("in [1, qpa.crop_max ({})]", q.crop_max),
    );
}

/// QPA's two loop-side parts around a backbone's answers: hybrid replay while feedback is
/// collected (`qpa.hybrid_replay`) and augmented reward training (`qpa.augment`). Policy-aligned
/// queries are the third part, a choice of D^cp made when the config resolves.
pub struct Switches {
    inner: Box<dyn Backbone>,
    /// SAC's minibatch, ω and N, with hybrid replay on.
    hybrid: Option<(usize, f64, usize)>,
    /// The crop and its schedule (steps per labelled pair, r̂'s batch, the accuracy stop),
    /// with augmentation on.
    augment: Option<(Augmentation, usize, usize, f64)>,
}

impl Switches {
    /// `inner`, wrapped where a switch of `c` is on.
    pub fn wrap(c: &Config, inner: Box<dyn Backbone>) -> Box<dyn Backbone> {
        if !c.hybrid_replay() && !c.augment() {
            return inner;
        }
        let q = &c.methods.qpa;
        let crop = Augmentation {
            tau: q.tau,
            min_len: q.crop_min,
            max_len: q.crop_max,
        };
        Box::new(Switches {
            inner,
            hybrid: c
                .hybrid_replay()
                .then_some((c.sac.batch, q.omega, q.episodes)),
            augment: c.augment().then_some((
                crop,
                q.reward_update,
                c.reward.batch,
                q.accuracy_stop,
            )),
        })
    }
}

impl Backbone for Switches {
    /// ω of the batch from the transitions of the last finished episodes (`recent.episode_starts`
    /// holds where each of the last N+1 began), the rest uniform over D: QPA's `sample_onpolicy`
    /// window, which reaches back from the step in progress.
    fn replay_indices(
        &self,
        replay: &ReplayBuffer,
        collecting: bool,
        recent: &Recent<'_>,
        rng: &mut SimRng,
    ) -> Vec<usize> {
        match self.hybrid {
            Some((batch, omega, _)) if collecting => {
                let finished = recent.episode_starts.len().saturating_sub(1);
                let window = finished * recent.episode_length;
                let since = replay.total_added().saturating_sub(window);
                replay.sample_hybrid(rng, batch, since, omega)
            }
            _ => self.inner.replay_indices(replay, collecting, recent, rng),
        }
    }

    /// ceil(reward_update·labelled/batch) minibatch steps (2000·n/128), each pair of a
    /// minibatch cropped τ times afresh, or until the cumulative accuracy reaches
    /// `accuracy_stop`; with a semi-supervised plugin (SURF) its term is added.
    fn train_reward(
        &self,
        model: &mut RewardEnsemble,
        prefs: &PreferenceBuffer,
        ssl: Option<&SemiSupervised>,
        rng: &mut SimRng,
    ) -> f64 {
        match self.augment {
            Some((crop, reward_update, batch, stop)) => {
                let steps = (reward_update * prefs.len()).div_ceil(batch.max(1));
                model.train_augmented(prefs, crop, steps, stop, ssl, rng)
            }
            None => self.inner.train_reward(model, prefs, ssl, rng),
        }
    }

    /// QPA's `update_after_reset` samples uniformly, as PEBBLE's does.
    fn reset_indices(&self, replay: &ReplayBuffer, rng: &mut SimRng) -> Vec<usize> {
        self.inner.reset_indices(replay, rng)
    }

    /// N with hybrid replay on.
    fn recent_episodes(&self) -> usize {
        match self.hybrid {
            Some((_, _, episodes)) => episodes,
            None => self.inner.recent_episodes(),
        }
    }
}

impl Config {
    /// Whether D^cp is QPA's policy-aligned buffer (the last N episodes, queried uniformly).
    pub fn policy_aligned(&self) -> bool {
        self.methods.qpa.policy_aligned.unwrap_or(false)
    }

    /// Whether SAC's batches mix in QPA's on-policy share while feedback is collected.
    pub fn hybrid_replay(&self) -> bool {
        self.methods.qpa.hybrid_replay.unwrap_or(false)
    }

    /// Whether r̂ trains on QPA's augmented crops.
    pub fn augment(&self) -> bool {
        self.methods.qpa.augment.unwrap_or(false)
    }
}
