//! `pbrl train` and `pbrl resume`.

use pbrl::io::files;
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;

use anyhow::{Context, Result};
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use pbrl::run::{CsvTable, RunDir};
use pbrl::train::{self, Outcome, Progress};

#[derive(Args)]
pub struct TrainArgs {
    /// Task, e.g. cartpole-swingup (`pbrl tasks`).
    #[arg(long)]
    pub task: Option<String>,
    /// Algorithm: sac, pebble, qpa, ppe, surf, rune or backbone+plugin (`pbrl algos` lists them).
    #[arg(long)]
    pub algo: Option<String>,
    /// Teacher: oracle, noisy, mistake, skip, myopic, equal (B-Pref's six scripts) or human.
    #[arg(long)]
    pub teacher: Option<String>,
    /// Starting point: `paper` (the paper's scale, GPU-sized), `paper-cpu` (its schedule with
    /// SAC 256x2), `cpu`, `cpu-quick` (`pbrl algos` lists the presets).
    #[arg(long, default_value = "paper")]
    pub preset: String,
    /// A TOML file of settings, applied over the preset.
    #[arg(long)]
    pub config: Option<PathBuf>,
    #[arg(long)]
    pub seed: Option<u64>,
    /// cpu, cuda or cuda:N.
    #[arg(long)]
    pub device: Option<String>,
    /// libtorch intra-op threads.
    #[arg(long)]
    pub threads: Option<usize>,
    /// Number format of the networks' matrix products: f32 or bf16 (the `precision` key).
    #[arg(long)]
    pub precision: Option<String>,
    /// Run folder; default runs/TASK/ALGO/seedN.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// If the run folder already holds this same run, continue it (or do nothing if it is
    /// finished) instead of refusing: what a batch job that may be preempted and resubmitted
    /// runs.
    #[arg(long)]
    pub or_resume: bool,
    /// Print the resolved configuration (what would be the run's config.toml) and exit without
    /// creating anything.
    #[arg(long)]
    pub print_config: bool,
    /// `key=value` settings applied last, e.g. `sac.batch=256 steps=20000`.
    pub overrides: Vec<String>,
}

#[derive(Args)]
pub struct ResumeArgs {
    /// The run folder to continue.
    pub run: PathBuf,
}

/// SIGINT and SIGTERM set the flag; the loop checkpoints and stops at the next step.
fn stop_flag() -> Result<Arc<AtomicBool>> {
    let flag = Arc::new(AtomicBool::new(false));
    for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register(sig, Arc::clone(&flag))
            .context("cannot install the signal handler")?;
    }
    Ok(flag)
}

fn bar(steps: usize) -> ProgressBar {
    let pb = ProgressBar::new(steps as u64);
    pb.set_style(
        ProgressStyle::with_template("{bar:30} {pos}/{len} steps  {per_sec}  ETA {eta}  {msg}")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    pb
}

fn report(pb: &ProgressBar) -> impl FnMut(Progress) + '_ {
    move |p: Progress| {
        pb.set_position(p.step as u64);
        let ret = p.last_return.map_or("-".into(), |r| format!("{r:.1}"));
        let ev = p.last_eval.map_or("-".into(), |r| format!("{r:.1}"));
        pb.set_message(format!("episode {} return {ret}  eval {ev}", p.episode));
    }
}

/// The CPU's model name (libtorch picks its kernels by CPU, so a run's numbers depend on it).
fn cpu_model() -> String {
    std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|t| {
            t.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split_once(':'))
                .map(|(_, v)| v.trim().to_string())
        })
        .unwrap_or_else(|| "unknown".into())
}

fn meta(config: &pbrl::Config) -> String {
    let args: Vec<String> = std::env::args().collect();
    let flags = super::shared::cpu_kernel_flags();
    format!(
        "pbrl_version = \"{}\"\ngit_revision = \"{}\"\nseed = {}\nthreads = {}\ndevice = \"{}\"\nprecision = \"{}\"\ncpu = {:?}\ncpu_amx_bf16 = {}\ncpu_flags = {:?}\nstarted_unix = {}\ncommand = {:?}\n",
        env!("CARGO_PKG_VERSION"),
        option_env!("PBRL_GIT_REVISION").unwrap_or("unknown"),
        config.seed,
        config.threads,
        config.device,
        config.precision.name(),
        cpu_model(),
        flags.contains(&"amx_bf16"),
        flags,
        std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map(|d| d.as_secs())
            .unwrap_or(0),
        args.join(" "),
    )
}

/// Peak resident memory of this process (VmHWM), in MiB.
fn peak_memory_mib() -> Option<f64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let kb: f64 = status
        .lines()
        .find(|l| l.starts_with("VmHWM:"))?
        .split_whitespace()
        .nth(1)?
        .parse()
        .ok()?;
    Some(kb / 1024.0)
}

/// The end-of-run summary: final evaluation return, feedback used, wall time, and where the
/// run folder and its learning curve (written here) are.
fn summary(run: &std::path::Path, config: &pbrl::Config, wall: f64) {
    let eval = CsvTable::read(&run.join(files::EVAL_CSV)).ok();
    let ret = eval.as_ref().and_then(|t| {
        Some((
            t.last("true_episode_reward")?.parse::<f64>().ok()?,
            t.last("step")?,
        ))
    });
    println!(
        "summary: {} on {} (seed {})",
        config.algo, config.task, config.seed
    );
    match ret {
        Some((r, step)) => {
            // The spread over the final evaluation's episodes (eval_episodes.csv).
            let episodes: Vec<f64> = CsvTable::read(&run.join(files::EVAL_EPISODES_CSV))
                .ok()
                .and_then(|t| {
                    let steps = t.values::<String>("step").ok()?;
                    let returns = t.values::<f64>("true_return").ok()?;
                    Some(
                        steps
                            .iter()
                            .zip(returns)
                            .filter(|(s, _)| *s == step)
                            .map(|(_, r)| r)
                            .collect(),
                    )
                })
                .unwrap_or_default();
            if episodes.len() >= 2 {
                let (lo, hi) = episodes
                    .iter()
                    .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
                        (a.min(v), b.max(v))
                    });
                println!(
                    "  final return {r:.1} ± {:.1} (true reward: mean ± std over the {} episodes of the evaluation at step {step}, min {lo:.1}, max {hi:.1})",
                    pbrl::study::stats::std(&episodes),
                    episodes.len()
                );
            } else {
                println!(
                    "  final return {r:.1} (true reward, mean of {} evaluation episodes at step {step})",
                    config.eval_episodes
                );
            }
        }
        None => println!("  no evaluation yet"),
    }
    if let Some(rate) = eval.as_ref().and_then(|t| t.last("success_rate")) {
        println!("  success rate {rate}% (evaluation episodes in which some step succeeded)");
    }
    if pbrl::config::learns_reward(&config.algo) {
        let q = CsvTable::read(&run.join(files::QUERIES_CSV)).ok();
        let asked = q
            .as_ref()
            .and_then(|t| t.last("total_feedback"))
            .unwrap_or("0");
        let labelled = q
            .as_ref()
            .and_then(|t| t.last("labelled_feedback"))
            .unwrap_or("0");
        println!(
            "  feedback {asked} pairs asked of {} allowed, {labelled} labelled",
            config.max_feedback()
        );
    }
    println!("  wall time {wall:.1} s (this invocation)");
    println!("  run folder {}", run.display());
    let curve = run.join("learning-curve");
    let plotted = pbrl_report::plot::curves_of_runs(
        &[run.to_path_buf()],
        &curve,
        &format!("{} {} seed {}", config.algo, config.task, config.seed),
    );
    match plotted {
        Ok(lines) => {
            for l in lines {
                println!("{l}");
            }
            println!(
                "  learning curve {} and .svg",
                curve.with_extension("png").display()
            );
        }
        Err(e) => println!("  no learning curve: {e:#}"),
    }
}

fn finish(
    outcome: Outcome,
    run: &std::path::Path,
    config: &pbrl::Config,
    started: std::time::Instant,
) {
    println!(
        "wall time {:.1} s, peak memory {}",
        started.elapsed().as_secs_f64(),
        peak_memory_mib().map_or("unknown".into(), |m| format!("{m:.0} MiB"))
    );
    match outcome {
        Outcome::Finished => {
            println!("finished: {}", run.display());
            summary(run, config, started.elapsed().as_secs_f64());
        }
        Outcome::Interrupted { step } => {
            println!(
                "stopped at step {step}; checkpoint written. Continue with: pbrl resume {}",
                run.display()
            )
        }
        Outcome::StoppedWaiting { step, checkpoint } => println!(
            "stopped at step {step} while waiting for labels; the labels given are in {}. \
             Continue with: pbrl resume {} (it restarts from the checkpoint at step {checkpoint} \
             and asks the same round again)",
            run.join(files::LABELS).display(),
            run.display()
        ),
    }
}

/// The paper preset's SAC (1024×2, batch 1024) on a CPU costs 0.34–0.6 s per update on one
/// core of a 2-core EPYC (`pbrl bench sac-update --hidden 1024 --batch 1024`, alone and beside
/// two runs): say how long that is before starting, and which presets fit.
fn warn_if_paper_scale_on_cpu(preset: &str, config: &pbrl::Config) {
    if preset != "paper"
        || config.device != pbrl::config::DeviceName::Cpu
        || config.sac.hidden < 1024
    {
        return;
    }
    let hours = |s: f64| config.steps as f64 * s / 3600.0;
    eprintln!(
        "note: the paper preset trains {} steps with SAC {}x{} at batch {}: on a CPU that is \
         about {:.0}-{:.0} h (0.34-0.6 s per update measured on one core here; `pbrl bench \
         sac-update --hidden {} --batch {}` measures this machine). For a CPU: --preset \
         cpu-quick (40k steps, minutes), cpu (100k), or paper-cpu (the paper's schedule with SAC \
         256x2, 1.5-3 h); on a GPU: --device cuda.",
        config.steps,
        config.sac.hidden,
        config.sac.depth,
        config.sac.batch,
        hours(0.34),
        hours(0.6),
        config.sac.hidden,
        config.sac.batch
    );
}

pub fn run(args: &TrainArgs) -> Result<()> {
    let mut overrides = Vec::new();
    for (k, v) in [
        ("task", &args.task),
        ("algo", &args.algo),
        ("device", &args.device),
    ] {
        if let Some(v) = v {
            overrides.push(format!("{k}=\"{v}\""));
        }
    }
    if let Some(s) = args.seed {
        overrides.push(format!("seed={s}"));
    }
    if let Some(t) = args.threads {
        overrides.push(format!("threads={t}"));
    }
    if let Some(p) = &args.precision {
        overrides.push(format!("precision={:?}", p));
    }
    if let Some(name) = &args.teacher {
        let Some(t) = pbrl::preference::teacher::teacher_preset(name) else {
            let known: Vec<&str> = pbrl::preference::teacher::TEACHERS
                .iter()
                .map(|t| t.0)
                .collect();
            anyhow::bail!("unknown teacher \"{name}\"; known: {}", known.join(", "));
        };
        for (k, v) in [
            ("beta", t.beta),
            ("gamma", t.gamma),
            ("eps_mistake", t.eps_mistake),
            ("eps_skip", t.eps_skip),
            ("eps_equal", t.eps_equal),
        ] {
            overrides.push(format!("teacher.{k}={v:?}"));
        }
        overrides.push(format!("teacher.human={}", t.human));
        if name == "terminal" {
            overrides.push("human.interface=\"terminal\"".into());
        }
    }
    overrides.extend(args.overrides.iter().cloned());
    let file = match &args.config {
        Some(p) => Some(
            std::fs::read_to_string(p)
                .with_context(|| format!("cannot read --config {}", p.display()))?,
        ),
        None => None,
    };
    let config = pbrl::run::resolve::load(&args.preset, file.as_deref(), &overrides)?;
    if args.print_config {
        print!("{}", config.to_toml());
        return Ok(());
    }
    warn_if_paper_scale_on_cpu(&args.preset, &config);
    // What can only be checked on this machine, before anything is created.
    train::preflight(&config)?;
    let out = args.out.clone().unwrap_or_else(|| {
        PathBuf::from(format!(
            "runs/{}/{}/seed{}",
            config.task, config.algo, config.seed
        ))
    });
    if args.or_resume && out.join(files::CONFIG).exists() {
        let (_, stored) = RunDir::open(&out)?;
        if stored != config {
            anyhow::bail!(
                "{} holds a different run (its config.toml differs from these settings); pick another --out",
                out.display()
            );
        }
        if RunDir::is_finished(&out) {
            println!("{} is finished already; nothing to do", out.display());
            return Ok(());
        }
        return resume(&ResumeArgs { run: out });
    }
    let run = RunDir::create(&out, &config, &meta(&config))?;
    println!(
        "run folder {}  ({} {} seed {}, {} steps, {} thread(s), {})",
        out.display(),
        config.algo,
        config.task,
        config.seed,
        config.steps,
        config.threads,
        config.device
    );
    let stop = stop_flag()?;
    let pb = bar(config.steps);
    let started = std::time::Instant::now();
    let outcome = train::train(config.clone(), run, &stop, &mut report(&pb))?;
    pb.finish();
    finish(outcome, &out, &config, started);
    Ok(())
}

pub fn resume(args: &ResumeArgs) -> Result<()> {
    let (run, config) = RunDir::open(&args.run)?;
    let from = run
        .latest_checkpoint()
        .map_or("the start".into(), |p| p.display().to_string());
    println!("resuming {} from {from}", args.run.display());
    let stop = stop_flag()?;
    let pb = bar(config.steps);
    let started = std::time::Instant::now();
    let outcome = train::resume(config.clone(), run, &stop, &mut report(&pb))?;
    pb.finish();
    finish(outcome, &args.run, &config, started);
    Ok(())
}
