//! QPA's config section, `[qpa]` (a field of
//! `methods::settings::MethodSettings`; the backbone's code is in
//! `mod.rs`).

use serde::{Deserialize, Serialize};

/// QPA's settings. The three switches unset = on for the `qpa` backbone (augmentation on DMC
/// only), off for `pebble`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct QpaConfig {
    /// Policy-aligned query buffer: candidates are the last `episodes` episodes, sampled uniformly.
    pub policy_aligned: Option<bool>,
    /// Hybrid experience replay while feedback is collected: `omega` of each SAC batch from the
    /// last `episodes` episodes.
    pub hybrid_replay: Option<bool>,
    /// Reward-learning augmentation: `tau` crops of each pair, lengths in [crop_min, crop_max].
    pub augment: Option<bool>,
    /// N: episodes in the policy-aligned buffer and the hybrid-replay window (10).
    pub episodes: usize,
    /// ω: share of each SAC batch from the last N episodes (0.5).
    pub omega: f64,
    /// τ crops of each pair per step, lengths in [crop_min, crop_max] (20, 35-45).
    pub tau: usize,
    pub crop_min: usize,
    pub crop_max: usize,
    /// Reward training stops once the cumulative accuracy reaches this (0.98).
    pub accuracy_stop: f64,
    /// Reward-model minibatch steps per labelled pair, over the reward batch: ceil(reward_update
    /// · labelled / reward.batch) steps after each query (QPA `reward_update=2000`).
    pub reward_update: usize,
}

impl Default for QpaConfig {
    fn default() -> Self {
        QpaConfig {
            policy_aligned: None,
            hybrid_replay: None,
            augment: None,
            episodes: 10,
            omega: 0.5,
            tau: 20,
            crop_min: 35,
            crop_max: 45,
            accuracy_stop: 0.98,
            reward_update: 2000,
        }
    }
}

impl crate::methods::settings::Settings for QpaConfig {
    fn fill_every_key(&mut self) {
        self.policy_aligned.get_or_insert(false);
        self.hybrid_replay.get_or_insert(false);
        self.augment.get_or_insert(false);
    }
}
