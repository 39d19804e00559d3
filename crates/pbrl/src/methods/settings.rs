//! The methods' config sections together (the run config of this build, `methods::Config`, is
//! the core sections of `crate::config` with these beside them). A method's section
//! is the first `pub struct` of its folder's `settings.rs` (`qpa/settings.rs`: `QpaConfig`, the
//! config file's `[qpa]`); build.rs gathers them into [`MethodSettings`], so adding one touches
//! nothing outside the method's folder, and `crate::config` names none of them.

use serde::{Deserialize, Serialize};

/// What a method's settings type answers besides serde's traits.
pub trait Settings {
    /// Every optional setting filled, so that serialising lists every key (`pbrl config keys`).
    fn fill_every_key(&mut self) {}
}

include!(concat!(env!("OUT_DIR"), "/method_settings.rs"));

impl MethodSettings {
    /// Every section's optional settings filled.
    pub(crate) fn fill_every_key(&mut self) {
        self.fill_each();
    }
}
