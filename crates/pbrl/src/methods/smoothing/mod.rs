//! Plugin `smoothing`: B-Pref's label smoothing (`train_soft_reward` in its `reward_model.py`,
//! switched on by `label_margin > 0`), the worked example of docs/extending.md of a plugin
//! with its own reward-training step. After each round it trains r̂ instead of the backbone:
//! up to `feedback.reward_epochs` epochs over D^p, each member on its own shuffle, stopping
//! once an epoch's accuracy passes `feedback.accuracy_stop` (B-Pref's schedule), with the
//! cross-entropy taken against smoothed targets: P(τ1 ≻ τ0) = 1 − m where the teacher
//! preferred τ1, m where it preferred τ0, 0.5 for equal labels, m = `smoothing.margin` (its
//! settings section, `settings.rs`). At m = 0 it is PEBBLE's training step for step and writes
//! PEBBLE's logs (`cargo test -p pbrl-cli --test algos smoothing_plugin`).

pub mod settings;

use pbrl_sim::EnvSpec;
use pbrl_sim::rng::SimRng;
use tch::Device;

use crate::methods::{Config, Plugin, PluginSpec};
use crate::preference::buffer::{Label, PreferenceBuffer};
use crate::preference::reward::{PairView, RewardEnsemble, full_views, permutation};

pub const SPEC: PluginSpec = PluginSpec {
    name: "smoothing",
    default_backbone: "pebble",
    columns: &[],
    active: None,
    needs_ensemble: false,
    resolve: |_, _, _| {},
    validate,
    build,
    migrate: None,
};

/// Its setting's check, whether or not the run uses it.
fn validate(c: &Config, _on: bool, errs: &mut Vec<String>) {
    let m = c.methods.smoothing.margin;
    crate::error::need(
        errs,
        (0.0..0.5).contains(&m),
        "smoothing.margin",
        m.to_string(),
        "in [0, 0.5) (0: the labels as they are; at 0.5 every target would be 0.5)",
    );
}

fn build(c: &Config, _spec: &EnvSpec, _device: Device) -> Box<dyn Plugin> {
    Box::new(LabelSmoothing {
        margin: c.methods.smoothing.margin,
        epochs: c.feedback.reward_epochs,
        accuracy_stop: c.feedback.accuracy_stop,
    })
}

pub struct LabelSmoothing {
    margin: f64,
    epochs: usize,
    accuracy_stop: f64,
}

// It keeps no state between rounds: its section is empty.
crate::stateless!(LabelSmoothing);

impl Plugin for LabelSmoothing {
    fn name(&self) -> &'static str {
        SPEC.name
    }

    fn train_reward(
        &mut self,
        model: &mut RewardEnsemble,
        prefs: &PreferenceBuffer,
        rng: &mut SimRng,
    ) -> Option<f64> {
        let views = full_views(prefs);
        let mut acc = 0.0;
        for _ in 0..self.epochs {
            acc = self.epoch(model, prefs, &views, rng);
            if acc > self.accuracy_stop {
                break;
            }
        }
        Some(acc)
    }
}

impl LabelSmoothing {
    /// One pass over `views` in minibatches of `reward.batch`, each member on its own shuffle;
    /// returns the accuracy over the pass (non-equal labels, all members).
    fn epoch(
        &self,
        model: &mut RewardEnsemble,
        prefs: &PreferenceBuffer,
        views: &[PairView],
        rng: &mut SimRng,
    ) -> f64 {
        let n = views.len();
        let perms: Vec<Vec<usize>> = (0..model.config.members)
            .map(|_| permutation(n, rng))
            .collect();
        let (mut correct, mut decided) = (0.0, 0usize);
        for start in (0..n).step_by(model.config.batch.max(1)) {
            let end = (start + model.config.batch).min(n);
            let minibatch: Vec<Vec<PairView>> = perms
                .iter()
                .map(|p| p[start..end].iter().map(|&i| views[i]).collect())
                .collect();
            let batch = model.pair_batch(prefs, &minibatch);
            // 1 → 1 − m, 0 → m, 0.5 → 0.5.
            let target = &batch.target * (1.0 - 2.0 * self.margin) + self.margin;
            let (loss, c) = model.loss_against(&batch, &target);
            model.optimise(loss);
            correct += c.double_value(&[]);
            decided += minibatch
                .iter()
                .flatten()
                .filter(|v| prefs.pairs[v.pair].label != Label::Equal)
                .count();
        }
        if decided == 0 {
            1.0
        } else {
            correct / decided as f64
        }
    }
}
