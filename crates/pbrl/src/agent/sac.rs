//! Soft Actor-Critic as B-Pref runs it (`agent/sac.py`, the paper's Table 12): a tanh-squashed
//! Gaussian actor with log-std squashed into [log_std_min, log_std_max], twin critics with a
//! Polyak-averaged target on every `target_every`-th environment step (B-Pref's `step %
//! critic_target_update_frequency`), learned temperature with target entropy
//! −|A|, one update per environment step. Exploration and reparameterisation noise come from
//! pbrl's own seeded streams, so a run is reproducible and resumable to the bit.

use pbrl_sim::rng::SimRng;
use serde::{Deserialize, Serialize};
use tch::{Device, Kind, Tensor};

use crate::agent::adam::Adam;
use crate::agent::nn::{Activation, EnsembleMlp, MlpSpec, Output};
use crate::io::checkpoint::{Section, Stateful};

/// SAC hyperparameters; defaults are B-Pref's DMC settings (paper Table 12).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SacConfig {
    /// Hidden units per layer (Table 12: 1024; B-Pref's Meta-World scripts: 256).
    pub hidden: i64,
    /// Hidden layers (Table 12: 2; B-Pref's Meta-World scripts: 3).
    pub depth: usize,
    /// Minibatch size (Table 12: 1024; B-Pref's Meta-World scripts: 512).
    pub batch: usize,
    /// Actor learning rate; unset = 5e-4 on walker and cheetah, 1e-4 elsewhere (B-Pref).
    pub actor_lr: Option<f64>,
    /// Critic learning rate; unset = as `actor_lr`.
    pub critic_lr: Option<f64>,
    /// Temperature learning rate (1e-4).
    pub alpha_lr: f64,
    /// Initial temperature α (0.1).
    pub init_temperature: f64,
    /// Discount γ (0.99).
    pub gamma: f64,
    /// Target-critic Polyak rate τ (5e-3).
    pub tau: f64,
    /// Update the target critic on every this many environment steps (2).
    pub target_every: i64,
    /// Update actor and temperature on every this many environment steps (1).
    pub actor_every: i64,
    /// Log-std range of the actor ([-5, 2]).
    pub log_std_min: f64,
    pub log_std_max: f64,
    /// Evaluate both critics as one 2-member batched network. Off: on this 2-core CPU it measured
    /// no faster than two networks (`pbrl bench sac-update`: 256x256 and 1024x1024 both within noise).
    pub fused_critic: bool,
}

impl SacConfig {
    /// This section's problems, each as "key = value: must be …" (unset learning rates are
    /// checked at their defaults).
    pub fn validate(&self, errs: &mut Vec<String>) {
        let mut need = |ok: bool, key: &str, value: String, allowed: &str| {
            crate::error::need(errs, ok, key, value, allowed)
        };
        let actor_lr = self.actor_lr.unwrap_or(1e-4);
        need(
            self.hidden >= 1,
            "sac.hidden",
            self.hidden.to_string(),
            ">= 1",
        );
        need(self.depth >= 1, "sac.depth", self.depth.to_string(), ">= 1");
        need(self.batch >= 1, "sac.batch", self.batch.to_string(), ">= 1");
        for (name, v) in [
            ("sac.actor_lr", actor_lr),
            ("sac.critic_lr", self.critic_lr.unwrap_or(actor_lr)),
            ("sac.alpha_lr", self.alpha_lr),
        ] {
            need(v > 0.0 && v < 1.0, name, v.to_string(), "in (0, 1)");
        }
        need(
            self.init_temperature > 0.0 && self.init_temperature <= 1000.0,
            "sac.init_temperature",
            self.init_temperature.to_string(),
            "in (0, 1000] (B-Pref: 0.1)",
        );
        for (key, v) in [
            ("sac.log_std_min", self.log_std_min),
            ("sac.log_std_max", self.log_std_max),
        ] {
            need(
                (-20.0..=20.0).contains(&v),
                key,
                v.to_string(),
                "in [-20, 20] (B-Pref: [-5, 2])",
            );
        }
        need(
            self.gamma > 0.0 && self.gamma <= 1.0,
            "sac.gamma",
            self.gamma.to_string(),
            "in (0, 1]",
        );
        need(
            self.tau > 0.0 && self.tau <= 1.0,
            "sac.tau",
            self.tau.to_string(),
            "in (0, 1]",
        );
        need(
            self.target_every >= 1,
            "sac.target_every",
            self.target_every.to_string(),
            ">= 1",
        );
        need(
            self.actor_every >= 1,
            "sac.actor_every",
            self.actor_every.to_string(),
            ">= 1",
        );
        need(
            self.log_std_min < self.log_std_max,
            "sac.log_std_min",
            self.log_std_min.to_string(),
            &format!("< sac.log_std_max ({})", self.log_std_max),
        );
    }
}

impl Default for SacConfig {
    fn default() -> Self {
        SacConfig {
            hidden: 1024,
            depth: 2,
            batch: 1024,
            actor_lr: None,
            critic_lr: None,
            alpha_lr: 1e-4,
            init_temperature: 0.1,
            gamma: 0.99,
            tau: 5e-3,
            target_every: 2,
            actor_every: 1,
            log_std_min: -5.0,
            log_std_max: 2.0,
            fused_critic: false,
        }
    }
}

/// Twin Q networks, fused into one 2-member network or kept as two.
#[derive(Debug)]
enum Critic {
    Fused(EnsembleMlp),
    Split(EnsembleMlp, EnsembleMlp),
}

impl Critic {
    fn new(fused: bool, input: i64, hidden: i64, depth: usize, device: Device) -> Self {
        let mlp = |members| {
            let spec = MlpSpec {
                members,
                input,
                hidden,
                depth,
                output: 1,
                activation: Activation::Relu,
                out: Output::Linear,
                init: crate::agent::nn::LinearInit::Orthogonal,
            };
            EnsembleMlp::new(&spec, device)
        };
        if fused {
            Critic::Fused(mlp(2))
        } else {
            Critic::Split(mlp(1), mlp(1))
        }
    }

    /// `[B, obs+act]` → `(Q1, Q2)`, each `[B, 1]`.
    fn q(&self, x: &Tensor) -> (Tensor, Tensor) {
        match self {
            Critic::Fused(m) => {
                let q = m.forward_shared(x);
                (q.get(0), q.get(1))
            }
            Critic::Split(a, b) => (a.forward_shared(x).get(0), b.forward_shared(x).get(0)),
        }
    }

    fn nets(&self) -> Vec<&EnsembleMlp> {
        match self {
            Critic::Fused(m) => vec![m],
            Critic::Split(a, b) => vec![a, b],
        }
    }

    fn nets_mut(&mut self) -> Vec<&mut EnsembleMlp> {
        match self {
            Critic::Fused(m) => vec![m],
            Critic::Split(a, b) => vec![a, b],
        }
    }

    fn parameters(&self) -> Vec<&Tensor> {
        self.nets()
            .into_iter()
            .flat_map(|n| n.parameters())
            .collect()
    }

    fn set_precision(&mut self, p: crate::agent::nn::Precision) {
        for n in self.nets_mut() {
            n.precision = p;
        }
    }
}

/// A sampled minibatch, already on the device.
pub struct Batch {
    pub obs: Tensor,      // [B, obs]
    pub action: Tensor,   // [B, act]
    pub reward: Tensor,   // [B, 1]
    pub next_obs: Tensor, // [B, obs]
    pub not_done: Tensor, // [B, 1]
}

/// Losses and temperature of one update, for logs.
#[derive(Debug, Clone, Copy, Default)]
pub struct UpdateStats {
    /// Whether this update stepped the actor and temperature (every `actor_every`).
    pub actor_updated: bool,
    pub critic_loss: f64,
    pub actor_loss: f64,
    /// α · mean(−log π − target entropy), the temperature's loss (where the actor updated).
    pub alpha_loss: f64,
    pub alpha: f64,
    pub entropy: f64,
}

pub struct Sac {
    pub config: SacConfig,
    obs_dim: i64,
    act_dim: i64,
    device: Device,
    actor: EnsembleMlp,
    critic: Critic,
    critic_target: Critic,
    log_alpha: Tensor,
    actor_opt: Adam,
    critic_opt: Adam,
    alpha_opt: Adam,
    target_entropy: f64,
    /// Updates done so far (B-Pref's `step` argument of `update`).
    pub updates: i64,
}

const HALF_LOG_2PI: f64 = 0.918_938_533_204_672_8;

impl Sac {
    /// Networks are initialised from libtorch's generator, seeded with `seed` first.
    pub fn new(
        config: SacConfig,
        obs_dim: usize,
        act_dim: usize,
        lr: f64,
        critic_lr: f64,
        device: Device,
        seed: u64,
    ) -> Self {
        tch::manual_seed(seed as i64);
        let (o, a) = (obs_dim as i64, act_dim as i64);
        let actor_spec = MlpSpec {
            members: 1,
            input: o,
            hidden: config.hidden,
            depth: config.depth,
            output: 2 * a,
            activation: Activation::Relu,
            out: Output::Linear,
            init: crate::agent::nn::LinearInit::Orthogonal,
        };
        let actor = EnsembleMlp::new(&actor_spec, device);
        let critic = Critic::new(
            config.fused_critic,
            o + a,
            config.hidden,
            config.depth,
            device,
        );
        let mut critic_target = Critic::new(
            config.fused_critic,
            o + a,
            config.hidden,
            config.depth,
            device,
        );
        for (t, s) in critic_target.nets_mut().into_iter().zip(critic.nets()) {
            t.copy_from(s);
        }
        let log_alpha = Tensor::from(config.init_temperature.ln() as f32)
            .to_device(device)
            .set_requires_grad(true);
        let actor_opt = Adam::new(&actor.parameters(), lr, 0.9, 0.999);
        let critic_opt = Adam::new(&critic.parameters(), critic_lr, 0.9, 0.999);
        let alpha_opt = Adam::new(&[&log_alpha], config.alpha_lr, 0.9, 0.999);
        Sac {
            target_entropy: -(act_dim as f64),
            config,
            obs_dim: o,
            act_dim: a,
            device,
            actor,
            critic,
            critic_target,
            log_alpha,
            actor_opt,
            critic_opt,
            alpha_opt,
            updates: 0,
        }
    }

    pub fn device(&self) -> Device {
        self.device
    }

    /// `[B, obs]` → (μ, log σ), each `[B, act]`, log σ squashed into its range.
    fn actor_dist(&self, obs: &Tensor) -> (Tensor, Tensor) {
        let out = self.actor.forward_shared(obs).squeeze_dim(0);
        let parts = out.chunk(2, -1);
        let (lo, hi) = (self.config.log_std_min, self.config.log_std_max);
        let log_std = (parts[1].tanh() + 1.0) * (0.5 * (hi - lo)) + lo;
        (parts[0].shallow_clone(), log_std)
    }

    /// Standard-normal noise `[rows, act]` from `rng`.
    fn noise(&self, rng: &mut SimRng, rows: i64) -> Tensor {
        let v: Vec<f32> = (0..rows * self.act_dim)
            .map(|_| rng.normal() as f32)
            .collect();
        Tensor::from_slice(&v)
            .view([rows, self.act_dim])
            .to_device(self.device)
    }

    /// Reparameterised sample a = tanh(μ + σ ε) and its log-probability `[B, 1]`.
    fn sample(&self, obs: &Tensor, rng: &mut SimRng) -> (Tensor, Tensor) {
        let eps = self.noise(rng, obs.size()[0]);
        self.sample_with(obs, &eps)
    }

    /// [`Sac::sample`] with the standard-normal noise ε `[B, act]` given.
    fn sample_with(&self, obs: &Tensor, eps: &Tensor) -> (Tensor, Tensor) {
        let (mu, log_std) = self.actor_dist(obs);
        let u = &mu + log_std.exp() * eps;
        let action = u.tanh();
        let log_normal =
            (eps.square() * -0.5 - &log_std - HALF_LOG_2PI).sum_dim_intlist(-1, true, Kind::Float);
        // log |d tanh(u)/du| = 2 (log 2 − u − softplus(−2u)), the numerically stable form.
        let log_det = ((-&u * 2.0).softplus() + &u - std::f64::consts::LN_2) * -2.0;
        (
            action,
            log_normal - log_det.sum_dim_intlist(-1, true, Kind::Float),
        )
    }

    /// The pre-tanh Gaussian of the policy at one observation: (μ, log σ).
    pub fn policy(&self, obs: &[f32]) -> (Vec<f32>, Vec<f32>) {
        tch::no_grad(|| {
            let o = Tensor::from_slice(obs)
                .view([1, self.obs_dim])
                .to_device(self.device);
            let (mu, log_std) = self.actor_dist(&o);
            let host = |t: Tensor| {
                Vec::<f32>::try_from(&t.to_device(Device::Cpu).view([-1])).unwrap_or_default()
            };
            (host(mu), host(log_std))
        })
    }

    /// The action for one observation: a sample for exploration, or tanh(μ) for evaluation.
    pub fn act(&self, obs: &[f32], deterministic: bool, rng: &mut SimRng) -> Vec<f32> {
        tch::no_grad(|| {
            let o = Tensor::from_slice(obs)
                .view([1, self.obs_dim])
                .to_device(self.device);
            let a = if deterministic {
                self.actor_dist(&o).0.tanh()
            } else {
                self.sample(&o, rng).0
            };
            let a = a.clamp(-1.0, 1.0).to_device(Device::Cpu).view([-1]);
            Vec::<f32>::try_from(&a).unwrap_or_default()
        })
    }

    /// The number format of every network's matrix products (actor, critics, target critics;
    /// kept across `reset_critic`).
    pub fn set_precision(&mut self, p: crate::agent::nn::Precision) {
        self.actor.precision = p;
        self.critic.set_precision(p);
        self.critic_target.set_precision(p);
    }

    pub fn alpha(&self) -> f64 {
        self.log_alpha.exp().double_value(&[])
    }

    /// One SAC update: critic, then (where `tick` is a multiple of `actor_every`) actor and
    /// temperature, then (where it is a multiple of `target_every`) the target critic. `tick` is
    /// the update's place in its schedule, as B-Pref counts it: the environment step in the main
    /// loop (`update(…, step)`), the update's index in the loop right after a critic reset
    /// (`update_after_reset`).
    pub fn update(&mut self, batch: &Batch, rng: &mut SimRng, tick: u64) -> UpdateStats {
        // The noise of the next action (critic target), then of the actor's action: the order
        // the two samples draw it in.
        let rows = batch.obs.size()[0];
        let next_noise = self.noise(rng, rows);
        let noise = (tick as i64 % self.config.actor_every == 0).then(|| self.noise(rng, rows));
        self.update_with_noise(batch, &next_noise, noise.as_ref(), tick)
    }

    /// [`Sac::update`] with the reparameterisation noise given: `next_noise` `[B, act]` for
    /// the next actions of the critic target, `noise` for the actor's actions (needed where the
    /// actor is updated). The differential harness (`pbrl diff sac-update`) calls it with the
    /// noise the reference implementation draws.
    pub fn update_with_noise(
        &mut self,
        batch: &Batch,
        next_noise: &Tensor,
        noise: Option<&Tensor>,
        tick: u64,
    ) -> UpdateStats {
        let tick = tick as i64;
        self.updates += 1;
        let alpha = self.log_alpha.exp().detach();
        let mut stats = UpdateStats {
            alpha: alpha.double_value(&[]),
            ..Default::default()
        };

        // Critic.
        let target_q = tch::no_grad(|| {
            let (next_action, log_prob) = self.sample_with(&batch.next_obs, next_noise);
            let (q1, q2) = self
                .critic_target
                .q(&Tensor::cat(&[&batch.next_obs, &next_action], 1));
            let target_v = q1.minimum(&q2) - &alpha * log_prob;
            &batch.reward + &batch.not_done * self.config.gamma * target_v
        });
        let (q1, q2) = self.critic.q(&Tensor::cat(&[&batch.obs, &batch.action], 1));
        let critic_loss = q1.mse_loss(&target_q, tch::Reduction::Mean)
            + q2.mse_loss(&target_q, tch::Reduction::Mean);
        let critic_params = self.critic.parameters();
        Adam::zero_grad(&critic_params);
        critic_loss.backward();
        self.critic_opt.step(&critic_params);
        stats.critic_loss = critic_loss.double_value(&[]);

        // Actor and temperature.
        if let Some(noise) = noise.filter(|_| tick % self.config.actor_every == 0) {
            // The actor's loss flows through the critic, but the critic's own weight gradients
            // would be thrown away: freeze them for this pass (saves two of every three
            // backward matmuls in the critic).
            for p in &critic_params {
                let _ = p.set_requires_grad(false);
            }
            let (action, log_prob) = self.sample_with(&batch.obs, noise);
            let (q1, q2) = self.critic.q(&Tensor::cat(&[&batch.obs, &action], 1));
            for p in &critic_params {
                let _ = p.set_requires_grad(true);
            }
            let actor_loss = (&alpha * &log_prob - q1.minimum(&q2)).mean(Kind::Float);
            let actor_params = self.actor.parameters();
            Adam::zero_grad(&actor_params);
            actor_loss.backward();
            self.actor_opt.step(&actor_params);
            stats.actor_loss = actor_loss.double_value(&[]);

            let entropy_gap = (-log_prob.detach() - self.target_entropy).mean(Kind::Float);
            let alpha_loss = self.log_alpha.exp() * &entropy_gap;
            Adam::zero_grad(&[&self.log_alpha]);
            alpha_loss.backward();
            self.alpha_opt.step(&[&self.log_alpha]);
            stats.alpha_loss = alpha_loss.double_value(&[]);
            stats.entropy = entropy_gap.double_value(&[]) + self.target_entropy;
            stats.actor_updated = true;
        }

        if tick % self.config.target_every == 0 {
            let tau = self.config.tau;
            let sources = self.critic.nets();
            for (t, s) in self.critic_target.nets_mut().into_iter().zip(sources) {
                t.soft_update_from(s, tau);
            }
        }
        stats
    }

    /// PEBBLE's `reset_critic` after unsupervised pre-training: fresh critic and target (drawn
    /// from libtorch's generator seeded with `seed`, so a resumed run draws the same) and a fresh
    /// critic optimiser. The actor and temperature are kept.
    pub fn reset_critic(&mut self, seed: u64) {
        tch::manual_seed(seed as i64);
        let input = self.obs_dim + self.act_dim;
        let (h, d, fused) = (
            self.config.hidden,
            self.config.depth,
            self.config.fused_critic,
        );
        self.critic = Critic::new(fused, input, h, d, self.device);
        self.critic_target = Critic::new(fused, input, h, d, self.device);
        for (t, s) in self
            .critic_target
            .nets_mut()
            .into_iter()
            .zip(self.critic.nets())
        {
            t.copy_from(s);
        }
        self.critic_opt = Adam::new(&self.critic.parameters(), self.critic_opt.lr, 0.9, 0.999);
        let p = self.actor.precision;
        self.critic.set_precision(p);
        self.critic_target.set_precision(p);
    }

    /// Every tensor of the agent's state, by name, for a checkpoint.
    pub fn named_tensors(&self) -> Vec<(String, Tensor)> {
        let mut out = self.actor.named("actor");
        for (i, n) in self.critic.nets().into_iter().enumerate() {
            out.extend(n.named(&format!("critic{i}")));
        }
        for (i, n) in self.critic_target.nets().into_iter().enumerate() {
            out.extend(n.named(&format!("critic_target{i}")));
        }
        out.push(("log_alpha".into(), self.log_alpha.shallow_clone()));
        out.extend(self.actor_opt.named("adam_actor"));
        out.extend(self.critic_opt.named("adam_critic"));
        out.extend(self.alpha_opt.named("adam_alpha"));
        out
    }

    /// Optimiser step counts and the update counter, for a checkpoint.
    pub fn counters(&self) -> SacCounters {
        SacCounters {
            updates: self.updates,
            actor_steps: self.actor_opt.step,
            critic_steps: self.critic_opt.step,
            alpha_steps: self.alpha_opt.step,
        }
    }
}

/// The agent's checkpoint section: its networks, their targets and optimisers as tensors, the
/// step counters as JSON.
impl Stateful for Sac {
    fn save(&self) -> Result<Section, String> {
        Ok(Section {
            tensors: self.named_tensors(),
            ..Section::of_json(&self.counters())?
        })
    }

    fn restore(&mut self, section: Section) -> Result<(), String> {
        let counters: SacCounters = section.json_as()?;
        section.copy_tensors_into(&self.named_tensors())?;
        self.updates = counters.updates;
        self.actor_opt.step = counters.actor_steps;
        self.critic_opt.step = counters.critic_steps;
        self.alpha_opt.step = counters.alpha_steps;
        Ok(())
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct SacCounters {
    pub updates: i64,
    pub actor_steps: i64,
    pub critic_steps: i64,
    pub alpha_steps: i64,
}
