//! `pbrl report RUN_DIRS…` and `pbrl report --sweep FILE`: the paper's tables, Welch's p, robust
//! statistics, ablations, curves and coverage maps from run folders, written by
//! `pbrl_report::page` (whose documentation lists every file).

use std::path::PathBuf;

use anyhow::Result;
use clap::Args;
use pbrl_report::page::{self, Source};

#[derive(Args)]
pub struct ReportArgs {
    /// Run folders, or folders to search for them (e.g. a sweep's root).
    #[arg(required_unless_present = "sweep", conflicts_with = "sweep")]
    pub runs: Vec<PathBuf>,
    /// A sweep file: report its runs (a finished run folder, else its copy kept under
    /// `results/`, else the unfinished folder) and write its `[[table]]`s to tables.md/.csv.
    #[arg(long)]
    pub sweep: Option<PathBuf>,
    /// Folder for the tables and curves.
    #[arg(long, default_value = "report")]
    pub out: PathBuf,
}

pub fn run(args: &ReportArgs) -> Result<()> {
    let source = match &args.sweep {
        Some(file) => Source::Sweep(file.clone()),
        None => Source::Runs(args.runs.clone()),
    };
    let written = page::write(&source, &args.out)?;
    for w in &written.warnings {
        eprintln!("{w}");
    }
    print!("{}", written.text);
    Ok(())
}
