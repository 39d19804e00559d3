//! The label-smoothing plugin's config section, `[smoothing]` (a field of
//! `methods::settings::MethodSettings`; the plugin is in `mod.rs`).

use serde::{Deserialize, Serialize};

/// Label smoothing's settings (B-Pref's `label_margin`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SmoothingConfig {
    /// The preferred segment's target is 1 − margin and the other's margin (equal labels stay
    /// 0.5 each), B-Pref's `label_margin`; 0 trains on the labels as they are. B-Pref's default
    /// is 0 (smoothing off); this plugin's 0.1 is a choice of pbrl's, not a number of the paper.
    pub margin: f64,
}

impl Default for SmoothingConfig {
    fn default() -> Self {
        SmoothingConfig { margin: 0.1 }
    }
}

impl crate::methods::settings::Settings for SmoothingConfig {}
