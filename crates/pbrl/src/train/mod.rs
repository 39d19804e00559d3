//! The training loop, the paper's Algorithm 2 as B-Pref runs it (`train_PEBBLE.py`). Each step:
//!
//! 1. evaluate / checkpoint when due;
//! 2. act: uniform random for `seed_steps`, then the SAC policy;
//! 3. learn:
//!    - `sac` (true reward): one SAC update per step after the seed steps;
//!    - PbRL: during `unsup_steps`, SAC on the k-NN state-entropy reward; then the first query
//!      (uniform), reward learning, relabelling D, a critic reset and `reset_updates` updates
//!      on uniform minibatches (whatever the backbone, as B-Pref and QPA);
//!      afterwards a query every `query_every` steps until `max_feedback`, each followed by a
//!      relabel, and one SAC update per step on r̂;
//! 4. step the env; store (s, a, r̂, s') in D and (s, a, sealed r) in D^cp.
//!
//! Everything the loop carries between steps is in [`LoopState`] and in the checkpoint, so a
//! resumed run continues bit for bit (with the same thread count, on CPU).

pub mod feedback;

use std::sync::atomic::{AtomicBool, Ordering};

use pbrl_sim::rng::SimRng;
use pbrl_sim::{Env, EnvState, OracleKey};
use serde::{Deserialize, Serialize};

use crate::agent::knn::{RunningStd, knn_distance};
use crate::agent::replay::ReplayBuffer;
use crate::agent::sac::Sac;
use crate::config::learns_reward;
use crate::error::{PbrlError, Result};
use crate::io::checkpoint::{self, Parts, Section, Stateful};
use crate::io::files::{self, EVAL_EPISODES_CSV, QUERIES_CSV};
use crate::io::tensorboard::EventLog;
use crate::io::video::EvalVideo;
use crate::methods;
use crate::methods::Config;
use crate::run::{CsvLog, RunDir, RunLock};
use crate::train::feedback::{Feedback, query_csv_header};
use pbrl_sim::rng::episode_seed;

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
    /// Stopped while waiting for a person's labels at `step`: no checkpoint is written there
    /// (the step is half done); a resume continues from `checkpoint` and asks the same round
    /// again, with the answers given so far kept in the label store.
    StoppedWaiting {
        step: usize,
        checkpoint: usize,
    },
}

/// The loop's own state between steps.
#[derive(Debug, Clone, Serialize, Deserialize)]
struct LoopState {
    step: usize,
    episode: u64,
    /// Return of the current episode under the reward the agent learns from, and the true one.
    episode_return: f64,
    episode_true_return: f64,
    /// Whether some step of the current episode succeeded (`None` on tasks without success).
    #[serde(default)]
    episode_success: Option<bool>,
    obs: Vec<f64>,
    last_eval_step: usize,
    last_checkpoint_step: usize,
    last_return: Option<f64>,
    last_eval: Option<f64>,
    /// True returns of the last 10 training episodes (the teacher's thresholds).
    recent_true_returns: Vec<f64>,
    /// Steps since the last query.
    interact: usize,
    /// The round last said to be postponed (for want of a complete episode), said once.
    #[serde(default)]
    postponed_round: Option<usize>,
    /// `replay.total_added()` at the start of each of the last episodes (hybrid replay).
    episode_starts: Vec<usize>,
    /// The streams of the policy's exploration noise, of replay minibatches and of SAC's
    /// reparameterisation noise.
    #[serde(with = "checkpoint::rng")]
    act_rng: SimRng,
    #[serde(with = "checkpoint::rng")]
    replay_rng: SimRng,
    #[serde(with = "checkpoint::rng")]
    update_rng: SimRng,
    /// Running std of the k-NN state entropy (unsupervised pre-training).
    entropy_stats: RunningStd,
    /// A round a person is labelling while the agent keeps training (`human.while_waiting =
    /// "train"`).
    #[serde(default)]
    pending: Option<crate::train::feedback::PendingRound>,
    /// Length of the TensorBoard event file when this state was saved: a resumed run cuts the
    /// file back to it (`None`: an older checkpoint, or `log.tensorboard` off).
    #[serde(default)]
    tensorboard_len: Option<u64>,
    /// SAC's numbers since the last TensorBoard row, so a resumed run logs the same means.
    #[serde(default)]
    window: UpdateWindow,
}

/// SAC's losses, temperature and entropy summed since the last TensorBoard row, and where that
/// row was (step, wall clock: not saved) for steps/s.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
struct UpdateWindow {
    updates: u32,
    actor_updates: u32,
    critic_loss: f64,
    actor_loss: f64,
    alpha: f64,
    entropy: f64,
    #[serde(skip)]
    since: Option<(usize, std::time::Instant)>,
}

impl UpdateWindow {
    fn add(&mut self, u: &crate::agent::sac::UpdateStats) {
        self.updates += 1;
        self.critic_loss += u.critic_loss;
        self.alpha += u.alpha;
        if u.actor_updated {
            self.actor_updates += 1;
            self.actor_loss += u.actor_loss;
            self.entropy += u.entropy;
        }
    }

    /// The window's means and steps/s as TensorBoard scalars, and a fresh window from `step`.
    fn take(&mut self, step: usize) -> Vec<(&'static str, f64)> {
        let mut out = Vec::new();
        if let Some((from, t)) = self.since {
            let secs = t.elapsed().as_secs_f64();
            if step > from && secs > 0.0 {
                out.push(("perf/steps_per_second", (step - from) as f64 / secs));
            }
        }
        if self.updates > 0 {
            let n = f64::from(self.updates);
            out.push(("sac/critic_loss", self.critic_loss / n));
            out.push(("sac/alpha", self.alpha / n));
        }
        if self.actor_updates > 0 {
            let n = f64::from(self.actor_updates);
            out.push(("sac/actor_loss", self.actor_loss / n));
            out.push(("sac/entropy", self.entropy / n));
        }
        *self = UpdateWindow::default();
        self.start_clock(step);
        out
    }

    fn start_clock(&mut self, step: usize) {
        self.since = Some((step, std::time::Instant::now()));
    }
}

/// The loop's checkpoint section: [`LoopState`] as JSON.
impl Stateful for LoopState {
    fn save(&self) -> std::result::Result<Section, String> {
        Section::of_json(self)
    }

    fn restore(&mut self, section: Section) -> std::result::Result<(), String> {
        *self = section.json_as()?;
        Ok(())
    }
}

/// The training environment's checkpoint section: its physics state and step count.
#[derive(Serialize, Deserialize)]
struct SavedEnv {
    physics: Vec<f64>,
    steps: Option<usize>,
}

impl Stateful for Box<dyn Env> {
    fn save(&self) -> std::result::Result<Section, String> {
        let saved = self.save_state();
        Section::of_json(&SavedEnv {
            physics: saved.physics,
            steps: saved.steps,
        })
    }

    fn restore(&mut self, section: Section) -> std::result::Result<(), String> {
        let saved: SavedEnv = section.json_as()?;
        self.restore_state(&EnvState {
            physics: saved.physics,
            steps: saved.steps,
        })
        .map_err(|e| e.to_string())
    }
}

const TRAIN_EPISODES: u64 = 1;
const EVAL_EPISODES: u64 = 2;

/// What can only be checked on this machine, before a run folder is created: the device, and
/// for `eval.video` that the task renders at the video size. The renderer made here is thrown
/// away on purpose: the run makes its own once its folder exists, so
/// a machine without offscreen rendering fails before anything is written.
pub fn preflight(config: &Config) -> Result<()> {
    config.device.open()?;
    if config.eval.video {
        EvalVideo::new(&config.task, &config.eval)?;
    }
    Ok(())
}

fn to_f32(x: &[f64]) -> Vec<f32> {
    x.iter().map(|&v| v as f32).collect()
}

/// One evaluation: `eval_episodes` deterministic episodes, seeded by the evaluation step.
struct Evaluation {
    /// Mean true return (eval.csv).
    mean: f64,
    /// Each episode's true return and, on tasks with a success criterion, whether some step
    /// succeeded (eval_episodes.csv).
    episodes: Vec<(f64, Option<bool>)>,
}

impl Evaluation {
    /// The percentage of successful episodes, on tasks with a success criterion.
    fn success_rate(&self) -> Option<f64> {
        let judged: Vec<bool> = self.episodes.iter().filter_map(|e| e.1).collect();
        (!judged.is_empty()).then(|| {
            let k = judged.iter().filter(|&&s| s).count();
            100.0 * k as f64 / self.episodes.len() as f64
        })
    }
}

fn evaluate(
    env: &mut dyn Env,
    sac: &Sac,
    config: &Config,
    step: usize,
    key: &OracleKey,
    mut video: Option<&mut EvalVideo>,
) -> Result<Evaluation> {
    // The mean is the sum over every step of every episode, in that order (not the sum of the
    // episode returns: a different rounding), as eval.csv has always been written.
    let mut total = 0.0;
    let mut episodes = Vec::with_capacity(config.eval_episodes);
    let mut unused = SimRng::seed_from(0);
    for ep in 0..config.eval_episodes as u64 {
        let mut obs = env.reset(episode_seed(
            config.seed,
            EVAL_EPISODES,
            step as u64 * 1000 + ep,
        ))?;
        let mut succeeded = None;
        let mut episode_return = 0.0;
        // The first episode of each evaluation is the one filmed (`eval.video`).
        let mut film = video.as_deref_mut().filter(|_| ep == 0);
        if let Some(v) = film.as_deref_mut() {
            v.capture(env, 0)?;
        }
        let mut t = 0;
        loop {
            let a: Vec<f64> = sac
                .act(&to_f32(&obs), true, &mut unused)
                .into_iter()
                .map(f64::from)
                .collect();
            let tr = env.step(&a)?;
            let truth = tr.hidden.reveal(key);
            total += truth.reward;
            episode_return += truth.reward;
            if let Some(s) = truth.success {
                succeeded = Some(succeeded.unwrap_or(false) || s);
            }
            obs = tr.observation;
            t += 1;
            if let Some(v) = film.as_deref_mut() {
                v.capture(env, t)?;
            }
            if tr.done {
                break;
            }
        }
        episodes.push((episode_return, succeeded));
    }
    Ok(Evaluation {
        mean: total / config.eval_episodes as f64,
        episodes,
    })
}

struct Loop {
    config: Config,
    run: RunDir,
    /// The run folder is this process's while the loop lives.
    _lock: RunLock,
    env: Box<dyn Env>,
    eval_env: Box<dyn Env>,
    sac: Sac,
    replay: ReplayBuffer,
    /// The preference side; `None` for `--algo sac`.
    feedback: Option<Feedback>,
    s: LoopState,
    train_csv: CsvLog,
    eval_csv: CsvLog,
    /// Every evaluation episode's return (`eval_episodes.csv`).
    eval_episodes_csv: CsvLog,
    /// `RUN/events.out.tfevents.*` (`log.tensorboard`), opened once the run knows where it starts.
    tensorboard: Option<EventLog>,
    /// Films the first episode of each evaluation (`eval.video`).
    video: Option<EvalVideo>,
    /// The observations of D as a device tensor for the k-NN reward, grown a row at a time during
    /// unsupervised pre-training (copying all of D every step would cost more than the search).
    knn_buffer: Option<(tch::Tensor, usize)>,
}

impl Loop {
    fn new(config: Config, run: RunDir) -> Result<Self> {
        let lock = run.lock()?;
        tch::set_num_threads(config.threads as i32);
        let dev = config.device.open()?;
        let mut env = pbrl_sim::make(&config.task)?;
        let eval_env = pbrl_sim::make(&config.task)?;
        let video = config
            .eval
            .video
            .then(|| EvalVideo::new(&config.task, &config.eval))
            .transpose()?;
        let spec = env.spec().clone();
        let mut sac = Sac::new(
            config.sac.clone(),
            spec.observation_dim,
            spec.action_dim,
            config.actor_lr(),
            config.critic_lr(),
            dev,
            config.seed,
        );
        sac.set_precision(config.precision);
        let mut feedback = learns_reward(&config.algo).then(|| Feedback::new(&config, &spec, dev));
        let mut replay = ReplayBuffer::new(
            config.replay_capacity(),
            spec.observation_dim,
            spec.action_dim,
        );
        if feedback.as_ref().is_some_and(Feedback::keeps_reward_std) {
            replay = replay.with_reward_std();
        }
        if let Some(f) = feedback.as_mut().filter(|_| config.teacher.human) {
            f.candidates.record_states = true;
            f.human = Some(crate::preference::human::HumanTeacher::start(
                &config.task,
                &config.human,
                &run.path,
                config.max_feedback() as i64,
            )?);
        }
        let obs = env.reset(episode_seed(config.seed, TRAIN_EPISODES, 0))?;
        let s = LoopState {
            step: 0,
            episode: 0,
            episode_return: 0.0,
            episode_true_return: 0.0,
            episode_success: None,
            obs,
            last_eval_step: 0,
            last_checkpoint_step: 0,
            last_return: None,
            last_eval: None,
            recent_true_returns: Vec::new(),
            interact: 0,
            postponed_round: None,
            episode_starts: vec![0],
            act_rng: SimRng::derived(config.seed, "actions"),
            replay_rng: SimRng::derived(config.seed, "replay"),
            update_rng: SimRng::derived(config.seed, "update-noise"),
            entropy_stats: RunningStd::default(),
            pending: None,
            tensorboard_len: None,
            window: UpdateWindow::default(),
        };
        if feedback.is_some() && !run.path.join(QUERIES_CSV).exists() {
            checkpoint::write_atomic(
                &run.path.join(QUERIES_CSV),
                format!("{}\n", query_csv_header()).as_bytes(),
            )?;
        }
        // A run begun before pbrl wrote this file: from here on its evaluations are in it.
        run.ensure_eval_episodes_log(pbrl_sim::is_metaworld(&config.task))?;
        let (train_csv, eval_csv) = (run.csv(files::TRAIN_CSV)?, run.csv(files::EVAL_CSV)?);
        let eval_episodes_csv = run.csv(EVAL_EPISODES_CSV)?;
        Ok(Loop {
            config,
            run,
            _lock: lock,
            env,
            eval_env,
            sac,
            replay,
            feedback,
            s,
            train_csv,
            eval_csv,
            eval_episodes_csv,
            tensorboard: None,
            video,
            knn_buffer: None,
        })
    }

    /// Opens the TensorBoard log, cut back to what the checkpoint the run starts from saw.
    fn open_tensorboard(&mut self) -> Result<()> {
        if self.config.log.tensorboard {
            self.tensorboard = Some(EventLog::open(&self.run.path, self.s.tensorboard_len)?);
        }
        self.s.window.start_clock(self.s.step);
        Ok(())
    }

    /// Scalars at `step` into the TensorBoard log, if the run keeps one.
    fn log_scalars(&mut self, step: usize, values: &[(&str, f64)]) -> Result<()> {
        match self.tensorboard.as_mut() {
            Some(tb) => tb.scalars(step, values),
            None => Ok(()),
        }
    }

    /// Every part of the run with state, under its checkpoint section's name: the loop, the
    /// environment, SAC, D, and the preference side's parts (r̂, D^c, D^p, the teacher, the
    /// schedule, each plugin).
    fn parts(&mut self) -> Parts<'_> {
        let mut parts: Parts<'_> = vec![
            ("loop".into(), Box::new(&mut self.s)),
            ("env".into(), Box::new(&mut self.env)),
            ("sac".into(), Box::new(&mut self.sac)),
            ("replay".into(), Box::new(&mut self.replay)),
        ];
        if let Some(f) = self.feedback.as_mut() {
            parts.extend(f.parts());
        }
        parts
    }

    fn checkpoint(&mut self) -> Result<()> {
        self.s.last_checkpoint_step = self.s.step;
        self.train_csv.sync()?;
        self.eval_csv.sync()?;
        if let Some(tb) = self.tensorboard.as_mut() {
            self.s.tensorboard_len = Some(tb.len()?);
        }
        let path = self
            .run
            .checkpoints()
            .join(checkpoint::file_name(self.s.step));
        checkpoint::save(&path, &self.parts())?;
        self.run.prune_checkpoints(2);
        Ok(())
    }

    fn restore(&mut self, path: &std::path::Path) -> Result<()> {
        checkpoint::load(path)?.restore(self.parts())?;
        if self
            .feedback
            .as_ref()
            .is_some_and(Feedback::keeps_reward_std)
            && !self.replay.has_reward_std()
        {
            if !self.replay.is_empty() {
                return Err(PbrlError::Checkpoint {
                    path: path.to_path_buf(),
                    message: "replay section has no reward-std labels, but a plugin of the run \
                              (RUNE) reads them"
                        .into(),
                });
            }
            self.replay.enable_reward_std();
        }
        if let Some(f) = self.feedback.as_mut() {
            f.resumed();
        }
        self.cut_logs_to(self.s.step)?;
        Ok(())
    }

    /// Drops the log rows after `step` (a resumed run writes them again) and reopens the logs:
    /// the cut files replace the old ones, so handles opened before would write to files no
    /// longer in the run folder.
    fn cut_logs_to(&mut self, step: usize) -> Result<()> {
        truncate_logs(&self.run, step)?;
        self.train_csv = self.run.csv(files::TRAIN_CSV)?;
        self.eval_csv = self.run.csv(files::EVAL_CSV)?;
        self.eval_episodes_csv = self.run.csv(EVAL_EPISODES_CSV)?;
        Ok(())
    }

    fn stopped_waiting(&mut self) -> Outcome {
        let _ = self.train_csv.sync();
        let _ = self.eval_csv.sync();
        let _ = self.eval_episodes_csv.sync();
        if let Some(tb) = self.tensorboard.as_mut() {
            let _ = tb.flush();
        }
        Outcome::StoppedWaiting {
            step: self.s.step,
            checkpoint: self.s.last_checkpoint_step,
        }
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

    /// A uniform minibatch of D on the agent's device.
    fn sample_batch(&mut self) -> crate::agent::sac::Batch {
        let idx = self
            .replay
            .sample_uniform(&mut self.s.replay_rng, self.config.sac.batch);
        self.replay.batch(&idx, self.sac.device())
    }

    /// One SAC update on the stored (learned or true) rewards, its minibatch as the backbone
    /// draws it (uniform for SAC on the true reward).
    fn update(&mut self) {
        let idx = match &self.feedback {
            Some(f) => {
                let collecting = f.counters.total_feedback < self.config.max_feedback();
                let recent = methods::Recent {
                    episode_starts: &self.s.episode_starts,
                    episode_length: self.env.spec().episode_length,
                };
                f.backbone
                    .replay_indices(&self.replay, collecting, &recent, &mut self.s.replay_rng)
            }
            None => self
                .replay
                .sample_uniform(&mut self.s.replay_rng, self.config.sac.batch),
        };
        self.update_on(&idx, self.s.step as u64);
    }

    /// The updates right after the critic reset (B-Pref's and QPA's `update_after_reset`),
    /// scheduled by their index, their minibatches as the backbone draws them.
    fn update_after_reset(&mut self, updates: usize) {
        for index in 0..updates {
            let idx = match &self.feedback {
                Some(f) => f
                    .backbone
                    .reset_indices(&self.replay, &mut self.s.replay_rng),
                None => self
                    .replay
                    .sample_uniform(&mut self.s.replay_rng, self.config.sac.batch),
            };
            self.update_on(&idx, index as u64);
        }
    }

    /// One SAC update on the transitions `idx` at schedule `tick` ([`Sac::update`]).
    fn update_on(&mut self, idx: &[usize], tick: u64) {
        // A plugin may add a weighted std(r̂) to r̂ in the batch (RUNE: β_t · std).
        let bonus = self
            .feedback
            .as_ref()
            .and_then(|f| f.reward_bonus(self.s.step));
        let batch = match bonus {
            Some(beta) => self.replay.batch_with_bonus(idx, self.sac.device(), beta),
            None => self.replay.batch(idx, self.sac.device()),
        };
        let stats = self.sac.update(&batch, &mut self.s.update_rng, tick);
        self.s.window.add(&stats);
    }

    /// One SAC update whose reward is the normalised k-NN state entropy of s among all stored
    /// observations (PEBBLE's unsupervised pre-training, B-Pref's `update_state_ent`).
    fn update_state_entropy(&mut self) {
        let mut batch = self.sample_batch();
        let (d, dev, len) = (self.replay.obs_dim, self.sac.device(), self.replay.len());
        let capacity = (self.config.seed_steps + self.config.unsup_steps).min(self.replay.capacity);
        let (buffer, filled) = self.knn_buffer.get_or_insert_with(|| {
            (
                tch::Tensor::zeros([capacity as i64, d as i64], (tch::Kind::Float, dev)),
                0,
            )
        });
        let rows_held = buffer.size()[0] as usize;
        if len > rows_held {
            // Pre-training outlasted seed + unsupervised steps (the first round waited for a
            // complete episode): grow the buffer.
            let grown = tch::Tensor::zeros(
                [(2 * rows_held).max(len) as i64, d as i64],
                (tch::Kind::Float, dev),
            );
            grown
                .narrow(0, 0, *filled as i64)
                .copy_(&buffer.narrow(0, 0, *filled as i64));
            *buffer = grown;
        }
        if *filled < len {
            let new = &self.replay.observations()[*filled * d..len * d];
            let rows = tch::Tensor::from_slice(new)
                .view([(len - *filled) as i64, d as i64])
                .to_device(dev);
            buffer
                .narrow(0, *filled as i64, (len - *filled) as i64)
                .copy_(&rows);
            *filled = len;
        }
        let stored = if self.replay.total_added() > self.replay.capacity {
            // D has wrapped around (replay_capacity < seed + unsupervised steps): copy it whole.
            crate::agent::knn::buffer_tensor(self.replay.observations(), d, dev)
        } else {
            buffer.narrow(0, 0, len as i64)
        };
        let ent =
            tch::no_grad(|| knn_distance(&batch.obs, &stored, self.config.knn_k as i64, 10_000));
        let ent_v = Vec::<f64>::try_from(&ent.to_kind(tch::Kind::Double)).unwrap_or_default();
        self.s.entropy_stats.update(&ent_v, self.config.knn_norm);
        batch.reward = (ent / self.s.entropy_stats.std()).unsqueeze(1);
        let stats = self
            .sac
            .update(&batch, &mut self.s.update_rng, self.s.step as u64);
        self.s.window.add(&stats);
    }

    /// A query round, reward learning and relabelling of D with r̂ (Algorithm 2, lines 6–15).
    /// False if stopped while a person was being asked (nothing of the round applied).
    fn query(&mut self, first: bool, stop: &AtomicBool) -> Result<bool> {
        let recent = self.recent_true_return();
        let Some(f) = self.feedback.as_mut() else {
            return Ok(true);
        };
        let Some(log) = f.query_round_with(&self.config, self.s.step, recent, first, stop)? else {
            return Ok(false);
        };
        self.apply(&log)?;
        Ok(true)
    }

    /// Says once per round that it waits for a complete episode.
    fn postponed(&mut self, step: usize) {
        let round = self.feedback.as_ref().map_or(0, |f| f.counters.queries);
        if self.s.postponed_round != Some(round) {
            self.s.postponed_round = Some(round);
            println!(
                "round {round} postponed at step {step}: no complete episode of at least {} steps \
                 among the query candidates yet; it is asked at the first step that has one",
                self.config.feedback.segment
            );
        }
    }

    /// Mean true return of the last 10 training episodes (the scripted teacher's thresholds).
    fn recent_true_return(&self) -> f64 {
        self.s.recent_true_returns.iter().sum::<f64>()
            / self.s.recent_true_returns.len().max(1) as f64
    }

    /// Whether a round is asked and the agent keeps training until a person has answered it.
    fn trains_while_waiting(&self) -> bool {
        self.config.teacher.human
            && self.config.human.while_waiting == crate::preference::human::WhileWaiting::Train
    }

    /// Chooses a round's pairs and hands them to the person, without waiting for the answers.
    fn ask_pending(&mut self) -> Result<()> {
        let recent = self.recent_true_return();
        let step = self.s.step;
        let Some(f) = self.feedback.as_mut() else {
            return Ok(());
        };
        let round = f.begin_round(&self.config, step, recent, false);
        if let Some(h) = f.human.as_mut() {
            h.post(round.round, step as i64, &round.pairs)?;
        }
        self.s.pending = Some(round);
        Ok(())
    }

    /// Applies the pending round once a person has answered all of it (at this step).
    fn poll_pending(&mut self) -> Result<()> {
        let Some(f) = self.feedback.as_mut() else {
            return Ok(());
        };
        let (Some(h), Some(round)) = (f.human.as_ref(), self.s.pending.as_ref()) else {
            return Ok(());
        };
        let Some(answers) = h.poll(round.round)? else {
            return Ok(());
        };
        let round = self.s.pending.take().expect("checked above");
        println!(
            "human teacher: round {} (asked at step {}) answered; applied at step {}",
            round.round, round.step, self.s.step
        );
        let log = f.finish_round(&self.config, round, &answers, self.s.step);
        self.apply(&log)
    }

    /// After a round: relabel D with the new r̂, log the round, restart the query clock.
    fn apply(&mut self, log: &crate::train::feedback::QueryLog) -> Result<()> {
        let Some(f) = self.feedback.as_ref() else {
            return Ok(());
        };
        let model = &f.model;
        if self.replay.has_reward_std() {
            self.replay
                .relabel_with_std(10_000, self.sac.device(), |x| model.reward_and_std(x));
        } else {
            self.replay
                .relabel(10_000, self.sac.device(), |x| model.reward(x));
        }
        let p = self.run.path.join(QUERIES_CSV);
        let mut text = std::fs::read_to_string(&p).map_err(crate::error::io(&p))?;
        text.push_str(&log.csv_row());
        text.push('\n');
        checkpoint::write_atomic(&p, text.as_bytes())?;
        self.s.interact = 0;
        self.log_scalars(log.step, &log.scalars())
    }

    fn run(&mut self, stop: &AtomicBool, report: &mut dyn FnMut(Progress)) -> Result<Outcome> {
        let key = OracleKey::for_teacher_or_evaluator(); // the evaluator, the teacher, and `sac`'s true reward
        let c = self.config.clone();
        loop {
            let step = self.s.step;
            if step > self.s.last_eval_step
                && (step.is_multiple_of(c.eval_every) || step == c.steps)
            {
                self.evaluate_and_log(&c, step, &key)?;
            }
            if step > self.s.last_checkpoint_step
                && (step.is_multiple_of(c.checkpoint_every) || step == c.steps)
            {
                self.checkpoint()?;
            }
            if step >= c.steps {
                if let Some(f) = &self.feedback {
                    let path = self.run.path.join(files::PREFERENCES_F16);
                    f.prefs.write_f16(&path)?;
                }
                if let Some(p) = &self.s.pending {
                    println!(
                        "human teacher: round {} (asked at step {}) was not answered before the run ended; answers given later stay in labels.sqlite (pbrl labels export)",
                        p.round, p.step
                    );
                }
                return Ok(Outcome::Finished);
            }
            if stop.load(Ordering::SeqCst) {
                self.checkpoint()?;
                return Ok(Outcome::Interrupted { step });
            }
            let obs32 = to_f32(&self.s.obs);
            let action = self.choose_action(&c, step, &obs32);
            if let Some(outcome) = self.learn(&c, step, stop)? {
                return Ok(outcome);
            }
            self.step_env(&c, &obs32, &action, &key)?;
            if self.s.step.is_multiple_of(c.log.every) {
                let scalars = self.s.window.take(self.s.step);
                self.log_scalars(self.s.step, &scalars)?;
            }
            if self.s.step.is_multiple_of(100) {
                report(self.progress());
            }
        }
    }

    /// The evaluation at `step`: eval.csv's mean, every episode in eval_episodes.csv, the
    /// video when asked, TensorBoard.
    fn evaluate_and_log(&mut self, c: &Config, step: usize, key: &OracleKey) -> Result<()> {
        let evaluation = evaluate(
            self.eval_env.as_mut(),
            &self.sac,
            c,
            step,
            key,
            self.video.as_mut(),
        )?;
        let (r, success) = (evaluation.mean, evaluation.success_rate());
        if let Some(v) = self.video.as_mut() {
            v.finish(&self.run.path, step)?;
        }
        self.eval_csv.row(self.s.episode, r, r, step, success)?;
        self.eval_csv.sync()?;
        for (i, (ret, ok)) in evaluation.episodes.iter().enumerate() {
            let ok = ok.map_or(String::new(), |s| format!(",{}", u8::from(s)));
            self.eval_episodes_csv
                .line(&format!("{step},{i},{ret}{ok}"))?;
        }
        self.eval_episodes_csv.sync()?;
        let mut scalars = vec![("eval/episode_reward", r)];
        scalars.extend(success.map(|s| ("eval/success_rate", s)));
        self.log_scalars(step, &scalars)?;
        self.s.last_eval_step = step;
        self.s.last_eval = Some(r);
        Ok(())
    }

    /// Uniform random actions during `seed_steps`, then a plugin's (PPE's EXT) or the policy's.
    fn choose_action(&mut self, c: &Config, step: usize, obs32: &[f32]) -> Vec<f32> {
        let act_dim = self.env.spec().action_dim;
        if step < c.seed_steps {
            (0..act_dim)
                .map(|_| self.s.act_rng.uniform(-1.0, 1.0) as f32)
                .collect()
        } else {
            // A plugin may act instead of the policy (PPE's EXT).
            let (sac, rng) = (&self.sac, &mut self.s.act_rng);
            let shifted = self.feedback.as_mut().and_then(|f| f.act(sac, obs32, rng));
            shifted.unwrap_or_else(|| sac.act(obs32, false, rng))
        }
    }

    /// This step's learning: SAC on the true reward (`sac`), or the PbRL schedule: state-entropy
    /// pre-training, the first query with the critic reset, later queries, SAC on r̂. Returns
    /// the outcome when a human round stopped the run while waiting.
    fn learn(&mut self, c: &Config, step: usize, stop: &AtomicBool) -> Result<Option<Outcome>> {
        let pbrl_start = c.seed_steps + c.unsup_steps;
        match &self.feedback {
            None if step >= c.seed_steps => self.update(),
            None => {}
            Some(f) => {
                let budget_left = f.counters.total_feedback < c.max_feedback();
                // A round waits for a complete episode to cut segments from (a short first
                // episode, or `segment` longer than what is stored): it is asked at the
                // first step that has one, and pre-training goes on until the first round.
                let first_done = f.counters.queries > 0;
                if step >= pbrl_start && !first_done && !f.can_query(c) {
                    self.postponed(step);
                    self.update_state_entropy();
                } else if step >= pbrl_start && !first_done {
                    self.knn_buffer = None;
                    if !self.query(true, stop)? {
                        return Ok(Some(self.stopped_waiting()));
                    }
                    self.sac.reset_critic(episode_seed(c.seed, 9, 0));
                    self.update_after_reset(c.feedback.reset_updates);
                } else if step > pbrl_start {
                    if self.s.pending.is_some() {
                        self.poll_pending()?;
                    } else if budget_left && self.s.interact >= c.query_every() {
                        if !f.can_query(c) {
                            self.postponed(step);
                        } else if self.trains_while_waiting() {
                            self.ask_pending()?;
                        } else if !self.query(false, stop)? {
                            return Ok(Some(self.stopped_waiting()));
                        }
                    }
                    self.update();
                } else if step > c.seed_steps {
                    self.update_state_entropy();
                }
            }
        }
        Ok(None)
    }

    /// Steps the environment with `action`, stores the transition with its reward (true for
    /// `sac`, r̂ otherwise), and closes the episode when it ends.
    fn step_env(
        &mut self,
        c: &Config,
        obs32: &[f32],
        action: &[f32],
        key: &OracleKey,
    ) -> Result<()> {
        let a64: Vec<f64> = action.iter().map(|&a| f64::from(a)).collect();
        // A human teacher's clips are rendered from the physics state each step starts at.
        let before = c.teacher.human.then(|| self.env.save_state().physics);
        let tr = self.env.step(&a64)?;
        let truth = tr.hidden.reveal(key);
        let true_reward = truth.reward;
        if let Some(ok) = truth.success {
            self.s.episode_success = Some(self.s.episode_success.unwrap_or(false) || ok);
        }
        let rune = self.replay.has_reward_std();
        let (reward, reward_std) = match self.feedback.as_mut() {
            None => (true_reward as f32, 0.0), // `sac`: the upper bound learns from the true reward
            Some(f) => {
                f.record(obs32, action, tr.hidden);
                if let Some(state) = before {
                    f.candidates.push_state(state);
                }
                if rune {
                    f.reward_and_std_of(obs32, action)
                } else {
                    (f.reward_of(obs32, action), 0.0)
                }
            }
        };
        // A time limit is not a termination: bootstrap through it (B-Pref's done_no_max).
        self.replay.push(
            obs32,
            action,
            reward,
            &to_f32(&tr.observation),
            true,
            self.s.episode,
        );
        self.replay.set_last_reward_std(reward_std);
        self.s.episode_return += f64::from(reward);
        self.s.episode_true_return += true_reward;
        self.s.step += 1;
        self.s.interact += 1;
        if tr.done {
            self.end_episode(c)?;
        } else {
            self.s.obs = tr.observation;
        }
        Ok(())
    }

    /// A training episode ended: train.csv and TensorBoard, the teacher's recent returns, the
    /// candidate episode closed, QPA's episode window, the next episode reset.
    fn end_episode(&mut self, c: &Config) -> Result<()> {
        let (r, t) = (self.s.episode_return, self.s.episode_true_return);
        let success = self
            .s
            .episode_success
            .take()
            .map(|s| f64::from(u8::from(s)));
        self.train_csv
            .row(self.s.episode, r, t, self.s.step, success)?;
        let mut scalars = vec![
            ("train/episode_reward", r),
            ("train/true_episode_reward", t),
        ];
        scalars.extend(success.map(|s| ("train/success", s)));
        self.log_scalars(self.s.step, &scalars)?;
        self.s.last_return = Some(t);
        self.s.recent_true_returns.push(t);
        if self.s.recent_true_returns.len() > 10 {
            self.s.recent_true_returns.remove(0);
        }
        if let Some(f) = self.feedback.as_mut() {
            f.end_episode();
        }
        self.s.episode += 1;
        self.s.episode_starts.push(self.replay.total_added());
        // Where the newest episodes began, as many as the backbone asks for (and the one now
        // starting).
        let keep = 1 + self
            .feedback
            .as_ref()
            .map_or(0, |f| f.backbone.recent_episodes());
        while self.s.episode_starts.len() > keep {
            self.s.episode_starts.remove(0);
        }
        self.s.episode_return = 0.0;
        self.s.episode_true_return = 0.0;
        self.s.obs = self
            .env
            .reset(episode_seed(c.seed, TRAIN_EPISODES, self.s.episode))?;
        Ok(())
    }
}

/// Drops log rows a resumed run will write again. A checkpoint at step s is taken at the top of
/// step s: after that step's evaluation (eval.csv rows ≤ s stay) and after the episode that
/// ended at s (train.csv rows ≤ s stay), but before that step's query (queries.csv rows < s stay).
fn truncate_logs(run: &RunDir, step: usize) -> Result<()> {
    CsvLog::truncate_after(&run.path.join(files::TRAIN_CSV), step)?;
    CsvLog::truncate_after(&run.path.join(files::EVAL_CSV), step)?;
    CsvLog::truncate_after(&run.path.join(EVAL_EPISODES_CSV), step)?;
    let q = run.path.join(QUERIES_CSV);
    if q.exists() {
        match step.checked_sub(1) {
            Some(last_kept) => CsvLog::truncate_after(&q, last_kept)?,
            None => checkpoint::write_atomic(&q, format!("{}\n", query_csv_header()).as_bytes())?,
        }
    }
    Ok(())
}

/// Trains a new run in `run`.
pub fn train(
    config: Config,
    run: RunDir,
    stop: &AtomicBool,
    report: &mut dyn FnMut(Progress),
) -> Result<Outcome> {
    let mut l = Loop::new(config, run)?;
    l.open_tensorboard()?;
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
            // Killed before its first checkpoint: it starts over, from empty logs.
            l.cut_logs_to(0)?;
            l.s.tensorboard_len = Some(0);
        }
    }
    l.open_tensorboard()?;
    report(l.progress());
    l.run(stop, report)
}
