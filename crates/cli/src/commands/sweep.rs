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
//! [[table]]                    # an ablation table: its rows are runs too (pbrl_report::sweep)
//! title = "Mixture ratio κ"
//! base = "ppe"                 # the row the others are tested against, at its defaults
//! algos = ["qpa"]              # other algorithms at their defaults
//! vary = { "ppe.kappa" = [0.0, 1.0] }  # the base with one key changed at a time
//! ```
//!
//! A folder is run once however many tables name it; `pbrl report --sweep FILE` reports the
//! sweep's runs and writes its tables.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Instant;

use anyhow::{Context, Result, bail};
use clap::Args;
use pbrl::run::RunDir;

use pbrl_report::sweep::{Action, Job, Sweep, SweepSpec, final_return, plan, resolve, train_args};

/// What a sweep is: a file and/or flags.
#[derive(Args, Clone, Default)]
pub struct SweepFlags {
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

impl SweepFlags {
    /// The library's sweep spec of these flags.
    pub fn spec(&self) -> SweepSpec {
        SweepSpec {
            file: self.file.clone(),
            root: self.root.clone(),
            preset: self.preset.clone(),
            teacher: self.teacher.clone(),
            tasks: self.tasks.clone(),
            algos: self.algos.clone(),
            seeds: self.seeds.clone(),
            jobs: self.jobs,
            threads: self.threads,
            set: self.set.clone(),
        }
    }
}

/// Where a sweep's runs go.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Target {
    /// This machine, `--jobs` at a time.
    Local,
    /// One Slurm job array, submitted with sbatch.
    Slurm,
}

#[derive(Args)]
#[command(
    args_conflicts_with_subcommands = true,
    subcommand_precedence_over_arg = true
)]
pub struct SweepArgs {
    #[command(subcommand)]
    pub command: Option<SweepCommand>,
    #[command(flatten)]
    pub spec: SweepFlags,
    /// Where the runs go: `local` (this machine, `--jobs` at a time) or `slurm` (one job array,
    /// submitted with sbatch; the `[slurm]` table of the sweep file sets its resources).
    #[arg(long, value_enum, default_value_t = Target::Local)]
    pub on: Target,
    /// Print the jobs and what would happen to each (with `--on slurm`: the sbatch script), run
    /// nothing.
    #[arg(long)]
    pub dry_run: bool,
}

#[derive(clap::Subcommand)]
pub enum SweepCommand {
    /// One line per run: finished (in its folder, or kept in `results/` with today's config), in
    /// progress (step, and the process training it now), or not started; with the Slurm
    /// queue's state of the array task when `squeue` is present.
    Status(SweepFlags),
}

/// The command that does a pending job's `act` (resume its folder, or train it from the start).
fn train_command(sweep: &Sweep, j: &Job, act: &Action, exe: &Path) -> Command {
    let mut c = Command::new(exe);
    if *act == Action::Resume {
        c.arg("resume").arg(&j.dir);
    } else {
        c.args(train_args(sweep, j));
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

pub fn run(args: &SweepArgs) -> Result<()> {
    if let Some(SweepCommand::Status(spec)) = &args.command {
        return super::slurm::status(&resolve(&spec.spec())?);
    }
    let sweep = resolve(&args.spec.spec())?;
    if args.on == Target::Slurm {
        return super::slurm::submit(&sweep, args.dry_run);
    }
    let exe = std::env::current_exe().context("cannot find the pbrl binary to run jobs with")?;
    println!(
        "pbrl sweep: {} in {} ({} preset, teacher {}), {} at a time, {} thread(s) each",
        super::shared::counted(sweep.runs.len(), "run"),
        sweep.root.display(),
        sweep.preset,
        sweep.teacher,
        sweep.jobs,
        sweep.threads
    );
    if args.dry_run {
        dry_run(&sweep, &exe);
        return Ok(());
    }
    let logs = sweep.root.join("logs");
    std::fs::create_dir_all(&logs).with_context(|| format!("cannot create {}", logs.display()))?;
    let stop = Arc::new(AtomicBool::new(false));
    for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register(sig, Arc::clone(&stop))
            .context("cannot install the signal handler")?;
    }
    let runner = Runner {
        sweep: &sweep,
        exe: &exe,
        logs: &logs,
        stop: &stop,
        next: Mutex::new(0),
        failed: Mutex::new(Vec::new()),
        elsewhere: AtomicUsize::new(0),
    };
    std::thread::scope(|s| {
        for _ in 0..sweep.jobs.min(sweep.runs.len()) {
            s.spawn(|| runner.work());
        }
    });
    runner.outcome()
}

/// `[3/12] runs/sweep/walker-walk/ppe/seed2`: a job as the sweep's lines name it.
fn label(sweep: &Sweep, i: usize) -> String {
    format!(
        "[{}/{}] {}",
        i + 1,
        sweep.runs.len(),
        sweep.runs[i].dir.display()
    )
}

/// `--dry-run`: what the sweep would do with each job, and the command of each it would start.
fn dry_run(sweep: &Sweep, exe: &Path) {
    for (i, j) in sweep.runs.iter().enumerate() {
        let act = plan(sweep, j, exe);
        if act.pending()
            && let Some(who) = RunDir::trained_by(&j.dir)
        {
            println!("{}  being trained by {who}: skip", label(sweep, i));
            continue;
        }
        let what = match &act {
            Action::Skip => "finished: skip".to_string(),
            Action::Kept(k) => format!("kept in {}: skip", k.display()),
            Action::Resume => "interrupted: resume".to_string(),
            Action::Start => {
                let c = train_command(sweep, j, &act, Path::new("pbrl"));
                let a: Vec<String> = c
                    .get_args()
                    .map(|a| a.to_string_lossy().into_owned())
                    .collect();
                format!("start: pbrl {}", a.join(" "))
            }
        };
        println!("{}  {what}", label(sweep, i));
    }
}

/// The sweep's jobs run `jobs` at a time: each worker takes the next job until none is left or
/// a signal asks to stop.
struct Runner<'a> {
    sweep: &'a Sweep,
    exe: &'a Path,
    logs: &'a Path,
    stop: &'a AtomicBool,
    next: Mutex<usize>,
    /// Runs that stopped or could not start.
    failed: Mutex<Vec<PathBuf>>,
    /// Runs another process was training.
    elsewhere: AtomicUsize,
}

impl Runner<'_> {
    fn work(&self) {
        loop {
            let i = {
                let mut k = self.next.lock().unwrap_or_else(|e| e.into_inner());
                if *k >= self.sweep.runs.len() {
                    return;
                }
                *k += 1;
                *k - 1
            };
            if self.stop.load(Ordering::SeqCst) {
                return; // stopping: start nothing new
            }
            self.job(i);
        }
    }

    /// Job `i`: skipped when done or trained elsewhere, else trained (started or resumed) into
    /// its folder with its output in the sweep's `logs/`.
    fn job(&self, i: usize) {
        let (sweep, j) = (self.sweep, &self.sweep.runs[i]);
        let act = plan(sweep, j, self.exe);
        match &act {
            Action::Skip => return println!("{}  finished already: skipped", label(sweep, i)),
            Action::Kept(k) => {
                return println!("{}  kept in {}: skipped", label(sweep, i), k.display());
            }
            Action::Resume | Action::Start => {}
        }
        if let Some(who) = RunDir::trained_by(&j.dir) {
            println!(
                "{}  being trained by {who}: skipped (not this sweep's to run)",
                label(sweep, i)
            );
            self.elsewhere.fetch_add(1, Ordering::SeqCst);
            return;
        }
        let name = j
            .dir
            .strip_prefix(&sweep.root)
            .unwrap_or(&j.dir)
            .to_string_lossy()
            .replace('/', "_");
        let log = self.logs.join(format!("{name}.log"));
        let verb = if act == Action::Resume {
            "resuming"
        } else {
            "starting"
        };
        println!("{}  {verb}", label(sweep, i));
        let t0 = Instant::now();
        let status = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(&log)
            .and_then(|f| {
                let e = f.try_clone()?;
                let child = train_command(sweep, j, &act, self.exe)
                    .stdout(Stdio::from(f))
                    .stderr(Stdio::from(e))
                    .spawn()?;
                wait_forwarding(child, self.stop)
            });
        let secs = t0.elapsed().as_secs_f64();
        match status {
            Ok(st) if st.success() && RunDir::is_finished(&j.dir) => println!(
                "{}  finished in {secs:.0} s, final return {}",
                label(sweep, i),
                final_return(&j.dir).map_or("-".into(), |r| format!("{r:.1}"))
            ),
            Ok(st) => {
                println!(
                    "{}  stopped ({st}) after {secs:.0} s; log {}",
                    label(sweep, i),
                    log.display()
                );
                self.fail(&j.dir);
            }
            Err(e) => {
                println!("{}  could not start: {e}", label(sweep, i));
                self.fail(&j.dir);
            }
        }
    }

    fn fail(&self, dir: &Path) {
        self.failed
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .push(dir.to_path_buf());
    }

    /// How the sweep ended, once every worker is done.
    fn outcome(self) -> Result<()> {
        let n = self.sweep.runs.len();
        let failed = self.failed.into_inner().unwrap_or_else(|e| e.into_inner());
        if self.stop.load(Ordering::SeqCst) {
            bail!(
                "stopped by a signal; running jobs wrote checkpoints. Run the same sweep again to continue"
            );
        }
        let elsewhere = self.elsewhere.into_inner();
        if failed.is_empty() && elsewhere == 0 {
            println!(
                "sweep complete: {n} runs finished in {}",
                self.sweep.root.display()
            );
            Ok(())
        } else if failed.is_empty() {
            println!(
                "sweep done here: {elsewhere} of {n} runs were being trained by another process and are left to it; run the same sweep again once they end to check"
            );
            Ok(())
        } else {
            bail!(
                "{} of {n} runs did not finish (their logs are in {}); run the same sweep again to resume them",
                failed.len(),
                self.logs.display()
            )
        }
    }
}
