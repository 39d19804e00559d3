//! The preference side of the loop (Algorithm 2, lines 6–15): query candidates D^cp, the
//! teacher, the preference buffer D^p and the reward model r̂, and one query round: select pairs,
//! label them, train r̂. The loop in `train.rs` calls it every `query_every` steps.

use pbrl_sim::rng::SimRng;
use pbrl_sim::{Hidden, OracleKey};
use serde::{Deserialize, Serialize};
use tch::{Device, Tensor};

use crate::candidates::CandidateStore;
use crate::config::Config;
use crate::ppe::{Ppe, PpeLog};
use crate::preference::{Label, PreferenceBuffer};
use crate::query::{self, QueryMethod};
use crate::reward::RewardEnsemble;
use crate::segments::Segment;
use crate::stats::{pearson, spearman};
use crate::teacher::{Answer, ScriptedTeacher};

/// One query round, as `queries.csv` logs it.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct QueryLog {
    pub step: usize,
    pub total_feedback: usize,
    pub labelled: usize,
    pub first: usize,
    pub second: usize,
    pub equal: usize,
    pub skipped: usize,
    pub reward_accuracy: f64,
    /// Correlation of r̂ with the true reward over the newest candidate episode (a diagnostic).
    pub spearman: f64,
    pub pearson: f64,
    /// PPE's per-query numbers (empty columns without the Morse network).
    pub ppe: Option<PpeLog>,
    /// Minibatch steps r̂ took this round (it stops early at accuracy 0.98): what a round's
    /// training time is proportional to, reproducible where the seconds are not.
    #[serde(default)]
    pub reward_steps: u64,
    /// Wall seconds spent training r̂ and the Morse network in this round (not logged: it
    /// differs between runs; `pbrl bench query-overhead` reports it).
    #[serde(skip)]
    pub reward_seconds: f64,
    #[serde(skip)]
    pub morse_seconds: f64,
    /// Wall seconds of the whole training phase (r̂ and Morse, side by side under
    /// `ppe.parallel`).
    #[serde(skip)]
    pub train_seconds: f64,
}

pub const QUERY_CSV_HEADER: &str = "step,total_feedback,labelled_feedback,label_first,label_second,label_equal,skipped,reward_accuracy,spearman,pearson,ppe_m_out,ppe_m_in,ppe_m_cp,ppe_m_cp_after,ppe_shift,morse_loss,reward_steps";

impl QueryLog {
    pub fn csv_row(&self) -> String {
        let ppe = match &self.ppe {
            None => ",,,,,".to_string(),
            Some(p) => format!(
                "{},{},{},{},{},{}",
                p.m_out, p.m_in, p.m_cp, p.m_cp_after, p.shift, p.morse_loss
            ),
        };
        format!(
            "{},{},{},{},{},{},{},{},{},{},{ppe},{}",
            self.step,
            self.total_feedback,
            self.labelled,
            self.first,
            self.second,
            self.equal,
            self.skipped,
            self.reward_accuracy,
            self.spearman,
            self.pearson,
            self.reward_steps
        )
    }

    /// The round's numbers as TensorBoard scalars (queries.csv's columns under B-Pref-like tags).
    pub fn scalars(&self) -> Vec<(&'static str, f64)> {
        let mut out = vec![
            ("feedback/total", self.total_feedback as f64),
            ("feedback/labelled", self.labelled as f64),
            ("feedback/skipped", self.skipped as f64),
            ("feedback/equal", self.equal as f64),
            ("reward/accuracy", self.reward_accuracy),
            ("reward/spearman", self.spearman),
            ("reward/pearson", self.pearson),
            ("reward/steps", self.reward_steps as f64),
        ];
        if let Some(p) = &self.ppe {
            out.extend([
                ("ppe/m_out", p.m_out),
                ("ppe/m_in", p.m_in),
                ("ppe/m_cp", p.m_cp),
                ("ppe/m_cp_after", p.m_cp_after),
                ("ppe/shift", p.shift),
                ("ppe/morse_loss", p.morse_loss),
            ]);
        }
        out
    }
}

/// Counters carried across checkpoints.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct FeedbackCounters {
    pub total_feedback: usize,
    pub labelled: usize,
    pub skipped: usize,
    pub queries: usize,
}

/// A round whose pairs are chosen and asked but not yet answered (a person is labelling while
/// the agent keeps training: `human.while_waiting = "train"`); checkpointed with the loop.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PendingRound {
    /// The round's number in the label store.
    pub round: i64,
    /// The step it was asked at.
    pub step: usize,
    /// Pairs asked (the budget's remainder may make it smaller than `query_batch`).
    pub b: usize,
    pub pairs: Vec<(Segment, Segment)>,
    #[serde(with = "nan_safe_ppe")]
    pub ppe_log: Option<PpeLog>,
}

/// JSON has no NaN (PPE logs NaN for "not drawn"): a pending round's log is saved as six
/// numbers or nulls.
mod nan_safe_ppe {
    use super::PpeLog;
    use serde::{Deserialize, Deserializer, Serialize, Serializer};

    pub fn serialize<S: Serializer>(v: &Option<PpeLog>, s: S) -> Result<S::Ok, S::Error> {
        let f = |x: f64| x.is_finite().then_some(x);
        v.map(|p| [p.m_out, p.m_in, p.m_cp, p.m_cp_after, p.shift, p.morse_loss].map(f))
            .serialize(s)
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Option<PpeLog>, D::Error> {
        let v: Option<[Option<f64>; 6]> = Deserialize::deserialize(d)?;
        Ok(v.map(|a| {
            let g = |i: usize| a[i].unwrap_or(f64::NAN);
            PpeLog {
                m_out: g(0),
                m_in: g(1),
                m_cp: g(2),
                m_cp_after: g(3),
                shift: g(4),
                morse_loss: g(5),
            }
        }))
    }
}

/// A human's answer as the loop reads it.
pub fn answer_from_store(a: pbrl_human::store::Answer) -> Answer {
    match a {
        pbrl_human::store::Answer::Left => Answer::Label(Label::First),
        pbrl_human::store::Answer::Right => Answer::Label(Label::Second),
        pbrl_human::store::Answer::Equal => Answer::Label(Label::Equal),
        pbrl_human::store::Answer::Skip => Answer::Skipped,
    }
}

pub struct Feedback {
    pub model: RewardEnsemble,
    pub prefs: PreferenceBuffer,
    pub candidates: CandidateStore,
    pub teacher: ScriptedTeacher,
    pub query_rng: SimRng,
    pub reward_rng: SimRng,
    pub counters: FeedbackCounters,
    /// PPE's Morse network, D^m and EXT (when EXT or MDQ is on).
    pub ppe: Option<Ppe>,
    /// SURF's unlabelled pairs (their labels are unused), grown by ratio·b each query.
    pub unlabelled: Option<PreferenceBuffer>,
    /// A person answering through the labelling page instead of the scripted teacher.
    pub human: Option<crate::human::HumanTeacher>,
    /// Agent steps per episode of the task (the teacher's thresholds scale with it).
    pub episode_length: usize,
    device: Device,
}

/// r̂'s training after a query, with the fields it borrows from [`Feedback`] (so the Morse
/// update can borrow the rest on another thread).
struct RewardJob<'a> {
    model: &'a mut RewardEnsemble,
    rng: &'a mut SimRng,
    unlabelled: Option<&'a PreferenceBuffer>,
}

impl RewardJob<'_> {
    /// Trains r̂ on `prefs` as the run's algorithm does; returns the last accuracy (0 with no
    /// labels).
    fn train(self, config: &Config, prefs: &PreferenceBuffer) -> f64 {
        let f = &config.feedback;
        let mut acc = 0.0;
        if prefs.is_empty() {
            return acc;
        }
        let ssl = self.unlabelled.map(|u| crate::reward::SemiSupervised {
            unlabelled: u,
            config: config.surf,
        });
        let q = &config.qpa;
        if config.augment() {
            // QPA: ceil(reward_update·labelled/batch) minibatch steps (2000·n/128), each pair
            // of a minibatch cropped τ times afresh, or until the cumulative accuracy reaches
            // 0.98.
            let crop = crate::reward::Augmentation {
                tau: q.tau,
                min_len: q.crop_min,
                max_len: q.crop_max,
            };
            let steps = (q.reward_update * prefs.len()).div_ceil(config.reward.batch.max(1));
            acc = self.model.train_augmented(
                prefs,
                crop,
                steps,
                q.accuracy_stop,
                ssl.as_ref(),
                self.rng,
            );
        } else if let Some(ssl) = &ssl {
            // SURF: ceil(reward_update·labelled/batch) steps (1000·n/128 on DMC), a fresh crop of
            // every pair each step plus the pseudo-label term, no accuracy stop.
            let u = &config.surf;
            let steps = (u.reward_update * prefs.len()).div_ceil(config.reward.batch.max(1));
            acc = self.model.train_surf(prefs, steps, ssl, self.rng);
        } else {
            let views = crate::reward::full_views(prefs);
            for _ in 0..f.reward_epochs {
                acc = self.model.train_epoch(prefs, &views, self.rng);
                if acc > f.accuracy_stop {
                    break;
                }
            }
        }
        acc
    }
}

impl Feedback {
    /// The preference side for a task of `spec`'s observation, action and episode sizes.
    pub fn new(config: &Config, spec: &pbrl_sim::EnvSpec, device: Device) -> Self {
        let (obs_dim, act_dim) = (spec.observation_dim, spec.action_dim);
        tch::manual_seed(pbrl_sim::rng::episode_seed(config.seed, 7, 0) as i64);
        let mut model = RewardEnsemble::new(config.reward, obs_dim, act_dim, device);
        model.net.precision = config.precision;
        Feedback {
            model,
            prefs: PreferenceBuffer::default(),
            candidates: CandidateStore::new(config.feedback.candidate_episodes, obs_dim, act_dim),
            teacher: ScriptedTeacher::new(config.teacher, SimRng::derived(config.seed, "teacher")),
            query_rng: SimRng::derived(config.seed, "queries"),
            reward_rng: SimRng::derived(config.seed, "reward-model"),
            counters: FeedbackCounters::default(),
            ppe: config.morse().then(|| {
                let mut ppe = Ppe::new(
                    &config.ppe,
                    obs_dim,
                    act_dim,
                    device,
                    SimRng::derived(config.seed, "morse"),
                );
                ppe.morse.net.precision = config.precision;
                ppe
            }),
            unlabelled: config.plugin("surf").then(PreferenceBuffer::default),
            human: None,
            episode_length: spec.episode_length,
            device,
        }
    }

    /// Whether a round can be asked now: some stored episode is long enough for a segment.
    pub fn can_query(&self, config: &Config) -> bool {
        self.candidates.can_sample(config.feedback.segment)
    }

    /// Closes the current candidate episode (and caches its M in D^m under PPE).
    pub fn end_episode(&mut self) {
        if self.candidates.end_episode()
            && let Some(p) = self.ppe.as_mut()
        {
            p.on_episode_end(&self.candidates);
        }
    }

    /// concat(s, a) of one step as a `[1, obs+act]` tensor on the reward model's device.
    fn step_features(&self, obs: &[f32], act: &[f32]) -> Tensor {
        let mut x = obs.to_vec();
        x.extend_from_slice(act);
        Tensor::from_slice(&x)
            .view([1, x.len() as i64])
            .to_device(self.device)
    }

    /// r̂(s, a) of one step (ensemble mean) and the ensemble's std (RUNE's bonus).
    pub fn reward_and_std_of(&self, obs: &[f32], act: &[f32]) -> (f32, f32) {
        let t = self.step_features(obs, act);
        let (m, s) = tch::no_grad(|| self.model.reward_and_std(&t));
        (m.double_value(&[0]) as f32, s.double_value(&[0]) as f32)
    }

    /// r̂(s, a) of one step (ensemble mean).
    pub fn reward_of(&self, obs: &[f32], act: &[f32]) -> f32 {
        let t = self.step_features(obs, act);
        tch::no_grad(|| self.model.reward(&t)).double_value(&[0]) as f32
    }

    pub fn record(&mut self, obs: &[f32], act: &[f32], hidden: Hidden) {
        self.candidates.push(obs, act, hidden);
    }

    /// One round: draw candidates, select `b` (uniformly on the first round), ask the teacher,
    /// store the labels, train r̂ for up to `reward_epochs` epochs (stopping at
    /// `accuracy_stop`). `recent_return` sets the teacher's thresholds.
    pub fn query_round(
        &mut self,
        config: &Config,
        step: usize,
        recent_return: f64,
        first: bool,
    ) -> QueryLog {
        let never = std::sync::atomic::AtomicBool::new(false);
        match self.query_round_with(config, step, recent_return, first, &never) {
            Ok(Some(log)) => log,
            _ => QueryLog::default(),
        }
    }

    /// [`Feedback::query_round`], asking the human teacher when there is one: `Ok(None)` when
    /// `stop` was set while waiting for a person (nothing of the round is applied; the answers
    /// given so far stay in the label store).
    pub fn query_round_with(
        &mut self,
        config: &Config,
        step: usize,
        recent_return: f64,
        first: bool,
        stop: &std::sync::atomic::AtomicBool,
    ) -> crate::error::Result<Option<QueryLog>> {
        let round = self.begin_round(config, step, recent_return, first);
        let answers = match self.human.as_mut() {
            None if config.plugin("surf") => {
                // SURF's teacher judges the central window of each segment.
                let (start, len) = config.surf.judged_window(config.feedback.segment);
                let central: Vec<(Segment, Segment)> = round
                    .pairs
                    .iter()
                    .map(|(a, b)| (a.crop(start, len), b.crop(start, len)))
                    .collect();
                let asked: Vec<(&Segment, &Segment)> =
                    central.iter().map(|(a, b)| (a, b)).collect();
                self.teacher.label(&asked)
            }
            None => {
                let asked: Vec<(&Segment, &Segment)> =
                    round.pairs.iter().map(|(a, b)| (a, b)).collect();
                self.teacher.label(&asked)
            }
            Some(h) => {
                h.post(round.round, step as i64, &round.pairs)?;
                match h.wait(round.round, stop)? {
                    None => return Ok(None),
                    Some(given) => given,
                }
            }
        };
        Ok(Some(self.finish_round(config, round, &answers, step)))
    }

    /// The first half of a round: set the teacher's thresholds and choose the pairs to ask
    /// (uniformly on the first round, by MDQ under PPE, else by the configured selector).
    pub fn begin_round(
        &mut self,
        config: &Config,
        step: usize,
        recent_return: f64,
        first: bool,
    ) -> PendingRound {
        let f = &config.feedback;
        let b = config
            .query_batch()
            .min(config.max_feedback() - self.counters.total_feedback);
        let method = if first {
            QueryMethod::Uniform
        } else {
            f.method
        };
        let judged = if config.plugin("surf") {
            config.surf.judged_window(f.segment).1
        } else {
            f.segment
        };
        self.teacher
            .set_thresholds(recent_return, judged, self.episode_length);
        let mut ppe_log = self.ppe.as_ref().map(|p| PpeLog {
            m_out: f64::NAN,
            m_in: f64::NAN,
            m_cp: p.mean_m(),
            ..PpeLog::default()
        });
        let mixture = !first && self.ppe.as_ref().is_some_and(|p| p.mdq);
        let pairs = if let (true, Some(p)) = (mixture, self.ppe.as_mut()) {
            // MDQ replaces the backbone's selector: κ·b pairs from P_out, the rest from P_in.
            let (pool, m_out, m_in) =
                p.mixture_query(&self.candidates, f.segment, b, &mut self.query_rng);
            if let Some(l) = ppe_log.as_mut() {
                (l.m_out, l.m_in) = (m_out, m_in);
            }
            pool
        } else {
            let pool =
                self.candidates
                    .sample_pairs(method.pool_size(b), f.segment, &mut self.query_rng);
            let pool_refs: Vec<(&Segment, &Segment)> = pool.iter().map(|(a, c)| (a, c)).collect();
            let labelled: Vec<Vec<f32>> = self
                .prefs
                .pairs
                .iter()
                .map(|p| query::pair_features(&p.first, &p.second))
                .collect();
            let chosen = if pool.is_empty() {
                Vec::new()
            } else {
                query::select(method, &self.model, &pool_refs, &labelled, b)
            };
            chosen.iter().map(|&i| pool[i].clone()).collect()
        };
        PendingRound {
            round: self.counters.queries as i64,
            step,
            b,
            pairs,
            ppe_log,
        }
    }

    /// The second half of a round: store the answers, grow SURF's unlabelled pairs, train r̂
    /// (and the Morse network under PPE) and log the round at `step`.
    pub fn finish_round(
        &mut self,
        config: &Config,
        round: PendingRound,
        answers: &[Answer],
        step: usize,
    ) -> QueryLog {
        let f = &config.feedback;
        let PendingRound {
            b,
            pairs,
            mut ppe_log,
            ..
        } = round;
        let mut log = QueryLog {
            step,
            ..QueryLog::default()
        };
        let asked = pairs.len();
        for ((x, y), a) in pairs.into_iter().zip(answers) {
            match a {
                Answer::Skipped => log.skipped += 1,
                Answer::Label(l) => {
                    match l {
                        Label::First => log.first += 1,
                        Label::Second => log.second += 1,
                        Label::Equal => log.equal += 1,
                    }
                    self.prefs.push(x, y, *l);
                }
            }
        }
        self.counters.total_feedback += asked;
        self.counters.labelled += asked - log.skipped;
        self.counters.skipped += log.skipped;
        self.counters.queries += 1;
        if let Some(u) = self.unlabelled.as_mut() {
            // SURF: ratio·b unlabelled pairs, drawn as the backbone draws candidates.
            let n = config.surf.unlabelled_per_label * b;
            for (x, y) in self
                .candidates
                .sample_pairs(n, f.segment, &mut self.query_rng)
            {
                u.push(x, y, Label::Equal);
            }
        }
        // r̂ and, under PPE, the Morse network both train on D^p and nothing else: the Morse update
        // (and its D^m refresh) runs on a second thread while r̂ trains (`ppe.parallel`; the
        // results are the same either way, each side has its own generator and no libtorch RNG).
        let started = std::time::Instant::now();
        let steps_before = self.model.steps_taken;
        let prefs = &self.prefs;
        let candidates = &self.candidates;
        let reward = RewardJob {
            model: &mut self.model,
            rng: &mut self.reward_rng,
            unlabelled: self.unlabelled.as_ref(),
        };
        let morse_job = |p: &mut Ppe| {
            let t = std::time::Instant::now();
            let loss = p.update(prefs, candidates).loss;
            (loss, t.elapsed().as_secs_f64())
        };
        let ppe = self.ppe.as_mut().filter(|_| !prefs.is_empty());
        let (acc, reward_seconds, morse) = match ppe {
            Some(p) if p.config.parallel => std::thread::scope(|scope| {
                let job = scope.spawn(|| morse_job(p));
                let acc = reward.train(config, prefs);
                let reward_seconds = started.elapsed().as_secs_f64();
                let morse = job.join().unwrap_or_else(|e| std::panic::resume_unwind(e));
                (acc, reward_seconds, Some(morse))
            }),
            p => {
                let acc = reward.train(config, prefs);
                (acc, started.elapsed().as_secs_f64(), p.map(morse_job))
            }
        };
        log.reward_seconds = reward_seconds;
        log.train_seconds = started.elapsed().as_secs_f64();
        log.reward_steps = self.model.steps_taken - steps_before;
        if let (Some(p), Some(l)) = (self.ppe.as_mut(), ppe_log.as_mut()) {
            if let Some((loss, seconds)) = morse {
                l.morse_loss = loss;
                log.morse_seconds = seconds;
            }
            l.m_cp_after = p.mean_m();
            l.shift = p.take_mean_shift();
        }
        log.ppe = ppe_log;
        log.total_feedback = self.counters.total_feedback;
        log.labelled = self.counters.labelled;
        log.reward_accuracy = acc;
        (log.spearman, log.pearson) = self.diagnostic();
        log
    }

    /// Spearman and Pearson correlation of r̂ and the true reward over the newest candidate
    /// episode: the evaluator's view, never fed to the agent.
    fn diagnostic(&self) -> (f64, f64) {
        let n = self.candidates.episodes();
        if n == 0 {
            return (0.0, 0.0);
        }
        let ep = self.candidates.episode(n - 1);
        let key = OracleKey::for_teacher_or_evaluator();
        let truth = ep.true_rewards(&key);
        let x = Tensor::from_slice(&ep.features())
            .view([ep.len() as i64, (ep.obs_dim + ep.act_dim) as i64])
            .to_device(self.device);
        let pred = Vec::<f64>::try_from(
            &tch::no_grad(|| self.model.reward(&x)).to_kind(tch::Kind::Double),
        )
        .unwrap_or_default();
        (spearman(&pred, &truth), pearson(&pred, &truth))
    }
}
