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

use super::shared::{cpu_kernel_flags, load_line, median, random_action, time_ms};

#[derive(Subcommand)]
pub enum BenchCommand {
    /// Environment stepping speed.
    Env(EnvBenchArgs),
    /// Median milliseconds per SAC update (critic + actor + temperature + target), pbrl vs the
    /// same update in PyTorch (benches/sac_update.py).
    SacUpdate(SacBenchArgs),
    /// Median ms per reward-ensemble training step (3 members 3x256, 128 pairs x 50 steps), pbrl
    /// vs the same step in PyTorch (benches/reward_update.py).
    RewardUpdate(RewardBenchArgs),
    /// Median ms for the k-NN state-entropy reward of one SAC batch against the buffer.
    KnnEntropy(KnnBenchArgs),
    /// Per-step action selection with and without PPE's proximal extension (EXT).
    Act(super::bench_ppe::ActBenchArgs),
    /// Reward-model training per query for QPA vs reward model + Morse network for PPE.
    QueryOverhead(super::bench_ppe::QueryOverheadArgs),
    /// Seconds to render one query clip (two segments side by side, APNG) for the human teacher.
    Clip(ClipBenchArgs),
    /// Seconds and bytes of one evaluation video (`eval.video`): a whole episode of random
    /// actions filmed and written as a run writes it.
    EvalVideo(EvalVideoBenchArgs),
}

#[derive(Args)]
pub struct EvalVideoBenchArgs {
    #[arg(long, default_value = "walker-walk")]
    pub task: String,
    /// Settings of the `[eval]` section (`eval.video_width`, `…_height`, `…_stride`).
    #[arg(long, default_value_t = 240)]
    pub width: usize,
    #[arg(long, default_value_t = 180)]
    pub height: usize,
    #[arg(long, default_value_t = 2)]
    pub stride: usize,
}

#[derive(Args)]
pub struct ClipBenchArgs {
    #[arg(long, default_value = "cheetah-run")]
    pub task: String,
    /// Steps per segment.
    #[arg(long, default_value_t = 50)]
    pub segment: usize,
    #[arg(long, default_value_t = 240)]
    pub width: usize,
    #[arg(long, default_value_t = 180)]
    pub height: usize,
    #[arg(long, default_value_t = 5)]
    pub repeat: usize,
    /// Render with the task's shadows and multisampling (the human teacher turns them off).
    #[arg(long)]
    pub shadows: bool,
}

#[derive(Args)]
pub struct RewardBenchArgs {
    #[arg(long, default_value_t = 128)]
    pub pairs: usize,
    #[arg(long, default_value_t = 50)]
    pub segment: usize,
    #[arg(long, default_value_t = 1)]
    pub threads: usize,
    #[arg(long, default_value_t = 30)]
    pub iters: usize,
    #[arg(long, default_value_t = 24)]
    pub obs: usize,
    #[arg(long, default_value_t = 6)]
    pub act: usize,
    /// Rounds of (pbrl, PyTorch) timed in alternation; the ratio printed is their median.
    #[arg(long, default_value_t = 3)]
    pub repeat: usize,
    #[arg(long)]
    pub no_python: bool,
    /// Also time the step with `precision = "bf16"`, in alternation with f32 (`repeat` rounds),
    /// and print the ratio.
    #[arg(long)]
    pub bf16: bool,
}

#[derive(Args)]
pub struct KnnBenchArgs {
    /// Buffered observations.
    #[arg(long, default_value_t = 10_000)]
    pub buffer: usize,
    /// SAC batch.
    #[arg(long, default_value_t = 256)]
    pub batch: usize,
    #[arg(long, default_value_t = 24)]
    pub obs: usize,
    #[arg(long, default_value_t = 1)]
    pub threads: usize,
    #[arg(long, default_value_t = 30)]
    pub iters: usize,
}

#[derive(Args)]
pub struct SacBenchArgs {
    #[arg(long, default_value_t = 256)]
    pub hidden: i64,
    #[arg(long, default_value_t = 256)]
    pub batch: usize,
    /// libtorch intra-op threads (both sides).
    #[arg(long, default_value_t = 1)]
    pub threads: usize,
    /// Timed updates (after 5 warm-up updates).
    #[arg(long, default_value_t = 50)]
    pub iters: usize,
    /// Observation and action sizes (default: walker's 24 and 6).
    #[arg(long, default_value_t = 24)]
    pub obs: usize,
    #[arg(long, default_value_t = 6)]
    pub act: usize,
    /// cpu, cuda or cuda:N (PyTorch runs on the CPU only when this is cpu).
    #[arg(long, default_value = "cpu")]
    pub device: pbrl::config::DeviceName,
    #[arg(long)]
    pub no_python: bool,
    /// Also time the update with `precision = "bf16"`, in alternation with f32, and print the
    /// ratio.
    #[arg(long)]
    pub bf16: bool,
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

pub fn run(cmd: &BenchCommand) -> Result<()> {
    match cmd {
        BenchCommand::Env(args) => env_bench(args),
        BenchCommand::SacUpdate(args) => sac_bench(args),
        BenchCommand::RewardUpdate(args) => reward_bench(args),
        BenchCommand::KnnEntropy(args) => knn_bench(args),
        BenchCommand::Act(args) => super::bench_ppe::act_bench(args),
        BenchCommand::QueryOverhead(args) => super::bench_ppe::query_overhead_bench(args),
        BenchCommand::Clip(args) => clip_bench(args),
        BenchCommand::EvalVideo(args) => eval_video_bench(args),
    }
}

fn env_bench(args: &EnvBenchArgs) -> Result<()> {
    if args.steps == 0 {
        bail!("--steps 0: give a positive number of steps to time, e.g. --steps 20000");
    }
    if args.repeat == 0 {
        bail!("--repeat 0: give at least one repetition, e.g. --repeat 3");
    }
    let tasks: Vec<String> = if args.task == "all" {
        // The DMC tasks: the Python baseline is dm_control's (Meta-World's is not wired up yet).
        pbrl_sim::dmc::task_names()
            .into_iter()
            .map(String::from)
            .collect()
    } else {
        vec![args.task.clone()]
    };
    println!(
        "pbrl bench env: {} steps per task, median of {} runs (the Python package: 5000 steps), single-threaded, {}",
        args.steps,
        args.repeat,
        load_line()
    );
    println!(
        "{:<18} {:>12} {:>14} {:>8} {:>14} {:>9}",
        "task", "pbrl step/s", "raw mj_step/s", "of raw", "python pkg/s", "speed-up"
    );
    for task in tasks {
        // pbrl and dm_control are timed in alternation, so that drift in the machine's speed
        // hits both sides of each ratio; the medians are reported.
        let (mut pbrl, mut raw, mut dmc, mut ratio, mut substeps) =
            (Vec::new(), Vec::new(), Vec::new(), Vec::new(), 1);
        for r in 0..args.repeat {
            let (p, m, s) = time_pbrl(&task, args.steps, args.seed + r as u64)?;
            pbrl.push(p);
            raw.push(m);
            substeps = s;
            if !args.no_python {
                let d = time_dm_control(&task, args.steps.min(5_000), args.seed + r as u64, 1)?[0];
                dmc.push(d);
                ratio.push(p / d);
            }
        }
        let (pbrl, raw) = (median(pbrl), median(raw));
        let raw_per_agent_step = raw / substeps as f64;
        let dmc = (!dmc.is_empty()).then(|| (median(dmc), median(ratio)));
        println!(
            "{:<18} {:>12.0} {:>14.0} {:>7.0}% {:>14} {:>9}",
            task,
            pbrl,
            raw,
            100.0 * pbrl / raw_per_agent_step,
            dmc.map_or("-".into(), |d| format!("{:.0}", d.0)),
            dmc.map_or("-".into(), |d| format!("{:.1}x", d.1)),
        );
    }
    println!(
        "of raw = pbrl steps/s ÷ (raw mj_step/s ÷ substeps); speed-up = median over the runs of pbrl ÷ the Python package's env.step (dm_control; metaworld 3.1.1 in its venv), timed in alternation."
    );
    println!(
        "RK4 tasks (cartpole) also pay the mj_step1 that dm_control's legacy step runs after mj_step."
    );
    Ok(())
}

/// (env steps/s, raw mj_step/s, substeps) on one core.
fn time_pbrl(task: &str, steps: usize, seed: u64) -> Result<(f64, f64, usize)> {
    if pbrl_sim::is_metaworld(task) {
        let mut env = pbrl_sim::metaworld::MetaWorldEnv::new(task)?;
        return time_env(&mut env, steps, seed, |e| e.physics_mut());
    }
    let mut env = DmcEnv::new(task)?;
    time_env(&mut env, steps, seed, |e| e.physics_mut())
}

fn time_env<E: Env>(
    env: &mut E,
    steps: usize,
    seed: u64,
    physics: impl Fn(&mut E) -> &mut pbrl_sim::physics::Physics,
) -> Result<(f64, f64, usize)> {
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
    let nu = spec.action_dim.min(physics(env).ctrl().len());
    for (i, a) in actions.iter().enumerate() {
        let p = physics(env);
        p.ctrl_mut()[..nu].copy_from_slice(&a[..nu]);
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

/// The kernel-deciding CPU flags for a bench line: `avx2 fma avx512f`, or `none of them`.
fn flags_text() -> String {
    let f = cpu_kernel_flags();
    if f.is_empty() {
        "none of them".into()
    } else {
        f.join(" ")
    }
}

fn bench_script(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../benches")
        .join(name)
}

/// Median ms per update of pbrl's SAC with fused or split twin critics.
fn time_sac(args: &SacBenchArgs, fused: bool) -> Result<f64> {
    let mut timer = sac_timer(args, fused, pbrl::agent::nn::Precision::F32)?;
    Ok(timer())
}

/// A SAC agent and its replay data; each call times `args.iters` updates (median ms, after 5
/// warm-up updates).
fn sac_timer(
    args: &SacBenchArgs,
    fused: bool,
    precision: pbrl::agent::nn::Precision,
) -> Result<impl FnMut() -> f64> {
    use pbrl::agent::replay::ReplayBuffer;
    use pbrl::agent::sac::{Sac, SacConfig};
    let device = args.device.open()?;
    let config = SacConfig {
        hidden: args.hidden,
        batch: args.batch,
        fused_critic: fused,
        ..SacConfig::default()
    };
    let mut sac = Sac::new(config, args.obs, args.act, 1e-4, 1e-4, device, 0);
    sac.set_precision(precision);
    let mut rng = SimRng::seed_from(0);
    let mut replay = ReplayBuffer::new(10_000, args.obs, args.act);
    for _ in 0..10_000 {
        let o: Vec<f32> = (0..args.obs).map(|_| rng.normal() as f32).collect();
        let a: Vec<f32> = (0..args.act)
            .map(|_| rng.uniform(-1.0, 1.0) as f32)
            .collect();
        replay.push(&o, &a, rng.normal() as f32, &o, true, 0);
    }
    let (iters, batch_size) = (args.iters, args.batch);
    let mut tick = 0;
    Ok(move || {
        time_ms(5, iters, || {
            let idx = replay.sample_uniform(&mut rng, batch_size);
            let batch = replay.batch(&idx, device);
            tick += 1; // as the main loop's steps: the target on every second update
            let stats = sac.update(&batch, &mut rng, tick);
            if let tch::Device::Cuda(i) = device {
                tch::Cuda::synchronize(i as i64);
            }
            std::hint::black_box(stats);
        })
    })
}

/// f32 against bf16 (`precision`) for the same update, timed in alternation (`rounds` rounds of
/// each, so drift in the machine's speed hits both): (f32 ms, bf16 ms), medians over rounds.
fn alternate(
    rounds: usize,
    mut f32: impl FnMut() -> f64,
    mut bf16: impl FnMut() -> f64,
) -> (f64, f64) {
    let (mut a, mut b) = (Vec::new(), Vec::new());
    for _ in 0..rounds.max(1) {
        a.push(f32());
        b.push(bf16());
    }
    (median(a), median(b))
}

fn sac_bench(args: &SacBenchArgs) -> Result<()> {
    if args.iters == 0 || args.threads == 0 {
        bail!("--iters and --threads must be at least 1");
    }
    tch::set_num_threads(args.threads as i32);
    println!(
        "pbrl bench sac-update: hidden {h}x2, batch {b}, obs {o}, act {a}, {t} thread(s), {d}, median of {i}, {load}",
        h = args.hidden,
        b = args.batch,
        o = args.obs,
        a = args.act,
        t = args.threads,
        d = args.device,
        i = args.iters,
        load = load_line()
    );
    let fused = time_sac(args, true)?;
    let split = time_sac(args, false)?;
    println!("pbrl, twin critics fused into one batched net   {fused:8.2} ms/update");
    println!("pbrl, twin critics as two nets                  {split:8.2} ms/update");
    if args.bf16 {
        use pbrl::agent::nn::Precision;
        let (f, b) = alternate(
            3,
            sac_timer(args, false, Precision::F32)?,
            sac_timer(args, false, Precision::Bf16)?,
        );
        println!(
            "precision, two nets, 3 rounds in alternation: f32 {f:.2} ms, bf16 {b:.2} ms, bf16/f32 {:.2} (CPU flags: {})",
            b / f,
            flags_text()
        );
    }
    if !args.no_python && args.device == pbrl::config::DeviceName::Cpu {
        let a = [
            args.hidden as usize,
            args.batch,
            args.threads,
            args.iters,
            args.obs,
            args.act,
        ]
        .map(|v| v.to_string());
        let torch = python_median_ms("sac_update.py", &a)?;
        println!("PyTorch (B-Pref's update, benches/sac_update.py) {torch:8.2} ms/update");
        println!(
            "ratio pbrl (default: two nets) / PyTorch = {:.2}",
            split / torch
        );
    }
    Ok(())
}

fn python() -> Option<PathBuf> {
    std::env::var_os("PBRL_PYTHON")
        .map(PathBuf::from)
        .or_else(|| option_env!("PBRL_PYTHON").map(PathBuf::from))
}

/// The Python package's own `env.step` rate: dm_control's for DMC tasks, metaworld's for
/// Meta-World tasks (as pip installs it, on its pinned MuJoCo 3.3.0).
fn time_dm_control(task: &str, steps: usize, seed: u64, repeat: usize) -> Result<Vec<f64>> {
    let (py, script) = if pbrl_sim::is_metaworld(task) {
        let py = std::env::var_os("PBRL_METAWORLD_PINNED_PYTHON")
            .map(PathBuf::from)
            .or_else(|| option_env!("PBRL_METAWORLD_PINNED_PYTHON").map(PathBuf::from))
            .context(
                "PBRL_METAWORLD_PINNED_PYTHON is not set: run scripts/setup, or pass --no-python",
            )?;
        (py, bench_script("metaworld_env_step.py"))
    } else {
        let py =
            python().context("PBRL_PYTHON is not set: run scripts/setup, or pass --no-python")?;
        (py, bench_script("dmc_env_step.py"))
    };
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

/// Runs a `benches/` Python script and returns its `median_ms`.
fn python_median_ms(script: &str, args: &[String]) -> Result<f64> {
    let py = python().context("PBRL_PYTHON is not set: run scripts/setup, or pass --no-python")?;
    let path = bench_script(script);
    let out = Command::new(&py)
        .arg(&path)
        .args(args)
        .output()
        .with_context(|| format!("cannot run {}", path.display()))?;
    if !out.status.success() {
        bail!("{script} failed:\n{}", String::from_utf8_lossy(&out.stderr));
    }
    let v: serde_json::Value =
        serde_json::from_slice(&out.stdout).with_context(|| format!("{script} printed no JSON"))?;
    v["median_ms"].as_f64().context("no median_ms")
}

/// `--pairs` labelled pairs of random segments (seeded), labels alternating.
fn random_pairs(args: &RewardBenchArgs) -> pbrl::preference::buffer::PreferenceBuffer {
    use pbrl::preference::buffer::{Label, PreferenceBuffer};
    use pbrl::preference::segments::Segment;
    let mut rng = SimRng::seed_from(0);
    let mut seg = || Segment {
        obs_dim: args.obs,
        act_dim: args.act,
        obs: (0..args.segment * args.obs)
            .map(|_| rng.normal() as f32)
            .collect(),
        act: (0..args.segment * args.act)
            .map(|_| rng.normal() as f32)
            .collect(),
        hidden: Vec::new(),
        states: Vec::new(),
    };
    let mut prefs = PreferenceBuffer::default();
    for i in 0..args.pairs {
        let (a, b) = (seg(), seg());
        prefs.push(
            a,
            b,
            if i % 2 == 0 {
                Label::First
            } else {
                Label::Second
            },
        );
    }
    prefs
}

fn reward_bench(args: &RewardBenchArgs) -> Result<()> {
    use pbrl::preference::reward::{RewardConfig, RewardEnsemble};
    if args.iters == 0 || args.threads == 0 || args.pairs == 0 || args.segment == 0 {
        bail!("--iters, --threads, --pairs and --segment must be at least 1");
    }
    tch::set_num_threads(args.threads as i32);
    println!(
        "pbrl bench reward-update: 3 members 3x256, {} pairs x {} steps, obs {} act {}, {} thread(s), median of {}, {}",
        args.pairs,
        args.segment,
        args.obs,
        args.act,
        args.threads,
        args.iters,
        load_line()
    );
    let prefs = random_pairs(args);
    let config = RewardConfig {
        batch: args.pairs,
        ..RewardConfig::default()
    };
    let mut model = RewardEnsemble::new(config, args.obs, args.act, tch::Device::Cpu);
    // One epoch over exactly `pairs` pairs is one training step of a `pairs`-pair minibatch.
    let mut shuffle = SimRng::seed_from(1);
    let views = pbrl::preference::reward::full_views(&prefs);
    if args.bf16 {
        let mut bf16 = RewardEnsemble::new(config, args.obs, args.act, tch::Device::Cpu);
        bf16.net.precision = pbrl::agent::nn::Precision::Bf16;
        let mut shuffle_b = SimRng::seed_from(1);
        let (f, b) = alternate(
            args.repeat,
            || {
                time_ms(3, args.iters, || {
                    std::hint::black_box(model.train_epoch(&prefs, &views, &mut shuffle));
                })
            },
            || {
                time_ms(3, args.iters, || {
                    std::hint::black_box(bf16.train_epoch(&prefs, &views, &mut shuffle_b));
                })
            },
        );
        println!(
            "precision, {} rounds in alternation: f32 {f:.2} ms/step, bf16 {b:.2} ms/step, bf16/f32 {:.2} (CPU flags: {})",
            args.repeat.max(1),
            b / f,
            flags_text()
        );
    }
    // pbrl and PyTorch are timed in alternation, so that drift in the machine's speed hits both
    // sides of each round's ratio; the median round is reported.
    let (mut ours, mut theirs, mut ratios) = (Vec::new(), Vec::new(), Vec::new());
    for round in 0..args.repeat.max(1) {
        let ms = time_ms(3, args.iters, || {
            std::hint::black_box(model.train_epoch(&prefs, &views, &mut shuffle));
        });
        ours.push(ms);
        if args.no_python {
            println!("round {}: pbrl {ms:8.2} ms/step", round + 1);
            continue;
        }
        let a = [
            args.pairs,
            args.segment,
            args.threads,
            args.iters,
            args.obs,
            args.act,
        ]
        .map(|v| v.to_string());
        let torch = python_median_ms("reward_update.py", &a)?;
        theirs.push(torch);
        ratios.push(ms / torch);
        println!(
            "round {}: pbrl {ms:8.2} ms/step, PyTorch {torch:8.2} ms/step, ratio {:.3}",
            round + 1,
            ms / torch
        );
    }
    println!(
        "pbrl (one [3, in, out] ensemble)                {:8.2} ms/step",
        median(ours)
    );
    if !ratios.is_empty() {
        println!(
            "PyTorch (B-Pref's 3 separate nets)              {:8.2} ms/step",
            median(theirs)
        );
        println!(
            "ratio pbrl / PyTorch = {:.2} (median of {} rounds timed in alternation)",
            median(ratios.clone()),
            ratios.len()
        );
    }
    Ok(())
}

fn knn_bench(args: &KnnBenchArgs) -> Result<()> {
    if args.iters == 0 || args.threads == 0 || args.buffer == 0 || args.batch == 0 {
        bail!("--iters, --threads, --buffer and --batch must be at least 1");
    }
    tch::set_num_threads(args.threads as i32);
    let mut rng = SimRng::seed_from(0);
    let buf: Vec<f32> = (0..args.buffer * args.obs)
        .map(|_| rng.normal() as f32)
        .collect();
    let buffer = pbrl::agent::knn::buffer_tensor(&buf, args.obs, tch::Device::Cpu);
    let batch = buffer.narrow(0, 0, args.batch.min(args.buffer) as i64);
    let ms = time_ms(3, args.iters, || {
        let _ = std::hint::black_box(tch::no_grad(|| {
            pbrl::agent::knn::knn_distance(&batch, &buffer, 5, 10_000)
        }));
    });
    println!(
        "pbrl bench knn-entropy: batch {} against {} observations of {} dims, k = 5, {} thread(s): {ms:.2} ms per batch (median of {}), {}",
        args.batch,
        args.buffer,
        args.obs,
        args.threads,
        args.iters,
        load_line()
    );
    Ok(())
}

fn clip_bench(args: &ClipBenchArgs) -> Result<()> {
    use pbrl_sim::render::{Camera, Frame, write_apng};
    if args.segment == 0 || args.repeat == 0 || args.width < 16 || args.height < 16 {
        bail!("--segment and --repeat must be at least 1, --width and --height at least 16");
    }
    let mut env = pbrl_sim::make(&args.task)?;
    let dim = env.spec().action_dim;
    let mut rng = SimRng::seed_from(0);
    env.reset(0)?;
    let mut states = Vec::new();
    for _ in 0..2 * args.segment {
        states.push(env.save_state());
        env.step(&random_action(&mut rng, dim))?;
    }
    let mut clip_env = if args.shadows {
        pbrl_sim::make(&args.task)?
    } else {
        pbrl_sim::make_for_clips(&args.task)?
    };
    let out = std::env::temp_dir().join(format!("pbrl-bench-clip-{}.png", std::process::id()));
    let mut render_s = 0.0;
    let ms = time_ms(1, args.repeat, || {
        let t0 = Instant::now();
        let mut frames = Vec::new();
        for t in 0..args.segment {
            let mut half = |st: &pbrl_sim::EnvState| -> Option<Frame> {
                clip_env.restore_state(st).ok()?;
                clip_env
                    .render(args.width, args.height, &Camera::Index(0))
                    .ok()
            };
            if let (Some(l), Some(r)) = (half(&states[t]), half(&states[args.segment + t])) {
                frames.push(Frame::side_by_side(&l, &r, 8));
            }
        }
        render_s = t0.elapsed().as_secs_f64();
        let _ = write_apng(&out, &frames, 25);
    });
    let bytes = std::fs::metadata(&out).map(|m| m.len()).unwrap_or(0);
    if std::env::var_os("PBRL_KEEP_CLIP").is_none() {
        let _ = std::fs::remove_file(&out);
    }
    println!(
        "pbrl bench clip: {} pair of {}-step segments at 2 x {}x{}: {:.0} ms per clip (rendering {:.0} ms of it, the rest APNG encoding), {} KiB, median of {}, {}",
        args.task,
        args.segment,
        args.width,
        args.height,
        ms,
        render_s * 1000.0,
        bytes / 1024,
        args.repeat,
        load_line()
    );
    Ok(())
}

fn eval_video_bench(args: &EvalVideoBenchArgs) -> Result<()> {
    use pbrl::io::video::EvalConfig;
    use pbrl::io::video::EvalVideo;
    let config = EvalConfig {
        video: true,
        video_width: args.width,
        video_height: args.height,
        video_stride: args.stride,
    };
    if args.stride == 0 {
        bail!("--stride must be at least 1");
    }
    let mut video = EvalVideo::new(&args.task, &config)?;
    let mut env = pbrl_sim::make(&args.task)?;
    let dim = env.spec().action_dim;
    let mut rng = SimRng::seed_from(0);
    env.reset(0)?;
    let started = Instant::now();
    let mut step_s = 0.0;
    video.capture(env.as_ref(), 0)?;
    let mut t = 0;
    loop {
        let t0 = Instant::now();
        let done = env.step(&random_action(&mut rng, dim))?.done;
        step_s += t0.elapsed().as_secs_f64();
        t += 1;
        video.capture(env.as_ref(), t)?;
        if done {
            break;
        }
    }
    let dir = std::env::temp_dir().join(format!("pbrl-bench-video-{}", std::process::id()));
    let path = video.finish(&dir, 0)?;
    let total = started.elapsed().as_secs_f64();
    let bytes = std::fs::metadata(&path).map(|m| m.len()).unwrap_or(0);
    let _ = std::fs::remove_dir_all(&dir);
    println!(
        "pbrl bench eval-video: {} episode of {t} steps, {} frames at {}x{} ({} fps): {:.1} s to film and write ({:.1} s of it stepping), {:.1} MiB, {}",
        args.task,
        t.div_ceil(args.stride) + usize::from(t % args.stride == 0),
        args.width,
        args.height,
        video.fps(),
        total,
        step_s,
        bytes as f64 / (1024.0 * 1024.0),
        load_line()
    );
    Ok(())
}
