use std::path::PathBuf;
use std::time::Instant;

use anyhow::{Context, Result};
use clap::Args;
use pbrl_sim::OracleKey;
use pbrl_sim::rng::SimRng;

use super::shared::random_action;

#[derive(Args)]
pub struct DemoArgs {
    #[arg(long, default_value = "walker-walk")]
    pub task: String,
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Folder for the rendered frames.
    #[arg(long, default_value = "runs/demo")]
    pub out: PathBuf,
    /// Frames to render, evenly spaced over the episode.
    #[arg(long, default_value_t = 4)]
    pub frames: usize,
}

pub fn run(args: &DemoArgs) -> Result<()> {
    let mut env = pbrl_sim::make(&args.task)?;
    let spec = env.spec().clone();
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("cannot create {}", args.out.display()))?;
    let key = OracleKey::for_teacher_or_evaluator(); // the demo reports the true return
    let mut rng = SimRng::seed_from(args.seed ^ 0x5eed);
    env.reset(args.seed)?;
    let every = spec.episode_length / args.frames.max(1);
    let (mut ret, mut step_time, mut written) = (0.0, 0.0, Vec::new());
    for t in 0..spec.episode_length {
        if args.frames > 0 && t % every == 0 && written.len() < args.frames {
            let path = args.out.join(format!("{}-step{t:04}.png", spec.name));
            env.render(320, 240, &env.view_camera())?.write_png(&path)?;
            written.push(path);
        }
        let a = random_action(&mut rng, spec.action_dim);
        let t0 = Instant::now();
        let tr = env.step(&a)?;
        step_time += t0.elapsed().as_secs_f64();
        ret += tr.hidden.reveal(&key).reward;
    }
    println!(
        "{}: one {}-step episode of random actions, true return {ret:.2}, {:.0} env steps/s",
        spec.name,
        spec.episode_length,
        spec.episode_length as f64 / step_time
    );
    for p in &written {
        println!("  frame {}", p.display());
    }
    Ok(())
}
