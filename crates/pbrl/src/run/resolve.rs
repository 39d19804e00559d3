//! From settings to a run's configuration: the preset, then a TOML file, then `key=value`
//! overrides ([`load`]), then the values that depend on others filled in
//! ([`Config::resolved`]: Table 10, learning rates by task, and each backbone's and plugin's
//! defaults from `methods`), then every bad value reported at once ([`Config::validate`], with
//! each method's own checks). `crate::config` holds the settings themselves and knows no method;
//! this module brings the two together.

use crate::config::*;
use crate::error::{PbrlError, Result};
use crate::methods::{self, Config, algo_parts};

/// preset ← file ← overrides, then resolved and validated. Every problem is reported at once,
/// each naming its dotted key: unknown keys (with the closest known one), values of the wrong
/// type (each key is tried alone over the preset, so one bad value hides no other), and the
/// values [`Config::validate`] refuses.
pub fn load(preset_name: &str, file: Option<&str>, overrides: &[String]) -> Result<Config> {
    let base: Config = preset(preset_name)?;
    let reference = table_of(&with_every_key(base.clone()));
    let mut known = Vec::new();
    all_keys(&reference, "", &mut known);
    known.sort();
    let base_table = table_of(&base);
    let mut errs = Vec::new();
    let mut layers = Vec::new();
    if let Some(text) = file {
        match toml::from_str::<toml::Table>(text) {
            Ok(t) => layers.push(t),
            Err(e) => errs.push(format!("config file: {}", e.message())),
        }
    }
    for o in overrides {
        match override_table(o) {
            Ok(t) => layers.push(t),
            Err(PbrlError::Config(v)) => errs.extend(v),
            Err(e) => errs.push(e.to_string()),
        }
    }
    let mut table = base_table.clone();
    let mut unknown = Vec::new();
    for l in &layers {
        unknown_keys(l, &reference, "", &mut unknown);
        merge(&mut table, l);
    }
    for k in &unknown {
        remove_dotted(&mut table, k);
        errs.push(match closest(k, &known) {
            Some(s) => format!(
                "unknown key \"{k}\"; did you mean {s}? (`pbrl config keys` lists every key)"
            ),
            None => format!("unknown key \"{k}\"; `pbrl config keys` lists every key"),
        });
    }
    let mut given = Vec::new();
    for l in &layers {
        leaves(l, &reference, "", &mut given);
    }
    let mut tried = std::collections::BTreeSet::new();
    let mut type_errs = Vec::new();
    for (key, value) in given.iter().rev() {
        // The last layer's value is the one that counts.
        if unknown.contains(key) || !tried.insert(key.clone()) {
            continue;
        }
        let mut probe = base_table.clone();
        set_dotted(&mut probe, key, value.clone());
        if let Err(e) = toml::Value::Table(probe).try_into::<Config>() {
            type_errs.push(format!("{key} = {value}: {}", allowed_words(e.message())));
            remove_dotted(&mut table, key);
        }
    }
    errs.extend(type_errs.into_iter().rev());
    let config: Config = match toml::Value::Table(table).try_into() {
        Ok(c) => c,
        Err(e) => {
            // Values that are each fine alone but not together (none known): say so plainly.
            errs.push(allowed_words(e.message()));
            return Err(PbrlError::Config(errs));
        }
    };
    let config = config.resolved(preset_name, &layers);
    match config.validate() {
        Ok(()) if errs.is_empty() => Ok(config),
        Ok(()) => Err(PbrlError::Config(errs)),
        Err(PbrlError::Config(v)) => {
            errs.extend(v);
            Err(PbrlError::Config(errs))
        }
        Err(e) => Err(e),
    }
}

impl Config {
    /// Fills the values that depend on others: PbRL defaults by algorithm and Table 10 (unless
    /// given), learning rates by task (B-Pref: 5e-4 on walker and cheetah, 1e-4 elsewhere),
    /// replay capacity = steps.
    pub fn resolved(mut self, preset: &str, given: &[toml::Table]) -> Self {
        let set = |key: &str| given.iter().any(|t| has_key(t, key));
        let (fb, every, batch, steps) = table10(&self.task);
        let paper_schedule = matches!(preset, "paper" | "paper-cpu");
        // The schedule's length is the task's, whoever learns: SAC on the true reward, the
        // upper bound the paper's figures draw, runs as many steps as the methods under it.
        if !set("steps") && paper_schedule {
            self.steps = steps;
        }
        if learns_reward(&self.algo) {
            if !set("seed_steps") {
                self.seed_steps = 1000;
            }
            if !set("unsup_steps") {
                self.unsup_steps = 9000;
            }
            let every = match preset {
                _ if paper_schedule => every,
                "cpu-quick" => 3_000,
                _ => 5_000,
            };
            self.feedback.max_feedback.get_or_insert(fb);
            self.feedback.query_every.get_or_insert(every);
            self.feedback.batch.get_or_insert(batch);
            let (backbone, plugins) =
                algo_parts(&self.algo).unwrap_or_else(|_| (Default::default(), Vec::new()));
            self.backbone.get_or_insert(backbone);
            self.plugins.get_or_insert(plugins);
            methods::resolve(&mut self, &set);
        }
        if pbrl_sim::is_metaworld(&self.task) && methods::bpref_metaworld_agent(&self) {
            // Meta-World's SAC in B-Pref's scripts: 3 hidden layers of 256, batch 512; the CPU
            // presets keep their batch (256) but take the depth. run_QPA.sh keeps its default
            // agent (1024x2, batch 1024, the paper's Table 12) on Meta-World too.
            if !set("sac.depth") {
                self.sac.depth = 3;
            }
            if preset == "paper" {
                if !set("sac.hidden") {
                    self.sac.hidden = 256;
                }
                if !set("sac.batch") {
                    self.sac.batch = 512;
                }
            }
        }
        self.resolved_lr()
    }

    fn resolved_lr(mut self) -> Self {
        let lr = if self.task.starts_with("walker") || self.task.starts_with("cheetah") {
            5e-4
        } else if pbrl_sim::is_metaworld(&self.task) && methods::bpref_metaworld_agent(&self) {
            // B-Pref's Meta-World scripts (SAC, PEBBLE; RUNE's too) pass 3e-4; run_QPA.sh 1e-4.
            3e-4
        } else {
            1e-4
        };
        self.sac.actor_lr.get_or_insert(lr);
        let actor_lr = self.sac.actor_lr.unwrap_or(lr);
        self.sac.critic_lr.get_or_insert(actor_lr);
        self.replay_capacity.get_or_insert(self.steps);
        self
    }

    /// Every problem at once. The top-level keys and the checks that span sections are here;
    /// each section checks itself next to its struct (`HumanConfig`, `FeedbackConfig`,
    /// `EvalConfig`, `LogConfig`, `SacConfig`), and each method its own section
    /// (`methods::validate`).
    pub fn validate(&self) -> Result<()> {
        let mut errs = Vec::new();
        // Each problem as "key = value: must be …"; a macro, not a closure, so that the
        // sections' own checks below can write to `errs` between these.
        macro_rules! need {
            ($($arg:expr),+ $(,)?) => {
                crate::error::need(&mut errs, $($arg),+)
            };
        }
        let tasks = pbrl_sim::task_names();
        need!(
            tasks.contains(&self.task.as_str()),
            "task",
            format!("\"{}\"", self.task),
            &format!("one of {}", tasks.join(", ")),
        );
        // The names of the algorithm, the backbone and the plugins were parsed against the
        // registry when the config was read (`methods::AlgoName`, `methods::Named`).
        if !learns_reward(&self.algo) {
            need!(
                self.backbone.is_none() && self.plugins.is_none(),
                "backbone/plugins",
                format!("{:?}/{:?}", self.backbone, self.plugins),
                "unset for algo \"sac\" (it learns from the true reward)",
            );
        }
        if self.teacher.human {
            need!(
                learns_reward(&self.algo),
                "teacher.human",
                "true".into(),
                "false for algo \"sac\" (it asks no one)",
            );
        }
        self.human.validate(self.teacher.human, &mut errs);
        if learns_reward(&self.algo) {
            self.feedback.validate(&mut errs);
            self.reward.validate(&mut errs);
            self.teacher.validate(&mut errs);
            need!(
                self.knn_k >= 1,
                "knn_k",
                self.knn_k.to_string(),
                ">= 1 (B-Pref: 5)",
            );
        }
        need!(
            self.threads >= 1,
            "threads",
            self.threads.to_string(),
            ">= 1",
        );
        need!(self.steps >= 1, "steps", self.steps.to_string(), ">= 1");
        need!(
            self.seed_steps <= self.steps,
            "seed_steps",
            self.seed_steps.to_string(),
            &format!("<= steps ({})", self.steps),
        );
        need!(
            self.eval_every >= 1,
            "eval_every",
            self.eval_every.to_string(),
            ">= 1",
        );
        need!(
            self.eval_episodes >= 1,
            "eval_episodes",
            self.eval_episodes.to_string(),
            ">= 1",
        );
        need!(
            self.checkpoint_every >= 1,
            "checkpoint_every",
            self.checkpoint_every.to_string(),
            ">= 1",
        );
        self.eval.validate(&mut errs);
        self.log.validate(&mut errs);
        let cap = self.replay_capacity();
        need!(
            cap >= self.sac.batch.max(1),
            "replay_capacity",
            cap.to_string(),
            &format!(">= sac.batch ({})", self.sac.batch),
        );
        self.sac.validate(&mut errs);
        methods::validate(self, &mut errs);
        if errs.is_empty() {
            Ok(())
        } else {
            Err(PbrlError::Config(errs))
        }
    }
}
