//! The training loop for `--algo sac`: SAC on the environment's true reward (the upper bound
//! PbRL papers plot), in B-Pref's order: at each step evaluate / checkpoint if due, act (uniform
//! random during the seed steps), update once, step the env, store the transition.
//! Everything the loop carries between steps is in [`LoopState`] and in the checkpoint, so a
//! resumed run continues bit for bit (with the same thread count, on CPU).

use std::collections::HashMap;
use std::sync::atomic::{AtomicBool, Ordering};

use pbrl_sim::rng::{RngState, SimRng};
use pbrl_sim::{Env, EnvState, OracleKey};
use serde::{Deserialize, Serialize};
use tch::Device;

use crate::checkpoint;
use crate::config::Config;
use crate::error::{PbrlError, Result};
use crate::replay::ReplayBuffer;
use crate::run::{CsvLog, RunDir};
use crate::sac::{Sac, SacCounters};

/// What the loop reports to its caller (the CLI's progress bar).
#[derive(Debug, Clone, Copy)]
pub struct Progress {
    pub step: usize,
    pub steps: usize,
    pub episode: u64,
    pub last_return: Option<f64>,
    pub last_eval: Option<f64>,
}

/// How a call to [`train`] ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Outcome {
    Finished,
    /// Stopped by the caller's flag (SIGINT/SIGTERM); a checkpoint was written at `step`.
    Interrupted {
        step: usize,
    },
}

/// The loop's own state between steps.
#[derive(Debug, Clone, Serialize, Deserialize)]
struct LoopState {
    step: usize,
    episode: u64,
    episode_return: f64,
    obs: Vec<f64>,
    env: SavedEnv,
    last_eval_step: usize,
    last_checkpoint_step: usize,
    last_return: Option<f64>,
    last_eval: Option<f64>,
    act_rng: SavedRng,
    replay_rng: SavedRng,
    update_rng: SavedRng,
    sac: SacCounters,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
struct SavedEnv {
    physics: Vec<f64>,
    steps: Option<usize>,
}

/// [`RngState`] in JSON (u128 and byte arrays as strings).
#[derive(Debug, Clone, Serialize, Deserialize)]
struct SavedRng {
    seed: String,
    stream: u64,
    word_pos: String,
}

impl SavedRng {
    fn of(rng: &SimRng) -> Self {
        let s = rng.state();
        SavedRng {
            seed: s.seed.iter().map(|b| format!("{b:02x}")).collect(),
            stream: s.stream,
            word_pos: s.word_pos.to_string(),
        }
    }

    fn restore(&self) -> Option<SimRng> {
        let mut seed = [0u8; 32];
        for (i, b) in seed.iter_mut().enumerate() {
            *b = u8::from_str_radix(self.seed.get(2 * i..2 * i + 2)?, 16).ok()?;
        }
        Some(SimRng::from_state(&RngState {
            seed,
            stream: self.stream,
            word_pos: self.word_pos.parse().ok()?,
        }))
    }
}

/// Seed of the `index`-th episode of kind `kind` (training or evaluation): a splitmix64 hash, so
/// episodes do not depend on how many random numbers anything else drew.
pub fn episode_seed(seed: u64, kind: u64, index: u64) -> u64 {
    let mut z =
        seed ^ kind.wrapping_mul(0x9e37_79b9_7f4a_7c15) ^ index.wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

const TRAIN_EPISODES: u64 = 1;
const EVAL_EPISODES: u64 = 2;

pub fn device(name: &str) -> Result<Device> {
    match name {
        "cpu" => Ok(Device::Cpu),
        _ => {
            let index = name
                .strip_prefix("cuda")
                .map(|r| r.trim_start_matches(':'))
                .unwrap_or("x");
            let index: usize = if index.is_empty() {
                0
            } else {
                index
                    .parse()
                    .map_err(|_| PbrlError::Device(name.into(), "use cpu, cuda or cuda:N".into()))?
            };
            let n = tch::Cuda::device_count() as usize;
            if index >= n {
                return Err(PbrlError::Device(
                    name.into(),
                    format!("libtorch sees {n} CUDA device(s); use --device cpu"),
                ));
            }
            Ok(Device::Cuda(index))
        }
    }
}

fn to_f32(x: &[f64]) -> Vec<f32> {
    x.iter().map(|&v| v as f32).collect()
}

/// Mean true return of `episodes` deterministic episodes, seeded by the evaluation step.
fn evaluate(
    env: &mut dyn Env,
    sac: &Sac,
    config: &Config,
    step: usize,
    key: &OracleKey,
) -> Result<f64> {
    let mut total = 0.0;
    let mut unused = SimRng::seed_from(0);
    for ep in 0..config.eval_episodes as u64 {
        let mut obs = env.reset(episode_seed(
            config.seed,
            EVAL_EPISODES,
            step as u64 * 1000 + ep,
        ))?;
        loop {
            let a: Vec<f64> = sac
                .act(&to_f32(&obs), true, &mut unused)
                .into_iter()
                .map(f64::from)
                .collect();
            let tr = env.step(&a)?;
            total += tr.hidden.reveal(key).reward;
            obs = tr.observation;
            if tr.done {
                break;
            }
        }
    }
    Ok(total / config.eval_episodes as f64)
}

struct Loop {
    config: Config,
    run: RunDir,
    env: Box<dyn Env>,
    eval_env: Box<dyn Env>,
    sac: Sac,
    replay: ReplayBuffer,
    act_rng: SimRng,
    replay_rng: SimRng,
    update_rng: SimRng,
    s: LoopState,
    train_csv: CsvLog,
    eval_csv: CsvLog,
}

impl Loop {
    fn new(config: Config, run: RunDir) -> Result<Self> {
        tch::set_num_threads(config.threads as i32);
        let dev = device(&config.device)?;
        let mut env = pbrl_sim::make(&config.task)?;
        let eval_env = pbrl_sim::make(&config.task)?;
        let spec = env.spec().clone();
        let sac = Sac::new(
            config.sac.clone(),
            spec.observation_dim,
            spec.action_dim,
            config.actor_lr(),
            config.critic_lr(),
            dev,
            config.seed,
        );
        let replay = ReplayBuffer::new(
            config.replay_capacity(),
            spec.observation_dim,
            spec.action_dim,
        );
        let obs = env.reset(episode_seed(config.seed, TRAIN_EPISODES, 0))?;
        let (act_rng, replay_rng, update_rng) = (
            SimRng::derived(config.seed, "actions"),
            SimRng::derived(config.seed, "replay"),
            SimRng::derived(config.seed, "update-noise"),
        );
        let s = LoopState {
            step: 0,
            episode: 0,
            episode_return: 0.0,
            obs,
            env: SavedEnv {
                physics: Vec::new(),
                steps: None,
            },
            last_eval_step: 0,
            last_checkpoint_step: 0,
            last_return: None,
            last_eval: None,
            act_rng: SavedRng::of(&act_rng),
            replay_rng: SavedRng::of(&replay_rng),
            update_rng: SavedRng::of(&update_rng),
            sac: sac.counters(),
        };
        let (train_csv, eval_csv) = (run.csv("train.csv")?, run.csv("eval.csv")?);
        Ok(Loop {
            config,
            run,
            env,
            eval_env,
            sac,
            replay,
            act_rng,
            replay_rng,
            update_rng,
            s,
            train_csv,
            eval_csv,
        })
    }

    fn checkpoint(&mut self) -> Result<()> {
        let saved = self.env.save_state();
        self.s.env = SavedEnv {
            physics: saved.physics,
            steps: saved.steps,
        };
        self.s.act_rng = SavedRng::of(&self.act_rng);
        self.s.replay_rng = SavedRng::of(&self.replay_rng);
        self.s.update_rng = SavedRng::of(&self.update_rng);
        self.s.sac = self.sac.counters();
        self.s.last_checkpoint_step = self.s.step;
        self.train_csv.sync()?;
        self.eval_csv.sync()?;
        let meta = serde_json::to_value(&self.s).map_err(|e| PbrlError::Checkpoint {
            path: self.run.checkpoints(),
            message: e.to_string(),
        })?;
        let path = self
            .run
            .checkpoints()
            .join(checkpoint::file_name(self.s.step));
        checkpoint::save(
            &path,
            &meta,
            &self.sac.named_tensors(),
            &self.replay.to_bytes(),
        )?;
        self.run.prune_checkpoints(2);
        Ok(())
    }

    fn restore(&mut self, path: &std::path::Path) -> Result<()> {
        let bad = |m: String| PbrlError::Checkpoint {
            path: path.to_path_buf(),
            message: m,
        };
        let data = checkpoint::load(path)?;
        let s: LoopState =
            serde_json::from_value(data.meta).map_err(|e| bad(format!("metadata: {e}")))?;
        let tensors: HashMap<String, tch::Tensor> = data.tensors;
        self.sac
            .restore(&tensors, &s.sac, &path.display().to_string())?;
        self.replay = ReplayBuffer::from_bytes(&data.replay)
            .ok_or_else(|| bad("replay section is malformed".into()))?;
        self.env.restore_state(&EnvState {
            physics: s.env.physics.clone(),
            steps: s.env.steps,
        })?;
        let rng = |r: &SavedRng| {
            r.restore()
                .ok_or_else(|| bad("an RNG state is malformed".into()))
        };
        self.act_rng = rng(&s.act_rng)?;
        self.replay_rng = rng(&s.replay_rng)?;
        self.update_rng = rng(&s.update_rng)?;
        for name in ["train.csv", "eval.csv"] {
            CsvLog::truncate_after(&self.run.path.join(name), s.step)?;
        }
        self.train_csv = self.run.csv("train.csv")?;
        self.eval_csv = self.run.csv("eval.csv")?;
        self.s = s;
        Ok(())
    }

    fn progress(&self) -> Progress {
        Progress {
            step: self.s.step,
            steps: self.config.steps,
            episode: self.s.episode,
            last_return: self.s.last_return,
            last_eval: self.s.last_eval,
        }
    }

    fn run(&mut self, stop: &AtomicBool, report: &mut dyn FnMut(Progress)) -> Result<Outcome> {
        let key = OracleKey::for_teacher_or_evaluator(); // SAC on the true reward: the upper bound
        let c = self.config.clone();
        let act_dim = self.env.spec().action_dim;
        loop {
            let step = self.s.step;
            if step > self.s.last_eval_step
                && (step.is_multiple_of(c.eval_every) || step == c.steps)
            {
                let r = evaluate(self.eval_env.as_mut(), &self.sac, &c, step, &key)?;
                self.eval_csv.row(self.s.episode, r, r, step)?;
                self.eval_csv.sync()?;
                self.s.last_eval_step = step;
                self.s.last_eval = Some(r);
            }
            if step > self.s.last_checkpoint_step
                && (step.is_multiple_of(c.checkpoint_every) || step == c.steps)
            {
                self.checkpoint()?;
            }
            if step >= c.steps {
                return Ok(Outcome::Finished);
            }
            if stop.load(Ordering::SeqCst) {
                self.checkpoint()?;
                return Ok(Outcome::Interrupted { step });
            }

            let obs32 = to_f32(&self.s.obs);
            let action: Vec<f32> = if step < c.seed_steps {
                (0..act_dim)
                    .map(|_| self.act_rng.uniform(-1.0, 1.0) as f32)
                    .collect()
            } else {
                self.sac.act(&obs32, false, &mut self.act_rng)
            };
            if step >= c.seed_steps {
                let idx = self
                    .replay
                    .sample_uniform(&mut self.replay_rng, c.sac.batch);
                let batch = self.replay.batch(&idx, self.sac.device());
                self.sac.update(&batch, &mut self.update_rng);
            }
            let a64: Vec<f64> = action.iter().map(|&a| f64::from(a)).collect();
            let tr = self.env.step(&a64)?;
            let reward = tr.hidden.reveal(&key).reward;
            // A time limit is not a termination: bootstrap through it (B-Pref's done_no_max).
            self.replay.push(
                &obs32,
                &action,
                reward as f32,
                &to_f32(&tr.observation),
                true,
                self.s.episode,
            );
            self.s.episode_return += reward;
            self.s.step += 1;
            if tr.done {
                let r = self.s.episode_return;
                self.train_csv.row(self.s.episode, r, r, self.s.step)?;
                self.s.last_return = Some(r);
                self.s.episode += 1;
                self.s.episode_return = 0.0;
                self.s.obs =
                    self.env
                        .reset(episode_seed(c.seed, TRAIN_EPISODES, self.s.episode))?;
            } else {
                self.s.obs = tr.observation;
            }
            if self.s.step.is_multiple_of(100) {
                report(self.progress());
            }
        }
    }
}

/// Trains a new run in `run`.
pub fn train(
    config: Config,
    run: RunDir,
    stop: &AtomicBool,
    report: &mut dyn FnMut(Progress),
) -> Result<Outcome> {
    let mut l = Loop::new(config, run)?;
    report(l.progress());
    l.run(stop, report)
}

/// Continues `run` from its newest checkpoint (or from the start if it has none).
pub fn resume(
    config: Config,
    run: RunDir,
    stop: &AtomicBool,
    report: &mut dyn FnMut(Progress),
) -> Result<Outcome> {
    let latest = run.latest_checkpoint();
    let mut l = Loop::new(config, run)?;
    match latest {
        Some(path) => l.restore(&path)?,
        None => {
            for name in ["train.csv", "eval.csv"] {
                CsvLog::truncate_after(&l.run.path.join(name), 0)?;
            }
        }
    }
    report(l.progress());
    l.run(stop, report)
}
