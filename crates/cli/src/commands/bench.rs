//! `pbrl bench env`: env steps/s single-threaded, against the raw `mj_step` rate of the same
//! model and against dm_control's `env.step` on the same task in the same run.

use std::path::PathBuf;
use std::process::Command;
use std::time::Instant;

use anyhow::{Context, Result, bail};
use clap::{Args, Subcommand};
use pbrl_sim::Env;
use pbrl_sim::dmc::DmcEnv;
use pbrl_sim::rng::SimRng;

use super::random_action;

#[derive(Subcommand)]
pub enum BenchCommand {
    /// Environment stepping speed.
    Env(EnvBenchArgs),
}

#[derive(Args)]
pub struct EnvBenchArgs {
    /// A task, or `all`.
    #[arg(long, default_value = "walker-walk")]
    pub task: String,
    /// Agent steps to time (episodes are reset as they end).
    #[arg(long, default_value_t = 20_000)]
    pub steps: usize,
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Timed repetitions of each measurement; the median is reported.
    #[arg(long, default_value_t = 3)]
    pub repeat: usize,
    /// Skip dm_control (it runs in the setup venv's Python).
    #[arg(long)]
    pub no_python: bool,
}

fn median(mut xs: Vec<f64>) -> f64 {
    xs.sort_by(f64::total_cmp);
    xs[xs.len() / 2]
}

pub fn run(cmd: &BenchCommand) -> Result<()> {
    match cmd {
        BenchCommand::Env(args) => env_bench(args),
    }
}

/// The machine's load while a benchmark ran, as DESIGN.md asks every benchmark to print.
pub fn load_line() -> String {
    let load = std::fs::read_to_string("/proc/loadavg").unwrap_or_default();
    let load: Vec<&str> = load.split_whitespace().take(3).collect();
    let cores = std::thread::available_parallelism()
        .map(|n| n.get())
        .unwrap_or(1);
    format!("load average {} on {cores} cores", load.join(" "))
}

fn env_bench(args: &EnvBenchArgs) -> Result<()> {
    if args.steps == 0 {
        bail!("--steps 0: give a positive number of steps to time, e.g. --steps 20000");
    }
    if args.repeat == 0 {
        bail!("--repeat 0: give at least one repetition, e.g. --repeat 3");
    }
    let tasks: Vec<String> = if args.task == "all" {
        pbrl_sim::task_names()
            .into_iter()
            .map(String::from)
            .collect()
    } else {
        vec![args.task.clone()]
    };
    println!(
        "pbrl bench env: {} steps per task, single-threaded, {}",
        args.steps,
        load_line()
    );
    println!(
        "{:<18} {:>12} {:>14} {:>8} {:>14} {:>9}",
        "task", "pbrl step/s", "raw mj_step/s", "of raw", "dm_control/s", "speed-up"
    );
    for task in tasks {
        let (mut pbrl, mut raw, mut substeps) = (Vec::new(), Vec::new(), 1);
        for r in 0..args.repeat {
            let (p, m, s) = time_pbrl(&task, args.steps, args.seed + r as u64)?;
            pbrl.push(p);
            raw.push(m);
            substeps = s;
        }
        let (pbrl, raw) = (median(pbrl), median(raw));
        let raw_per_agent_step = raw / substeps as f64;
        let dmc = if args.no_python {
            None
        } else {
            Some(median(time_dm_control(
                &task,
                args.steps.min(5_000),
                args.seed,
                args.repeat,
            )?))
        };
        println!(
            "{:<18} {:>12.0} {:>14.0} {:>7.0}% {:>14} {:>9}",
            task,
            pbrl,
            raw,
            100.0 * pbrl / raw_per_agent_step,
            dmc.map_or("-".into(), |d| format!("{d:.0}")),
            dmc.map_or("-".into(), |d| format!("{:.1}x", pbrl / d)),
        );
    }
    println!(
        "of raw = pbrl steps/s ÷ (raw mj_step/s ÷ substeps); speed-up = pbrl ÷ dm_control env.step."
    );
    println!(
        "RK4 tasks (cartpole) also pay the mj_step1 that dm_control's legacy step runs after mj_step."
    );
    Ok(())
}

/// (env steps/s, raw mj_step/s, substeps) on one core.
fn time_pbrl(task: &str, steps: usize, seed: u64) -> Result<(f64, f64, usize)> {
    let mut env = DmcEnv::new(task)?;
    let spec = env.spec().clone();
    let mut rng = SimRng::seed_from(seed);
    let actions: Vec<Vec<f64>> = (0..steps)
        .map(|_| random_action(&mut rng, spec.action_dim))
        .collect();

    env.reset(seed)?;
    let mut episode = 0;
    let t0 = Instant::now();
    for a in &actions {
        let tr = env.step(a)?;
        if tr.done {
            episode += 1;
            env.reset(seed + episode)?;
        }
    }
    let env_rate = steps as f64 / t0.elapsed().as_secs_f64();

    // The same model, same controls, nothing but mj_step.
    env.reset(seed)?;
    let raw_steps = steps * spec.substeps;
    let t0 = Instant::now();
    for (i, a) in actions.iter().enumerate() {
        let p = env.physics_mut();
        p.ctrl_mut().copy_from_slice(a);
        for _ in 0..spec.substeps {
            p.mj_step_raw();
        }
        if (i + 1) % spec.episode_length == 0 {
            env.reset(seed)?;
        }
    }
    let raw_rate = raw_steps as f64 / t0.elapsed().as_secs_f64();
    Ok((env_rate, raw_rate, spec.substeps))
}

fn bench_script() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../benches/dmc_env_step.py")
}

fn python() -> Option<PathBuf> {
    std::env::var_os("PBRL_PYTHON")
        .map(PathBuf::from)
        .or_else(|| option_env!("PBRL_PYTHON").map(PathBuf::from))
}

fn time_dm_control(task: &str, steps: usize, seed: u64, repeat: usize) -> Result<Vec<f64>> {
    let py = python().context("PBRL_PYTHON is not set: run scripts/setup, or pass --no-python")?;
    let script = bench_script();
    let out = Command::new(&py)
        .arg(&script)
        .args([
            task,
            &steps.to_string(),
            &seed.to_string(),
            &repeat.to_string(),
        ])
        .output()
        .with_context(|| {
            format!(
                "cannot run {} {}: run scripts/setup, or pass --no-python",
                py.display(),
                script.display()
            )
        })?;
    if !out.status.success() {
        bail!(
            "dm_control bench failed ({}):\n{}",
            out.status,
            String::from_utf8_lossy(&out.stderr)
        );
    }
    let v: serde_json::Value =
        serde_json::from_slice(&out.stdout).context("dm_control bench printed no JSON")?;
    let rates = v["steps_per_s"]
        .as_array()
        .context("dm_control bench JSON has no steps_per_s")?;
    rates
        .iter()
        .map(|r| r.as_f64().context("steps_per_s holds a non-number"))
        .collect()
}
