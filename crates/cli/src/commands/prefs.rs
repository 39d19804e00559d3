//! `pbrl prefs export RUN --out FILE.jsonl`: a run's preference buffer, one labelled pair a line,
//! from its newest checkpoint, to share or inspect.

use std::path::PathBuf;

use anyhow::Result;
use clap::Subcommand;
use pbrl::preference::buffer::PreferenceBuffer;
use pbrl::run::RunDir;

#[derive(Subcommand)]
pub enum PrefsCommand {
    /// Write the preference buffer of RUN's newest checkpoint as JSONL.
    Export {
        run: PathBuf,
        #[arg(long)]
        out: PathBuf,
    },
}

/// The preference buffer of the run's newest checkpoint, in labelling order.
pub fn load_preferences(run: &std::path::Path) -> Result<PreferenceBuffer> {
    let (dir, config) = RunDir::open(run)?;
    Ok(dir.preferences(&config)?)
}

pub fn run(cmd: &PrefsCommand) -> Result<()> {
    match cmd {
        PrefsCommand::Export { run, out } => {
            let buffer = load_preferences(run)?;
            buffer.export_jsonl(out)?;
            let (first, second, equal) = buffer.counts();
            println!(
                "wrote {} pairs ({first} first, {second} second, {equal} equal) to {}",
                buffer.len(),
                out.display()
            );
            Ok(())
        }
    }
}
