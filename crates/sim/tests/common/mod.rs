//! Helpers shared by the integration tests: running the dm_control oracle in the setup venv.
#![allow(dead_code)] // each test binary uses a part

use std::path::PathBuf;
use std::process::Command;

/// The setup venv's Python: `$PBRL_PYTHON` (written into .cargo/config.toml by scripts/setup).
pub fn python() -> PathBuf {
    let p = std::env::var_os("PBRL_PYTHON")
        .map(PathBuf::from)
        .or_else(|| option_env!("PBRL_PYTHON").map(PathBuf::from))
        .expect("PBRL_PYTHON is not set: run scripts/setup first (it writes .cargo/config.toml)");
    assert!(
        p.exists(),
        "{} does not exist: run scripts/setup",
        p.display()
    );
    p
}

/// Runs a script from tests/oracle with arguments and parses its JSON output.
pub fn oracle(script: &str, args: &[&str]) -> serde_json::Value {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("tests/oracle")
        .join(script);
    let out = Command::new(python())
        .arg(&path)
        .args(args)
        .output()
        .expect("cannot start the oracle python");
    assert!(
        out.status.success(),
        "oracle {script} {args:?} failed:\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("oracle printed no JSON")
}

pub fn vec_f64(v: &serde_json::Value) -> Vec<f64> {
    v.as_array()
        .expect("array")
        .iter()
        .map(|x| x.as_f64().expect("number"))
        .collect()
}

/// |a - b| <= tol or |a - b| <= tol·|b|: "agree to 1e-6, absolute or relative".
pub fn close(a: f64, b: f64, tol: f64) -> bool {
    let d = (a - b).abs();
    d <= tol || d <= tol * b.abs()
}

/// metaworld 3.1.1's venv Python (`$PBRL_METAWORLD_PYTHON`, written into .cargo/config.toml by
/// scripts/setup): metaworld pins its own MuJoCo, so it cannot share the setup venv.
pub fn metaworld_python() -> PathBuf {
    let p = std::env::var_os("PBRL_METAWORLD_PYTHON")
        .map(PathBuf::from)
        .or_else(|| option_env!("PBRL_METAWORLD_PYTHON").map(PathBuf::from))
        .expect("PBRL_METAWORLD_PYTHON is not set: run scripts/setup first");
    assert!(
        p.exists(),
        "{} does not exist: run scripts/setup",
        p.display()
    );
    p
}

/// Runs tests/oracle/metaworld_oracle.py in the metaworld venv and parses its JSON output.
pub fn metaworld_oracle(args: &[&str]) -> serde_json::Value {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/oracle/metaworld_oracle.py");
    let out = Command::new(metaworld_python())
        .arg(&path)
        .args(args)
        .env("MUJOCO_GL", "egl")
        .output()
        .expect("cannot start the metaworld python");
    assert!(
        out.status.success(),
        "metaworld oracle {args:?} failed:\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("the metaworld oracle printed no JSON")
}
