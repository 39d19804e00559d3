//! Plugin `entropy`: B-Pref's entropy-based query (Lee et al. 2021, `entropy_sampling`) written
//! against the [`Plugin`] interface, as the worked example of docs/extending.md. After the
//! first round it draws a pool of `entropy.pool`·b candidate pairs uniformly from D^cp (its
//! settings section, `settings.rs`) and asks the b
//! whose preference r̂ is least sure of: the highest mean over the ensemble of the binary
//! entropy of P(τ1 ≻ τ0). It is the built-in selector `feedback.method = "entropy"` as a
//! stand-alone module, and asks the same pairs (`cargo test -p pbrl-cli --test algos
//! entropy_plugin`).

pub mod settings;

use pbrl_sim::EnvSpec;
use tch::{Device, Kind, Tensor};

use crate::methods::{Config, Plugin, PluginSpec, Selection};
use crate::preference::segments::Segment;

pub const SPEC: PluginSpec = PluginSpec {
    name: "entropy",
    default_backbone: "pebble",
    columns: &[],
    active: None,
    needs_ensemble: false,
    resolve: |_, _, _| {},
    validate,
    build,
    migrate: None,
};

/// Its one setting's check, whether or not the run uses it (a typo'd value should not wait for
/// the day the plugin is switched on).
fn validate(c: &Config, _on: bool, errs: &mut Vec<String>) {
    let pool = c.methods.entropy.pool;
    crate::error::need(
        errs,
        pool >= 1,
        "entropy.pool",
        pool.to_string(),
        ">= 1 (B-Pref: 10)",
    );
}

fn build(config: &Config, _spec: &EnvSpec, _device: Device) -> Box<dyn Plugin> {
    Box::new(EntropyQuery {
        pool: config.methods.entropy.pool,
    })
}

pub struct EntropyQuery {
    /// Candidate pairs drawn per pair asked.
    pool: usize,
}

// It keeps no state between rounds: its section is empty.
crate::stateless!(EntropyQuery);

impl Plugin for EntropyQuery {
    fn name(&self) -> &'static str {
        SPEC.name
    }

    fn select(&mut self, s: &mut Selection<'_>) -> Option<Vec<(Segment, Segment)>> {
        let pool = s
            .candidates
            .sample_pairs(self.pool * s.pairs, s.segment, s.rng);
        if pool.is_empty() {
            return Some(pool);
        }
        let refs: Vec<(&Segment, &Segment)> = pool.iter().map(|(a, b)| (a, b)).collect();
        // P(τ1 ≻ τ0) per member and pair, [members, pairs]; H(p) = −p ln p − (1 − p) ln(1 − p).
        let p = s
            .model
            .preference_probability(&refs)
            .clamp(1e-12, 1.0 - 1e-12);
        let q: Tensor = 1.0 - &p;
        let h = -(&p * p.log() + &q * q.log());
        let score = Vec::<f64>::try_from(&h.mean_dim(0, false, Kind::Double)).unwrap_or_default();
        // The b highest, highest first (ties: the earlier drawn first).
        let mut order: Vec<usize> = (0..pool.len()).collect();
        order.sort_by(|&a, &b| score[b].total_cmp(&score[a]).then(a.cmp(&b)));
        Some(
            order[..s.pairs.min(pool.len())]
                .iter()
                .map(|&i| pool[i].clone())
                .collect(),
        )
    }
}
