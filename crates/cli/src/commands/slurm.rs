//! `pbrl sweep --on slurm`: the sweep's unfinished runs as one Slurm job array. Each array task
//! runs one `pbrl train --or-resume` as a job step, so a preempted or `scancel --signal=TERM`-ed
//! task checkpoints (pbrl handles SIGTERM) and the next submission continues it; finished runs
//! (in their folders, or kept in `results/` with today's config) are never submitted again.
//! `pbrl sweep status` reads the run folders and, where `squeue` and `sacct` answer, the queue
//! and the accounting database.
//!
//! The sweep file's `[slurm]` table (every key optional):
//!
//! ```toml
//! [slurm]
//! cpus = 2            # --cpus-per-task (default: the sweep's threads)
//! gpus = 1            # --gres=gpu:N (default 0; add set = ["device=cuda"] to train on it)
//! mem = "8G"          # --mem
//! time = "12:00:00"   # --time
//! partition = "gpu"
//! account = "mylab"
//! max_running = 20    # --array=…%N
//! extra = ["--qos=normal"]
//! ```

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::Command;

use anyhow::{Context, Result, bail};

use pbrl_report::sweep::{Action, Job, Sweep, final_return, plan, train_args};

fn absolute(p: &Path) -> PathBuf {
    if p.is_absolute() {
        p.to_path_buf()
    } else {
        std::env::current_dir()
            .map(|d| d.join(p))
            .unwrap_or_else(|_| p.to_path_buf())
    }
}

/// Single-quotes `s` for the shell.
fn quote(s: &str) -> String {
    if !s.is_empty()
        && s.chars()
            .all(|c| c.is_ascii_alphanumeric() || "-_./=:,+@%".contains(c))
    {
        s.to_string()
    } else {
        format!("'{}'", s.replace('\'', "'\\''"))
    }
}

/// The sbatch script for the runs at `indices` of the sweep.
pub fn script(sweep: &Sweep, indices: &[usize], exe: &Path) -> String {
    let c = &sweep.slurm;
    let root = absolute(&sweep.root);
    let mut s = String::from("#!/bin/bash\n");
    let array: Vec<String> = indices.iter().map(usize::to_string).collect();
    let mut array = array.join(",");
    if let Some(n) = c.max_running {
        let _ = write!(array, "%{n}");
    }
    let mut directives = vec![
        "--job-name=pbrl-sweep".to_string(),
        format!("--array={array}"),
        "--ntasks=1".to_string(),
        format!("--cpus-per-task={}", c.cpus.unwrap_or(sweep.threads)),
        format!("--mem={}", c.mem.clone().unwrap_or_else(|| "4G".into())),
        format!(
            "--time={}",
            c.time.clone().unwrap_or_else(|| "24:00:00".into())
        ),
        format!("--output={}/logs/slurm-%A_%a.log", root.display()),
        // SIGTERM two minutes before the time limit: the run checkpoints and the next
        // submission continues it.
        "--signal=TERM@120".to_string(),
    ];
    if let Some(g) = c.gpus.filter(|&g| g > 0) {
        directives.push(format!("--gres=gpu:{g}"));
    }
    if let Some(p) = &c.partition {
        directives.push(format!("--partition={p}"));
    }
    if let Some(a) = &c.account {
        directives.push(format!("--account={a}"));
    }
    directives.extend(c.extra.clone().unwrap_or_default());
    for d in directives {
        let _ = writeln!(s, "#SBATCH {d}");
    }
    s.push_str(
        "# Written by `pbrl sweep --on slurm`. One array task per unfinished run folder; each runs\n\
         # `pbrl train --or-resume` as a job step: SIGTERM (preemption, time limit, scancel\n\
         # --signal=TERM) makes it checkpoint and exit, and resubmitting the sweep continues it.\n\
         set -euo pipefail\n\
         case \"$SLURM_ARRAY_TASK_ID\" in\n",
    );
    for &i in indices {
        let j = &sweep.runs[i];
        let mut job = j.clone();
        job.dir = absolute(&j.dir);
        let mut args = train_args(sweep, &job);
        args.insert(1, "--or-resume".into());
        let cmd: Vec<String> = args.iter().map(|a| quote(a)).collect();
        let _ = writeln!(
            s,
            "  {i}) exec srun --ntasks=1 {} {} ;;",
            quote(&exe.display().to_string()),
            cmd.join(" ")
        );
    }
    s.push_str("  *) echo \"pbrl sweep: no run for array task $SLURM_ARRAY_TASK_ID\" >&2; exit 2 ;;\nesac\n");
    s
}

pub fn submit(sweep: &Sweep, dry_run: bool) -> Result<()> {
    let exe = std::env::current_exe().context("cannot find the pbrl binary for the jobs")?;
    let pending: Vec<usize> = (0..sweep.runs.len())
        .filter(|&i| plan(sweep, &sweep.runs[i], &exe).pending())
        .collect();
    let n = sweep.runs.len();
    if pending.is_empty() {
        println!(
            "nothing to submit: all {n} runs in {} are finished (in their folders or kept in results/)",
            sweep.root.display()
        );
        return Ok(());
    }
    let text = script(sweep, &pending, &exe);
    if dry_run {
        print!("{text}");
        return Ok(());
    }
    let dir = sweep.root.join("slurm");
    std::fs::create_dir_all(&dir).with_context(|| format!("cannot create {}", dir.display()))?;
    std::fs::create_dir_all(sweep.root.join("logs"))?;
    let stamp = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_millis())
        .unwrap_or(0);
    let path = dir.join(format!("sweep-{stamp}.sbatch"));
    std::fs::write(&path, &text).with_context(|| format!("cannot write {}", path.display()))?;
    let out = Command::new("sbatch")
        .arg("--parsable")
        .arg(&path)
        .output()
        .context("cannot run sbatch: is this a Slurm login node (is `sbatch` on PATH)?")?;
    if !out.status.success() {
        bail!(
            "sbatch refused {}: {}",
            path.display(),
            String::from_utf8_lossy(&out.stderr).trim()
        );
    }
    let id = String::from_utf8_lossy(&out.stdout)
        .trim()
        .split(';')
        .next()
        .unwrap_or_default()
        .to_string();
    let mut log = std::fs::read_to_string(dir.join("submissions.tsv")).unwrap_or_default();
    for &i in &pending {
        let _ = writeln!(log, "{id}\t{i}\t{}", sweep.runs[i].dir.display());
    }
    pbrl::io::checkpoint::write_atomic(&dir.join("submissions.tsv"), log.as_bytes())?;
    println!(
        "submitted job array {id}: {} of {n} runs ({} finished already); script {}",
        pending.len(),
        n - pending.len(),
        path.display()
    );
    Ok(())
}

/// The queue's view: `JOBID_TASK STATE` for every array task `squeue` knows.
fn queue_states() -> Option<Vec<(String, String)>> {
    let out = Command::new("squeue")
        .args(["-h", "-r", "-o", "%i %T", "--name=pbrl-sweep"])
        .output()
        .ok()?;
    if !out.status.success() {
        return None;
    }
    Some(
        String::from_utf8_lossy(&out.stdout)
            .lines()
            .filter_map(|l| {
                let (a, b) = l.trim().split_once(' ')?;
                Some((a.to_string(), b.to_string()))
            })
            .collect(),
    )
}

/// The accounting database's state of array task `task` (`JOBID_INDEX`), where `sacct` works
/// (clusters without accounting storage answer with an error: then nothing).
fn accounting_state(task: &str) -> Option<String> {
    let out = Command::new("sacct")
        .args(["-n", "-X", "-P", "-o", "JobID,State", "-j", task])
        .output()
        .ok()?;
    if !out.status.success() {
        return None;
    }
    String::from_utf8_lossy(&out.stdout).lines().find_map(|l| {
        let (id, state) = l.split_once('|')?;
        (id == task).then(|| state.to_string())
    })
}

/// A run's state, and whether it is finished: in its folder, or (a folder not started here)
/// kept in `results/` with the config the sweep would run today, as `pbrl sweep` skips it.
fn progress(sweep: &Sweep, j: &Job, exe: &Path) -> (String, bool) {
    let dir = &j.dir;
    let finished = |dir: &Path| {
        let r = final_return(dir).map_or("-".into(), |r| format!("{r:.1}"));
        format!("finished, final return {r}")
    };
    match plan(sweep, j, exe) {
        Action::Skip => (finished(dir), true),
        Action::Kept(k) => (format!("kept in {}: {}", k.display(), finished(&k)), true),
        Action::Resume => {
            let step = pbrl::run::RunDir::open(dir).ok().and_then(|(r, c)| {
                let s = r
                    .latest_checkpoint()?
                    .file_stem()?
                    .to_string_lossy()
                    .trim_start_matches("step-")
                    .parse::<usize>()
                    .ok()?;
                Some(format!("checkpoint at step {s} of {}", c.steps))
            });
            let who = pbrl::run::RunDir::trained_by(dir)
                .map_or_else(String::new, |w| format!(", being trained by {w}"));
            let line = format!(
                "in progress, {}{who}",
                step.unwrap_or_else(|| "no checkpoint yet".into())
            );
            (line, false)
        }
        Action::Start => ("not started".into(), false),
    }
}

pub fn status(sweep: &Sweep) -> Result<()> {
    let submitted =
        std::fs::read_to_string(sweep.root.join("slurm/submissions.tsv")).unwrap_or_default();
    let queue = queue_states();
    let exe = std::env::current_exe().context("cannot find the pbrl binary")?;
    let n = sweep.runs.len();
    let mut finished = 0;
    for (i, j) in sweep.runs.iter().enumerate() {
        let (state, done) = progress(sweep, j, &exe);
        let mut line = format!("[{}/{n}] {}  {state}", i + 1, j.dir.display());
        finished += usize::from(done);
        // The newest submission of this run folder, and its queue state.
        let last = submitted.lines().rev().find_map(|l| {
            let f: Vec<&str> = l.split('\t').collect();
            (f.len() == 3 && Path::new(f[2]) == j.dir).then(|| format!("{}_{}", f[0], f[1]))
        });
        if let Some(task) = last {
            let state = queue
                .as_ref()
                .and_then(|q| q.iter().find(|(id, _)| *id == task).map(|(_, s)| s.clone()));
            match (&queue, state) {
                (_, Some(s)) => {
                    let _ = write!(line, "  [slurm {task}: {s}]");
                }
                (Some(_), None) => match accounting_state(&task) {
                    Some(s) => {
                        let _ = write!(line, "  [slurm {task}: {s}]");
                    }
                    None => {
                        let _ = write!(line, "  [slurm {task}: not in the queue]");
                    }
                },
                (None, None) => {
                    let _ = write!(line, "  [slurm {task}]");
                }
            }
        }
        println!("{line}");
    }
    println!("{finished} of {n} runs finished");
    Ok(())
}
