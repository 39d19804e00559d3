//! The run configuration: its core settings (each component's section type is defined beside
//! the component and held here), the presets, Table 10, and the key utilities that resolving a
//! config uses (`run::resolve`: a preset, then a TOML file, then `key=value` overrides, then
//! validation that reports every bad value at once with its name, value and allowed range). The
//! methods' sections are the type parameter `M`, so this layer names no method.

use serde::{Deserialize, Serialize};

use crate::agent::sac::SacConfig;
use crate::error::{PbrlError, Result};
use crate::io::video::EvalConfig;
use crate::preference::query::QueryMethod;
use crate::preference::reward::RewardConfig;
use crate::preference::teacher::TeacherConfig;

/// The methods' config sections as one value (`methods::settings::MethodSettings`): the
/// config holds them without knowing them, so that the methods, which read the config, sit
/// above it. Flattened into the config file, so their keys are `qpa.omega`, `ppe.kappa`, ….
pub trait MethodSections:
    Default + Clone + PartialEq + std::fmt::Debug + Serialize + serde::de::DeserializeOwned
{
    /// An algorithm's name (`algo = "ppe"`), checked against the methods' registry when the
    /// config is read and kept as written; its default is `sac`.
    type Algo: AlgoText;
    /// A backbone's name (`backbone = "qpa"`), parsed against the methods' registry when the
    /// config is read; its default is the backbone of a run that names none.
    type Backbone: RegistryName + Default;
    /// A plugin's name (`plugins = ["ppe"]`), parsed likewise.
    type Plugin: RegistryName;

    /// Every optional setting filled, so that serialising lists every key.
    fn fill_every_key(&mut self);
}

/// An algorithm's name as the config holds it: checked when read, used as its text.
pub trait AlgoText:
    Clone
    + PartialEq
    + std::fmt::Debug
    + std::fmt::Display
    + Default
    + Serialize
    + serde::de::DeserializeOwned
    + std::ops::Deref<Target = str>
    + Send
    + Sync
{
}

/// A name from the methods' registry as the config holds it: only names of registry entries
/// parse (the error lists the allowed ones), and it is written by its name.
pub trait RegistryName:
    Copy + PartialEq + std::fmt::Debug + Serialize + serde::de::DeserializeOwned + Send + Sync
{
    fn name(&self) -> &'static str;
}

/// How preferences are gathered (PbRL algorithms only). Unset values come from the paper's
/// Table 10 for the task (total feedback, query interval, pairs per query).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FeedbackConfig {
    /// Total pairs that may be asked (skipped ones count).
    pub max_feedback: Option<usize>,
    /// Environment steps between queries.
    pub query_every: Option<usize>,
    /// Pairs per query.
    pub batch: Option<usize>,
    /// Segment length (Table 15: 50).
    pub segment: usize,
    /// Complete episodes kept as query candidates (Table 15: 100).
    pub candidate_episodes: usize,
    /// Query selection after the first query, which is always uniform (B-Pref).
    pub method: QueryMethod,
    /// Reward-model epochs per query, stopped early above `accuracy_stop` (0.97); unset by the
    /// backbone and task: PEBBLE 50 on DMC, 10 on Meta-World (B-Pref's scripts), QPA 200.
    pub reward_epochs: usize,
    /// Stop the epochs once the accuracy over an epoch exceeds this (0.97, B-Pref and QPA).
    pub accuracy_stop: f64,
    /// SAC updates right after the critic is reset at the first query (B-Pref: 100).
    pub reset_updates: usize,
}

impl Default for FeedbackConfig {
    fn default() -> Self {
        FeedbackConfig {
            max_feedback: None,
            query_every: None,
            batch: None,
            segment: 50,
            candidate_episodes: 100,
            method: QueryMethod::Disagreement,
            reward_epochs: 200,
            accuracy_stop: 0.97,
            reset_updates: 100,
        }
    }
}

impl FeedbackConfig {
    /// This section's problems, each as "key = value: must be …" (unset counts come from
    /// Table 10 and are fine).
    pub fn validate(&self, errs: &mut Vec<String>) {
        for (name, v) in [
            ("feedback.max_feedback", self.max_feedback),
            ("feedback.query_every", self.query_every),
            ("feedback.batch", self.batch),
        ] {
            crate::error::need(
                errs,
                v.is_none_or(|v| v >= 1),
                name,
                v.map_or("unset".into(), |v| v.to_string()),
                ">= 1 (a PbRL run asks for at least one pair)",
            );
        }
        let mut need = |ok: bool, key: &str, value: String, allowed: &str| {
            crate::error::need(errs, ok, key, value, allowed)
        };
        need(
            self.segment >= 1,
            "feedback.segment",
            self.segment.to_string(),
            ">= 1",
        );
        need(
            self.candidate_episodes >= 1,
            "feedback.candidate_episodes",
            self.candidate_episodes.to_string(),
            ">= 1 (B-Pref: 100; QPA: 10)",
        );
        need(
            self.reward_epochs >= 1,
            "feedback.reward_epochs",
            self.reward_epochs.to_string(),
            ">= 1",
        );
        need(
            self.accuracy_stop > 0.0 && self.accuracy_stop <= 1.0,
            "feedback.accuracy_stop",
            self.accuracy_stop.to_string(),
            "in (0, 1] (B-Pref: 0.97)",
        );
    }
}

/// Table 10 of the paper: (total feedback, query interval, pairs per query, training steps).
pub fn table10(task: &str) -> (usize, usize, usize, usize) {
    match task {
        "walker-walk" => (100, 20_000, 10, 500_000),
        "walker-run" | "cheetah-run" => (100, 20_000, 10, 1_000_000),
        "quadruped-walk" | "quadruped-run" => (1000, 30_000, 100, 1_000_000),
        "humanoid-stand" => (10_000, 5_000, 50, 2_000_000),
        "drawer-open" => (4000, 5_000, 20, 1_000_000),
        "sweep-into" | "hammer" => (10_000, 5_000, 50, 2_000_000),
        "door-open" | "door-unlock" => (3000, 5_000, 30, 1_000_000),
        "button-press" => (2000, 5_000, 25, 1_000_000),
        "window-open" => (400, 5_000, 10, 500_000),
        // Not in the paper (walker-stand, cartpole-swingup): walker-walk's settings.
        _ => (100, 20_000, 10, 500_000),
    }
}

/// Whether `algo` learns its reward from preferences (all but `sac`, SAC on the true reward).
/// Where the networks run (`device`), parsed once from its name: `cpu`, `cuda` (= `cuda:0`) or
/// `cuda:N`; stored in config.toml by that name.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum DeviceName {
    #[default]
    Cpu,
    Cuda(usize),
}

impl std::str::FromStr for DeviceName {
    type Err = String;

    fn from_str(s: &str) -> std::result::Result<Self, String> {
        match s {
            "cpu" => Ok(DeviceName::Cpu),
            "cuda" => Ok(DeviceName::Cuda(0)),
            _ => s
                .strip_prefix("cuda:")
                .and_then(|n| n.parse().ok())
                .map(DeviceName::Cuda)
                .ok_or_else(|| format!("\"{s}\" is no device: use cpu, cuda or cuda:N")),
        }
    }
}

impl std::fmt::Display for DeviceName {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            DeviceName::Cpu => write!(f, "cpu"),
            DeviceName::Cuda(i) => write!(f, "cuda:{i}"),
        }
    }
}

impl Serialize for DeviceName {
    fn serialize<S: serde::Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        s.collect_str(self)
    }
}

impl<'de> Deserialize<'de> for DeviceName {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        String::deserialize(d)?
            .parse()
            .map_err(serde::de::Error::custom)
    }
}

impl DeviceName {
    /// The libtorch device, once libtorch sees it on this machine.
    pub fn open(self) -> crate::error::Result<tch::Device> {
        match self {
            DeviceName::Cpu => Ok(tch::Device::Cpu),
            DeviceName::Cuda(index) => {
                let n = tch::Cuda::device_count() as usize;
                if index >= n {
                    return Err(crate::error::PbrlError::Device(
                        self.to_string(),
                        format!("libtorch sees {n} CUDA device(s); use --device cpu"),
                    ));
                }
                Ok(tch::Device::Cuda(index))
            }
        }
    }
}

pub fn learns_reward(algo: &str) -> bool {
    algo != "sac"
}

/// Everything a run depends on. The resolved value is saved as `config.toml` in the run folder.
/// `M` is the methods' sections; the run config of this build is `methods::Config`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
#[serde(bound = "M: MethodSections")]
pub struct Config<M: MethodSections> {
    /// Task name (`pbrl tasks`).
    pub task: String,
    /// Algorithm (`pbrl algos`): `sac` (SAC on the true reward, the upper bound PbRL papers
    /// plot), a backbone (`pebble`, `qpa`), a named combination (`ppe` = `qpa+ppe`), or
    /// `backbone+plugin+…`.
    pub algo: M::Algo,
    /// The PbRL loop the run uses, `pebble` or `qpa`; unset = the algorithm's.
    pub backbone: Option<M::Backbone>,
    /// Plugins on the backbone (`ppe`); unset = the algorithm's.
    pub plugins: Option<Vec<M::Plugin>>,
    /// Run seed: every generator of the run (environment, actions, replay, networks, teacher)
    /// is derived from it.
    pub seed: u64,
    /// `cpu`, `cuda` (the first GPU) or `cuda:N`.
    pub device: DeviceName,
    /// libtorch intra-op threads (1 unless asked: OpenMP busy-waits on a shared 2-core machine).
    pub threads: usize,
    /// Number format of the matrix products of SAC, the reward model and the Morse network:
    /// `f32`, or `bf16` (bf16 operands, f32 results; fast only with AMX or a GPU: on a CPU
    /// without AMX it is about 4x slower, docs/precision.md).
    pub precision: crate::agent::nn::Precision,
    /// Environment steps in the run.
    pub steps: usize,
    /// Uniform-random steps before learning starts (B-Pref SAC: 5000).
    pub seed_steps: usize,
    /// Evaluate every this many steps (10 000), with `eval_episodes` (10) deterministic episodes.
    pub eval_every: usize,
    pub eval_episodes: usize,
    /// Write a checkpoint every this many steps.
    pub checkpoint_every: usize,
    /// Replay capacity; unset = `steps` (B-Pref).
    pub replay_capacity: Option<usize>,
    /// PEBBLE's unsupervised pre-training steps after the seed steps (Table 15: 9000; 0 for SAC).
    pub unsup_steps: usize,
    /// k of the k-NN state-entropy reward (5).
    pub knn_k: usize,
    /// How the running std that divides the k-NN reward is updated: `bpref` (B-Pref's
    /// `update_mean_var_count_from_moments`, as QPA, SURF and RUNE inherit it) or `textbook`
    /// (the parallel-variance merge as published). docs/fidelity.md measures the difference.
    pub knn_norm: crate::agent::knn::KnnNorm,
    pub sac: SacConfig,
    pub feedback: FeedbackConfig,
    pub reward: RewardConfig,
    pub teacher: TeacherConfig,
    /// The methods' own sections (`[qpa]`, `[ppe]`, …), each defined, defaulted and checked by
    /// its method's module.
    #[serde(flatten)]
    pub methods: M,
    /// The labelling page of `--teacher human`.
    pub human: crate::preference::human::HumanConfig,
    /// Logs written beside the CSV files.
    pub log: LogConfig,
    /// Videos of evaluation episodes.
    pub eval: EvalConfig,
}

/// What a run logs beside train.csv, eval.csv and queries.csv.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LogConfig {
    /// Write a TensorBoard event file into the run folder (`tensorboard --logdir runs/`): the
    /// CSV logs' returns, success and query numbers, and every `every` steps SAC's losses, α,
    /// entropy and steps/s.
    pub tensorboard: bool,
    /// Steps between TensorBoard rows of SAC's losses (their means over the steps) and steps/s.
    pub every: usize,
}

impl Default for LogConfig {
    fn default() -> Self {
        LogConfig {
            tensorboard: true,
            every: 1000,
        }
    }
}

impl LogConfig {
    /// This section's problems, each as "key = value: must be …".
    pub fn validate(&self, errs: &mut Vec<String>) {
        crate::error::need(
            errs,
            self.every >= 1,
            "log.every",
            self.every.to_string(),
            ">= 1",
        );
    }
}

impl<M: MethodSections> Default for Config<M> {
    fn default() -> Self {
        Config {
            task: "walker-walk".into(),
            algo: M::Algo::default(),
            backbone: None,
            plugins: None,
            seed: 0,
            device: DeviceName::Cpu,
            threads: 1,
            precision: crate::agent::nn::Precision::F32,
            steps: 1_000_000,
            seed_steps: 5_000,
            eval_every: 10_000,
            eval_episodes: 10,
            checkpoint_every: 10_000,
            replay_capacity: None,
            unsup_steps: 0,
            knn_k: 5,
            knn_norm: crate::agent::knn::KnnNorm::default(),
            sac: SacConfig::default(),
            feedback: FeedbackConfig::default(),
            reward: RewardConfig::default(),
            teacher: TeacherConfig::default(),
            methods: M::default(),
            human: crate::preference::human::HumanConfig::default(),
            log: LogConfig::default(),
            eval: EvalConfig::default(),
        }
    }
}

/// A stored run config's core keys that earlier builds did not write, set to what those builds
/// did: `knn_norm` (they had only the textbook formula). A method's own keys are its `migrate`'s.
pub fn migrate(table: &mut toml::Table) {
    table
        .entry("knn_norm")
        .or_insert_with(|| toml::Value::String(crate::agent::knn::KnnNorm::Textbook.name().into()));
}

/// Named starting points.
pub const PRESETS: [(&str, &str); 5] = [
    (
        "paper",
        "B-Pref/PPE paper scale: SAC 1024x2, batch 1024, Table 10's steps and feedback by task (GPU-sized)",
    ),
    (
        "paper-cpu",
        "the paper's schedule (Table 10 steps and feedback, 9000 unsupervised steps, 10 evaluation episodes every 10k steps) with the CPU's SAC 256x2, batch 256",
    ),
    (
        "cpu",
        "fits this 2-core CPU: SAC 256x2, batch 256, 100k steps, a query every 5000 steps",
    ),
    (
        "cpu-quick",
        "cpu at 40k steps: all 100 walker labels (a query every 3000 steps from 10k), 10 evaluation episodes every 5000 steps; the README's main run",
    ),
    (
        "qpa-bench",
        "the configuration QPA's own code was timed on: cpu with 1000 seed + 9000 unsupervised + 10 000 PbRL steps",
    ),
];

pub fn preset<M: MethodSections>(name: &str) -> Result<Config<M>> {
    let mut c = Config::default();
    match name {
        "paper" => {}
        "paper-cpu" => {
            c.sac.hidden = 256;
            c.sac.batch = 256;
        }
        "cpu" | "qpa-bench" | "cpu-quick" => {
            c.steps = match name {
                "cpu" => 100_000,
                "cpu-quick" => 40_000,
                _ => 20_000,
            };
            c.sac.hidden = 256;
            c.sac.batch = 256;
            if name == "cpu-quick" {
                c.eval_every = 5_000;
                c.eval_episodes = 10;
                c.checkpoint_every = 5_000;
            }
        }
        _ => {
            let known: Vec<&str> = PRESETS.iter().map(|p| p.0).collect();
            return Err(PbrlError::Config(vec![format!(
                "unknown preset \"{name}\"; known: {}",
                known.join(", ")
            )]));
        }
    }
    Ok(c)
}

pub(crate) fn table_of<M: MethodSections>(c: &Config<M>) -> toml::Table {
    toml::Table::try_from(c).unwrap_or_default()
}

/// Dotted keys that exist in `reference`, for reporting unknown ones.
pub(crate) fn unknown_keys(
    given: &toml::Table,
    reference: &toml::Table,
    prefix: &str,
    out: &mut Vec<String>,
) {
    for (k, v) in given {
        let name = if prefix.is_empty() {
            k.clone()
        } else {
            format!("{prefix}.{k}")
        };
        match (v, reference.get(k)) {
            (toml::Value::Table(g), Some(toml::Value::Table(r))) => unknown_keys(g, r, &name, out),
            (_, Some(_)) => {}
            (_, None) => out.push(name),
        }
    }
}

/// `c` with every optional setting filled, so that serialising it lists every known key.
pub(crate) fn with_every_key<M: MethodSections>(mut c: Config<M>) -> Config<M> {
    c.replay_capacity.get_or_insert(0);
    c.sac.actor_lr.get_or_insert(0.0);
    c.sac.critic_lr.get_or_insert(0.0);
    c.feedback.max_feedback.get_or_insert(0);
    c.feedback.query_every.get_or_insert(0);
    c.feedback.batch.get_or_insert(0);
    c.backbone.get_or_insert_with(M::Backbone::default);
    c.plugins.get_or_insert_with(Vec::new);
    c.methods.fill_every_key();
    c.human.token.get_or_insert_with(String::new);
    c
}

pub(crate) fn all_keys(t: &toml::Table, prefix: &str, out: &mut Vec<String>) {
    for (k, v) in t {
        let name = if prefix.is_empty() {
            k.clone()
        } else {
            format!("{prefix}.{k}")
        };
        if let toml::Value::Table(sub) = v {
            all_keys(sub, &name, out);
        } else {
            out.push(name);
        }
    }
}

pub(crate) fn has_key(t: &toml::Table, dotted: &str) -> bool {
    match dotted.split_once('.') {
        None => t.contains_key(dotted),
        Some((head, rest)) => {
            matches!(t.get(head), Some(toml::Value::Table(sub)) if has_key(sub, rest))
        }
    }
}

pub(crate) fn merge(base: &mut toml::Table, top: &toml::Table) {
    for (k, v) in top {
        match (base.get_mut(k), v) {
            (Some(toml::Value::Table(b)), toml::Value::Table(t)) => merge(b, t),
            _ => {
                base.insert(k.clone(), v.clone());
            }
        }
    }
}

/// Parses `key=value` (value as TOML, else as a string) into a one-key table.
pub fn override_table(arg: &str) -> Result<toml::Table> {
    let Some((key, value)) = arg.split_once('=') else {
        return Err(PbrlError::Config(vec![format!(
            "override \"{arg}\" is not key=value (e.g. sac.batch=256)"
        )]));
    };
    let value = toml::from_str::<toml::Table>(&format!("v = {value}"))
        .ok()
        .and_then(|mut t| t.remove("v"))
        .unwrap_or_else(|| toml::Value::String(value.to_string()));
    let mut table = toml::Table::new();
    let parts: Vec<&str> = key.trim().split('.').collect();
    let mut cur = &mut table;
    for p in &parts[..parts.len() - 1] {
        cur = match cur
            .entry(p.to_string())
            .or_insert_with(|| toml::Value::Table(toml::Table::new()))
        {
            toml::Value::Table(t) => t,
            _ => unreachable!("just inserted a table"),
        };
    }
    cur.insert(parts[parts.len() - 1].to_string(), value);
    Ok(table)
}

/// The known key closest to `unknown` (by edit distance, allowing about a third of it to
/// differ), for "did you mean …?".
pub(crate) fn closest<'a>(unknown: &str, known: &'a [String]) -> Option<&'a str> {
    let tail = |k: &str| k.rsplit('.').next().unwrap_or(k).to_string();
    known
        .iter()
        .map(|k| {
            let whole = strsim::levenshtein(unknown, k);
            let last = strsim::levenshtein(&tail(unknown), &tail(k));
            (whole.min(last + usize::from(tail(unknown) != *unknown)), k)
        })
        .filter(|(d, _)| *d <= unknown.len().div_ceil(3).max(2))
        .min_by_key(|(d, _)| *d)
        .map(|(_, k)| k.as_str())
}

/// serde's "expected usize" and the like, in words.
pub(crate) fn allowed_words(message: &str) -> String {
    let mut m = message.to_string();
    for (rust, words) in [
        ("expected usize", "expected a non-negative integer"),
        ("expected u64", "expected a non-negative integer"),
        ("expected u32", "expected a non-negative integer"),
        (
            "expected u16",
            "expected a non-negative integer up to 65535",
        ),
        ("expected i64", "expected an integer"),
        ("expected f64", "expected a number"),
    ] {
        m = m.replace(rust, words);
    }
    m
}

/// Every setting of `t` as (dotted key, value): its leaves, where a table given for a key that
/// is not a section (`qpa.tau = { a = 1 }`) is one bad value.
pub(crate) fn leaves(
    t: &toml::Table,
    reference: &toml::Table,
    prefix: &str,
    out: &mut Vec<(String, toml::Value)>,
) {
    for (k, v) in t {
        let name = if prefix.is_empty() {
            k.clone()
        } else {
            format!("{prefix}.{k}")
        };
        match (v, reference.get(k)) {
            (toml::Value::Table(sub), Some(toml::Value::Table(r))) => leaves(sub, r, &name, out),
            _ => out.push((name, v.clone())),
        }
    }
}

/// `t` with the dotted `key` set to `value` (tables made as needed).
pub(crate) fn set_dotted(t: &mut toml::Table, key: &str, value: toml::Value) {
    match key.split_once('.') {
        None => {
            t.insert(key.to_string(), value);
        }
        Some((head, rest)) => {
            let sub = t
                .entry(head.to_string())
                .or_insert_with(|| toml::Value::Table(toml::Table::new()));
            if !sub.is_table() {
                *sub = toml::Value::Table(toml::Table::new());
            }
            if let toml::Value::Table(sub) = sub {
                set_dotted(sub, rest, value);
            }
        }
    }
}

/// `t` without the dotted `key`.
pub(crate) fn remove_dotted(t: &mut toml::Table, key: &str) {
    match key.split_once('.') {
        None => {
            t.remove(key);
        }
        Some((head, rest)) => {
            if let Some(toml::Value::Table(sub)) = t.get_mut(head) {
                remove_dotted(sub, rest);
            }
        }
    }
}

mod docs {
    include!(concat!(env!("OUT_DIR"), "/config_docs.rs"));
}

/// The doc comment of a dotted key (`sac.batch` → `SacConfig::batch`'s), empty if none.
pub fn key_doc(key: &str) -> &'static str {
    let find = |st: &str, field: &str| {
        docs::FIELD_DOCS
            .iter()
            .find(|(s, f, _, _)| *s == st && *f == field)
    };
    match key.split_once('.') {
        None => find("Config", key).map_or("", |r| r.3),
        Some((section, field)) => {
            // A core section is a field of Config, a method's one of the flattened
            // MethodSettings.
            let ty = find("Config", section)
                .or_else(|| find("MethodSettings", section))
                .map_or("", |r| r.2);
            let ty = ty.rsplit("::").next().unwrap_or(ty);
            find(ty, field).map_or("", |r| r.3)
        }
    }
}

/// Every dotted key a config file or override may set, sorted.
pub fn known_keys<M: MethodSections>() -> Vec<String> {
    let reference = table_of(&with_every_key(Config::<M>::default()));
    let mut known = Vec::new();
    all_keys(&reference, "", &mut known);
    known.sort();
    known
}

impl<M: MethodSections> Config<M> {
    /// The run's backbone: as resolved, else the default (`methods::DEFAULT_BACKBONE`).
    pub fn backbone_name(&self) -> M::Backbone {
        self.backbone.unwrap_or_default()
    }

    /// The run's backbone's name.
    pub fn backbone(&self) -> &'static str {
        self.backbone_name().name()
    }

    /// Whether the run's plugins include `name`.
    pub fn plugin(&self, name: &str) -> bool {
        self.plugins.iter().flatten().any(|p| p.name() == name)
    }

    pub fn max_feedback(&self) -> usize {
        self.feedback.max_feedback.unwrap_or(0)
    }

    pub fn query_every(&self) -> usize {
        self.feedback.query_every.unwrap_or(1)
    }

    pub fn query_batch(&self) -> usize {
        self.feedback.batch.unwrap_or(1)
    }

    pub fn actor_lr(&self) -> f64 {
        self.sac.actor_lr.unwrap_or(1e-4)
    }

    pub fn critic_lr(&self) -> f64 {
        self.sac.critic_lr.unwrap_or(self.actor_lr())
    }

    pub fn replay_capacity(&self) -> usize {
        self.replay_capacity.unwrap_or(self.steps)
    }

    pub fn to_toml(&self) -> String {
        toml::to_string_pretty(self).unwrap_or_default()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::run::resolve::load;

    type Config = crate::methods::Config;

    fn errors(r: Result<Config>) -> Vec<String> {
        match r {
            Err(PbrlError::Config(v)) => v,
            Err(e) => vec![e.to_string()],
            Ok(_) => Vec::new(),
        }
    }

    #[test]
    fn precision_is_f32_or_bf16_and_round_trips() {
        let c = load("cpu", None, &["precision=\"bf16\"".into()]).unwrap();
        assert_eq!(c.precision, crate::agent::nn::Precision::Bf16);
        assert!(c.to_toml().contains("precision = \"bf16\""));
        let back: Config = toml::from_str(&c.to_toml()).unwrap();
        assert_eq!(back, c, "a run folder's config.toml keeps it (resume)");
        assert_eq!(
            load("cpu", None, &[]).unwrap().precision,
            crate::agent::nn::Precision::F32
        );
        let e = errors(load("cpu", None, &["precision=\"fp16\"".into()])).join("\n");
        assert!(
            e.contains("precision") && e.contains("fp16") && e.contains("bf16"),
            "{e}"
        );
    }

    #[test]
    fn every_bad_value_is_reported_at_once_with_its_key() {
        let o = |v: &[&str]| v.iter().map(|s| s.to_string()).collect::<Vec<_>>();
        let errs = errors(load(
            "paper",
            None,
            &o(&[
                "algo=pebble",
                "sac.batch=-1",
                "steps=abc",
                "feedback.max_feedback=0",
            ]),
        ));
        assert_eq!(errs.len(), 3, "{errs:?}");
        assert!(errs[0].starts_with("sac.batch = -1: ") && errs[0].contains("non-negative"));
        assert!(errs[1].starts_with("steps = \"abc\": "), "{errs:?}");
        assert!(errs[2].starts_with("feedback.max_feedback = 0"), "{errs:?}");
        let errs = errors(load(
            "paper",
            None,
            &o(&["feedback.metod=uniform", "sac.hiden=4"]),
        ));
        assert_eq!(
            errs,
            [
                "unknown key \"feedback.metod\"; did you mean feedback.method? (`pbrl config keys` lists every key)",
                "unknown key \"sac.hiden\"; did you mean sac.hidden? (`pbrl config keys` lists every key)",
            ]
        );
        let errs = errors(load("paper", None, &o(&["zzzz=1"])));
        assert_eq!(
            errs,
            ["unknown key \"zzzz\"; `pbrl config keys` lists every key"]
        );
    }

    #[test]
    fn every_known_key_has_a_meaning() {
        let missing: Vec<String> = known_keys::<crate::methods::settings::MethodSettings>()
            .into_iter()
            .filter(|k| key_doc(k).is_empty())
            .collect();
        assert!(
            missing.is_empty(),
            "keys without a doc comment: {missing:?}"
        );
    }

    /// Random override sets (known keys, misspelt keys, values of every TOML type, NaN, huge
    /// numbers): loading never panics, and every error names the key it is about.
    #[test]
    fn random_overrides_never_panic_and_every_error_names_a_key() {
        let known = known_keys::<crate::methods::settings::MethodSettings>();
        let mut rng = pbrl_sim::rng::SimRng::seed_from(22);
        let values = [
            "1",
            "-1",
            "0",
            "3.5",
            "-0.0",
            "nan",
            "inf",
            "-inf",
            "1e308",
            "1e400",
            "99999999999999999999",
            "true",
            "false",
            "\"walker-walk\"",
            "\"\"",
            "abc",
            "[1, 2]",
            "[\"ppe\"]",
            "{ a = 1 }",
            "2026-12-16",
            "'x'",
            "\"cuda:7\"",
        ];
        let pick = |rng: &mut pbrl_sim::rng::SimRng, n: usize| (rng.unit() * n as f64) as usize % n;
        for case in 0..400 {
            let n = 1 + pick(&mut rng, 5);
            let mut overrides = Vec::new();
            let mut keys = Vec::new();
            for _ in 0..n {
                let mut key = known[pick(&mut rng, known.len())].clone();
                if rng.unit() < 0.3 {
                    // Misspell: drop, double or swap a character.
                    let mut c: Vec<char> = key.chars().collect();
                    let i = pick(&mut rng, c.len());
                    match pick(&mut rng, 3) {
                        0 => {
                            c.remove(i);
                        }
                        1 => {
                            let x = c[i];
                            c.insert(i, x);
                        }
                        _ => {
                            let j = (i + 1) % c.len();
                            c.swap(i, j);
                        }
                    }
                    key = c.into_iter().collect();
                }
                let value = values[pick(&mut rng, values.len())];
                overrides.push(format!("{key}={value}"));
                keys.push(key);
            }
            let preset = ["paper", "cpu", "cpu-quick"][pick(&mut rng, 3)];
            let result = std::panic::catch_unwind(|| load(preset, None, &overrides));
            let Ok(result) = result else {
                panic!("case {case}: load panicked on {overrides:?}");
            };
            for e in errors(result) {
                let names_a_key = e.starts_with("unknown key \"")
                    || known
                        .iter()
                        .chain(&keys)
                        .any(|k| e.starts_with(&format!("{k} ")) || e.contains(&format!("{k} = ")))
                    || e.starts_with("backbone/plugins");
                assert!(
                    names_a_key,
                    "case {case}: {overrides:?} gave an error naming no key: {e}"
                );
            }
        }
    }

    #[test]
    fn overrides_apply_in_order_and_resolve() {
        let c = load(
            "cpu",
            Some("seed = 3\n[sac]\nhidden = 64\n"),
            &["sac.hidden=32".into(), "task=cheetah-run".into()],
        )
        .unwrap();
        assert_eq!(
            (c.seed, c.sac.hidden, c.task.as_str()),
            (3, 32, "cheetah-run")
        );
        assert_eq!(c.actor_lr(), 5e-4);
        assert_eq!(c.replay_capacity(), 100_000);
        let c = load("cpu", None, &["task=cartpole-swingup".into()]).unwrap();
        assert_eq!(c.actor_lr(), 1e-4);
    }

    #[test]
    fn every_bad_value_is_reported_at_once() {
        let err = load(
            "cpu",
            None,
            &[
                "sac.gamma=1.5".into(),
                "threads=0".into(),
                "task=walker-wlk".into(),
                "sac.batch=0".into(),
            ],
        )
        .unwrap_err()
        .to_string();
        for needle in [
            "sac.gamma = 1.5",
            "threads = 0",
            "walker-wlk",
            "walker-walk",
            "sac.batch = 0",
        ] {
            assert!(err.contains(needle), "missing {needle} in:\n{err}");
        }
        let err = load("cpu", None, &["sac.hiden=3".into(), "stpes=4".into()])
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("sac.hiden") && err.contains("stpes") && err.contains("sac.hidden"),
            "{err}"
        );
        assert!(
            load("nope", None, &[])
                .unwrap_err()
                .to_string()
                .contains("paper")
        );
    }

    #[test]
    fn ppe_is_qpa_plus_ext_and_mdq_and_composes_with_pebble() {
        let p = load("cpu", None, &["algo=ppe".into()]).unwrap();
        assert_eq!((p.backbone(), p.plugin("ppe")), ("qpa", true));
        assert!(p.ext() && p.mdq() && p.morse() && p.policy_aligned() && p.augment());
        assert_eq!(
            (
                p.methods.ppe.epsilon,
                p.methods.ppe.kappa,
                p.methods.ppe.lambda
            ),
            (0.01, 0.5, 5.0)
        );
        let on_pebble = load("cpu", None, &["algo=pebble+ppe".into()]).unwrap();
        assert_eq!(on_pebble.backbone(), "pebble");
        assert!(on_pebble.ext() && on_pebble.mdq() && !on_pebble.policy_aligned());
        let same = load("cpu", None, &["algo=ppe".into(), "backbone=pebble".into()]).unwrap();
        assert_eq!((same.backbone(), same.mdq()), ("pebble", true));
        let ext_only = load("cpu", None, &["algo=ppe".into(), "ppe.mdq=false".into()]).unwrap();
        assert!(ext_only.ext() && !ext_only.mdq() && ext_only.morse());
        let qpa = load("cpu", None, &["algo=qpa".into()]).unwrap();
        assert!(!qpa.morse() && !qpa.plugin("ppe"));
        let err = load(
            "cpu",
            None,
            &[
                "algo=qpa+magic".into(),
                "ppe.kappa=1.5".into(),
                "ppe.epsilon=0".into(),
            ],
        )
        .unwrap_err()
        .to_string();
        for needle in ["\"magic\" is not one", "ppe.kappa = 1.5", "ppe.epsilon = 0"] {
            assert!(err.contains(needle), "missing {needle} in:\n{err}");
        }
        let err = load("cpu", None, &["algo=sac".into(), "backbone=qpa".into()])
            .unwrap_err()
            .to_string();
        assert!(err.contains("backbone"), "{err}");
    }

    #[test]
    fn rune_beta_decays_per_environment_step_and_surf_stores_60_step_segments() {
        let r = crate::methods::rune::settings::RuneConfig::default();
        assert_eq!(r.beta_at(0), 0.05);
        assert!((r.beta_at(1) - 0.05 * (1.0 - 1e-5)).abs() < 1e-15);
        assert!((r.beta_at(100_000) - 0.05 * (-1.0f64).exp()).abs() < 1e-6);
        let surf = load("cpu", None, &["algo=surf".into()]).unwrap();
        assert_eq!((surf.backbone(), surf.feedback.segment), ("pebble", 60));
        assert_eq!(
            (surf.methods.surf.crop_min, surf.methods.surf.crop_max),
            (45, 55)
        );
        assert_eq!(surf.methods.surf.unlabelled_ratio, 4);
        let qr = load("cpu", None, &["algo=qpa+rune".into()]).unwrap();
        assert!(qr.plugin("rune") && qr.policy_aligned() && qr.feedback.segment == 50);
        // Every listed algorithm resolves and validates from its name alone.
        for (name, _) in crate::methods::ALGOS {
            load("cpu", None, &[format!("algo=\"{name}\"")]).unwrap();
        }
    }

    #[test]
    fn qpa_is_pebble_plus_three_switchable_parts() {
        let q = load("cpu", None, &["algo=\"qpa\"".into()]).unwrap();
        assert!(q.policy_aligned() && q.hybrid_replay() && q.augment());
        assert_eq!(
            (q.feedback.candidate_episodes, q.feedback.method),
            (10, QueryMethod::Uniform)
        );
        assert_eq!((q.seed_steps, q.unsup_steps), (1000, 9000));
        let ablated = load(
            "cpu",
            None,
            &["algo=\"qpa\"".into(), "qpa.hybrid_replay=false".into()],
        )
        .unwrap();
        assert!(ablated.policy_aligned() && !ablated.hybrid_replay() && ablated.augment());
        let p = load("cpu", None, &["algo=\"pebble\"".into()]).unwrap();
        assert!(!p.policy_aligned() && !p.hybrid_replay() && !p.augment());
        assert_eq!(
            (p.feedback.candidate_episodes, p.feedback.method),
            (100, QueryMethod::Disagreement)
        );
        let pq = load(
            "cpu",
            None,
            &["algo=\"pebble\"".into(), "qpa.augment=true".into()],
        )
        .unwrap();
        assert!(pq.augment() && !pq.policy_aligned());
        let paper = load(
            "paper",
            None,
            &["algo=\"qpa\"".into(), "task=\"quadruped-walk\"".into()],
        )
        .unwrap();
        assert_eq!(
            (
                paper.max_feedback(),
                paper.query_every(),
                paper.query_batch(),
                paper.steps
            ),
            (1000, 30_000, 100, 1_000_000)
        );
    }

    #[test]
    fn sac_on_the_true_reward_runs_the_schedules_length() {
        // The upper bound is drawn over the same steps as the methods: Table 10's length of
        // each task, at both paper presets; B-Pref's SAC keeps its own seed steps.
        for (task, steps) in [("walker-walk", 500_000), ("cheetah-run", 1_000_000)] {
            for preset in ["paper", "paper-cpu"] {
                let sac = load(
                    preset,
                    None,
                    &["algo=\"sac\"".into(), format!("task=\"{task}\"")],
                )
                .unwrap();
                assert_eq!(
                    (
                        sac.steps,
                        sac.replay_capacity,
                        sac.seed_steps,
                        sac.unsup_steps
                    ),
                    (steps, Some(steps), 5000, 0),
                    "{preset} {task}"
                );
            }
        }
        let long = load(
            "paper-cpu",
            None,
            &[
                "algo=\"sac\"".into(),
                "task=\"walker-walk\"".into(),
                "steps=700000".into(),
            ],
        )
        .unwrap();
        assert_eq!(long.steps, 700_000, "a given length stands");
    }

    #[test]
    fn paper_cpu_preset_is_the_papers_schedule_with_the_cpu_sac() {
        for algo in ["ppe", "qpa", "pebble"] {
            let c = load(
                "paper-cpu",
                None,
                &[format!("algo=\"{algo}\""), "task=\"walker-walk\"".into()],
            )
            .unwrap();
            assert_eq!(
                (c.max_feedback(), c.query_every(), c.query_batch(), c.steps),
                (100, 20_000, 10, 500_000),
                "{algo}: Table 10's walker-walk row"
            );
            assert_eq!(
                (c.sac.hidden, c.sac.depth, c.sac.batch),
                (256, 2, 256),
                "{algo}"
            );
            assert_eq!(
                (c.seed_steps, c.unsup_steps, c.eval_every, c.eval_episodes),
                (1000, 9000, 10_000, 10),
                "{algo}"
            );
            // Everything else is the paper preset's.
            let paper = load(
                "paper",
                None,
                &[format!("algo=\"{algo}\""), "task=\"walker-walk\"".into()],
            )
            .unwrap();
            let mut same = c.clone();
            same.sac.hidden = paper.sac.hidden;
            same.sac.batch = paper.sac.batch;
            assert_eq!(same, paper, "{algo}");
        }
    }

    #[test]
    fn resolved_config_round_trips_through_toml() {
        let c = load("paper", None, &["task=humanoid-stand".into()]).unwrap();
        let back: Config = toml::from_str(&c.to_toml()).unwrap();
        assert_eq!(back, c);
    }

    #[test]
    fn stored_configs_without_knn_norm_ran_the_textbook_formula() {
        let mut old: toml::Table = toml::from_str("task = \"walker-walk\"").unwrap();
        migrate(&mut old);
        let c: Config = toml::Value::Table(old).try_into().unwrap();
        assert_eq!(c.knn_norm, crate::agent::knn::KnnNorm::Textbook);
        let mut new = table_of(&Config::default());
        migrate(&mut new);
        let c: Config = toml::Value::Table(new).try_into().unwrap();
        assert_eq!(
            c.knn_norm,
            crate::agent::knn::KnnNorm::Bpref,
            "the default is B-Pref's"
        );
    }
}
