//! The methods' config sections together: one field per method with settings, each its
//! module's `settings.rs` type, and the run config of this build, [`Config`]: the core
//! sections of `crate::config` with these beside them.

use serde::{Deserialize, Serialize};

/// Every method's own config section, each its module's settings type: a config file's
/// `[qpa]`, `[ppe]`, `[surf]`, `[rune]` and `[entropy]` tables, read into `Config::methods`
/// (flattened, so the keys stay `qpa.omega`, …). A method with settings adds its field here,
/// beside its line in `BACKBONES` or `PLUGINS`; `crate::config` names none of them.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(default)]
pub struct MethodSettings {
    pub qpa: crate::methods::qpa::settings::QpaConfig,
    pub ppe: crate::methods::ppe::settings::PpeConfig,
    /// SURF's semi-supervised reward learning (plugin `surf`).
    pub surf: crate::methods::surf::settings::SurfConfig,
    /// RUNE's exploration bonus (plugin `rune`).
    pub rune: crate::methods::rune::settings::RuneConfig,
    /// The entropy query's pool (plugin `entropy`, docs/extending.md's example).
    pub entropy: crate::methods::entropy::settings::EntropyConfig,
}

/// The run configuration: the core settings (`crate::config`) and every method's section.
pub type Config = crate::config::Config<MethodSettings>;

impl crate::config::MethodSections for MethodSettings {
    fn fill_every_key(&mut self) {
        self.qpa.fill_every_key();
        self.ppe.fill_every_key();
    }
}
