//! Helpers shared by the integration tests: running the dm_control oracle in the setup venv.
#![allow(dead_code)] // each test binary uses a part

use std::path::PathBuf;
use std::process::Command;

/// The setup venv's Python: `$PBRL_PYTHON` (written into .cargo/config.toml by scripts/setup).
pub fn python() -> PathBuf {
    venv_python("PBRL_PYTHON", option_env!("PBRL_PYTHON"))
}

/// The interpreter `$VAR` names at run time, else the one it named at build time (both written
/// by scripts/setup into .cargo/config.toml); it must exist.
fn venv_python(var: &str, built: Option<&'static str>) -> PathBuf {
    let p = std::env::var_os(var)
        .map(PathBuf::from)
        .or_else(|| built.map(PathBuf::from))
        .unwrap_or_else(|| {
            panic!("{var} is not set: run scripts/setup first (it writes .cargo/config.toml)")
        });
    assert!(
        p.exists(),
        "{} does not exist: run scripts/setup",
        p.display()
    );
    p
}

/// Runs a script from tests/oracle with arguments and parses its JSON output.
pub fn oracle(script: &str, args: &[&str]) -> serde_json::Value {
    oracle_in(&python(), script, args)
}

/// Runs `script` from tests/oracle with `python` and parses its JSON output.
fn oracle_in(python: &std::path::Path, script: &str, args: &[&str]) -> serde_json::Value {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("tests/oracle")
        .join(script);
    let out = Command::new(python)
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
    venv_python(
        "PBRL_METAWORLD_PYTHON",
        option_env!("PBRL_METAWORLD_PYTHON"),
    )
}

/// Runs tests/oracle/metaworld_oracle.py in the metaworld venv and parses its JSON output.
pub fn metaworld_oracle(args: &[&str]) -> serde_json::Value {
    oracle_in(&metaworld_python(), "metaworld_oracle.py", args)
}

/// metaworld 3.1.1 as pip installs it, on its own pin MuJoCo 3.3.0
/// (`$PBRL_METAWORLD_PINNED_PYTHON`, written by scripts/setup).
pub fn metaworld_pinned_python() -> PathBuf {
    venv_python(
        "PBRL_METAWORLD_PINNED_PYTHON",
        option_env!("PBRL_METAWORLD_PINNED_PYTHON"),
    )
}

/// Runs tests/oracle/metaworld_oracle.py in the pinned metaworld venv (MuJoCo 3.3.0).
pub fn metaworld_pinned_oracle(args: &[&str]) -> serde_json::Value {
    oracle_in(&metaworld_pinned_python(), "metaworld_oracle.py", args)
}
