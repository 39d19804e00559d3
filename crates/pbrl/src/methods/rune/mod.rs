//! RUNE (Liang et al. 2022), plugin `rune`: an exploration bonus from the reward ensemble's
//! disagreement. D keeps std(r̂) of every transition beside r̂ (both relabelled after each
//! round), and SAC's critic target uses r̂ + β_t · std(r̂) with β_t = β_0 · (1 − decay)^t, t the
//! environment step.

pub mod settings;

use pbrl_sim::EnvSpec;
use tch::Device;

use crate::methods::{Config, Plugin, PluginSpec};
use settings::RuneConfig;

pub const SPEC: PluginSpec = PluginSpec {
    name: "rune",
    default_backbone: "pebble",
    columns: &[],
    // The bonus is the members' std: a one-network r̂ would have none.
    active: None,
    needs_ensemble: true,
    resolve: |_, _, _| {},
    validate,
    build,
    migrate: None,
};

fn validate(c: &Config, _on: bool, errs: &mut Vec<String>) {
    let r = &c.methods.rune;
    if !(0.0..=1000.0).contains(&r.beta) {
        errs.push(format!(
            "rune.beta = {}: must be in [0, 1000] (RUNE: 0.05)",
            r.beta
        ));
    }
    if !(0.0..1.0).contains(&r.decay) {
        errs.push(format!(
            "rune.decay = {}: must be in [0, 1) (RUNE: 1e-5)",
            r.decay
        ));
    }
}

fn build(c: &Config, _spec: &EnvSpec, _device: Device) -> Box<dyn Plugin> {
    Box::new(Rune {
        config: c.methods.rune,
    })
}

/// RUNE holds no state of its own: the std labels live in D, β_t follows from the step.
pub struct Rune {
    pub config: RuneConfig,
}

// RUNE's β_t is a function of the step and its settings: its section is empty.
crate::stateless!(Rune);

impl Plugin for Rune {
    fn name(&self) -> &'static str {
        SPEC.name
    }

    fn keeps_reward_std(&self) -> bool {
        true
    }

    fn reward_bonus(&self, step: usize) -> Option<f64> {
        Some(self.config.beta_at(step))
    }
}
