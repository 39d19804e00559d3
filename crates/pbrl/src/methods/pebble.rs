//! PEBBLE (Lee et al. 2021), backbone `pebble`: B-Pref's loop (`train_PEBBLE.py`). The loop
//! itself is in `train/mod.rs` (k-NN unsupervised pre-training, the first uniform round, a critic
//! reset, a round every `query_every` steps, relabelling D after each); what is PEBBLE's own
//! here is how r̂ trains after a round: up to `reward_epochs` epochs over D^p (50 on DMC, 10 on
//! Meta-World, B-Pref's scripts), stopping once an epoch's accuracy passes `accuracy_stop`.

use pbrl_sim::rng::SimRng;

use crate::agent::replay::ReplayBuffer;
use crate::methods::{Backbone, BackboneSpec, Config, Recent};
use crate::preference::buffer::PreferenceBuffer;
use crate::preference::reward::{RewardEnsemble, SemiSupervised, full_views};

pub const SPEC: BackboneSpec = BackboneSpec {
    name: "pebble",
    build: |c| Box::new(Pebble::new(c)),
    resolve,
    validate: |_, _, _| {},
    // B-Pref's Meta-World scripts: SAC 3×256, batch 512, lr 3e-4.
    bpref_metaworld_agent: true,
};

fn resolve(c: &mut Config, on: bool, set: &dyn Fn(&str) -> bool) {
    if on && !set("feedback.reward_epochs") {
        // B-Pref's PEBBLE scripts pass reward_update=50 on DMC and 10 on Meta-World.
        c.feedback.reward_epochs = if pbrl_sim::is_metaworld(&c.task) {
            10
        } else {
            50
        };
    }
}

/// B-Pref's answers: uniform minibatches of D, r̂ trained by epochs (or on a semi-supervised
/// plugin's schedule).
pub struct Pebble {
    /// SAC's minibatch.
    batch: usize,
    /// r̂'s minibatch (pairs).
    reward_batch: usize,
    reward_epochs: usize,
    accuracy_stop: f64,
}

impl Pebble {
    pub fn new(c: &Config) -> Pebble {
        Pebble {
            batch: c.sac.batch,
            reward_batch: c.reward.batch,
            reward_epochs: c.feedback.reward_epochs,
            accuracy_stop: c.feedback.accuracy_stop,
        }
    }
}

impl Backbone for Pebble {
    fn replay_indices(
        &self,
        replay: &ReplayBuffer,
        _collecting: bool,
        _recent: &Recent<'_>,
        rng: &mut SimRng,
    ) -> Vec<usize> {
        replay.sample_uniform(rng, self.batch)
    }

    /// Epochs, or with a semi-supervised term (SURF on PEBBLE) SURF's schedule:
    /// ceil(reward_update·labelled/batch) steps (1000·n/128 on DMC), a fresh crop of every pair
    /// each step plus the pseudo-label term, no accuracy stop.
    fn train_reward(
        &self,
        model: &mut RewardEnsemble,
        prefs: &PreferenceBuffer,
        ssl: Option<&SemiSupervised>,
        rng: &mut SimRng,
    ) -> f64 {
        match ssl {
            Some(ssl) => {
                let steps = (ssl.reward_update * prefs.len()).div_ceil(self.reward_batch.max(1));
                model.train_surf(prefs, steps, ssl, rng)
            }
            None => by_epochs(model, prefs, self.reward_epochs, self.accuracy_stop, rng),
        }
    }

    fn reset_indices(&self, replay: &ReplayBuffer, rng: &mut SimRng) -> Vec<usize> {
        replay.sample_uniform(rng, self.batch)
    }
}

/// Up to `epochs` epochs over D^p, stopping once one's accuracy passes `accuracy_stop`; returns
/// the last epoch's accuracy.
fn by_epochs(
    model: &mut RewardEnsemble,
    prefs: &PreferenceBuffer,
    epochs: usize,
    accuracy_stop: f64,
    rng: &mut SimRng,
) -> f64 {
    let views = full_views(prefs);
    let mut acc = 0.0;
    for _ in 0..epochs {
        acc = model.train_epoch(prefs, &views, rng);
        if acc > accuracy_stop {
            break;
        }
    }
    acc
}
