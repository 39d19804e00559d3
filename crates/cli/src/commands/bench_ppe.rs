//! PPE's two costs: `pbrl bench act` (per-step action selection with and without the proximal
//! extension) and `pbrl bench query-overhead` (reward-model training per query for QPA against
//! reward-model + Morse training for PPE, as the paper's Appendix F.2 times them).

use anyhow::{Result, bail};
use clap::Args;
use pbrl::Config;
use pbrl::agent::sac::Sac;
use pbrl::methods::ppe::Ppe;
use pbrl::train::feedback::Feedback;
use pbrl_sim::rng::SimRng;
use pbrl_sim::{Env, OracleKey};

use super::shared::{load_line, random_action, time_ms};

#[derive(Args)]
pub struct ActBenchArgs {
    #[arg(long, default_value = "walker-walk")]
    pub task: String,
    /// Config preset for the network sizes (`cpu`: SAC 256x2; `paper`: 1024x2).
    #[arg(long, default_value = "cpu")]
    pub preset: String,
    /// Actions timed per repetition; the median over repetitions is reported.
    #[arg(long, default_value_t = 2000)]
    pub steps: usize,
    #[arg(long, default_value_t = 7)]
    pub repeat: usize,
    #[arg(long, default_value_t = 1)]
    pub threads: usize,
}

#[derive(Args)]
pub struct QueryOverheadArgs {
    #[arg(long, default_value = "walker-walk")]
    pub task: String,
    #[arg(long, default_value = "cpu")]
    pub preset: String,
    /// Query rounds timed (the paper averages five).
    #[arg(long, default_value_t = 5)]
    pub queries: usize,
    #[arg(long, default_value_t = 1)]
    pub threads: usize,
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
}

fn config_for(preset: &str, task: &str, algo: &str, threads: usize) -> Result<Config> {
    Ok(pbrl::run::resolve::load(
        preset,
        None,
        &[
            format!("task=\"{task}\""),
            format!("algo=\"{algo}\""),
            format!("threads={threads}"),
        ],
    )?)
}

/// Observations of `n` steps of a random policy (their states are what the policy acts on).
fn random_observations(env: &mut dyn Env, n: usize, seed: u64) -> Result<Vec<Vec<f32>>> {
    let mut rng = SimRng::seed_from(seed);
    let dim = env.spec().action_dim;
    let mut obs = env.reset(seed)?;
    let mut out = Vec::with_capacity(n);
    for i in 0..n {
        out.push(obs.iter().map(|&v| v as f32).collect());
        let tr = env.step(&random_action(&mut rng, dim))?;
        obs = if tr.done {
            env.reset(seed + i as u64 + 1)?
        } else {
            tr.observation
        };
    }
    Ok(out)
}

pub fn act_bench(args: &ActBenchArgs) -> Result<()> {
    if args.steps == 0 || args.repeat == 0 || args.threads == 0 {
        bail!("--steps, --repeat and --threads must be at least 1");
    }
    let config = config_for(&args.preset, &args.task, "ppe", args.threads)?;
    tch::set_num_threads(args.threads as i32);
    let mut env = pbrl_sim::make(&args.task)?;
    let spec = env.spec().clone();
    let (o, a) = (spec.observation_dim, spec.action_dim);
    let sac = Sac::new(
        config.sac.clone(),
        o,
        a,
        config.actor_lr(),
        config.critic_lr(),
        tch::Device::Cpu,
        0,
    );
    let observations = random_observations(env.as_mut(), args.steps, 1)?;
    // A Morse network trained on some of these states, so the gradient is a real one.
    let mut ppe = Ppe::new(
        &config.methods.ppe,
        o,
        a,
        tch::Device::Cpu,
        SimRng::seed_from(2),
    );
    let mut rows = Vec::new();
    let mut rng = SimRng::seed_from(3);
    for obs in observations.iter().take(500) {
        rows.extend_from_slice(obs);
        rows.extend(sac.act(obs, false, &mut rng));
    }
    let data = tch::Tensor::from_slice(&rows).view([-1, (o + a) as i64]);
    ppe.morse.train(&data, 50, 128, 8, &mut rng);
    ppe.host = ppe.morse.host();
    ppe.stats.updates = 1;
    println!(
        "pbrl bench act: {} ({o} obs, {a} actions), SAC actor {}x{} ({} preset), Morse {}x{}, {} thread(s), median of {} x {} steps, {}",
        args.task,
        config.sac.hidden,
        config.sac.depth,
        args.preset,
        config.methods.ppe.hidden,
        config.methods.ppe.depth,
        args.threads,
        args.repeat,
        args.steps,
        load_line()
    );
    let per_step = |ms: f64| ms * 1000.0 / args.steps as f64;
    let plain = per_step(time_ms(1, args.repeat, || {
        for obs in &observations {
            std::hint::black_box(sac.act(obs, false, &mut rng));
        }
    }));
    let ext = per_step(time_ms(1, args.repeat, || {
        for obs in &observations {
            std::hint::black_box(ppe.act(&sac, obs, &mut rng));
        }
    }));
    println!("SAC policy sample (no EXT)          {plain:8.1} µs/step");
    println!("EXT: policy + Morse ∇ + shift       {ext:8.1} µs/step");
    println!("ratio EXT / no EXT = {:.2}", ext / plain);
    println!(
        "mean shift ‖μ_E − μ_T‖ = {:.4} (pre-tanh; √(2ε)·σ-scaled)",
        ppe.take_mean_shift()
    );
    Ok(())
}

/// What a timed pass trains after each query.
#[derive(Clone, Copy, PartialEq)]
enum Pass {
    /// QPA alone.
    Qpa,
    /// QPA's queries and labels, with PPE's Morse network trained after each round as PPE
    /// trains it (MDQ and EXT off, so nothing QPA does changes): PPE's own added cost on
    /// identical labels.
    QpaWithMorse { parallel: bool },
    /// PPE on its own (MDQ) queries.
    Ppe,
}

/// One round's seconds: r̂'s training, the Morse update (on its own thread under
/// `ppe.parallel`) and the wall time of the whole training phase.
struct Round {
    reward: f64,
    morse: f64,
    wall: f64,
    /// The reward model's minibatch steps in this round.
    steps: u64,
}

/// One timed pass: its own task, random-policy episodes (the same in every pass) and feedback.
struct PassRun {
    config: Config,
    env: Box<dyn Env>,
    fb: Feedback,
    rng: SimRng,
    seed: u64,
    episode: u64,
    returns: Vec<f64>,
}

impl PassRun {
    fn new(args: &QueryOverheadArgs, pass: Pass) -> Result<Self> {
        let algo = if pass == Pass::Ppe { "ppe" } else { "qpa" };
        let config = config_for(&args.preset, &args.task, algo, args.threads)?;
        let env = pbrl_sim::make(&args.task)?;
        let spec = env.spec().clone();
        let mut fb = Feedback::new(&config, &spec, tch::Device::Cpu);
        if let Pass::QpaWithMorse { parallel } = pass {
            let mut ppe = config_for(&args.preset, &args.task, "ppe", args.threads)?
                .methods
                .ppe;
            (ppe.ext, ppe.mdq, ppe.parallel) = (Some(false), Some(false), parallel);
            fb.plugins.push(Box::new(Ppe::new(
                &ppe,
                spec.observation_dim,
                spec.action_dim,
                tch::Device::Cpu,
                SimRng::derived(config.seed, "morse"),
            )));
        }
        let mut run = PassRun {
            env,
            fb,
            rng: SimRng::seed_from(args.seed),
            seed: args.seed,
            episode: 0,
            returns: Vec::new(),
            config,
        };
        for _ in 0..run.config.feedback.candidate_episodes.min(10) {
            run.add_episode()?;
        }
        Ok(run)
    }

    fn add_episode(&mut self) -> Result<()> {
        let key = OracleKey::for_teacher_or_evaluator();
        let dim = self.env.spec().action_dim;
        let mut obs = self.env.reset(self.seed * 1000 + self.episode)?;
        self.episode += 1;
        let mut total = 0.0;
        loop {
            let act = random_action(&mut self.rng, dim);
            let tr = self.env.step(&act)?;
            let o32: Vec<f32> = obs.iter().map(|&v| v as f32).collect();
            let a32: Vec<f32> = act.iter().map(|&v| v as f32).collect();
            total += tr.hidden.reveal(&key).reward;
            self.fb.record(&o32, &a32, tr.hidden);
            obs = tr.observation;
            if tr.done {
                break;
            }
        }
        self.fb.end_episode();
        self.returns.push(total);
        Ok(())
    }

    /// Query round `q` after two fresh episodes.
    fn round(&mut self, q: usize) -> Result<Round> {
        self.add_episode()?;
        self.add_episode()?;
        let r = &self.returns;
        let recent = r.iter().rev().take(10).sum::<f64>() / r.len().min(10) as f64;
        let before = self.fb.model.steps_taken;
        let log = self
            .fb
            .query_round(&self.config, (q + 1) * 5000, recent, q == 0);
        Ok(Round {
            reward: log.reward_seconds,
            morse: log.beside_seconds,
            wall: log.train_seconds,
            steps: self.fb.model.steps_taken - before,
        })
    }
}

pub fn query_overhead_bench(args: &QueryOverheadArgs) -> Result<()> {
    if args.queries == 0 || args.threads == 0 {
        bail!("--queries and --threads must be at least 1");
    }
    tch::set_num_threads(args.threads as i32);
    println!(
        "pbrl bench query-overhead: {} ({} preset), {} query rounds from random-policy episodes, oracle teacher, {} libtorch thread(s), {}",
        args.task,
        args.preset,
        args.queries,
        args.threads,
        load_line()
    );
    // The four passes go round by round in turn, so a drift of the machine's speed over the
    // minutes of the bench falls on all of them alike.
    let passes = [
        Pass::Qpa,
        Pass::QpaWithMorse { parallel: true },
        Pass::QpaWithMorse { parallel: false },
        Pass::Ppe,
    ];
    let mut runs = passes
        .iter()
        .map(|&p| PassRun::new(args, p))
        .collect::<Result<Vec<_>>>()?;
    let mut times: [Vec<Round>; 4] = Default::default();
    for q in 0..args.queries {
        for (run, t) in runs.iter_mut().zip(times.iter_mut()) {
            t.push(run.round(q)?);
        }
    }
    let [qpa, side, seq, ppe] = times;
    let (qpa_labels, ppe_labels) = (runs[0].fb.counters.labelled, runs[3].fb.counters.labelled);
    let mean = |v: &[Round], f: fn(&Round) -> f64| v.iter().map(f).sum::<f64>() / v.len() as f64;
    println!("per query, wall seconds of the training phase (round by round):");
    for (q, (((a, b), c), d)) in qpa.iter().zip(&side).zip(&seq).zip(&ppe).enumerate() {
        println!(
            "  query {}: QPA {:7.2}   QPA + Morse alongside {:7.2}   QPA + Morse after {:7.2}   PPE {:7.2} (reward {:6.2}, Morse {:5.2} alongside)",
            q + 1,
            a.wall,
            b.wall,
            c.wall,
            d.wall,
            d.reward,
            d.morse
        );
    }
    let (q, s, t, p) = (
        mean(&qpa, |r| r.wall),
        mean(&side, |r| r.wall),
        mean(&seq, |r| r.wall),
        mean(&ppe, |r| r.wall),
    );
    println!("QPA: reward model {q:.2} s/query ({qpa_labels} labels at the end)");
    println!(
        "on QPA's own labels, PPE's Morse update ({:.2} s on its thread, {:.2} s after r̂):",
        mean(&side, |r| r.morse),
        mean(&seq, |r| r.morse)
    );
    println!(
        "  alongside r̂ (ppe.parallel = true, the default): {s:.2} s/query, ratio {:.3}",
        s / q
    );
    println!(
        "  after r̂ (ppe.parallel = false):                 {t:.2} s/query, ratio {:.3}",
        t / q
    );
    println!(
        "PPE on its own MDQ labels: {p:.2} s/query ({ppe_labels} labels; reward model {:.2}, Morse {:.2} alongside), ratio PPE / QPA = {:.3} (the paper: 50.42 s / 45.29 s = 1.11)",
        mean(&ppe, |r| r.reward),
        mean(&ppe, |r| r.morse),
        p / q
    );
    // Where end-to-end time goes: how many minibatch steps the reward model needed (it stops at
    // accuracy 0.98) and what one step cost.
    let steps = |v: &[Round]| v.iter().map(|r| r.steps).sum::<u64>() as f64 / v.len() as f64;
    let per_step = |v: &[Round]| {
        1000.0 * v.iter().map(|r| r.reward).sum::<f64>()
            / v.iter().map(|r| r.steps).sum::<u64>().max(1) as f64
    };
    let rounds = |v: &[Round]| {
        v.iter()
            .map(|r| r.steps.to_string())
            .collect::<Vec<_>>()
            .join(", ")
    };
    println!(
        "reward-model minibatch steps per query: QPA {:.0} ({}), PPE {:.0} ({}); ms per step: QPA {:.2}, PPE {:.2}",
        steps(&qpa),
        rounds(&qpa),
        steps(&ppe),
        rounds(&ppe),
        per_step(&qpa),
        per_step(&ppe)
    );
    Ok(())
}
