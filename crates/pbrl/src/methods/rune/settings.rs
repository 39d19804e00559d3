//! RUNE's config section, `[rune]` (a field of
//! `methods::settings::MethodSettings`; the plugin is in `mod.rs`).

use serde::{Deserialize, Serialize};

/// RUNE's settings (its paper's Table 15 on B-Pref): β_0 = 0.05, decay 1e-5 per step.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RuneConfig {
    /// β_0, the bonus weight at step 0 (0.05).
    pub beta: f64,
    /// Per-step decay of β (1e-5).
    pub decay: f64,
}

impl Default for RuneConfig {
    fn default() -> Self {
        RuneConfig {
            beta: 0.05,
            decay: 1e-5,
        }
    }
}

impl crate::methods::settings::Settings for RuneConfig {}

impl RuneConfig {
    /// β_t at environment step `t`.
    pub fn beta_at(&self, t: usize) -> f64 {
        self.beta * (1.0 - self.decay).powf(t as f64)
    }
}
