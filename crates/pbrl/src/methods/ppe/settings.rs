//! PPE's config section, `[ppe]` (a field of
//! `methods::settings::MethodSettings`; the plugin is in `mod.rs`).

use serde::{Deserialize, Serialize};

/// PPE's settings (Table 11: ε = 0.01, λ = 5, κ = 0.5). `ext` and `mdq` unset = on when the
/// run's plugins include `ppe`, off otherwise.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PpeConfig {
    /// Proximal-policy extension: act with the shifted behaviour policy.
    pub ext: Option<bool>,
    /// Mixture-distribution query: draw queried segments from P_out / P_in.
    pub mdq: Option<bool>,
    /// KL bound of the behaviour policy around the target policy.
    pub epsilon: f64,
    /// Share of each query's pairs drawn from P_out.
    pub kappa: f64,
    /// Morse kernel sensitivity.
    pub lambda: f64,
    /// Morse network f_φ: hidden width and layers (3×256).
    pub hidden: i64,
    pub depth: usize,
    /// Morse training after each query: iterations (200), (s, a) per minibatch, uniform actions
    /// per (s, a) (the paper's M), Adam learning rate.
    pub iterations: usize,
    pub batch: usize,
    pub uniform_actions: usize,
    pub lr: f64,
    /// Train the Morse network on a second thread while the reward model trains (both learn
    /// from D^p alone and draw from their own generators, so the run is the same either way;
    /// with a free core the Morse update costs no wall time).
    pub parallel: bool,
}

impl Default for PpeConfig {
    fn default() -> Self {
        PpeConfig {
            ext: None,
            mdq: None,
            epsilon: 0.01,
            kappa: 0.5,
            lambda: 5.0,
            hidden: 256,
            depth: 3,
            iterations: 200,
            batch: 128,
            uniform_actions: 4,
            lr: 3e-4,
            parallel: true,
        }
    }
}

impl crate::methods::settings::Settings for PpeConfig {
    fn fill_every_key(&mut self) {
        self.ext.get_or_insert(false);
        self.mdq.get_or_insert(false);
    }
}
