//! The entropy plugin's config section, `[entropy]` (a field of
//! `methods::settings::MethodSettings`; the
//! plugin is in `mod.rs`).

use serde::{Deserialize, Serialize};

/// The entropy query's settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EntropyConfig {
    /// Candidate pairs drawn per pair asked, of which the most uncertain are asked (B-Pref's
    /// `large_batch`: 10).
    pub pool: usize,
}

impl Default for EntropyConfig {
    fn default() -> Self {
        EntropyConfig { pool: 10 }
    }
}

impl crate::methods::settings::Settings for EntropyConfig {}
