//! `pbrl sweep`: tasks × algorithms × seeds (× any config key) as one `pbrl train` per run
//! folder, N at a time on this machine. Idempotent: a finished run is skipped, an interrupted
//! one is resumed, so the same command continues a sweep after a crash or a reboot.
//!
//! A sweep file (TOML; every key optional, flags override it):
//!
//! ```toml
//! root = "runs/sweep"          # run folders: ROOT/TASK/ALGO[/KEY=VALUE,…]/seedN
//! preset = "cpu-quick"
//! teacher = "oracle"
//! tasks = ["walker-walk", "cheetah-run"]
//! algos = ["ppe", "qpa", "pebble"]
//! seeds = [0, 1, 2, 3, 4]
//! jobs = 2                     # runs at once
//! threads = 1                  # libtorch threads per run
//! set = ["eval_episodes=10"]   # overrides for every run
//! [grid]                       # config keys to sweep (cartesian product)
//! "ppe.kappa" = [0.25, 0.5, 0.75]
//! ```

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Instant;

use anyhow::{Context, Result, bail};
use clap::Args;
use pbrl::run::RunDir;
use serde::Deserialize;

#[derive(Args)]
#[command(
    args_conflicts_with_subcommands = true,
    subcommand_precedence_over_arg = true
)]
pub struct SweepArgs {
    #[command(subcommand)]
    pub command: Option<SweepCommand>,
    #[command(flatten)]
    pub spec: SweepSpec,
    /// Where the runs go: `local` (this machine, `--jobs` at a time) or `slurm` (one job array,
    /// submitted with sbatch; the `[slurm]` table of the sweep file sets its resources).
    #[arg(long, default_value = "local")]
    pub on: String,
    /// Print the jobs and what would happen to each (with `--on slurm`: the sbatch script), run
    /// nothing.
    #[arg(long)]
    pub dry_run: bool,
}

#[derive(clap::Subcommand)]
pub enum SweepCommand {
    /// One line per run: finished, in progress (step), or not started; with the Slurm queue's
    /// state of the array task when `squeue` is present.
    Status(SweepSpec),
}

/// What a sweep is: a file and/or flags.
#[derive(Args, Clone, Default)]
pub struct SweepSpec {
    /// A sweep file (TOML); flags given here override its values.
    #[arg(long)]
    pub file: Option<PathBuf>,
    #[arg(long)]
    pub root: Option<PathBuf>,
    #[arg(long)]
    pub preset: Option<String>,
    #[arg(long)]
    pub teacher: Option<String>,
    /// Comma-separated tasks.
    #[arg(long, value_delimiter = ',')]
    pub tasks: Vec<String>,
    /// Comma-separated algorithms.
    #[arg(long, value_delimiter = ',')]
    pub algos: Vec<String>,
    /// Seeds: a list (0,1,2) or a range (0-4).
    #[arg(long)]
    pub seeds: Option<String>,
    /// Runs at once.
    #[arg(long)]
    pub jobs: Option<usize>,
    /// libtorch threads per run.
    #[arg(long)]
    pub threads: Option<usize>,
    /// `key=value` overrides for every run.
    pub set: Vec<String>,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SweepFile {
    pub root: Option<PathBuf>,
    pub preset: Option<String>,
    pub teacher: Option<String>,
    pub tasks: Option<Vec<String>>,
    pub algos: Option<Vec<String>>,
    pub seeds: Option<Vec<u64>>,
    pub jobs: Option<usize>,
    pub threads: Option<usize>,
    pub set: Option<Vec<String>>,
    pub grid: Option<BTreeMap<String, Vec<toml::Value>>>,
    pub slurm: Option<super::slurm::SlurmConfig>,
}

/// One run of the sweep.
#[derive(Debug, Clone, PartialEq)]
pub struct Job {
    pub task: String,
    pub algo: String,
    pub seed: u64,
    /// The grid point: `key=value` overrides, in key order.
    pub point: Vec<String>,
    pub dir: PathBuf,
}

/// The resolved sweep.
#[derive(Debug, Clone, PartialEq)]
pub struct Sweep {
    pub root: PathBuf,
    pub preset: String,
    pub teacher: String,
    pub jobs: usize,
    pub threads: usize,
    pub set: Vec<String>,
    pub runs: Vec<Job>,
    pub slurm: super::slurm::SlurmConfig,
}

pub fn parse_seeds(s: &str) -> Result<Vec<u64>> {
    let bad = || anyhow::anyhow!("--seeds {s:?}: give a list like 0,1,2 or a range like 0-4");
    if let Some((a, b)) = s.split_once('-') {
        let (a, b): (u64, u64) = (
            a.trim().parse().map_err(|_| bad())?,
            b.trim().parse().map_err(|_| bad())?,
        );
        if b < a {
            return Err(bad());
        }
        return Ok((a..=b).collect());
    }
    s.split(',')
        .map(|x| x.trim().parse().map_err(|_| bad()))
        .collect()
}

/// A TOML value as it is written on a command line (`0.5`, `true`, `"pebble"`).
fn value_text(v: &toml::Value) -> String {
    match v {
        toml::Value::String(s) => format!("\"{s}\""),
        other => other.to_string(),
    }
}

/// The folder name of a grid point: `key=value,…` (strings unquoted).
fn point_name(point: &[String]) -> String {
    point
        .iter()
        .map(|p| p.replace('"', ""))
        .collect::<Vec<_>>()
        .join(",")
}

pub fn resolve(args: &SweepSpec) -> Result<Sweep> {
    let file: SweepFile = match &args.file {
        Some(p) => {
            let text = std::fs::read_to_string(p)
                .with_context(|| format!("cannot read sweep file {}", p.display()))?;
            toml::from_str(&text).with_context(|| format!("sweep file {}", p.display()))?
        }
        None => SweepFile::default(),
    };
    let tasks = if args.tasks.is_empty() {
        file.tasks.unwrap_or_default()
    } else {
        args.tasks.clone()
    };
    let algos = if args.algos.is_empty() {
        file.algos.unwrap_or_default()
    } else {
        args.algos.clone()
    };
    let seeds = match &args.seeds {
        Some(s) => parse_seeds(s)?,
        None => file.seeds.unwrap_or_else(|| vec![0]),
    };
    if tasks.is_empty() || algos.is_empty() || seeds.is_empty() {
        bail!(
            "a sweep needs at least one task, algorithm and seed (--tasks walker-walk --algos ppe,qpa --seeds 0-4, or a sweep file)"
        );
    }
    let jobs = args.jobs.or(file.jobs).unwrap_or(1);
    let threads = args.threads.or(file.threads).unwrap_or(1);
    if jobs == 0 || threads == 0 {
        bail!("--jobs {jobs} --threads {threads}: both must be at least 1");
    }
    let mut set = file.set.unwrap_or_default();
    set.extend(args.set.iter().cloned());
    // The grid's cartesian product, keys in order.
    let mut points: Vec<Vec<String>> = vec![Vec::new()];
    for (key, values) in file.grid.unwrap_or_default() {
        if values.is_empty() {
            bail!("grid key {key} has no values");
        }
        let mut grown = Vec::new();
        for p in &points {
            for v in &values {
                let mut q = p.clone();
                q.push(format!("{key}={}", value_text(v)));
                grown.push(q);
            }
        }
        points = grown;
    }
    let root = args
        .root
        .clone()
        .or(file.root)
        .unwrap_or_else(|| PathBuf::from("runs/sweep"));
    let mut runs = Vec::new();
    for task in &tasks {
        for algo in &algos {
            for point in &points {
                for &seed in &seeds {
                    let mut dir = root.join(task).join(algo);
                    if !point.is_empty() {
                        dir = dir.join(point_name(point));
                    }
                    runs.push(Job {
                        task: task.clone(),
                        algo: algo.clone(),
                        seed,
                        point: point.clone(),
                        dir: dir.join(format!("seed{seed}")),
                    });
                }
            }
        }
    }
    let sweep = Sweep {
        root,
        preset: args
            .preset
            .clone()
            .or(file.preset)
            .unwrap_or_else(|| "cpu".into()),
        teacher: args
            .teacher
            .clone()
            .or(file.teacher)
            .unwrap_or_else(|| "oracle".into()),
        jobs,
        threads,
        set,
        runs,
        slurm: file.slurm.unwrap_or_default(),
    };
    // Every run's configuration must be valid before anything starts.
    for j in &sweep.runs {
        let mut o = vec![
            format!("task=\"{}\"", j.task),
            format!("algo=\"{}\"", j.algo),
            format!("seed={}", j.seed),
            format!("threads={}", sweep.threads),
        ];
        o.extend(sweep.set.iter().cloned());
        o.extend(j.point.iter().cloned());
        pbrl::config::load(&sweep.preset, None, &o)
            .with_context(|| format!("run {}", j.dir.display()))?;
    }
    Ok(sweep)
}

/// What the sweep does with a job's folder.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Action {
    Skip,
    Resume,
    Start,
}

pub fn action(dir: &Path) -> Action {
    if RunDir::is_finished(dir) {
        Action::Skip
    } else if dir.join("config.toml").exists() {
        Action::Resume
    } else {
        Action::Start
    }
}

/// The `pbrl train` arguments of a job (after the binary).
pub fn train_args(sweep: &Sweep, j: &Job) -> Vec<String> {
    let mut a: Vec<String> = [
        "train",
        "--task",
        &j.task,
        "--algo",
        &j.algo,
        "--teacher",
        &sweep.teacher,
        "--preset",
        &sweep.preset,
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    a.extend([
        "--seed".into(),
        j.seed.to_string(),
        "--threads".into(),
        sweep.threads.to_string(),
        "--out".into(),
        j.dir.display().to_string(),
    ]);
    a.extend(sweep.set.iter().cloned());
    a.extend(j.point.iter().cloned());
    a
}

fn train_command(sweep: &Sweep, j: &Job, exe: &Path) -> Command {
    let mut c = Command::new(exe);
    match action(&j.dir) {
        Action::Resume => {
            c.arg("resume").arg(&j.dir);
        }
        _ => {
            c.args(train_args(sweep, j));
        }
    }
    c
}

/// Waits for `child`; once the sweep is asked to stop (SIGINT/SIGTERM), passes SIGTERM on so the
/// run writes a checkpoint and exits, and keeps waiting for it.
fn wait_forwarding(
    mut child: std::process::Child,
    stop: &AtomicBool,
) -> std::io::Result<std::process::ExitStatus> {
    let mut forwarded = false;
    loop {
        if let Some(st) = child.try_wait()? {
            return Ok(st);
        }
        if stop.load(Ordering::SeqCst) && !forwarded {
            if let Ok(pid) = i32::try_from(child.id()) {
                // SAFETY: kill(2) on our own child's pid; no memory is touched.
                #[allow(unsafe_code)]
                unsafe {
                    libc::kill(pid, libc::SIGTERM);
                }
            }
            forwarded = true;
        }
        std::thread::sleep(std::time::Duration::from_millis(100));
    }
}

/// The return of a run's newest evaluation (eval.csv's last row).
pub fn final_return(dir: &Path) -> Option<f64> {
    pbrl::run::CsvTable::read(&dir.join("eval.csv"))
        .ok()?
        .last("true_episode_reward")?
        .parse()
        .ok()
}

pub fn run(args: &SweepArgs) -> Result<()> {
    if let Some(SweepCommand::Status(spec)) = &args.command {
        return super::slurm::status(&resolve(spec)?);
    }
    let sweep = resolve(&args.spec)?;
    match args.on.as_str() {
        "local" => {}
        "slurm" => return super::slurm::submit(&sweep, args.dry_run),
        other => bail!("--on {other}: use local or slurm"),
    }
    let exe = std::env::current_exe().context("cannot find the pbrl binary to run jobs with")?;
    let n = sweep.runs.len();
    println!(
        "pbrl sweep: {n} runs in {} ({} preset, teacher {}), {} at a time, {} thread(s) each",
        sweep.root.display(),
        sweep.preset,
        sweep.teacher,
        sweep.jobs,
        sweep.threads
    );
    let label = |i: usize, j: &Job| format!("[{}/{n}] {}", i + 1, j.dir.display());
    if args.dry_run {
        for (i, j) in sweep.runs.iter().enumerate() {
            let what = match action(&j.dir) {
                Action::Skip => "finished: skip".to_string(),
                Action::Resume => "interrupted: resume".to_string(),
                Action::Start => {
                    let c = train_command(&sweep, j, Path::new("pbrl"));
                    let a: Vec<String> = c
                        .get_args()
                        .map(|a| a.to_string_lossy().into_owned())
                        .collect();
                    format!("start: pbrl {}", a.join(" "))
                }
            };
            println!("{}  {what}", label(i, j));
        }
        return Ok(());
    }
    let logs = sweep.root.join("logs");
    std::fs::create_dir_all(&logs).with_context(|| format!("cannot create {}", logs.display()))?;
    let stop = Arc::new(AtomicBool::new(false));
    for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register(sig, Arc::clone(&stop))
            .context("cannot install the signal handler")?;
    }
    let next = Mutex::new(0usize);
    let failed = Mutex::new(Vec::new());
    std::thread::scope(|s| {
        for _ in 0..sweep.jobs.min(n) {
            s.spawn(|| {
                loop {
                    let i = {
                        let mut k = next.lock().unwrap_or_else(|e| e.into_inner());
                        if *k >= n {
                            return;
                        }
                        *k += 1;
                        *k - 1
                    };
                    if stop.load(Ordering::SeqCst) {
                        return; // stopping: start nothing new
                    }
                    let j = &sweep.runs[i];
                    let act = action(&j.dir);
                    if act == Action::Skip {
                        println!("{}  finished already: skipped", label(i, j));
                        continue;
                    }
                    let name = j
                        .dir
                        .strip_prefix(&sweep.root)
                        .unwrap_or(&j.dir)
                        .to_string_lossy()
                        .replace('/', "_");
                    let log = logs.join(format!("{name}.log"));
                    println!(
                        "{}  {}",
                        label(i, j),
                        if act == Action::Resume {
                            "resuming"
                        } else {
                            "starting"
                        }
                    );
                    let t0 = Instant::now();
                    let status = std::fs::OpenOptions::new()
                        .create(true)
                        .append(true)
                        .open(&log)
                        .and_then(|f| {
                            let e = f.try_clone()?;
                            let child = train_command(&sweep, j, &exe)
                                .stdout(Stdio::from(f))
                                .stderr(Stdio::from(e))
                                .spawn()?;
                            wait_forwarding(child, &stop)
                        });
                    let secs = t0.elapsed().as_secs_f64();
                    match status {
                        Ok(st) if st.success() && RunDir::is_finished(&j.dir) => println!(
                            "{}  finished in {secs:.0} s, final return {}",
                            label(i, j),
                            final_return(&j.dir).map_or("-".into(), |r| format!("{r:.1}"))
                        ),
                        Ok(st) => {
                            println!(
                                "{}  stopped ({st}) after {secs:.0} s; log {}",
                                label(i, j),
                                log.display()
                            );
                            failed
                                .lock()
                                .unwrap_or_else(|e| e.into_inner())
                                .push(j.dir.clone());
                        }
                        Err(e) => {
                            println!("{}  could not start: {e}", label(i, j));
                            failed
                                .lock()
                                .unwrap_or_else(|e| e.into_inner())
                                .push(j.dir.clone());
                        }
                    }
                }
            });
        }
    });
    let failed = failed.into_inner().unwrap_or_else(|e| e.into_inner());
    if stop.load(Ordering::SeqCst) {
        bail!(
            "stopped by a signal; running jobs wrote checkpoints. Run the same sweep again to continue"
        );
    }
    if failed.is_empty() {
        println!(
            "sweep complete: {n} runs finished in {}",
            sweep.root.display()
        );
        Ok(())
    } else {
        bail!(
            "{} of {n} runs did not finish (their logs are in {}); run the same sweep again to resume them",
            failed.len(),
            logs.display()
        )
    }
}
