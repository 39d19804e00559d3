//! The methods a run combines (`pbrl algos`): a backbone, the PbRL loop itself ([`pebble`],
//! [`qpa`]), and plugins on it ([`ppe`], [`surf`], [`rune`]). Each lives in its own module with
//! its config section, its defaults and its checks. [`PLUGINS`] is the one registry: the loop,
//! the query round and the config reach a plugin only through it and the [`Plugin`] hooks, so a
//! new method is a module and one line here (docs/extending.md).

pub mod entropy;
pub mod pebble;
pub mod ppe;
pub mod qpa;
pub mod rune;
pub mod settings;
pub mod smoothing;
pub mod surf;

use pbrl_sim::EnvSpec;
use pbrl_sim::rng::SimRng;
use serde::{Deserialize, Serialize};
use tch::Device;

use crate::agent::replay::ReplayBuffer;
use crate::agent::sac::Sac;
use crate::config::learns_reward;
use crate::io::checkpoint::Stateful;
use crate::preference::buffer::PreferenceBuffer;
use crate::preference::candidates::CandidateStore;
use crate::preference::reward::{RewardEnsemble, SemiSupervised};
use crate::preference::segments::Segment;
use settings::MethodSettings;

/// Fills a method's defaults in a config (`on`: the run uses the method), except the keys that
/// `set` says were given.
pub type Resolve = fn(config: &mut Config, on: bool, set: &dyn Fn(&str) -> bool);

/// A plugin's static side: what the registry knows before a run exists.
pub struct PluginSpec {
    /// The name in `algo = "backbone+name"` and `plugins = [...]`.
    pub name: &'static str,
    /// The backbone the plugin's name alone stands for (`ppe` = `qpa+ppe`, `surf` =
    /// `pebble+surf`).
    pub default_backbone: &'static str,
    /// queries.csv columns it fills, each with its TensorBoard tag, in order (empty cells in
    /// runs without the plugin).
    pub columns: &'static [(&'static str, &'static str)],
    /// Whether a resolved run uses it, where that is not simply being listed in `plugins`
    /// (PPE: when `ppe.ext` or `ppe.mdq` is on, which the plugin's name switches on by default
    /// and which can be switched on without it), or `None`: when listed.
    pub active: Option<fn(&Config) -> bool>,
    /// Whether it reads r̂ as an ensemble (RUNE's bonus is the members' std), so a backbone that
    /// would train one network keeps B-Pref's three.
    pub needs_ensemble: bool,
    /// Fills the defaults of its section (and of others it changes) that depend on the rest of
    /// the run, except those `set` says were given; `on`: the run uses the plugin.
    pub resolve: Resolve,
    /// Its settings' problems, each as "key = value: must be …" (`on` as in `resolve`).
    pub validate: fn(config: &Config, on: bool, errs: &mut Vec<String>),
    /// The plugin for a run of `config` on a task of `spec`, its networks on `device`.
    pub build: fn(config: &Config, spec: &EnvSpec, device: Device) -> Box<dyn Plugin>,
    /// Rewrites its keys in a stored run config that earlier builds wrote otherwise (SURF:
    /// `surf.judged`), so old run folders still load; `None`: it renamed none.
    pub migrate: Option<fn(table: &mut toml::Table)>,
}

/// A backbone's static side: the PbRL loop's variant a run's name starts with.
pub struct BackboneSpec {
    pub name: &'static str,
    /// Its answers to the loop's questions for a run of `config` (QPA's switches then wrap
    /// them where on: [`backbone`]).
    pub build: fn(config: &Config) -> Box<dyn Backbone>,
    /// Fills its defaults (`on`: the run's backbone), except those `set` says were given.
    pub resolve: Resolve,
    /// Its settings' problems (`on` as in `resolve`).
    pub validate: fn(config: &Config, on: bool, errs: &mut Vec<String>),
    /// Whether Meta-World tasks take B-Pref's Meta-World SAC (3×256, batch 512 at the paper
    /// preset, lr 3e-4) instead of the DMC agent.
    pub bpref_metaworld_agent: bool,
}

/// The run configuration: the core settings (`crate::config`) and every method's section,
/// with backbones and plugins named by the registry's entries.
pub type Config = crate::config::Config<MethodSettings>;

impl crate::config::MethodSections for MethodSettings {
    type Algo = AlgoName;
    type Backbone = Named<BackboneSpec>;
    type Plugin = Named<PluginSpec>;

    fn fill_every_key(&mut self) {
        MethodSettings::fill_every_key(self);
    }
}

/// An algorithm as a config names it (`algo = "ppe"`): `sac`, or what [`algo_parts`] reads (a
/// backbone, a plugin alone, `backbone+plugin+…`). Checked when the config is read, the allowed
/// names listed otherwise; kept as written, since it names the run in tables and plots.
#[derive(Clone, PartialEq, Eq, PartialOrd, Ord, Hash, Debug)]
pub struct AlgoName(String);

impl Default for AlgoName {
    fn default() -> Self {
        AlgoName("sac".into())
    }
}

impl std::str::FromStr for AlgoName {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, String> {
        if s == "sac" {
            return Ok(AlgoName(s.into()));
        }
        algo_parts(s)
            .map(|_| AlgoName(s.into()))
            .map_err(|e| format!("must be {e}"))
    }
}

impl std::ops::Deref for AlgoName {
    type Target = str;

    fn deref(&self) -> &str {
        &self.0
    }
}

impl std::fmt::Display for AlgoName {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl PartialEq<&str> for AlgoName {
    fn eq(&self, other: &&str) -> bool {
        self.0 == *other
    }
}

impl Serialize for AlgoName {
    fn serialize<Z: serde::Serializer>(&self, z: Z) -> Result<Z::Ok, Z::Error> {
        z.serialize_str(&self.0)
    }
}

impl<'de> Deserialize<'de> for AlgoName {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        String::deserialize(d)?
            .parse()
            .map_err(serde::de::Error::custom)
    }
}

impl crate::config::AlgoText for AlgoName {}

/// A registry's entries, for [`Named`].
pub trait Entry: Sync + 'static {
    /// What the registry holds, for errors ("backbone", "plugin").
    const KIND: &'static str;
    fn entries() -> &'static [&'static Self];
    fn entry_name(&self) -> &'static str;
}

impl Entry for BackboneSpec {
    const KIND: &'static str = "backbone";
    fn entries() -> &'static [&'static Self] {
        &BACKBONES
    }
    fn entry_name(&self) -> &'static str {
        self.name
    }
}

impl Entry for PluginSpec {
    const KIND: &'static str = "plugin";
    fn entries() -> &'static [&'static Self] {
        PLUGINS
    }
    fn entry_name(&self) -> &'static str {
        self.name
    }
}

/// A registry entry as a config names it (`backbone = "qpa"`, `plugins = ["ppe"]`): parsed once,
/// when the config is read, into the entry itself; a name the registry lacks is refused then,
/// with the allowed ones listed. Written back by its name.
pub struct Named<S: 'static>(&'static S);

impl<S: Entry> Named<S> {
    /// The entry.
    pub fn spec(self) -> &'static S {
        self.0
    }
}

impl<S> Clone for Named<S> {
    fn clone(&self) -> Self {
        *self
    }
}

impl<S> Copy for Named<S> {}

/// Two entries are the same when their names are: a registry's names are unique, while the
/// address of a `const` entry may differ between the places that borrow it.
impl<S: Entry> PartialEq for Named<S> {
    fn eq(&self, other: &Self) -> bool {
        self.0.entry_name() == other.0.entry_name()
    }
}

impl<S: Entry> std::fmt::Debug for Named<S> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{:?}", self.0.entry_name())
    }
}

impl<S: Entry> std::str::FromStr for Named<S> {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, String> {
        S::entries()
            .iter()
            .find(|e| e.entry_name() == s)
            .map(|e| Named(*e))
            .ok_or_else(|| {
                let names: Vec<&str> = S::entries().iter().map(|e| e.entry_name()).collect();
                format!(
                    "must be one of {} (\"{s}\" is not a {})",
                    names.join(", "),
                    S::KIND
                )
            })
    }
}

impl<S: Entry> Serialize for Named<S> {
    fn serialize<Z: serde::Serializer>(&self, z: Z) -> Result<Z::Ok, Z::Error> {
        z.serialize_str(self.0.entry_name())
    }
}

impl<'de, S: Entry> Deserialize<'de> for Named<S> {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        String::deserialize(d)?
            .parse()
            .map_err(serde::de::Error::custom)
    }
}

impl<S: Entry> crate::config::RegistryName for Named<S> {
    fn name(&self) -> &'static str {
        self.0.entry_name()
    }
}

impl Default for Named<BackboneSpec> {
    /// B-Pref's PbRL loop, for a run whose algorithm names no backbone.
    fn default() -> Self {
        Named(&pebble::SPEC)
    }
}

/// The backbone of a run whose algorithm names none (B-Pref's PbRL loop).
pub const DEFAULT_BACKBONE: &str = pebble::SPEC.name;

/// Rewrites the keys of a stored run config that earlier builds wrote as today's, each plugin
/// its own (`PluginSpec::migrate`), so old run folders still load.
pub fn migrate(table: &mut toml::Table) {
    for migrate in PLUGINS.iter().filter_map(|p| p.migrate) {
        migrate(table);
    }
}

/// The backbones.
pub const BACKBONES: [&BackboneSpec; 2] = [&pebble::SPEC, &qpa::SPEC];

/// The backbone called `name`.
pub fn backbone_spec(name: &str) -> Option<&'static BackboneSpec> {
    BACKBONES.iter().copied().find(|b| b.name == name)
}

/// The backbones' names.
pub fn backbone_names() -> Vec<&'static str> {
    BACKBONES.iter().map(|b| b.name).collect()
}

/// The algorithm names `pbrl algos` lists: `sac`, the backbones, and named combinations.
pub const ALGOS: [(&str, &str); 9] = [
    (
        "sac",
        "SAC on the true reward: the upper bound PbRL papers plot",
    ),
    (
        "pebble",
        "PEBBLE: unsupervised k-NN pre-training, disagreement queries, relabelling",
    ),
    (
        "qpa",
        "QPA on the PEBBLE loop: policy-aligned queries, hybrid replay, reward augmentation",
    ),
    (
        "ppe",
        "PPE = QPA + EXT + MDQ: Morse-network exploration inside a KL ball, mixture-distribution queries",
    ),
    (
        "pebble+ppe",
        "PPE's EXT and MDQ on the PEBBLE backbone (the paper's Table 3)",
    ),
    (
        "surf",
        "SURF = PEBBLE + pseudo-labelled unlabelled pairs and temporal crops (60-step segments, 45-55 crops)",
    ),
    (
        "rune",
        "RUNE = PEBBLE + exploration bonus beta_t * std of the reward ensemble",
    ),
    (
        "pebble+rune",
        "the same as rune, named as in the paper's Table 3",
    ),
    (
        "qpa+rune",
        "RUNE's bonus on the QPA backbone (the paper's Table 4)",
    ),
];

/// The backbone and plugins an algorithm name stands for: a plugin's name alone is its default
/// backbone with it (`ppe` = `qpa+ppe`), otherwise `backbone[+plugin…]`.
pub fn algo_parts(algo: &str) -> Result<(Named<BackboneSpec>, Vec<Named<PluginSpec>>), String> {
    let mut parts = algo.split('+').map(str::trim);
    let head = parts.next().unwrap_or_default();
    let (backbone, mut plugins) = if let Some(b) = backbone_spec(head) {
        (Named(b), Vec::new())
    } else if let Some(p) = plugin_spec(head) {
        let b = backbone_spec(p.default_backbone).unwrap_or(&pebble::SPEC);
        (Named(b), vec![Named(p)])
    } else {
        let names: Vec<&str> = ALGOS.iter().map(|a| a.0).collect();
        return Err(format!(
            "one of {} or backbone+plugin ({} + {}); \"{head}\" is none of them (`pbrl algos` lists them)",
            names.join(", "),
            backbone_names().join("|"),
            plugin_names().join("|")
        ));
    };
    for p in parts {
        let Some(spec) = plugin_spec(p) else {
            return Err(format!(
                "a backbone followed by known plugins ({}); \"{p}\" is not one",
                plugin_names().join(", ")
            ));
        };
        if !plugins.contains(&Named(spec)) {
            plugins.push(Named(spec));
        }
    }
    Ok((backbone, plugins))
}

/// Every backbone's and plugin's defaults for a run that learns its reward (each told whether
/// the run uses it), backbones first.
pub fn resolve(config: &mut Config, set: &dyn Fn(&str) -> bool) {
    for b in BACKBONES {
        let on = config.backbone() == b.name;
        (b.resolve)(config, on, set);
    }
    for p in PLUGINS {
        let on = config.plugin(p.name);
        (p.resolve)(config, on, set);
    }
}

/// Every backbone's and plugin's checks.
pub fn validate(config: &Config, errs: &mut Vec<String>) {
    let learns = learns_reward(&config.algo);
    for b in BACKBONES {
        (b.validate)(config, learns && config.backbone() == b.name, errs);
    }
    for p in PLUGINS {
        (p.validate)(config, p.is_active(config), errs);
    }
}

/// Whether Meta-World tasks take B-Pref's Meta-World SAC under `config`'s backbone (`sac`
/// runs, which have none, do).
pub fn bpref_metaworld_agent(config: &Config) -> bool {
    !learns_reward(&config.algo) || config.backbone_name().spec().bpref_metaworld_agent
}

/// The questions Algorithm 2 asks its backbone, answered once per run by the object
/// [`backbone`] builds: which transitions a SAC update learns from, how r̂ trains after a round,
/// and which transitions the updates right after the critic reset use. PEBBLE answers as
/// B-Pref's loop does ([`pebble::Pebble`]); QPA's parts change two answers, on any backbone
/// ([`qpa::Switches`]).
pub trait Backbone: Send + Sync {
    /// The minibatch indices of a regular SAC update; `collecting`: feedback is still being
    /// collected; `recent`: where the last episodes began.
    fn replay_indices(
        &self,
        replay: &ReplayBuffer,
        collecting: bool,
        recent: &Recent<'_>,
        rng: &mut SimRng,
    ) -> Vec<usize>;

    /// r̂'s training after a round on D^p (which holds labels), with a plugin's semi-supervised
    /// term where one gives it (SURF); returns the last accuracy.
    fn train_reward(
        &self,
        model: &mut RewardEnsemble,
        prefs: &PreferenceBuffer,
        ssl: Option<&SemiSupervised>,
        rng: &mut SimRng,
    ) -> f64;

    /// The minibatch indices of an update right after the critic reset.
    fn reset_indices(&self, replay: &ReplayBuffer, rng: &mut SimRng) -> Vec<usize>;

    /// How many of the newest finished episodes [`Recent`] must cover for
    /// [`Backbone::replay_indices`] (QPA's hybrid replay: N; none by default).
    fn recent_episodes(&self) -> usize {
        0
    }
}

/// Where the newest episodes of D began (the last N+1 starts) and the task's episode length:
/// what QPA's hybrid replay draws its on-policy share from.
pub struct Recent<'a> {
    pub episode_starts: &'a [usize],
    pub episode_length: usize,
}

/// The run's backbone: its spec's answers, with QPA's hybrid replay and reward augmentation
/// wrapped around them where `qpa.hybrid_replay` / `qpa.augment` are on (by default on the QPA
/// backbone only, and switchable on PEBBLE too).
pub fn backbone(config: &Config) -> Box<dyn Backbone> {
    let spec = config.backbone_name().spec();
    qpa::Switches::wrap(config, (spec.build)(config))
}

/// r̂'s training after a round as the run's backbone does it (0 with no labels yet).
pub fn train_reward(
    config: &Config,
    model: &mut RewardEnsemble,
    prefs: &PreferenceBuffer,
    ssl: Option<&SemiSupervised>,
    rng: &mut SimRng,
) -> f64 {
    if prefs.is_empty() {
        0.0
    } else {
        backbone(config).train_reward(model, prefs, ssl, rng)
    }
}

/// Every plugin, in the order their hooks run. A new plugin is one line here.
pub const PLUGINS: &[&PluginSpec] = &[
    &ppe::SPEC,
    &surf::SPEC,
    &rune::SPEC,
    &entropy::SPEC,
    &smoothing::SPEC,
];

/// The plugin called `name`.
pub fn plugin_spec(name: &str) -> Option<&'static PluginSpec> {
    PLUGINS.iter().copied().find(|p| p.name == name)
}

impl PluginSpec {
    /// Whether the resolved run `config` uses this plugin.
    pub fn is_active(&self, config: &Config) -> bool {
        learns_reward(&config.algo)
            && match self.active {
                Some(uses) => uses(config),
                None => config.plugin(self.name),
            }
    }
}

/// The plugins' names, in registry order.
pub fn plugin_names() -> Vec<&'static str> {
    PLUGINS.iter().map(|p| p.name).collect()
}

/// The plugins of a resolved `config`, in registry order (so `qpa+ppe+surf` and
/// `qpa+surf+ppe` are the same run).
pub fn build_plugins(config: &Config, spec: &EnvSpec, device: Device) -> Vec<Box<dyn Plugin>> {
    PLUGINS
        .iter()
        .filter(|p| p.is_active(config))
        .map(|p| (p.build)(config, spec, device))
        .collect()
}

/// Whether some plugin of `config` needs r̂ as an ensemble.
pub fn needs_ensemble(config: &Config) -> bool {
    PLUGINS
        .iter()
        .any(|p| p.needs_ensemble && p.is_active(config))
}

/// One query round's plugin columns (queries.csv, TensorBoard), by column name.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Columns(pub Vec<(&'static str, f64)>);

impl Columns {
    pub fn set(&mut self, name: &'static str, value: f64) {
        match self.0.iter_mut().find(|(n, _)| *n == name) {
            Some(slot) => slot.1 = value,
            None => self.0.push((name, value)),
        }
    }

    pub fn get(&self, name: &str) -> Option<f64> {
        self.0.iter().find(|(n, _)| *n == name).map(|c| c.1)
    }

    /// Every registered plugin's columns, in registry order.
    pub fn header() -> Vec<&'static str> {
        PLUGINS
            .iter()
            .flat_map(|p| p.columns.iter().map(|c| c.0))
            .collect()
    }

    /// The CSV cells of every registered column (empty where not set), comma-joined.
    pub fn csv_cells(&self) -> String {
        Self::header()
            .iter()
            .map(|name| self.get(name).map(|v| v.to_string()).unwrap_or_default())
            .collect::<Vec<_>>()
            .join(",")
    }

    /// The set columns as TensorBoard scalars.
    pub fn scalars(&self) -> Vec<(&'static str, f64)> {
        PLUGINS
            .iter()
            .flat_map(|p| p.columns.iter())
            .filter_map(|(name, tag)| self.get(name).map(|v| (*tag, v)))
            .collect()
    }
}

/// [`Columns`] in a checkpoint: JSON has no NaN (PPE logs NaN for "not drawn"), so each value is
/// a number or null.
impl Serialize for Columns {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let v: Vec<(&str, Option<f64>)> = self
            .0
            .iter()
            .map(|(n, x)| (*n, x.is_finite().then_some(*x)))
            .collect();
        v.serialize(s)
    }
}

impl<'de> Deserialize<'de> for Columns {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let v: Vec<(String, Option<f64>)> = Deserialize::deserialize(d)?;
        let header = Columns::header();
        let mut out = Columns::default();
        for (name, x) in v {
            let known = header.iter().find(|h| **h == name).ok_or_else(|| {
                serde::de::Error::custom(format!("unknown query column \"{name}\""))
            })?;
            out.set(known, x.unwrap_or(f64::NAN));
        }
        Ok(out)
    }
}

/// What the backbone's selector sees when a plugin may choose a round's pairs instead.
pub struct Selection<'a> {
    pub candidates: &'a CandidateStore,
    /// r̂ as it stands before the round.
    pub model: &'a RewardEnsemble,
    /// Segment length and pairs to choose.
    pub segment: usize,
    pub pairs: usize,
    pub rng: &'a mut SimRng,
    pub columns: &'a mut Columns,
}

/// A plugin's hooks into Algorithm 2. Every hook has a default that leaves the backbone's
/// behaviour as it is, so a plugin implements only what it changes.
pub trait Plugin: Send + Stateful {
    /// Its registry name.
    fn name(&self) -> &'static str;

    /// Choosing the acting policy (PPE's EXT): an action instead of the SAC policy's sample,
    /// or `None` to act with the policy.
    fn act(&mut self, _sac: &Sac, _obs: &[f32], _rng: &mut SimRng) -> Option<Vec<f32>> {
        None
    }

    /// A complete episode has just entered D^cp (PPE caches its M).
    fn episode_stored(&mut self, _candidates: &CandidateStore) {}

    /// The part `(start, len)` of each stored `segment`-step segment the teacher judges
    /// (SURF: the middle), or `None` for all of it.
    fn judged_window(&self, _segment: usize) -> Option<(usize, usize)> {
        None
    }

    /// A round begins: its columns before the pairs are chosen.
    fn begin_round(&mut self, _columns: &mut Columns) {}

    /// Selecting a round's pairs instead of the backbone's selector (PPE's MDQ), or `None`.
    /// Not asked on the first round, which is uniform.
    fn select(&mut self, _selection: &mut Selection<'_>) -> Option<Vec<(Segment, Segment)>> {
        None
    }

    /// A round's labels are in D^p, before r̂ trains; `asked` pairs were planned for it (SURF
    /// draws its unlabelled pairs here).
    fn labels_stored(
        &mut self,
        _candidates: &CandidateStore,
        _asked: usize,
        _segment: usize,
        _rng: &mut SimRng,
    ) {
    }

    /// Unlabelled pairs and settings for r̂'s semi-supervised term (SURF's pseudo-labels).
    fn semi_supervised(&self) -> Option<SemiSupervised<'_>> {
        None
    }

    /// r̂'s training after a round, instead of the backbone's ([`Backbone::train_reward`]),
    /// returning the last accuracy; `None` leaves it to the backbone. The first plugin that
    /// answers trains r̂ (asked of the plugins that are not [`Plugin::parallel`], and only when
    /// D^p holds labels); `rng` is the generator the backbone's training would draw from.
    fn train_reward(
        &mut self,
        _model: &mut RewardEnsemble,
        _prefs: &PreferenceBuffer,
        _rng: &mut SimRng,
    ) -> Option<f64> {
        None
    }

    /// Whether [`Plugin::train_beside`] runs on its own thread while r̂ trains (it must then
    /// draw only from its own generators, so that the run is the same either way).
    fn parallel(&self) -> bool {
        false
    }

    /// Training beside the reward model after a round, on D^p (PPE's Morse network). Called
    /// only when D^p holds labels.
    fn train_beside(&mut self, _prefs: &PreferenceBuffer, _candidates: &CandidateStore) {}

    /// The round has trained: its columns after the update.
    fn end_round(&mut self, _columns: &mut Columns) {}

    /// Whether D keeps r̂'s ensemble std per transition, relabelled with r̂ (RUNE).
    fn keeps_reward_std(&self) -> bool {
        false
    }

    /// The weight of that std added to r̂ in SAC's batches at environment step `step` (RUNE's
    /// β_t), or `None`.
    fn reward_bonus(&self, _step: usize) -> Option<f64> {
        None
    }

    /// The run resumed from a checkpoint: every part, D^c included, holds its saved state
    /// (PPE recomputes its cache of M over D^c).
    fn resumed(&mut self, _candidates: &CandidateStore) {}
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `Config::backbone` names the default itself (the config does not import the methods);
    /// it must be the registry's.
    #[test]
    fn an_unresolved_config_has_the_default_backbone() {
        assert_eq!(Config::default().backbone(), DEFAULT_BACKBONE);
        assert!(backbone_spec(DEFAULT_BACKBONE).is_some());
    }

    /// A config read back equals the one it was written from whatever address its entries sit
    /// at (a `const` entry borrowed in two places may sit at two): entries compare by name, so
    /// the same entry at another address is equal and another entry is not.
    #[test]
    fn named_entries_compare_by_name_not_by_address() {
        let parsed: Named<PluginSpec> = "ppe".parse().unwrap();
        let elsewhere: &'static PluginSpec = Box::leak(Box::new(ppe::SPEC));
        assert!(!std::ptr::eq(elsewhere, parsed.spec()));
        assert_eq!(Named(elsewhere), parsed);
        assert_ne!(Named(Box::leak(Box::new(rune::SPEC))), parsed);
        let backbone: Named<BackboneSpec> = "qpa".parse().unwrap();
        assert_eq!(Named(Box::leak(Box::new(qpa::SPEC))), backbone);
    }
}
