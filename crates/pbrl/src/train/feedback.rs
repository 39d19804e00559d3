//! The preference side of the loop (Algorithm 2, lines 6–15): query candidates D^cp, the
//! teacher, the preference buffer D^p and the reward model r̂, and one query round: select pairs,
//! label them, train r̂. The loop (`train/mod.rs`) calls it every `query_every` steps.

use pbrl_sim::rng::SimRng;
use pbrl_sim::{Hidden, OracleKey};
use serde::{Deserialize, Serialize};
use tch::{Device, Tensor};

use crate::io::checkpoint::{Parts, Section, Stateful};
use crate::methods::{self, Columns, Config, Plugin, Selection};
use crate::preference::buffer::{Label, PreferenceBuffer};
use crate::preference::candidates::CandidateStore;
use crate::preference::query::{self, QueryMethod};
use crate::preference::reward::RewardEnsemble;
use crate::preference::segments::Segment;
use crate::preference::teacher::{Answer, ScriptedTeacher};
use crate::study::stats::{pearson, spearman};

/// One query round, as `queries.csv` logs it.
#[derive(Debug, Clone, PartialEq, Default)]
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
    /// The plugins' columns (PPE's `ppe_*`; empty cells for a plugin the run does not use).
    pub columns: Columns,
    /// Minibatch steps r̂ took this round (it stops early at accuracy 0.98): what a round's
    /// training time is proportional to, reproducible where the seconds are not.
    pub reward_steps: u64,
    /// Wall seconds spent training r̂ and what trains beside it (the Morse network) in this
    /// round (not logged: it differs between runs; `pbrl bench query-overhead` reports it).
    pub reward_seconds: f64,
    pub beside_seconds: f64,
    /// Wall seconds of the whole training phase (r̂ and Morse, side by side under
    /// `ppe.parallel`).
    pub train_seconds: f64,
}

/// queries.csv's header: the round's numbers, every registered plugin's columns, then r̂'s steps.
pub fn query_csv_header() -> String {
    format!(
        "step,total_feedback,labelled_feedback,label_first,label_second,label_equal,skipped,reward_accuracy,spearman,pearson,{},reward_steps",
        Columns::header().join(",")
    )
}

impl QueryLog {
    pub fn csv_row(&self) -> String {
        format!(
            "{},{},{},{},{},{},{},{},{},{},{},{}",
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
            self.columns.csv_cells(),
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
        out.extend(self.columns.scalars());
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
    /// The plugins' columns as far as the round has them.
    pub columns: Columns,
}

/// The feedback schedule's checkpoint section: the label counters and the query and
/// reward-training RNG streams.
struct Schedule<'a> {
    counters: &'a mut FeedbackCounters,
    query_rng: &'a mut SimRng,
    reward_rng: &'a mut SimRng,
}

#[derive(Serialize, Deserialize)]
struct SavedSchedule {
    counters: FeedbackCounters,
    #[serde(with = "crate::io::checkpoint::rng")]
    query_rng: SimRng,
    #[serde(with = "crate::io::checkpoint::rng")]
    reward_rng: SimRng,
}

impl Stateful for Schedule<'_> {
    fn save(&self) -> std::result::Result<Section, String> {
        Section::of_json(&SavedSchedule {
            counters: *self.counters,
            query_rng: self.query_rng.clone(),
            reward_rng: self.reward_rng.clone(),
        })
    }

    fn restore(&mut self, section: Section) -> std::result::Result<(), String> {
        let saved: SavedSchedule = section.json_as()?;
        *self.counters = saved.counters;
        *self.query_rng = saved.query_rng;
        *self.reward_rng = saved.reward_rng;
        Ok(())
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
    /// The run's plugins (`methods::PLUGINS`, in registry order) and their state.
    pub plugins: Vec<Box<dyn Plugin>>,
    /// The run's backbone: how SAC samples D and how r̂ trains after a round.
    pub backbone: Box<dyn methods::Backbone>,
    /// A person answering through the labelling page instead of the scripted teacher.
    pub human: Option<crate::preference::human::HumanTeacher>,
    /// Agent steps per episode of the task (the teacher's thresholds scale with it).
    pub episode_length: usize,
    device: Device,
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
            plugins: methods::build_plugins(config, spec, device),
            backbone: methods::backbone(config),
            human: None,
            episode_length: spec.episode_length,
            device,
        }
    }

    /// Its parts with state, under their checkpoint section names.
    pub fn parts(&mut self) -> Parts<'_> {
        let mut parts: Parts<'_> = vec![
            (
                "feedback".into(),
                Box::new(Schedule {
                    counters: &mut self.counters,
                    query_rng: &mut self.query_rng,
                    reward_rng: &mut self.reward_rng,
                }),
            ),
            ("teacher".into(), Box::new(&mut self.teacher)),
            ("reward".into(), Box::new(&mut self.model)),
            ("candidates".into(), Box::new(&mut self.candidates)),
            ("preferences".into(), Box::new(&mut self.prefs)),
        ];
        for p in &mut self.plugins {
            parts.push((format!("plugin.{}", p.name()), Box::new(p.as_mut())));
        }
        parts
    }

    /// Every part holds its saved state again: the plugins may rebuild what they derive.
    pub fn resumed(&mut self) {
        for p in &mut self.plugins {
            p.resumed(&self.candidates);
        }
    }

    /// Whether a round can be asked now: some stored episode is long enough for a segment.
    pub fn can_query(&self, config: &Config) -> bool {
        self.candidates.can_sample(config.feedback.segment)
    }

    /// Closes the current candidate episode (and tells the plugins: PPE caches its M in D^m).
    pub fn end_episode(&mut self) {
        if self.candidates.end_episode() {
            for p in &mut self.plugins {
                p.episode_stored(&self.candidates);
            }
        }
    }

    /// A plugin's action instead of the policy's (PPE's EXT), if one acts.
    pub fn act(
        &mut self,
        sac: &crate::agent::sac::Sac,
        obs: &[f32],
        rng: &mut SimRng,
    ) -> Option<Vec<f32>> {
        self.plugins.iter_mut().find_map(|p| p.act(sac, obs, rng))
    }

    /// Whether a plugin reads r̂'s ensemble std of every transition in D (RUNE).
    pub fn keeps_reward_std(&self) -> bool {
        self.plugins.iter().any(|p| p.keeps_reward_std())
    }

    /// The weight of std(r̂) added to r̂ in SAC's batches at `step`, if a plugin adds it (RUNE).
    pub fn reward_bonus(&self, step: usize) -> Option<f64> {
        self.plugins.iter().find_map(|p| p.reward_bonus(step))
    }

    /// The part `(start, len)` of a `segment`-step segment the teacher judges, if a plugin
    /// narrows it (SURF).
    fn judged_window(&self, segment: usize) -> Option<(usize, usize)> {
        self.plugins.iter().find_map(|p| p.judged_window(segment))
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
        let judged = self.judged_window(config.feedback.segment);
        let answers = match self.human.as_mut() {
            None if judged.is_some() => {
                // The teacher judges the window a plugin narrows segments to (SURF: the middle).
                let (start, len) = judged.unwrap_or((0, config.feedback.segment));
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
        let judged = self.judged_window(f.segment).map_or(f.segment, |w| w.1);
        self.teacher
            .set_thresholds(recent_return, judged, self.episode_length);
        let mut columns = Columns::default();
        for p in &mut self.plugins {
            p.begin_round(&mut columns);
        }
        // After the first round a plugin may choose the pairs instead of the backbone's
        // selector (PPE's MDQ); the first of them that does.
        let mut chosen = None;
        if !first {
            let mut selection = Selection {
                candidates: &self.candidates,
                model: &self.model,
                segment: f.segment,
                pairs: b,
                rng: &mut self.query_rng,
                columns: &mut columns,
            };
            chosen = self
                .plugins
                .iter_mut()
                .find_map(|p| p.select(&mut selection));
        }
        let pairs = if let Some(pairs) = chosen {
            pairs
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
            columns,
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
        let PendingRound {
            b,
            pairs,
            mut columns,
            ..
        } = round;
        let mut log = QueryLog {
            step,
            ..QueryLog::default()
        };
        self.store_answers(pairs, answers, &mut log);
        for p in &mut self.plugins {
            p.labels_stored(
                &self.candidates,
                b,
                config.feedback.segment,
                &mut self.query_rng,
            );
        }
        let started = std::time::Instant::now();
        let steps_before = self.model.steps_taken;
        let (acc, reward_seconds, beside_seconds) = self.train_on_prefs(started);
        log.reward_seconds = reward_seconds;
        log.beside_seconds = beside_seconds;
        log.train_seconds = started.elapsed().as_secs_f64();
        log.reward_steps = self.model.steps_taken - steps_before;
        for p in &mut self.plugins {
            p.end_round(&mut columns);
        }
        log.columns = columns;
        log.total_feedback = self.counters.total_feedback;
        log.labelled = self.counters.labelled;
        log.reward_accuracy = acc;
        (log.spearman, log.pearson) = self.diagnostic();
        log
    }

    /// The round's answers into D^p (labels) and the counters (every pair asked counts, a
    /// skipped one too), tallied in `log`.
    fn store_answers(
        &mut self,
        pairs: Vec<(Segment, Segment)>,
        answers: &[Answer],
        log: &mut QueryLog,
    ) {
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
    }

    /// r̂'s training after a round, by a plugin that trains it or else the backbone, and what
    /// trains beside it (PPE's Morse network). Both learn from D^p and nothing else: a plugin
    /// that says `parallel` trains on a second thread while r̂ trains (the results are the same
    /// either way: each side has its own generator and no libtorch RNG). Returns r̂'s last
    /// accuracy (0 with no labels yet), the seconds from `started` to r̂'s end, and the seconds
    /// spent beside.
    fn train_on_prefs(&mut self, started: std::time::Instant) -> (f64, f64, f64) {
        let prefs = &self.prefs;
        let candidates = &self.candidates;
        let labelled = !prefs.is_empty();
        let (mut beside, mut serial): (Vec<_>, Vec<_>) =
            self.plugins.iter_mut().partition(|p| p.parallel());
        let timed = |p: &mut Box<dyn Plugin>| {
            let t = std::time::Instant::now();
            if labelled {
                p.train_beside(prefs, candidates);
            }
            t.elapsed().as_secs_f64()
        };
        let (model, rng, backbone) = (&mut self.model, &mut self.reward_rng, &self.backbone);
        let (acc, reward_seconds, mut beside_seconds) = std::thread::scope(|scope| {
            let jobs: Vec<_> = beside
                .iter_mut()
                .map(|p| scope.spawn(|| timed(p)))
                .collect();
            let acc = if !labelled {
                0.0
            } else if let Some(acc) = serial
                .iter_mut()
                .find_map(|p| p.train_reward(model, prefs, rng))
            {
                acc
            } else {
                let ssl = serial.iter().find_map(|p| p.semi_supervised());
                backbone.train_reward(model, prefs, ssl.as_ref(), rng)
            };
            let reward_seconds = started.elapsed().as_secs_f64();
            let seconds: f64 = jobs
                .into_iter()
                .map(|j| j.join().unwrap_or_else(|e| std::panic::resume_unwind(e)))
                .sum();
            (acc, reward_seconds, seconds)
        });
        beside_seconds += serial.iter_mut().map(|p| timed(p)).sum::<f64>();
        (acc, reward_seconds, beside_seconds)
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
