//! `pbrl config keys`: every setting a config file or `key=value` may set, with its value for a
//! task, algorithm and preset and its one-line meaning.

use anyhow::Result;
use clap::{Args, Subcommand};
use pbrl::config;

#[derive(Subcommand)]
pub enum ConfigCommand {
    /// Every key with its resolved value (for the task, algorithm and preset given) and meaning.
    Keys(KeysArgs),
}

#[derive(Args)]
pub struct KeysArgs {
    #[arg(long, default_value = "walker-walk")]
    pub task: String,
    #[arg(long, default_value = "ppe")]
    pub algo: String,
    #[arg(long, default_value = "paper")]
    pub preset: String,
}

pub fn run(what: &ConfigCommand) -> Result<()> {
    let ConfigCommand::Keys(a) = what;
    let resolved = pbrl::run::resolve::load(
        &a.preset,
        None,
        &[
            format!("task=\"{}\"", a.task),
            format!("algo=\"{}\"", a.algo),
        ],
    )?;
    let table: toml::Table = toml::from_str(&resolved.to_toml())?;
    let value = |key: &str| -> String {
        let mut t = &table;
        let mut parts = key.split('.').peekable();
        while let Some(p) = parts.next() {
            match (t.get(p), parts.peek()) {
                (Some(toml::Value::Table(sub)), Some(_)) => t = sub,
                (Some(v), None) => return v.to_string(),
                _ => break,
            }
        }
        "(unset)".into()
    };
    println!(
        "# {} on {} at the `{}` preset; `pbrl train --print-config` prints one run's values",
        a.algo, a.task, a.preset
    );
    for key in config::known_keys::<pbrl::methods::settings::MethodSettings>() {
        let doc = config::key_doc(&key);
        if doc.is_empty() {
            println!("{key} = {}", value(&key));
        } else {
            println!("{key} = {}  # {doc}", value(&key));
        }
    }
    Ok(())
}
