//! `pbrl diff COMPONENT --input DIR --output DIR`: one part of one method run on inputs written to
//! files, so that the same inputs can go through the authors' function and the two outputs be
//! compared (the differential harness, `benches/reference/diff/`, docs/fidelity.md).
//!
//! `DIR/settings.json` holds the component's settings, `DIR/inputs.npz` its tensors; the outputs
//! are written to `OUT/outputs.npz`. Nothing here computes anything of its own: each component
//! calls the library function a run calls.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, anyhow, bail};
use clap::{Args, ValueEnum};
use pbrl::agent::knn::{KnnNorm, RunningStd, knn_distance};
use pbrl::agent::sac::{Batch, Sac, SacConfig};
use pbrl::preference::query::{QueryMethod, select_from};
use pbrl::preference::segments::Segment;
use pbrl::preference::teacher::{Answer, ScriptedTeacher, TeacherConfig};
use pbrl_sim::Hidden;
use pbrl_sim::rng::SimRng;
use serde_json::Value;
use tch::{Device, Kind, Tensor};

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Component {
    /// One SAC update from given weights, batch and noise: losses and every parameter after it.
    SacUpdate,
    /// The k-th nearest-neighbour distance of each row among a buffer's rows.
    Knn,
    /// The running mean and variance after each of a sequence of batches, by both formulas.
    RunningStd,
    /// A scripted teacher's labels of given pairs of reward sequences, and its draws.
    Teacher,
    /// A query selector's picks from given probabilities and features.
    Select,
    /// The observations stored in a run's checkpoint (`checkpoint` in the settings), in order.
    ReplayObs,
    /// The query candidates: which episodes a store of `capacity` keeps, and the episodes and
    /// starts of `draws` sampled segments.
    Candidates,
    /// The reward ensemble's per-member r̂, mean and std of given rows.
    Reward,
    /// QPA's (or SURF's) crops: the masks of `tau` crops of each of `pairs` pairs.
    Crops,
    /// QPA's augmented cross-entropy of a minibatch with given crop masks.
    CropLoss,
    /// QPA's hybrid replay: the minibatch indices of `draws` updates.
    Hybrid,
    /// RUNE's β_t at given steps.
    RuneBeta,
    /// SURF's pseudo-label loss of a minibatch with given crops and judged window.
    SurfLoss,
    /// PPE's EXT: μ_E of given states from the Morse network's weights.
    PpeExt,
    /// PPE's MDQ draws: which segments each of `draws` queries takes from P_out and P_in.
    Mdq,
    /// The Morse network's loss (Eq. 2) on given rows and uniform actions.
    MorseLoss,
    /// The report's robust statistics of score matrices on given bootstrap resamples.
    Robust,
}

#[derive(Args)]
pub struct DiffArgs {
    /// The component to run.
    #[arg(value_enum)]
    component: Component,
    /// Folder with settings.json and inputs.npz.
    #[arg(long)]
    input: PathBuf,
    /// Folder to write outputs.npz into (made if missing).
    #[arg(long)]
    output: PathBuf,
}

pub fn run(args: &DiffArgs) -> Result<()> {
    tch::set_num_threads(1);
    let settings: Value = {
        let p = args.input.join("settings.json");
        let text =
            std::fs::read_to_string(&p).with_context(|| format!("reading {}", p.display()))?;
        serde_json::from_str(&text).with_context(|| format!("{} is not JSON", p.display()))?
    };
    let inputs = read_npz(&args.input.join("inputs.npz"))?;
    let s = Settings(&settings);
    let outputs = match args.component {
        Component::SacUpdate => sac_update(&s, &inputs)?,
        Component::Knn => knn(&s, &inputs)?,
        Component::RunningStd => running_std(&inputs)?,
        Component::Teacher => teacher(&s, &inputs)?,
        Component::Select => select(&s, &inputs)?,
        Component::ReplayObs => replay_obs(&s)?,
        Component::Candidates => candidates(&s)?,
        Component::Reward => reward(&s, &inputs)?,
        Component::Crops => crops(&s)?,
        Component::CropLoss => crop_loss(&s, &inputs)?,
        Component::Hybrid => hybrid(&s)?,
        Component::RuneBeta => rune_beta(&s, &inputs)?,
        Component::SurfLoss => surf_loss(&s, &inputs)?,
        Component::PpeExt => ppe_ext(&s, &inputs)?,
        Component::Mdq => mdq(&s, &inputs)?,
        Component::MorseLoss => morse_loss(&s, &inputs)?,
        Component::Robust => robust(&inputs)?,
    };
    std::fs::create_dir_all(&args.output)
        .with_context(|| format!("making {}", args.output.display()))?;
    let path = args.output.join("outputs.npz");
    let named: Vec<(&str, &Tensor)> = outputs.iter().map(|(n, t)| (n.as_str(), t)).collect();
    Tensor::write_npz(&named, &path).with_context(|| format!("writing {}", path.display()))?;
    println!(
        "pbrl diff {:?}: {} outputs in {}",
        args.component,
        outputs.len(),
        path.display()
    );
    Ok(())
}

type Inputs = HashMap<String, Tensor>;
type Outputs = Vec<(String, Tensor)>;

fn read_npz(path: &Path) -> Result<Inputs> {
    Ok(Tensor::read_npz(path)
        .with_context(|| format!("reading {}", path.display()))?
        .into_iter()
        .collect())
}

fn tensor<'a>(inputs: &'a Inputs, name: &str) -> Result<&'a Tensor> {
    inputs
        .get(name)
        .ok_or_else(|| anyhow!("inputs.npz has no array \"{name}\""))
}

fn float(inputs: &Inputs, name: &str) -> Result<Tensor> {
    Ok(tensor(inputs, name)?.to_kind(Kind::Float))
}

fn doubles(inputs: &Inputs, name: &str) -> Result<Vec<f64>> {
    let t = tensor(inputs, name)?.to_kind(Kind::Double).reshape([-1]);
    Ok(Vec::<f64>::try_from(&t)?)
}

struct Settings<'a>(&'a Value);

impl Settings<'_> {
    fn get(&self, key: &str) -> Result<&Value> {
        self.0
            .get(key)
            .ok_or_else(|| anyhow!("settings.json has no \"{key}\""))
    }

    fn f64(&self, key: &str) -> Result<f64> {
        self.get(key)?
            .as_f64()
            .ok_or_else(|| anyhow!("settings.json: \"{key}\" is not a number"))
    }

    fn usize(&self, key: &str) -> Result<usize> {
        self.get(key)?
            .as_u64()
            .map(|v| v as usize)
            .ok_or_else(|| anyhow!("settings.json: \"{key}\" is not a non-negative integer"))
    }

    fn str(&self, key: &str) -> Result<&str> {
        self.get(key)?
            .as_str()
            .ok_or_else(|| anyhow!("settings.json: \"{key}\" is not a string"))
    }
}

/// One update of [`Sac::update_with_noise`]. Inputs: pbrl's named tensors of the networks
/// (`actor.w0`, …, `critic0.*`, `critic1.*`, `critic_target0.*`, `critic_target1.*`,
/// `log_alpha`; fresh optimisers), the batch (`obs`, `action`, `reward`, `next_obs`,
/// `not_done`), `next_noise` and `noise`.
fn sac_update(s: &Settings, inputs: &Inputs) -> Result<Outputs> {
    let config = SacConfig {
        hidden: s.usize("hidden")? as i64,
        depth: s.usize("depth")?,
        batch: s.usize("batch")?,
        alpha_lr: s.f64("alpha_lr")?,
        init_temperature: s.f64("init_temperature")?,
        gamma: s.f64("gamma")?,
        tau: s.f64("tau")?,
        target_every: s.usize("target_every")? as i64,
        actor_every: s.usize("actor_every")? as i64,
        log_std_min: s.f64("log_std_min")?,
        log_std_max: s.f64("log_std_max")?,
        ..SacConfig::default()
    };
    let (obs_dim, act_dim) = (s.usize("obs_dim")?, s.usize("act_dim")?);
    let (lr, critic_lr) = (s.f64("actor_lr")?, s.f64("critic_lr")?);
    let mut sac = Sac::new(config, obs_dim, act_dim, lr, critic_lr, Device::Cpu, 0);
    let mut loaded = 0;
    tch::no_grad(|| -> Result<()> {
        for (name, t) in sac.named_tensors() {
            if name.starts_with("adam_") {
                continue;
            }
            let src = tensor(inputs, &name)?;
            // npz keeps a 0-d array as shape [1].
            if src.numel() != t.numel() || (src.size() != t.size() && t.dim() > 0) {
                bail!(
                    "input {name} has shape {:?}; pbrl's is {:?}",
                    src.size(),
                    t.size()
                );
            }
            t.shallow_clone()
                .copy_(&src.to_kind(t.kind()).reshape(t.size()));
            loaded += 1;
        }
        Ok(())
    })?;
    let batch = Batch {
        obs: float(inputs, "obs")?,
        action: float(inputs, "action")?,
        reward: float(inputs, "reward")?,
        next_obs: float(inputs, "next_obs")?,
        not_done: float(inputs, "not_done")?,
    };
    let noise = float(inputs, "noise")?;
    let stats = sac.update_with_noise(
        &batch,
        &float(inputs, "next_noise")?,
        Some(&noise),
        s.usize("tick")? as u64,
    );
    let mut out: Outputs = sac
        .named_tensors()
        .into_iter()
        .filter(|(n, _)| !n.starts_with("adam_"))
        .map(|(n, t)| (n, t.detach().copy()))
        .collect();
    for (name, v) in [
        ("critic_loss", stats.critic_loss),
        ("actor_loss", stats.actor_loss),
        ("alpha_loss", stats.alpha_loss),
    ] {
        out.push((name.into(), Tensor::from(v)));
    }
    println!("sac-update: {loaded} tensors loaded");
    Ok(out)
}

/// [`knn_distance`] of `x` `[B, D]` among `buffer` `[N, D]`, k from the settings.
fn knn(s: &Settings, inputs: &Inputs) -> Result<Outputs> {
    let (x, buffer) = (float(inputs, "x")?, float(inputs, "buffer")?);
    let k = s.usize("k")? as i64;
    let d = tch::no_grad(|| knn_distance(&x, &buffer, k, 10_000));
    Ok(vec![("distance".into(), d)])
}

/// [`RunningStd`] over the rows of `batches` `[T, B]`, one row a batch: mean and var after each,
/// for `bpref` and `textbook`.
fn running_std(inputs: &Inputs) -> Result<Outputs> {
    let batches = tensor(inputs, "batches")?.to_kind(Kind::Double);
    let (t, b) = batches
        .size2()
        .map_err(|_| anyhow!("\"batches\" must be [T, B]"))?;
    let values = Vec::<f64>::try_from(&batches.reshape([-1]))?;
    let mut out = Outputs::new();
    for norm in [KnnNorm::Bpref, KnnNorm::Textbook] {
        let mut stats = RunningStd::default();
        let (mut means, mut vars) = (Vec::new(), Vec::new());
        for row in values.chunks_exact(b as usize) {
            stats.update(row, norm);
            means.push(stats.mean);
            vars.push(stats.var);
        }
        debug_assert_eq!(means.len() as i64, t);
        out.push((format!("{}_mean", norm.name()), Tensor::from_slice(&means)));
        out.push((format!("{}_var", norm.name()), Tensor::from_slice(&vars)));
    }
    Ok(out)
}

/// [`ScriptedTeacher::label_with`] on pairs of true-reward sequences `r0`, `r1` `[N, H]`, with
/// the thresholds set from `mean_recent_return`, `segment` and `episode_length`. Outputs the
/// labels (0 first, 1 second, −1 equal, −2 skipped) and the draws of each pair (`bernoulli_u`,
/// `mistake_u`; NaN where none was drawn).
fn teacher(s: &Settings, inputs: &Inputs) -> Result<Outputs> {
    let config = TeacherConfig {
        beta: s.f64("beta")?,
        gamma: s.f64("gamma")?,
        eps_mistake: s.f64("eps_mistake")?,
        eps_skip: s.f64("eps_skip")?,
        eps_equal: s.f64("eps_equal")?,
        human: false,
    };
    let r0 = tensor(inputs, "r0")?;
    let h = r0.size().get(1).copied().unwrap_or(0) as usize;
    let (r0, r1) = (doubles(inputs, "r0")?, doubles(inputs, "r1")?);
    if h == 0 || r0.len() != r1.len() {
        bail!("\"r0\" and \"r1\" must both be [N, H] with H >= 1");
    }
    let segment = |r: &[f64]| Segment {
        obs_dim: 1,
        act_dim: 1,
        obs: vec![0.0; r.len()],
        act: vec![0.0; r.len()],
        hidden: r.iter().map(|&x| Hidden::seal(x, None)).collect(),
        states: Vec::new(),
    };
    let first: Vec<Segment> = r0.chunks_exact(h).map(segment).collect();
    let second: Vec<Segment> = r1.chunks_exact(h).map(segment).collect();
    let mut teacher = ScriptedTeacher::new(config, SimRng::seed_from(s.usize("seed")? as u64));
    teacher.set_thresholds(
        s.f64("mean_recent_return")?,
        s.usize("segment")?,
        s.usize("episode_length")?,
    );
    let mut bernoulli = Vec::new();
    let mut mistake = Vec::new();
    let mut rng = SimRng::seed_from(s.usize("seed")? as u64);
    let mut labels = Vec::new();
    for (a, b) in first.iter().zip(&second) {
        let mut draws = Vec::new();
        let answer = teacher.label_with(&[(a, b)], &mut || {
            let u = rng.unit();
            draws.push(u);
            u
        })[0];
        let (bern, mis) = match draws.as_slice() {
            [] => (f64::NAN, f64::NAN),
            [m] => (f64::NAN, *m),
            [b, m, ..] => (*b, *m),
        };
        bernoulli.push(bern);
        mistake.push(mis);
        labels.push(match answer {
            Answer::Skipped => -2i64,
            Answer::Label(l) => match l {
                pbrl::preference::buffer::Label::First => 0,
                pbrl::preference::buffer::Label::Second => 1,
                pbrl::preference::buffer::Label::Equal => -1,
            },
        });
    }
    let (skip, equal) = teacher.thresholds();
    Ok(vec![
        ("labels".into(), Tensor::from_slice(&labels)),
        ("bernoulli_u".into(), Tensor::from_slice(&bernoulli)),
        ("mistake_u".into(), Tensor::from_slice(&mistake)),
        ("thresholds".into(), Tensor::from_slice(&[skip, equal])),
    ])
}

/// [`select_from`] with the members' probabilities `p` `[E, P]` of P(τ1 ≻ τ0), the pool's
/// features `features` `[P, F]` and the labelled pairs' `labelled` `[L, F]`.
fn select(s: &Settings, inputs: &Inputs) -> Result<Outputs> {
    let name = s.str("method")?;
    let method = QueryMethod::ALL
        .iter()
        .find(|(n, _)| *n == name)
        .map(|(_, m)| *m)
        .ok_or_else(|| anyhow!("unknown method \"{name}\""))?;
    let p = float(inputs, "p")?;
    let rows = |name: &str| -> Result<Vec<Vec<f32>>> {
        let t = float(inputs, name)?;
        let (n, f) = t
            .size2()
            .map_err(|_| anyhow!("\"{name}\" must be [N, F]"))?;
        let v = Vec::<f32>::try_from(&t.reshape([-1]))?;
        Ok(v.chunks_exact(f.max(1) as usize)
            .take(n as usize)
            .map(<[f32]>::to_vec)
            .collect())
    };
    let features = rows("features")?;
    let labelled = rows("labelled")?;
    let n = p.size()[1] as usize;
    let picks = select_from(
        method,
        n,
        || p.shallow_clone(),
        || features,
        &labelled,
        s.usize("b")?,
    );
    let picks: Vec<i64> = picks.into_iter().map(|i| i as i64).collect();
    Ok(vec![("picks".into(), Tensor::from_slice(&picks))])
}

/// The replay buffer's observations `[N, obs]` of the checkpoint file `checkpoint`.
fn replay_obs(s: &Settings) -> Result<Outputs> {
    let path = Path::new(s.str("checkpoint")?);
    let section = pbrl::io::checkpoint::load(path)?.take("replay")?;
    let replay = pbrl::agent::replay::ReplayBuffer::from_bytes(&section.bytes)
        .ok_or_else(|| anyhow!("{}: the replay section is malformed", path.display()))?;
    let obs = replay.observations();
    let d = replay.obs_dim as i64;
    Ok(vec![(
        "obs".into(),
        Tensor::from_slice(obs).view([obs.len() as i64 / d, d]),
    )])
}

/// Copies `inputs[name]` into every named tensor of `into` (npz keeps a 0-d array as [1]).
fn load_named(into: &[(String, Tensor)], inputs: &Inputs) -> Result<()> {
    tch::no_grad(|| {
        for (name, t) in into {
            let src = tensor(inputs, name)?;
            if src.numel() != t.numel() || (src.size() != t.size() && t.dim() > 0) {
                bail!(
                    "input {name} has shape {:?}; pbrl's is {:?}",
                    src.size(),
                    t.size()
                );
            }
            t.shallow_clone()
                .copy_(&src.to_kind(t.kind()).reshape(t.size()));
        }
        Ok(())
    })
}

/// A reward ensemble of the settings' shape with the weights `reward.w0`, `reward.b0`, ….
fn reward_model(s: &Settings, inputs: &Inputs) -> Result<pbrl::preference::reward::RewardEnsemble> {
    let config = pbrl::preference::reward::RewardConfig {
        members: s.usize("members")? as i64,
        hidden: s.usize("hidden")? as i64,
        depth: s.usize("depth")?,
        lr: 3e-4,
        batch: s.usize("batch").unwrap_or(128),
    };
    let model = pbrl::preference::reward::RewardEnsemble::new(
        config,
        s.usize("obs_dim")?,
        s.usize("act_dim")?,
        Device::Cpu,
    );
    let nets: Vec<(String, Tensor)> = model
        .named_tensors()
        .into_iter()
        .filter(|(n, _)| n.starts_with("reward."))
        .collect();
    load_named(&nets, inputs)?;
    Ok(model)
}

/// Per-member r̂ `[E, N]`, the mean and the std the agent and RUNE use, of rows `x` `[N, D]`.
fn reward(s: &Settings, inputs: &Inputs) -> Result<Outputs> {
    let model = reward_model(s, inputs)?;
    let x = float(inputs, "x")?;
    let (members, (mean, std)) =
        tch::no_grad(|| (model.members_reward(&x), model.reward_and_std(&x)));
    Ok(vec![
        ("members".into(), members),
        ("mean".into(), mean),
        ("std".into(), std),
    ])
}

/// The crop masks `[1, B, τ, 2, T]` QPA's training draws for `pairs` pairs of `segment` steps
/// (`tau` crops each, lengths in [min_len, max_len]).
fn crops(s: &Settings) -> Result<Outputs> {
    use pbrl::preference::buffer::{Label, PreferenceBuffer};
    let (t, pairs) = (s.usize("segment")?, s.usize("pairs")?);
    let seg = || Segment {
        obs_dim: 1,
        act_dim: 1,
        obs: vec![0.0; t],
        act: vec![0.0; t],
        hidden: (0..t).map(|_| Hidden::seal(0.0, None)).collect(),
        states: Vec::new(),
    };
    let mut prefs = PreferenceBuffer::default();
    for _ in 0..pairs {
        prefs.push(seg(), seg(), Label::First);
    }
    let model = pbrl::preference::reward::RewardEnsemble::new(
        pbrl::preference::reward::RewardConfig {
            members: 1,
            ..Default::default()
        },
        1,
        1,
        Device::Cpu,
    );
    let crop = pbrl::preference::reward::Augmentation {
        tau: s.usize("tau")?,
        min_len: s.usize("min_len")?,
        max_len: s.usize("max_len")?,
    };
    let idx: Vec<usize> = (0..pairs).collect();
    let mut rng = SimRng::seed_from(s.usize("seed")? as u64);
    let (batch, _) = model.crop_batch(&prefs, &[&idx], crop, &mut rng);
    Ok(vec![("mask".into(), batch.mask)])
}

/// [`RewardEnsemble::crop_loss`] of segments `x` `[E, B, 2, T, D]`, masks `mask`
/// `[E, B, τ, 2, T]` and targets `target` `[E, B, 1]`.
fn crop_loss(s: &Settings, inputs: &Inputs) -> Result<Outputs> {
    let model = reward_model(s, inputs)?;
    let batch = pbrl::preference::reward::CropBatch {
        x: float(inputs, "x")?,
        mask: float(inputs, "mask")?,
        target: float(inputs, "target")?,
    };
    let (loss, correct) = tch::no_grad(|| model.crop_loss(&batch));
    Ok(vec![("loss".into(), loss), ("correct".into(), correct)])
}

/// QPA's hybrid minibatches: a replay of `total` transitions in episodes of `episode_length`,
/// the last `finished` of them complete and kept in the window (QPA keeps N = `episodes`),
/// `draws` minibatches of `batch` with share `omega` from the window.
fn hybrid(s: &Settings) -> Result<Outputs> {
    let (total, t) = (s.usize("total")?, s.usize("episode_length")?);
    let mut config = pbrl::Config::default();
    config.sac.batch = s.usize("batch")?;
    config.methods.qpa.episodes = s.usize("episodes")?;
    config.methods.qpa.omega = s.f64("omega")?;
    config.methods.qpa.hybrid_replay = Some(true);
    // The run's own path: the backbone with QPA's hybrid replay, while feedback is collected.
    let backbone = pbrl::methods::backbone(&config);
    let mut replay = pbrl::agent::replay::ReplayBuffer::new(total, 1, 1);
    for i in 0..total {
        replay.push(&[i as f32], &[0.0], 0.0, &[0.0], true, (i / t) as u64);
    }
    // The starts of the episodes the loop keeps (at most N + 1: the window's and the current).
    let finished = total / t;
    let first = finished.saturating_sub(config.methods.qpa.episodes);
    let starts: Vec<usize> = (first..=finished).map(|e| e * t).collect();
    let mut rng = SimRng::seed_from(s.usize("seed")? as u64);
    let mut idx = Vec::new();
    for _ in 0..s.usize("draws")? {
        let recent = pbrl::methods::Recent {
            episode_starts: &starts,
            episode_length: t,
        };
        let picks = backbone.replay_indices(&replay, true, &recent, &mut rng);
        idx.extend(picks.into_iter().map(|i| i as i64));
    }
    let draws = s.usize("draws")? as i64;
    Ok(vec![(
        "indices".into(),
        Tensor::from_slice(&idx).view([draws, -1]),
    )])
}

/// RUNE's β_t = β_0 (1 − decay)^t at `steps`.
fn rune_beta(s: &Settings, inputs: &Inputs) -> Result<Outputs> {
    let config = pbrl::methods::rune::settings::RuneConfig {
        beta: s.f64("beta")?,
        decay: s.f64("decay")?,
    };
    let beta: Vec<f64> = doubles(inputs, "steps")?
        .into_iter()
        .map(|t| config.beta_at(t as usize))
        .collect();
    Ok(vec![("beta".into(), Tensor::from_slice(&beta))])
}

/// SURF's pseudo-label term ([`RewardEnsemble::pseudo_label_loss`]) of unlabelled segments `x`
/// `[E, B, 2, T, D]` with crop masks `mask` `[E, B, 2, T]`, judged on the steps `judged` marks.
fn surf_loss(s: &Settings, inputs: &Inputs) -> Result<Outputs> {
    let model = reward_model(s, inputs)?;
    let x = float(inputs, "x")?;
    let batch = pbrl::preference::reward::PairBatch {
        target: Tensor::zeros([x.size()[0], x.size()[1]], (Kind::Float, Device::Cpu)),
        x,
        mask: float(inputs, "mask")?,
    };
    let (judged, threshold) = (float(inputs, "judged")?, s.f64("threshold")?);
    let (loss, share) = tch::no_grad(|| model.pseudo_label_loss(&batch, Some(&judged), threshold));
    Ok(vec![
        ("loss".into(), loss),
        ("share".into(), Tensor::from(share)),
    ])
}

/// A Morse network of the settings' shape with the weights `morse.w0`, `morse.b0`, ….
fn morse_net(s: &Settings, inputs: &Inputs) -> Result<pbrl::methods::ppe::morse::MorseNet> {
    let spec = pbrl::methods::ppe::morse::MorseSpec {
        obs_dim: s.usize("obs_dim")?,
        act_dim: s.usize("act_dim")?,
        hidden: s.usize("hidden")? as i64,
        depth: s.usize("depth")?,
        lambda: s.f64("lambda")?,
        lr: 3e-4,
    };
    let net = pbrl::methods::ppe::morse::MorseNet::new(spec, Device::Cpu);
    load_named(&net.net.named("morse"), inputs)?;
    Ok(net)
}

/// EXT's μ_E ([`pbrl::methods::ppe::ext_mean`]) of each row of `obs` `[N, obs]` with the
/// target policy's pre-tanh `mu` and `log_std` `[N, act]`, and M at tanh(μ_T).
fn ppe_ext(s: &Settings, inputs: &Inputs) -> Result<Outputs> {
    let host = morse_net(s, inputs)?.host();
    let rows = |name: &str| -> Result<Vec<Vec<f32>>> {
        let t = float(inputs, name)?;
        let w = t.size().last().copied().unwrap_or(1).max(1) as usize;
        Ok(Vec::<f32>::try_from(&t.reshape([-1]))?
            .chunks_exact(w)
            .map(<[f32]>::to_vec)
            .collect())
    };
    let (obs, mu, log_std) = (rows("obs")?, rows("mu")?, rows("log_std")?);
    let epsilon = s.f64("epsilon")?;
    let (mut mu_e, mut m) = (Vec::new(), Vec::new());
    for ((o, u), l) in obs.iter().zip(&mu).zip(&log_std) {
        mu_e.extend(pbrl::methods::ppe::ext_mean(&host, o, u, l, epsilon));
        let a: Vec<f32> = u.iter().map(|v| v.tanh()).collect();
        m.push(host.m_and_grad(o, &a).0);
    }
    let n = obs.len() as i64;
    Ok(vec![
        ("mu_e".into(), Tensor::from_slice(&mu_e).view([n, -1])),
        ("m".into(), Tensor::from_slice(&m)),
    ])
}

/// MDQ: the segment scores M(τ) ([`pbrl::methods::ppe::segment_scores`]) of every `segment`-step
/// window of the episodes' per-step M in `cache` `[episodes, T]`, then `draws` times
/// [`pbrl::methods::ppe::mixture_draw`] over them; outputs the scores, how often each segment
/// was drawn from P_out and from P_in, and the pairs per side.
fn mdq(s: &Settings, inputs: &Inputs) -> Result<Outputs> {
    let cache = float(inputs, "cache")?;
    let t = cache.size().get(1).copied().unwrap_or(0).max(1) as usize;
    let steps = Vec::<f32>::try_from(&cache.reshape([-1]))?;
    let episodes: std::collections::VecDeque<Vec<f32>> =
        steps.chunks_exact(t).map(<[f32]>::to_vec).collect();
    let (_, m) = pbrl::methods::ppe::segment_scores(&episodes, s.usize("segment")?);
    let (b, kappa) = (s.usize("b")?, s.f64("kappa")?);
    let mut rng = SimRng::seed_from(s.usize("seed")? as u64);
    let (mut out, mut inside) = (vec![0i64; m.len()], vec![0i64; m.len()]);
    let mut sizes = Vec::new();
    for _ in 0..s.usize("draws")? {
        let d = pbrl::methods::ppe::mixture_draw(&m, b, kappa, &mut rng);
        sizes.extend([d.out.len() as i64, d.inside.len() as i64]);
        for (x, y) in &d.out {
            out[*x] += 1;
            out[*y] += 1;
        }
        for (x, y) in &d.inside {
            inside[*x] += 1;
            inside[*y] += 1;
        }
    }
    Ok(vec![
        ("scores".into(), Tensor::from_slice(&m)),
        ("out".into(), Tensor::from_slice(&out)),
        ("inside".into(), Tensor::from_slice(&inside)),
        ("sizes".into(), Tensor::from_slice(&sizes).view([-1, 2])),
    ])
}

/// [`MorseNet::loss`](pbrl::methods::ppe::morse::MorseNet::loss) of D^p rows `x` `[B, obs+act]`
/// and uniform-action rows `xu` `[B·M, obs+act]`, with M(s, a) of `x`.
fn morse_loss(s: &Settings, inputs: &Inputs) -> Result<Outputs> {
    let net = morse_net(s, inputs)?;
    let (x, xu) = (float(inputs, "x")?, float(inputs, "xu")?);
    let (loss, _, _) = tch::no_grad(|| net.loss(&x, &xu));
    Ok(vec![("loss".into(), loss), ("m".into(), net.m(&x))])
}

/// A candidate store of `capacity` episodes fed `episodes` complete episodes of
/// `episode_length` steps and `partial` steps of one more (a step's observation is its
/// episode's number, its action its step in the episode): the episodes it keeps, then
/// `draws` segments of `segment` steps as (episode, start).
fn candidates(s: &Settings) -> Result<Outputs> {
    let (t, n) = (s.usize("episode_length")?, s.usize("episodes")?);
    let mut store = pbrl::preference::candidates::CandidateStore::new(s.usize("capacity")?, 1, 1);
    for e in 0..=n {
        let steps = if e == n { s.usize("partial")? } else { t };
        for k in 0..steps {
            store.push(&[e as f32], &[k as f32], Hidden::seal(0.0, None));
        }
        if e < n {
            store.end_episode();
        }
    }
    let kept: Vec<i64> = (0..store.episodes())
        .map(|i| store.episode(i).obs[0] as i64)
        .collect();
    let mut rng = SimRng::seed_from(s.usize("seed")? as u64);
    let mut drawn = Vec::new();
    for (a, b) in store.sample_pairs(s.usize("draws")?, s.usize("segment")?, &mut rng) {
        for seg in [a, b] {
            drawn.extend([seg.obs[0] as i64, seg.act[0] as i64]);
        }
    }
    Ok(vec![
        ("kept".into(), Tensor::from_slice(&kept)),
        ("drawn".into(), Tensor::from_slice(&drawn).view([-1, 2])),
    ])
}

/// The report's statistics ([`pbrl_report::robust::stats`]) of score matrices `x`, `y` `[runs, tasks]`:
/// IQM of `x`, P(x > y) and the score distribution of `x` at `taus`, with intervals from the
/// given resamples: `ix` `[reps, runs, tasks]` (run indices of `x` per task; for the IQM and
/// the distributions) and `px`, `py` (independent ones for P(x > y)).
fn robust(inputs: &Inputs) -> Result<Outputs> {
    use pbrl_report::robust::stats as r;
    let columns = |name: &str| -> Result<Vec<Vec<f64>>> {
        let t = tensor(inputs, name)?.to_kind(Kind::Double);
        let (runs, tasks) = t
            .size2()
            .map_err(|_| anyhow!("\"{name}\" must be [runs, tasks]"))?;
        let v = Vec::<f64>::try_from(&t.tr().contiguous().reshape([-1]))?;
        Ok(v.chunks_exact(runs.max(1) as usize)
            .take(tasks as usize)
            .map(<[f64]>::to_vec)
            .collect())
    };
    let resamples = |name: &str| -> Result<Vec<Vec<Vec<usize>>>> {
        let t = tensor(inputs, name)?.to_kind(Kind::Int64);
        let s = t.size();
        if s.len() != 3 {
            bail!("\"{name}\" must be [reps, runs, tasks]");
        }
        let v = Vec::<i64>::try_from(&t.permute([0, 2, 1]).contiguous().reshape([-1]))?;
        let (runs, tasks) = (s[1] as usize, s[2] as usize);
        Ok(v.chunks_exact(runs * tasks)
            .map(|rep| {
                rep.chunks_exact(runs)
                    .map(|task| task.iter().map(|&i| i as usize).collect())
                    .collect()
            })
            .collect())
    };
    let (x, y) = (columns("x")?, columns("y")?);
    let (ix, px, py) = (resamples("ix")?, resamples("px")?, resamples("py")?);
    let iqm = r::bootstrap_given(&x, r::iqm, &ix);
    // P(x > y) on the paired resamples: rep k resamples x by px[k] and y by py[k].
    let stats: Vec<f64> = px
        .iter()
        .zip(&py)
        .map(|(a, b)| {
            let rx = r::resample(&x, |t, _| a[t].clone());
            let ry = r::resample(&y, |t, _| b[t].clone());
            r::probability_of_improvement(&rx, &ry)
        })
        .collect();
    let mut sorted = stats;
    sorted.sort_by(f64::total_cmp);
    let poi = [
        r::probability_of_improvement(&x, &y),
        r::percentile(&sorted, 2.5),
        r::percentile(&sorted, 97.5),
    ];
    let taus = doubles(inputs, "taus")?;
    let (mut dist, mut low, mut high) = (Vec::new(), Vec::new(), Vec::new());
    for &tau in &taus {
        let i = r::bootstrap_given(&x, |s| r::score_distribution(s, tau), &ix);
        dist.push(i.point);
        low.push(i.low);
        high.push(i.high);
    }
    Ok(vec![
        (
            "iqm".into(),
            Tensor::from_slice(&[iqm.point, iqm.low, iqm.high]),
        ),
        ("poi".into(), Tensor::from_slice(&poi)),
        ("dist".into(), Tensor::from_slice(&dist)),
        ("dist_low".into(), Tensor::from_slice(&low)),
        ("dist_high".into(), Tensor::from_slice(&high)),
    ])
}
