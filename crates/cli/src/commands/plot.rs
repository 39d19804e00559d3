//! `pbrl plot`: learning curves (mean ± std over seeds of each run group's eval.csv) as PNG and
//! SVG, drawn by `pbrl_report::plot`.

use std::path::PathBuf;

use anyhow::Result;
use clap::Args;

#[derive(Args)]
pub struct PlotArgs {
    /// Run folders; runs with the same task and algo are one curve (mean ± std over seeds).
    #[arg(required = true)]
    pub runs: Vec<PathBuf>,
    /// Output file stem: writes STEM.png and STEM.svg.
    #[arg(long)]
    pub out: PathBuf,
    #[arg(long, default_value = "")]
    pub title: String,
}

pub fn run(args: &PlotArgs) -> Result<()> {
    for line in pbrl_report::plot::curves_of_runs(&args.runs, &args.out, &args.title)? {
        println!("{line}");
    }
    Ok(())
}
