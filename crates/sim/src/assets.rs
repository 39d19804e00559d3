//! Where the task models live: the cache the setup script fills.

use std::path::PathBuf;

use crate::error::{Result, SimError};

pub const DM_CONTROL_VERSION: &str = "1.0.50";
pub const METAWORLD_VERSION: &str = "3.1.1";

/// The assets root: `$PBRL_ASSETS` at run time, else the path scripts/setup wrote into
/// `.cargo/config.toml` when this binary was built, else `~/.cache/pbrl/assets`.
pub fn assets_root() -> PathBuf {
    if let Some(p) = std::env::var_os("PBRL_ASSETS") {
        return PathBuf::from(p);
    }
    if let Some(p) = option_env!("PBRL_ASSETS") {
        return PathBuf::from(p);
    }
    let home = std::env::var_os("HOME")
        .map(PathBuf::from)
        .unwrap_or_default();
    home.join(".cache/pbrl/assets")
}

/// The dm_control suite folder (`…/dm_control-1.0.50/suite`), checked to exist.
pub fn dm_control_suite() -> Result<PathBuf> {
    let dir = assets_root()
        .join(format!("dm_control-{DM_CONTROL_VERSION}"))
        .join("suite");
    if dir.join("common").is_dir() {
        Ok(dir)
    } else {
        Err(SimError::AssetsMissing { path: dir })
    }
}
