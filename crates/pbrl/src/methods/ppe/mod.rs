//! PPE, Proximal Policy Exploration (paper §3.2), as a plugin of either backbone:
//!
//! - **EXT** (Eq. 4, Proposition 3.1): the behaviour policy N(μ_E, Σ_T) with
//!   μ_E = μ_T + √(2ε) Σ_T g / √(gᵀ Σ_T g), g = ∇ M at the target policy's mean. With SAC's
//!   tanh-squashed Gaussian this is done in pre-tanh space (as OAC does): μ_T and Σ_T = diag(σ²)
//!   are the pre-tanh Gaussian's, and g is the gradient with respect to the pre-tanh mean,
//!   g = ∇ₐM(s, tanh μ_T) ⊙ (1 − tanh² μ_T). The action is tanh(N(μ_E, Σ_T)).
//! - **D^m**: M(s, a) of every (s, a) in D^cp, computed when an episode enters D^cp (one batched
//!   pass per episode) and recomputed after each Morse update (Algorithm 2, lines 4 and 15).
//! - **MDQ** (Eq. 5–6, Algorithm 1): M(τ) = mean M over a segment; κ·b pairs with both segments
//!   drawn from P_out ∝ M(τ), (1 − κ)·b from P_in ∝ 1 − M(τ), over every segment of the
//!   backbone's candidate episodes D^cp (QPA: the last 10 episodes; PEBBLE: the last 100).

pub mod settings;

pub mod morse;

use std::collections::VecDeque;

use pbrl_sim::EnvSpec;
use pbrl_sim::rng::SimRng;
use serde::{Deserialize, Serialize};
use tch::{Device, Tensor};

use crate::agent::sac::Sac;
use crate::io::checkpoint::{SavedRng, Section, Stateful};
use crate::methods::Config;
use crate::methods::ppe::morse::{HostMorse, MorseNet, MorseSpec, MorseStats};
use crate::methods::{Columns, Plugin, PluginSpec, Selection};
use crate::preference::buffer::PreferenceBuffer;
use crate::preference::candidates::CandidateStore;
use crate::preference::segments::Segment;
use settings::PpeConfig;

/// Below this gᵀΣg the gradient carries no direction: no shift (and no 0/0).
const MIN_QUADRATIC: f64 = 1e-24;

/// Proposition 3.1: μ_E = μ_T + √(2ε) Σ g / √(gᵀ Σ g) with Σ = diag(std²). Returns μ_T itself
/// when g is (numerically) zero or not finite.
pub fn proximal_shift(mu: &[f64], std: &[f64], g: &[f64], epsilon: f64) -> Vec<f64> {
    let q: f64 = g.iter().zip(std).map(|(g, s)| g * g * s * s).sum();
    if !(q.is_finite() && q > MIN_QUADRATIC) {
        return mu.to_vec();
    }
    let scale = (2.0 * epsilon).sqrt() / q.sqrt();
    mu.iter()
        .zip(std)
        .zip(g)
        .map(|((m, s), g)| m + scale * s * s * g)
        .collect()
}

/// EXT's μ_E at one state in pre-tanh space: g = ∇ₐM(s, tanh μ_T) ⊙ (1 − tanh² μ_T), the
/// gradient with respect to the pre-tanh mean, then [`proximal_shift`] with Σ = diag(exp(2 log σ)).
pub fn ext_mean(
    host: &HostMorse,
    obs: &[f32],
    mu: &[f32],
    log_std: &[f32],
    epsilon: f64,
) -> Vec<f64> {
    let mu64: Vec<f64> = mu.iter().map(|&v| f64::from(v)).collect();
    let std: Vec<f64> = log_std.iter().map(|&v| f64::from(v).exp()).collect();
    let a: Vec<f32> = mu.iter().map(|v| v.tanh()).collect();
    let (_, grad_a) = host.m_and_grad(obs, &a);
    let g: Vec<f64> = grad_a
        .iter()
        .zip(&a)
        .map(|(g, &a)| g * (1.0 - f64::from(a) * f64::from(a)))
        .collect();
    proximal_shift(&mu64, &std, &g, epsilon)
}

/// `n` indices drawn independently with probability ∝ `weights` (uniform if they sum to 0).
fn draw_weighted(weights: &[f64], n: usize, rng: &mut SimRng) -> Vec<usize> {
    let mut cum = Vec::with_capacity(weights.len());
    let mut total = 0.0;
    for &w in weights {
        total += w.max(0.0);
        cum.push(total);
    }
    let len = weights.len();
    (0..n)
        .map(|_| {
            if total <= 0.0 {
                return ((rng.unit() * len as f64) as usize).min(len - 1);
            }
            let x = rng.unit() * total;
            cum.partition_point(|&c| c <= x).min(len - 1)
        })
        .collect()
}

/// Algorithm 1's draws over candidates with segment scores `m` = M(τ) ∈ [0, 1]:
/// `round(κ·b)` pairs from P_out ∝ M(τ), the other pairs from P_in ∝ 1 − M(τ), both segments of
/// a pair drawn independently, with replacement.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct MixtureDraw {
    pub out: Vec<(usize, usize)>,
    pub inside: Vec<(usize, usize)>,
}

pub fn mixture_draw(m: &[f64], b: usize, kappa: f64, rng: &mut SimRng) -> MixtureDraw {
    if m.is_empty() || b == 0 {
        return MixtureDraw::default();
    }
    let n_out = ((kappa * b as f64).round() as usize).min(b);
    let p_out: Vec<f64> = m.to_vec();
    let p_in: Vec<f64> = m.iter().map(|v| 1.0 - v).collect();
    let pairs = |w: &[f64], n: usize, rng: &mut SimRng| {
        let d = draw_weighted(w, 2 * n, rng);
        d.chunks_exact(2).map(|c| (c[0], c[1])).collect()
    };
    MixtureDraw {
        out: pairs(&p_out, n_out, rng),
        inside: pairs(&p_in, b - n_out, rng),
    }
}

/// Every `len`-step segment of the candidate episodes with its M(τ): (episode, start) and score.
pub fn segment_scores(cache: &VecDeque<Vec<f32>>, len: usize) -> (Vec<(usize, usize)>, Vec<f64>) {
    let (mut at, mut score) = (Vec::new(), Vec::new());
    for (e, m) in cache.iter().enumerate() {
        if m.len() < len || len == 0 {
            continue;
        }
        let mut prefix = Vec::with_capacity(m.len() + 1);
        prefix.push(0.0f64);
        for &v in m {
            prefix.push(prefix.last().copied().unwrap_or(0.0) + f64::from(v));
        }
        for s in 0..=m.len() - len {
            at.push((e, s));
            score.push((prefix[s + len] - prefix[s]) / len as f64);
        }
    }
    (at, score)
}

/// What a PPE query and Morse update report (`queries.csv`'s `ppe_*` columns).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct PpeLog {
    /// Mean M(τ) of the segments drawn from P_out and from P_in (NaN without MDQ).
    pub m_out: f64,
    pub m_in: f64,
    /// Mean M over D^cp as the query saw it, and after the Morse update.
    pub m_cp: f64,
    pub m_cp_after: f64,
    /// Mean ‖μ_E − μ_T‖ (pre-tanh) per step since the previous query (0 without EXT).
    pub shift: f64,
    pub morse_loss: f64,
}

/// Shift statistics carried across checkpoints.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct ShiftStats {
    pub sum: f64,
    pub steps: u64,
    /// Morse updates so far (EXT starts after the first).
    pub updates: u64,
}

pub struct Ppe {
    /// Its settings; `ext` and `mdq` are read from here (resolved: never unset).
    pub config: PpeConfig,
    pub morse: MorseNet,
    pub host: HostMorse,
    /// D^m: M of each step of each complete candidate episode, aligned with D^cp.
    pub cache: VecDeque<Vec<f32>>,
    pub rng: SimRng,
    pub stats: ShiftStats,
    /// The last Morse update's loss, until the round's columns take it.
    last_loss: Option<f64>,
}

impl Ppe {
    pub fn new(
        config: &PpeConfig,
        obs_dim: usize,
        act_dim: usize,
        device: Device,
        rng: SimRng,
    ) -> Self {
        let morse = MorseNet::new(
            MorseSpec {
                obs_dim,
                act_dim,
                hidden: config.hidden,
                depth: config.depth,
                lambda: config.lambda,
                lr: config.lr,
            },
            device,
        );
        Ppe {
            config: config.clone(),
            host: morse.host(),
            morse,
            cache: VecDeque::new(),
            rng,
            stats: ShiftStats::default(),
            last_loss: None,
        }
    }

    /// Whether EXT is on (the behaviour policy is shifted).
    pub fn ext(&self) -> bool {
        self.config.ext.unwrap_or(false)
    }

    /// Whether MDQ is on (the queries are mixture draws).
    pub fn mdq(&self) -> bool {
        self.config.mdq.unwrap_or(false)
    }

    fn episode_m(&self, ep: &Segment) -> Vec<f32> {
        self.morse.m_of_features(&ep.features(), ep.len())
    }

    /// Line 4 of Algorithm 2 for a whole episode as it enters D^cp; drops the cache of episodes
    /// D^cp dropped.
    pub fn on_episode_end(&mut self, candidates: &CandidateStore) {
        let n = candidates.episodes();
        if n == 0 {
            return;
        }
        if self.cache.len() == n {
            self.cache.pop_front(); // D^cp was full: its oldest episode just left
        }
        let m = self.episode_m(candidates.episode(n - 1));
        self.cache.push_back(m);
        while self.cache.len() > n {
            self.cache.pop_front();
        }
    }

    /// Line 15: D^m recomputed for all of D^cp (after a Morse update, or on resume).
    pub fn recompute(&mut self, candidates: &CandidateStore) {
        self.cache = (0..candidates.episodes())
            .map(|i| self.episode_m(candidates.episode(i)))
            .collect();
    }

    /// Mean M over D^m.
    pub fn mean_m(&self) -> f64 {
        let (s, n) = self.cache.iter().fold((0.0, 0usize), |(s, n), ep| {
            (
                s + ep.iter().map(|&v| f64::from(v)).sum::<f64>(),
                n + ep.len(),
            )
        });
        if n == 0 { f64::NAN } else { s / n as f64 }
    }

    /// MDQ: `b` pairs from D^cp, the out-draws first, and the mean M(τ) of each kind.
    pub fn mixture_query(
        &mut self,
        candidates: &CandidateStore,
        len: usize,
        b: usize,
        rng: &mut SimRng,
    ) -> (Vec<(Segment, Segment)>, f64, f64) {
        let (at, score) = segment_scores(&self.cache, len);
        let draw = mixture_draw(&score, b, self.config.kappa, rng);
        let seg = |i: usize| {
            let (e, s) = at[i];
            candidates.episode(e).crop(s, len)
        };
        let mean = |pairs: &[(usize, usize)]| {
            if pairs.is_empty() {
                return f64::NAN;
            }
            pairs.iter().map(|&(x, y)| score[x] + score[y]).sum::<f64>() / (2 * pairs.len()) as f64
        };
        let (m_out, m_in) = (mean(&draw.out), mean(&draw.inside));
        let pairs = draw
            .out
            .iter()
            .chain(&draw.inside)
            .map(|&(x, y)| (seg(x), seg(y)))
            .collect();
        (pairs, m_out, m_in)
    }

    /// Trains f_φ on the (s, a) of D^p (Eq. 2), refreshes the host copy and D^m.
    pub fn update(&mut self, prefs: &PreferenceBuffer, candidates: &CandidateStore) -> MorseStats {
        let mut rows = Vec::new();
        let mut n = 0;
        for p in &prefs.pairs {
            for s in [&p.first, &p.second] {
                s.append_features(&mut rows);
                n += s.len();
            }
        }
        let width = (self.morse.spec.obs_dim + self.morse.spec.act_dim) as i64;
        let data = Tensor::from_slice(&rows)
            .view([n as i64, width])
            .to_device(self.morse.device());
        let c = &self.config;
        let stats = self.morse.train(
            &data,
            c.iterations,
            c.batch,
            c.uniform_actions,
            &mut self.rng,
        );
        self.host = self.morse.host();
        self.recompute(candidates);
        self.stats.updates += 1;
        stats
    }

    /// EXT for one state: μ_E from the target policy's pre-tanh mean and log-std. Returns μ_E
    /// and ‖μ_E − μ_T‖; μ_T unchanged before the first Morse update or with EXT off.
    pub fn behaviour_mean(&mut self, obs: &[f32], mu: &[f32], log_std: &[f32]) -> Vec<f64> {
        let mu64: Vec<f64> = mu.iter().map(|&v| f64::from(v)).collect();
        if !self.ext() || self.stats.updates == 0 {
            return mu64;
        }
        let mu_e = ext_mean(&self.host, obs, mu, log_std, self.config.epsilon);
        let shift: f64 = mu_e
            .iter()
            .zip(&mu64)
            .map(|(x, y)| (x - y).powi(2))
            .sum::<f64>()
            .sqrt();
        self.stats.sum += shift;
        self.stats.steps += 1;
        mu_e
    }

    /// EXT's action for one observation: a sample of tanh(N(μ_E, Σ_T)).
    pub fn act(&mut self, sac: &Sac, obs: &[f32], rng: &mut SimRng) -> Vec<f32> {
        let (mu, log_std) = sac.policy(obs);
        let mu_e = self.behaviour_mean(obs, &mu, &log_std);
        mu_e.iter()
            .zip(&log_std)
            .map(|(m, ls)| {
                let u = m + f64::from(*ls).exp() * rng.normal();
                u.tanh().clamp(-1.0, 1.0) as f32
            })
            .collect()
    }

    /// Mean shift since the last call, and reset.
    pub fn take_mean_shift(&mut self) -> f64 {
        let m = if self.stats.steps == 0 {
            0.0
        } else {
            self.stats.sum / self.stats.steps as f64
        };
        self.stats.sum = 0.0;
        self.stats.steps = 0;
        m
    }
}

/// queries.csv's PPE columns and their TensorBoard tags.
const COLUMNS: [(&str, &str); 6] = [
    ("ppe_m_out", "ppe/m_out"),
    ("ppe_m_in", "ppe/m_in"),
    ("ppe_m_cp", "ppe/m_cp"),
    ("ppe_m_cp_after", "ppe/m_cp_after"),
    ("ppe_shift", "ppe/shift"),
    ("morse_loss", "ppe/morse_loss"),
];

pub const SPEC: PluginSpec = PluginSpec {
    name: "ppe",
    default_backbone: "qpa",
    columns: &COLUMNS,
    active: Some(|c| c.ext() || c.mdq()),
    needs_ensemble: false,
    resolve,
    validate,
    build,
    migrate: None,
};

/// EXT and MDQ are on under the plugin and off without it, unless set; the Morse network is
/// built when either is on.
fn resolve(c: &mut Config, on: bool, _set: &dyn Fn(&str) -> bool) {
    c.methods.ppe.ext.get_or_insert(on);
    c.methods.ppe.mdq.get_or_insert(on);
}

fn validate(c: &Config, _on: bool, errs: &mut Vec<String>) {
    let p = &c.methods.ppe;
    let mut need = |ok: bool, key: &str, value: String, allowed: &str| {
        crate::error::need(errs, ok, key, value, allowed)
    };
    need(
        p.epsilon > 0.0 && p.epsilon <= 1.0,
        "ppe.epsilon",
        p.epsilon.to_string(),
        "in (0, 1], a KL bound in nats (the paper: 0.01)",
    );
    need(
        (0.0..=1.0).contains(&p.kappa),
        "ppe.kappa",
        p.kappa.to_string(),
        "in [0, 1] (the paper: 0.5)",
    );
    need(
        p.lambda > 0.0 && p.lambda <= 100.0,
        "ppe.lambda",
        p.lambda.to_string(),
        "in (0, 100] (the paper: 5)",
    );
    need(
        p.iterations >= 1,
        "ppe.iterations",
        p.iterations.to_string(),
        ">= 1 (the paper: 200)",
    );
    need(p.hidden >= 1, "ppe.hidden", p.hidden.to_string(), ">= 1");
    need(p.depth >= 1, "ppe.depth", p.depth.to_string(), ">= 1");
    need(p.batch >= 1, "ppe.batch", p.batch.to_string(), ">= 1");
    need(
        p.uniform_actions >= 1,
        "ppe.uniform_actions",
        p.uniform_actions.to_string(),
        ">= 1",
    );
    need(
        p.lr > 0.0 && p.lr < 1.0,
        "ppe.lr",
        p.lr.to_string(),
        "in (0, 1)",
    );
}

fn build(c: &Config, spec: &EnvSpec, device: Device) -> Box<dyn Plugin> {
    let mut ppe = Ppe::new(
        &c.methods.ppe,
        spec.observation_dim,
        spec.action_dim,
        device,
        SimRng::derived(c.seed, "morse"),
    );
    ppe.morse.net.precision = c.precision;
    Box::new(ppe)
}

/// PPE's checkpoint section beside the Morse network's tensors: its optimiser step, generator
/// and shift statistics.
#[derive(Debug, Clone, Serialize, Deserialize)]
struct SavedPpe {
    rng: SavedRng,
    adam_step: i64,
    stats: ShiftStats,
}

impl Plugin for Ppe {
    fn name(&self) -> &'static str {
        SPEC.name
    }

    /// EXT, once the Morse network has been trained.
    fn act(&mut self, sac: &Sac, obs: &[f32], rng: &mut SimRng) -> Option<Vec<f32>> {
        (self.ext() && self.stats.updates > 0).then(|| Ppe::act(self, sac, obs, rng))
    }

    fn episode_stored(&mut self, candidates: &CandidateStore) {
        self.on_episode_end(candidates);
    }

    fn begin_round(&mut self, columns: &mut Columns) {
        columns.set("ppe_m_out", f64::NAN);
        columns.set("ppe_m_in", f64::NAN);
        columns.set("ppe_m_cp", self.mean_m());
        columns.set("ppe_m_cp_after", 0.0);
        columns.set("ppe_shift", 0.0);
        columns.set("morse_loss", 0.0);
    }

    /// MDQ replaces the backbone's selector: κ·b pairs from P_out, the rest from P_in.
    fn select(&mut self, s: &mut Selection<'_>) -> Option<Vec<(Segment, Segment)>> {
        if !self.mdq() {
            return None;
        }
        let (pairs, m_out, m_in) = self.mixture_query(s.candidates, s.segment, s.pairs, s.rng);
        s.columns.set("ppe_m_out", m_out);
        s.columns.set("ppe_m_in", m_in);
        Some(pairs)
    }

    fn parallel(&self) -> bool {
        self.config.parallel
    }

    fn train_beside(&mut self, prefs: &PreferenceBuffer, candidates: &CandidateStore) {
        self.last_loss = Some(self.update(prefs, candidates).loss);
    }

    fn end_round(&mut self, columns: &mut Columns) {
        if let Some(loss) = self.last_loss.take() {
            columns.set("morse_loss", loss);
        }
        columns.set("ppe_m_cp_after", self.mean_m());
        columns.set("ppe_shift", self.take_mean_shift());
    }

    fn resumed(&mut self, candidates: &CandidateStore) {
        self.recompute(candidates);
    }
}

/// PPE's checkpoint section: the Morse network and its Adam moments as tensors; its RNG, Adam
/// step and running statistics as JSON. Its cache of M over D^c is recomputed on resume.
impl Stateful for Ppe {
    fn save(&self) -> Result<Section, String> {
        let saved = SavedPpe {
            rng: SavedRng::of(&self.rng),
            adam_step: self.morse.adam_step(),
            stats: self.stats,
        };
        Ok(Section {
            tensors: self.morse.named_tensors(),
            ..Section::of_json(&saved)?
        })
    }

    fn restore(&mut self, section: Section) -> Result<(), String> {
        let saved: SavedPpe = section.json_as().map_err(|e| format!("PPE's state: {e}"))?;
        section.copy_tensors_into(&self.morse.named_tensors())?;
        self.morse.set_adam_step(saved.adam_step);
        self.rng = saved.rng.restore().ok_or("PPE's RNG state is malformed")?;
        self.stats = saved.stats;
        self.host = self.morse.host();
        Ok(())
    }
}

impl Config {
    /// Whether the run acts with PPE's shifted behaviour policy (EXT).
    pub fn ext(&self) -> bool {
        self.methods.ppe.ext.unwrap_or(false)
    }

    /// Whether the run draws queries from PPE's mixture distribution (MDQ).
    pub fn mdq(&self) -> bool {
        self.methods.ppe.mdq.unwrap_or(false)
    }

    /// Whether the run needs the Morse network (EXT or MDQ on).
    pub fn morse(&self) -> bool {
        crate::config::learns_reward(&self.algo) && (self.ext() || self.mdq())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::study::stats::auroc;

    fn random_case(rng: &mut SimRng, n: usize) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
        let mu = (0..n).map(|_| rng.uniform(-2.0, 2.0)).collect();
        let std = (0..n).map(|_| rng.uniform(-5.0, 2.0).exp()).collect();
        let g = (0..n)
            .map(|_| rng.normal() * 10f64.powf(rng.uniform(-3.0, 2.0)))
            .collect();
        (mu, std, g)
    }

    #[test]
    fn shift_sits_on_the_kl_boundary_and_ascends_the_gradient() {
        let mut rng = SimRng::seed_from(11);
        for case in 0..2000 {
            let n = 1 + case % 12;
            let (mu, std, g) = random_case(&mut rng, n);
            let eps = [0.01, 0.001, 0.1][case % 3];
            let mu_e = proximal_shift(&mu, &std, &g, eps);
            let d: Vec<f64> = mu_e.iter().zip(&mu).map(|(a, b)| a - b).collect();
            let mahalanobis: f64 = d.iter().zip(&std).map(|(d, s)| d * d / (s * s)).sum();
            assert!(
                (mahalanobis - 2.0 * eps).abs() < 1e-5,
                "case {case}: (μE−μT)ᵀΣ⁻¹(μE−μT) = {mahalanobis}, want {}",
                2.0 * eps
            );
            let first_order: f64 = g.iter().zip(&d).map(|(g, d)| g * d).sum();
            assert!(first_order > 0.0, "case {case}: gᵀΔ = {first_order}");
        }
    }

    #[test]
    fn zero_or_broken_gradient_gives_no_shift() {
        let (mu, std) = (vec![0.5, -1.0, 0.0], vec![0.3, 1.2, 0.01]);
        assert_eq!(proximal_shift(&mu, &std, &[0.0; 3], 0.01), mu);
        assert_eq!(proximal_shift(&mu, &std, &[1e-15, 0.0, 0.0], 0.01), mu);
        assert_eq!(proximal_shift(&mu, &std, &[f64::NAN, 1.0, 0.0], 0.01), mu);
        assert!(
            proximal_shift(&mu, &std, &[1e-6, 0.0, 0.0], 0.01)
                .iter()
                .all(|v| v.is_finite())
        );
    }

    #[test]
    fn mixture_draws_follow_p_out_and_p_in_with_the_kappa_split() {
        let m = [0.05, 0.2, 0.5, 0.8, 0.95, 0.0];
        let mut rng = SimRng::seed_from(5);
        let (mut out, mut inside) = ([0usize; 6], [0usize; 6]);
        let rounds = 4000;
        let b = 10;
        for _ in 0..rounds {
            let d = mixture_draw(&m, b, 0.3, &mut rng);
            assert_eq!((d.out.len(), d.inside.len()), (3, 7), "κ·b / (1−κ)·b");
            for &(x, y) in &d.out {
                out[x] += 1;
                out[y] += 1;
            }
            for &(x, y) in &d.inside {
                inside[x] += 1;
                inside[y] += 1;
            }
        }
        // Pearson's chi-square against P_out ∝ M and P_in ∝ 1 − M. Cells with probability 0 must
        // be empty; the others: 5 (or 4) degrees of freedom, 0.999 quantile < 21.
        let chi2 = |counts: &[usize; 6], w: &[f64]| {
            let total: f64 = w.iter().sum();
            let n: usize = counts.iter().sum();
            let mut chi = 0.0;
            for (c, wi) in counts.iter().zip(w) {
                let expect = n as f64 * wi / total;
                if expect == 0.0 {
                    assert_eq!(*c, 0, "a segment with probability 0 was drawn");
                } else {
                    chi += (*c as f64 - expect).powi(2) / expect;
                }
            }
            chi
        };
        let w_in: Vec<f64> = m.iter().map(|v| 1.0 - v).collect();
        let (c_out, c_in) = (chi2(&out, &m), chi2(&inside, &w_in));
        assert!(c_out < 21.0, "P_out chi-square {c_out}");
        assert!(c_in < 21.0, "P_in chi-square {c_in}");
        // Each draw uses only its own distribution: a 0-weight candidate never appears.
        assert_eq!(out[5], 0);
    }

    #[test]
    fn segment_scores_are_window_means() {
        let cache: VecDeque<Vec<f32>> = vec![vec![0.0, 1.0, 0.5, 0.5], vec![1.0, 1.0]].into();
        let (at, score) = segment_scores(&cache, 2);
        assert_eq!(at, vec![(0, 0), (0, 1), (0, 2), (1, 0)]);
        let want = [0.5, 0.75, 0.5, 1.0];
        for (s, w) in score.iter().zip(want) {
            assert!((s - w).abs() < 1e-12);
        }
    }

    /// Trained on (s, a) from a small cluster, M separates held-out in-cluster pairs from far
    /// and from uniformly random actions.
    #[test]
    fn morse_net_tells_the_cluster_from_the_rest() {
        tch::manual_seed(0);
        let (obs_dim, act_dim) = (4, 3);
        let mut rng = SimRng::seed_from(9);
        let centre_s = [0.3, -0.5, 0.1, 0.8];
        let centre_a = [0.4, -0.3, 0.2];
        let sample = |rng: &mut SimRng, n: usize| -> Vec<f32> {
            let mut v = Vec::new();
            for _ in 0..n {
                v.extend(centre_s.iter().map(|c| (c + 0.05 * rng.normal()) as f32));
                v.extend(centre_a.iter().map(|c| (c + 0.05 * rng.normal()) as f32));
            }
            v
        };
        let train = sample(&mut rng, 2000);
        let data = Tensor::from_slice(&train).view([2000, 7]);
        let mut net = MorseNet::new(
            MorseSpec {
                obs_dim,
                act_dim,
                hidden: 256,
                depth: 3,
                lambda: 5.0,
                lr: 3e-4,
            },
            Device::Cpu,
        );
        // The loop's schedule: 200 iterations of 128 pairs × 4 uniform actions.
        net.train(&data, 200, 128, 4, &mut rng);
        let held_out = sample(&mut rng, 500);
        let m_in = net.m_of_features(&held_out, 500);
        // Same states, actions far from the cluster's (the opposite corner of the box).
        let mut far = held_out.clone();
        for row in far.chunks_exact_mut(7) {
            for (a, c) in row[4..].iter_mut().zip(centre_a) {
                *a = if c > 0.0 { -0.9 } else { 0.9 };
            }
        }
        let m_far = net.m_of_features(&far, 500);
        let mut unif = held_out.clone();
        for row in unif.chunks_exact_mut(7) {
            for a in &mut row[4..] {
                *a = rng.uniform(-1.0, 1.0) as f32;
            }
        }
        let m_unif = net.m_of_features(&unif, 500);
        let mean = |v: &[f32]| v.iter().map(|&x| f64::from(x)).sum::<f64>() / v.len() as f64;
        assert!(mean(&m_in) < 0.1, "mean M in-cluster {}", mean(&m_in));
        assert!(mean(&m_far) > 0.9, "mean M far away {}", mean(&m_far));
        let auroc = auroc(&m_unif, &m_in);
        eprintln!(
            "M in {} far {} uniform {} AUROC {auroc}",
            mean(&m_in),
            mean(&m_far),
            mean(&m_unif)
        );
        assert!(auroc >= 0.95, "AUROC {auroc}");
        // The host copy gives the same M.
        let host = net.host();
        let (hm, _) = host.m_and_grad(&held_out[..4], &held_out[4..7]);
        assert!((hm - f64::from(m_in[0])).abs() < 1e-4);
    }
}
