//! `pbrl sweep --on slurm` against a real single-node Slurm (Debian's slurmctld, slurmd and munge,
//! installed by scripts/setup) that this test starts in a temporary folder: a 2 tasks × 2 seeds
//! sweep completes; submitting it again starts nothing; a run cancelled with
//! `scancel --signal=TERM` checkpoints and is finished by the next submission, ending exactly as
//! an uninterrupted local run.

#![allow(clippy::unwrap_used)]

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

fn pbrl() -> Command {
    Command::new(env!("CARGO_BIN_EXE_pbrl"))
}

fn have(bin: &str) -> bool {
    Command::new("sh")
        .args(["-c", &format!("command -v {bin}")])
        .stdout(Stdio::null())
        .status()
        .is_ok_and(|s| s.success())
}

fn sh(cmd: &str) -> String {
    let out = Command::new("sh").args(["-c", cmd]).output().unwrap();
    String::from_utf8_lossy(&out.stdout).trim().to_string()
}

/// The daemons, stopped when the test ends (pass or fail).
struct Cluster {
    dir: PathBuf,
    conf: PathBuf,
    daemons: Vec<Child>,
}

impl Drop for Cluster {
    fn drop(&mut self) {
        for d in &mut self.daemons {
            let _ = Command::new("kill")
                .args(["-TERM", &d.id().to_string()])
                .status();
        }
        for d in &mut self.daemons {
            let _ = d.wait();
        }
        let _ = std::fs::remove_dir_all(&self.dir);
    }
}

fn wait_for(what: &str, secs: u64, mut ok: impl FnMut() -> bool) {
    let t0 = Instant::now();
    while !ok() {
        assert!(
            t0.elapsed() < Duration::from_secs(secs),
            "timed out waiting for {what}"
        );
        std::thread::sleep(Duration::from_millis(250));
    }
}

fn start_cluster() -> Cluster {
    for bin in [
        "slurmctld",
        "slurmd",
        "sbatch",
        "squeue",
        "scancel",
        "munged",
        "munge",
    ] {
        assert!(
            have(bin) || Path::new(&format!("/usr/sbin/{bin}")).exists(),
            "{bin} is missing: run scripts/setup (it installs Debian's slurm-wlm and munge)"
        );
    }
    // munge authenticates Slurm's messages; start its daemon unless one is running.
    if !Command::new("sh")
        .args(["-c", "munge -n | unmunge >/dev/null 2>&1"])
        .status()
        .unwrap()
        .success()
    {
        let _ = std::fs::create_dir_all("/run/munge");
        let st = Command::new("sh")
            .args(["-c", "/usr/sbin/munged --force 2>&1 || munged --force 2>&1"])
            .status()
            .unwrap();
        assert!(st.success(), "munged did not start");
        wait_for("munge", 20, || {
            Command::new("sh")
                .args(["-c", "munge -n | unmunge >/dev/null 2>&1"])
                .status()
                .unwrap()
                .success()
        });
    }
    let dir = std::env::temp_dir().join(format!("pbrl-slurm-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    for d in ["state", "spool", "log"] {
        std::fs::create_dir_all(dir.join(d)).unwrap();
    }
    let host = sh("hostname -s");
    // The daemons run as whoever runs the test (root on the project's machines).
    let user = sh("id -un");
    let port = 20_000 + (std::process::id() % 5000) * 2;
    let conf = dir.join("slurm.conf");
    let d = dir.display();
    std::fs::write(
        &conf,
        format!(
            "ClusterName=pbrltest\nSlurmctldHost={host}\nSlurmUser={user}\nSlurmdUser={user}\n\
             AuthType=auth/munge\nStateSaveLocation={d}/state\nSlurmdSpoolDir={d}/spool\n\
             SlurmctldPidFile={d}/slurmctld.pid\nSlurmdPidFile={d}/slurmd.pid\n\
             SlurmctldLogFile={d}/log/slurmctld.log\nSlurmdLogFile={d}/log/slurmd.log\n\
             SlurmctldPort={port}\nSlurmdPort={}\nProctrackType=proctrack/linuxproc\n\
             TaskPlugin=task/none\nJobAcctGatherType=jobacct_gather/none\n\
             SelectType=select/cons_tres\nSelectTypeParameters=CR_Core_Memory\nReturnToService=2\n\
             MpiDefault=none\nNodeName={host} CPUs=2 RealMemory=8000 State=UNKNOWN\n\
             PartitionName=test Nodes={host} Default=YES MaxTime=INFINITE State=UP\n",
            port + 1
        ),
    )
    .unwrap();
    let daemon = |bin: &str| {
        Command::new(bin)
            .args(["-D", "-f"])
            .arg(&conf)
            .env("SLURM_CONF", &conf)
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .unwrap_or_else(|e| panic!("cannot start {bin}: {e}"))
    };
    let cluster = Cluster {
        daemons: vec![daemon("slurmctld"), daemon("slurmd")],
        conf: conf.clone(),
        dir,
    };
    wait_for("the node to be idle", 60, || {
        let out = Command::new("sinfo")
            .args(["-h", "-o", "%T"])
            .env("SLURM_CONF", &conf)
            .output()
            .unwrap();
        String::from_utf8_lossy(&out.stdout).contains("idle")
    });
    cluster
}

const TINY: [&str; 7] = [
    "seed_steps=200",
    "eval_every=400",
    "eval_episodes=1",
    "checkpoint_every=400",
    "sac.hidden=16",
    "sac.batch=16",
    "replay_capacity=5000",
];

fn sweep_file(
    dir: &Path,
    tasks: &[&str],
    seeds: &[u64],
    steps: usize,
    checkpoint: usize,
) -> PathBuf {
    let mut set: Vec<String> = TINY.iter().map(|s| format!("\"{s}\"")).collect();
    set.push(format!("\"steps={steps}\""));
    set.push(format!("\"checkpoint_every={checkpoint}\""));
    let text = format!(
        "root = \"{}\"\npreset = \"cpu\"\ntasks = {:?}\nalgos = [\"sac\"]\nseeds = {:?}\nset = [{}]\n\
         [slurm]\ncpus = 1\nmem = \"1000M\"\ntime = \"00:20:00\"\n",
        dir.join("runs").display(),
        tasks,
        seeds,
        set.join(", ")
    );
    let p = dir.join(format!("sweep-{steps}.toml"));
    std::fs::write(&p, text).unwrap();
    p
}

fn sweep(cluster: &Cluster, args: &[&str], file: &Path) -> String {
    let out = pbrl()
        .arg("sweep")
        .args(args)
        .arg("--file")
        .arg(file)
        .env("SLURM_CONF", &cluster.conf)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "pbrl sweep {args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).to_string()
}

fn finished(dir: &Path) -> bool {
    pbrl::run::RunDir::is_finished(dir)
}

#[test]
fn slurm_sweep_completes_skips_finished_runs_and_resumes_a_cancelled_one() {
    let cluster = start_cluster();
    let work = cluster.dir.join("work");
    std::fs::create_dir_all(&work).unwrap();

    // 2 tasks × 2 seeds as one job array.
    let file = sweep_file(
        &work,
        &["cartpole-swingup", "walker-stand"],
        &[0, 1],
        800,
        400,
    );
    let script = sweep(&cluster, &["--on", "slurm", "--dry-run"], &file);
    assert!(
        script.contains("#SBATCH --array=0,1,2,3") && script.contains("--or-resume"),
        "{script}"
    );
    let out = sweep(&cluster, &["--on", "slurm"], &file);
    assert!(
        out.contains("submitted job array") && out.contains("4 of 4 runs"),
        "{out}"
    );
    let mut runs: Vec<PathBuf> = Vec::new();
    for t in ["cartpole-swingup", "walker-stand"] {
        for seed in 0..2 {
            runs.push(work.join(format!("runs/{t}/sac/seed{seed}")));
        }
    }
    wait_for("the 4 runs", 600, || runs.iter().all(|r| finished(r)));
    let again = sweep(&cluster, &["--on", "slurm"], &file);
    assert!(again.contains("nothing to submit"), "{again}");
    let status = sweep(&cluster, &["status"], &file);
    assert!(status.contains("4 of 4 runs finished"), "{status}");

    // A longer run, cancelled with SIGTERM once it has a checkpoint, then resubmitted.
    let long = sweep_file(&work, &["cartpole-swingup"], &[5], 4000, 500);
    let out = sweep(&cluster, &["--on", "slurm"], &long);
    let id = out
        .split("submitted job array ")
        .nth(1)
        .and_then(|s| s.split(':').next())
        .unwrap()
        .to_string();
    let run = work.join("runs/cartpole-swingup/sac/seed5");
    wait_for("the first checkpoint", 300, || {
        run.join("checkpoints/step-000000500.pbrl").exists()
    });
    let st = Command::new("scancel")
        .args(["--signal=TERM", &id])
        .env("SLURM_CONF", &cluster.conf)
        .status()
        .unwrap();
    assert!(st.success(), "scancel failed");
    wait_for("the cancelled job to leave the queue", 120, || {
        let out = Command::new("squeue")
            .args(["-h", "-j", &id])
            .env("SLURM_CONF", &cluster.conf)
            .output()
            .unwrap();
        String::from_utf8_lossy(&out.stdout).trim().is_empty()
    });
    assert!(
        !finished(&run),
        "the TERM came after the run ended: nothing was tested"
    );
    let status = sweep(&cluster, &["status"], &long);
    assert!(
        status.contains("in progress, checkpoint at step"),
        "{status}"
    );
    let out = sweep(&cluster, &["--on", "slurm"], &long);
    assert!(out.contains("submitted job array"), "{out}");
    wait_for("the resumed run", 600, || finished(&run));
    let logs = std::fs::read_dir(work.join("runs/logs"))
        .unwrap()
        .map(|e| std::fs::read_to_string(e.unwrap().path()).unwrap_or_default())
        .collect::<String>();
    assert!(
        logs.contains("stopped at step") && logs.contains("resuming"),
        "{logs}"
    );

    // The interrupted run ends as the same run never interrupted, trained locally.
    let reference = work.join("reference");
    let mut args: Vec<String> = [
        "train",
        "--task",
        "cartpole-swingup",
        "--algo",
        "sac",
        "--teacher",
        "oracle",
        "--preset",
        "cpu",
        "--seed",
        "5",
        "--threads",
        "1",
        "--out",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    args.push(reference.display().to_string());
    args.extend(TINY.iter().map(|s| s.to_string()));
    args.extend(["steps=4000".into(), "checkpoint_every=500".into()]);
    let out = pbrl().args(&args).output().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_eq!(
        std::fs::read_to_string(run.join("eval.csv")).unwrap(),
        std::fs::read_to_string(reference.join("eval.csv")).unwrap()
    );
}
