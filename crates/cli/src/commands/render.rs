use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::Args;
use pbrl_sim::render::Camera;
use pbrl_sim::rng::SimRng;

use super::shared::random_action;

#[derive(Args)]
pub struct RenderArgs {
    /// Task to render, e.g. walker-walk (`pbrl tasks` lists them).
    #[arg(long)]
    pub task: String,
    /// PNG file to write.
    #[arg(long)]
    pub out: PathBuf,
    /// Random-action steps to take after the reset before rendering.
    #[arg(long, default_value_t = 0)]
    pub steps: usize,
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    #[arg(long, default_value_t = 320)]
    pub width: usize,
    #[arg(long, default_value_t = 240)]
    pub height: usize,
    /// `free`, a camera index (dmc2gym uses 0) or a camera name.
    #[arg(long, default_value = "0")]
    pub camera: String,
}

pub fn run(args: &RenderArgs) -> Result<()> {
    let mut env = pbrl_sim::make(&args.task)?;
    env.reset(args.seed)?;
    let mut rng = SimRng::seed_from(args.seed ^ 0x5eed);
    let dim = env.spec().action_dim;
    for _ in 0..args.steps {
        env.step(&random_action(&mut rng, dim))?;
    }
    let frame = env.render(args.width, args.height, &Camera::parse(&args.camera))?;
    if let Some(dir) = args.out.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    }
    frame.write_png(&args.out)?;
    println!(
        "wrote {} ({}x{}, {} after {} steps, seed {})",
        args.out.display(),
        frame.width,
        frame.height,
        args.task,
        args.steps,
        args.seed
    );
    Ok(())
}
