//! PEBBLE (Lee et al. 2021), backbone `pebble`: B-Pref's loop (`train_PEBBLE.py`). The loop
//! itself is in `train.rs` (k-NN unsupervised pre-training, the first uniform round, a critic
//! reset, a round every `query_every` steps, relabelling D after each); what is PEBBLE's own
//! here is how r̂ trains after a round: up to `reward_epochs` epochs over D^p (50 on DMC, 10 on
//! Meta-World, B-Pref's scripts), stopping once an epoch's accuracy passes `accuracy_stop`.

use pbrl_sim::rng::SimRng;

use crate::methods::BackboneSpec;
use crate::preference::buffer::PreferenceBuffer;
use crate::preference::reward::{RewardEnsemble, full_views};
use crate::run::config::Config;

pub const SPEC: BackboneSpec = BackboneSpec {
    name: "pebble",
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

/// Up to `feedback.reward_epochs` epochs over D^p, stopping once one's accuracy passes
/// `feedback.accuracy_stop`; returns the last epoch's accuracy.
pub fn train_by_epochs(
    c: &Config,
    model: &mut RewardEnsemble,
    prefs: &PreferenceBuffer,
    rng: &mut SimRng,
) -> f64 {
    let f = &c.feedback;
    let views = full_views(prefs);
    let mut acc = 0.0;
    for _ in 0..f.reward_epochs {
        acc = model.train_epoch(prefs, &views, rng);
        if acc > f.accuracy_stop {
            break;
        }
    }
    acc
}
