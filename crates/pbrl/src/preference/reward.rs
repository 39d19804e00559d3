//! The reward model: an ensemble of MLPs r̂(s, a) (B-Pref: 3 members, 3×256 LeakyReLU, tanh
//! output, input concat(s, a)) trained on preference pairs with the Bradley-Terry cross-entropy,
//! P(τ1 ≻ τ0) = exp Σr̂(τ1) / (exp Σr̂(τ0) + exp Σr̂(τ1)), "equal" as a 0.5/0.5 target. All
//! members are one batched network; each member sees its own shuffle of the data, as in B-Pref.

use pbrl_sim::rng::SimRng;
use tch::{Device, Kind, Tensor};

use crate::agent::adam::Adam;
use crate::agent::nn::{Activation, EnsembleMlp, MlpSpec, Output};
use crate::io::checkpoint::{Section, Stateful};
use crate::preference::buffer::PreferenceBuffer;
use crate::preference::segments::Segment;

/// The reward ensemble's shape and training (B-Pref: 3 members of 3×256, Adam 3e-4, batch 128).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RewardConfig {
    /// Networks in the ensemble (B-Pref 3; QPA and PPE 1, from run_QPA.sh).
    pub members: i64,
    /// Hidden units per layer and hidden layers of each network (3×256).
    pub hidden: i64,
    pub depth: usize,
    /// Adam learning rate (3e-4).
    pub lr: f64,
    /// Labelled pairs per minibatch (128).
    pub batch: usize,
}

impl RewardConfig {
    /// This section's problems, each as "key = value: must be …".
    pub fn validate(&self, errs: &mut Vec<String>) {
        let mut need = |ok: bool, key: &str, value: String, allowed: &str| {
            crate::error::need(errs, ok, key, value, allowed)
        };
        need(
            self.members >= 1,
            "reward.members",
            self.members.to_string(),
            ">= 1 (B-Pref: 3; QPA and PPE: 1)",
        );
        need(
            self.hidden >= 1,
            "reward.hidden",
            self.hidden.to_string(),
            ">= 1",
        );
        need(
            self.depth >= 1,
            "reward.depth",
            self.depth.to_string(),
            ">= 1",
        );
        need(
            self.lr > 0.0 && self.lr < 1.0,
            "reward.lr",
            self.lr.to_string(),
            "in (0, 1) (B-Pref: 3e-4)",
        );
        need(
            self.batch >= 1,
            "reward.batch",
            self.batch.to_string(),
            ">= 1",
        );
    }
}

impl Default for RewardConfig {
    fn default() -> Self {
        RewardConfig {
            members: 3,
            hidden: 256,
            depth: 3,
            lr: 3e-4,
            batch: 128,
        }
    }
}

/// What r̂'s semi-supervised training takes from SURF's settings (`methods::surf`): crop
/// lengths, the unlabelled minibatch as a multiple of the labelled one, the pseudo-label
/// confidence threshold and loss weight, and the steps left out at each end of a segment where
/// pseudo-labels are taken.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PseudoLabels {
    pub crop_min: usize,
    pub crop_max: usize,
    pub unlabelled_ratio: usize,
    pub threshold: f64,
    pub weight: f64,
    pub window: usize,
}

impl PseudoLabels {
    /// The judged window `(start, len)` of a `segment`-step segment: all but `window` steps at
    /// each end (at least one step is judged).
    pub fn judged_window(&self, segment: usize) -> (usize, usize) {
        let w = self.window.min(segment.saturating_sub(1) / 2);
        (w, segment - 2 * w)
    }
}

/// The unlabelled side of one semi-supervised training call: the stored unlabelled pairs (their
/// `label` field is unused), the settings, and the minibatch steps per labelled pair over the
/// batch where this schedule replaces epochs.
pub struct SemiSupervised<'a> {
    pub unlabelled: &'a PreferenceBuffer,
    pub config: PseudoLabels,
    pub reward_update: usize,
}

pub struct RewardEnsemble {
    pub config: RewardConfig,
    pub net: EnsembleMlp,
    opt: Adam,
    input: i64,
    device: Device,
    /// Minibatch steps taken since this model was made (a diagnostic for benchmarks; not in the
    /// checkpoint).
    pub steps_taken: u64,
}

/// `[E, B, 2, T, D]` segments of a minibatch per member, a 0/1 mask `[E, B, 2, T]` of the steps
/// that count (all of them, or a crop), and targets `[E, B]` = P(τ1 ≻ τ0).
pub struct PairBatch {
    pub x: Tensor,
    pub mask: Tensor,
    pub target: Tensor,
}

/// QPA's minibatch: whole segments `[E, B, 2, T, D]`, `τ` crop masks `[E, B, τ, 2, T]` and
/// targets `[E, B, 1]` = P(τ1 ≻ τ0).
pub struct CropBatch {
    pub x: Tensor,
    pub mask: Tensor,
    pub target: Tensor,
}

/// One view of labelled pair `pair`: steps `[start0, start0 + len)` of τ0 and
/// `[start1, start1 + len)` of τ1 (the whole segments unless augmented).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PairView {
    pub pair: usize,
    pub len: usize,
    pub start0: usize,
    pub start1: usize,
}

/// Every pair, uncropped.
pub fn full_views(prefs: &PreferenceBuffer) -> Vec<PairView> {
    (0..prefs.len())
        .map(|i| PairView {
            pair: i,
            len: prefs.pairs[i].first.len(),
            start0: 0,
            start1: 0,
        })
        .collect()
}

/// SURF's pseudo-labels from segment-return logits `[E, B, 2]`: CE against the argmax label
/// `[E, B]` (gradient through the logits) and the 0/1 mask of pairs whose max softmax
/// probability is ≥ `threshold` (no gradient).
pub fn pseudo_label_terms(logits: &Tensor, threshold: f64) -> (Tensor, Tensor) {
    pseudo_label_terms_judged(logits, logits, threshold)
}

/// [`pseudo_label_terms`] with the labels and the mask from `judge` `[E, B, 2]` (no gradient)
/// and the cross-entropy on `logits`.
pub fn pseudo_label_terms_judged(
    logits: &Tensor,
    judge: &Tensor,
    threshold: f64,
) -> (Tensor, Tensor) {
    let logp = logits.log_softmax(-1, Kind::Float);
    let (pmax, arg) = judge
        .detach()
        .log_softmax(-1, Kind::Float)
        .exp()
        .max_dim(-1, false);
    let mask = pmax.ge(threshold).to_kind(Kind::Float);
    let ce = -logp.gather(-1, &arg.unsqueeze(-1), false).squeeze_dim(-1);
    (ce, mask)
}

/// A SURF crop of pair `pair` (segments of length `t`): one length in [crop_min, crop_max],
/// an independent start per segment.
pub fn crop_view(pair: usize, t: usize, c: &PseudoLabels, rng: &mut SimRng) -> PairView {
    crop_between(pair, t, c.crop_min, c.crop_max, rng)
}

/// A crop of pair `pair` (segments of length `t`): one length uniform in [min_len, max_len] (at
/// most `t`), shared by both segments, an independent start per segment (SURF's and QPA's).
fn crop_between(
    pair: usize,
    t: usize,
    min_len: usize,
    max_len: usize,
    rng: &mut SimRng,
) -> PairView {
    let (lo, hi) = (min_len.min(t), max_len.min(t));
    let len = lo + ((rng.unit() * (hi - lo + 1) as f64) as usize).min(hi - lo);
    let mut start = || ((rng.unit() * (t - len + 1) as f64) as usize).min(t - len);
    let start0 = start();
    let start1 = start();
    PairView {
        pair,
        len,
        start0,
        start1,
    }
}

/// QPA's reward-learning augmentation (Table 13): every labelled pair is cropped `tau` times
/// at each training step, each copy to a length uniform in [min_len, max_len] (at most the
/// segment length) with an independent start per segment.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Augmentation {
    pub tau: usize,
    pub min_len: usize,
    pub max_len: usize,
}

impl RewardEnsemble {
    pub fn new(config: RewardConfig, obs_dim: usize, act_dim: usize, device: Device) -> Self {
        let input = (obs_dim + act_dim) as i64;
        let spec = MlpSpec {
            members: config.members,
            input,
            hidden: config.hidden,
            depth: config.depth,
            output: 1,
            activation: Activation::LeakyRelu,
            out: Output::Tanh,
            init: crate::agent::nn::LinearInit::TorchDefault,
        };
        let net = EnsembleMlp::new(&spec, device);
        let opt = Adam::new(&net.parameters(), config.lr, 0.9, 0.999);
        RewardEnsemble {
            config,
            net,
            opt,
            input,
            device,
            steps_taken: 0,
        }
    }

    /// Segment-return logits `[E, B, 2]` for `x` `[E, B, 2, T, D]`.
    fn logits(&self, x: &Tensor, mask: Option<&Tensor>) -> Tensor {
        let r = self.step_rewards(x);
        let r = match mask {
            Some(m) => r * m,
            None => r,
        };
        r.sum_dim_intlist(-1, false, Kind::Float)
    }

    /// r̂ of every step `[E, B, 2, T]` for `x` `[E, B, 2, T, D]`.
    fn step_rewards(&self, x: &Tensor) -> Tensor {
        let s = x.size();
        let (e, b, t) = (s[0], s[1], s[3]);
        self.net
            .forward(&x.reshape([e, b * 2 * t, self.input]))
            .reshape([e, b, 2, t])
    }

    /// Σ over members of the mean cross-entropy, and the number of correct non-equal predictions.
    pub fn loss(&self, batch: &PairBatch) -> (Tensor, Tensor) {
        self.loss_against(batch, &batch.target)
    }

    /// [`RewardEnsemble::loss`] with the cross-entropy taken against `target` `[E, B]` (P(τ1 ≻
    /// τ0) per pair, e.g. smoothed labels) instead of the batch's labels; the predictions are
    /// still counted against the labels.
    pub fn loss_against(&self, batch: &PairBatch, target: &Tensor) -> (Tensor, Tensor) {
        let logp = self
            .logits(&batch.x, Some(&batch.mask))
            .log_softmax(-1, Kind::Float); // [E, B, 2]
        let t1 = target.unsqueeze(-1);
        let target = Tensor::cat(&[1.0 - &t1, t1.shallow_clone()], -1);
        let ce = -(target * &logp).sum_dim_intlist(-1, false, Kind::Float); // [E, B]
        let loss = ce.mean_dim(-1, false, Kind::Float).sum(Kind::Float);
        let predicted_second = logp
            .select(-1, 1)
            .gt_tensor(&logp.select(-1, 0))
            .to_kind(Kind::Float);
        let decided = batch.target.ne(0.5).to_kind(Kind::Float);
        let correct = (predicted_second
            .eq_tensor(&batch.target)
            .to_kind(Kind::Float)
            * decided)
            .sum(Kind::Float);
        (loss, correct)
    }

    /// SURF's pseudo-label term, Σ over members of mean(mask · CE(argmax p)) with mask =
    /// max(p, 1 − p) ≥ `threshold`: the cross-entropy on the batch's crops, p (without gradient)
    /// from the steps `judged` marks `[E, B, 2, T]` (SURF: the central 50), or from the same
    /// crops without it. Also the share of pairs that passed the threshold.
    pub fn pseudo_label_loss(
        &self,
        batch: &PairBatch,
        judged: Option<&Tensor>,
        threshold: f64,
    ) -> (Tensor, f64) {
        let r = self.step_rewards(&batch.x);
        let logits = (&r * &batch.mask).sum_dim_intlist(-1, false, Kind::Float); // [E, B, 2]
        let (ce, mask) = match judged {
            Some(m) => {
                let judge = (r.detach() * m).sum_dim_intlist(-1, false, Kind::Float);
                pseudo_label_terms_judged(&logits, &judge, threshold)
            }
            None => pseudo_label_terms(&logits, threshold),
        };
        let loss = (ce * &mask)
            .mean_dim(-1, false, Kind::Float)
            .sum(Kind::Float);
        (loss, mask.mean(Kind::Float).double_value(&[]))
    }

    /// The minibatch of views `views[e]` for each member `e`.
    pub fn pair_batch(&self, prefs: &PreferenceBuffer, views: &[Vec<PairView>]) -> PairBatch {
        let (e, b) = (views.len() as i64, views[0].len() as i64);
        let t = prefs.pairs[views[0][0].pair].first.len();
        let mut x = Vec::with_capacity((e * b) as usize * 2 * t * self.input as usize);
        let mut mask = Vec::with_capacity((e * b) as usize * 2 * t);
        let mut target = Vec::with_capacity((e * b) as usize);
        for member in views {
            for v in member {
                let p = &prefs.pairs[v.pair];
                p.first.append_features(&mut x);
                p.second.append_features(&mut x);
                for start in [v.start0, v.start1] {
                    mask.extend((0..t).map(|i| {
                        if i >= start && i < start + v.len {
                            1.0f32
                        } else {
                            0.0
                        }
                    }));
                }
                target.push(p.label.target());
            }
        }
        let t = t as i64;
        PairBatch {
            x: Tensor::from_slice(&x)
                .view([e, b, 2, t, self.input])
                .to_device(self.device),
            mask: Tensor::from_slice(&mask)
                .view([e, b, 2, t])
                .to_device(self.device),
            target: Tensor::from_slice(&target)
                .view([e, b])
                .to_device(self.device),
        }
    }

    /// One optimiser step on the minibatch; returns (correct, decided) counts for accuracy.
    /// With SURF, an unlabelled minibatch (the pairs `picks[e]` for member `e`, freshly
    /// cropped) adds its pseudo-label term.
    fn step(
        &mut self,
        prefs: &PreferenceBuffer,
        views: &[Vec<PairView>],
        ssl: Option<(&SemiSupervised, &[Vec<usize>], &mut SimRng)>,
    ) -> (f64, usize) {
        let batch = self.pair_batch(prefs, views);
        let (mut loss, c) = self.loss(&batch);
        if let Some((ssl, picks, rng)) = ssl {
            loss += self.unlabelled_term(ssl, picks, rng);
        }
        self.optimise(loss);
        let decided = views
            .iter()
            .flatten()
            .filter(|v| prefs.pairs[v.pair].label != crate::preference::buffer::Label::Equal)
            .count();
        (c.double_value(&[]), decided)
    }

    /// SURF's weighted pseudo-label term on the unlabelled pairs `picks[e]` for member `e`
    /// (freshly cropped, judged on the central window); zero without picks.
    fn unlabelled_term(
        &self,
        ssl: &SemiSupervised,
        picks: &[Vec<usize>],
        rng: &mut SimRng,
    ) -> Tensor {
        let u = ssl.unlabelled;
        if picks.first().is_none_or(Vec::is_empty) {
            return Tensor::zeros([], (Kind::Float, self.device));
        }
        let (members, n) = (picks.len(), picks[0].len());
        let uviews: Vec<Vec<PairView>> = picks
            .iter()
            .map(|p| {
                p.iter()
                    .map(|&i| crop_view(i, u.pairs[i].first.len(), &ssl.config, rng))
                    .collect()
            })
            .collect();
        let ubatch = self.pair_batch(u, &uviews);
        let t = u.pairs[uviews[0][0].pair].first.len();
        let (start, len) = ssl.config.judged_window(t);
        let row: Vec<f32> = (0..t)
            .map(|k| f32::from(u8::from(k >= start && k < start + len)))
            .collect();
        let judged = Tensor::from_slice(&row)
            .view([1, 1, 1, t as i64])
            .expand([members as i64, n as i64, 2, t as i64], false)
            .to_device(self.device);
        let (pseudo, _) = self.pseudo_label_loss(&ubatch, Some(&judged), ssl.config.threshold);
        pseudo * ssl.config.weight
    }

    /// One Adam step on `loss` (counted in `steps_taken`).
    pub fn optimise(&mut self, loss: Tensor) {
        self.steps_taken += 1;
        let params = self.net.parameters();
        Adam::zero_grad(&params);
        loss.backward();
        self.opt.step(&params);
    }

    /// QPA's reward training (`train_reward_iter` in its `reward_model.py`): up to `steps`
    /// minibatch steps of `batch` labelled pairs in [`RewardEnsemble::train_by_cursor`]'s order.
    /// Every pair of a minibatch is cropped `crop.tau` times afresh at every step, and the loss
    /// is the cross-entropy over all B·τ crops, from one forward pass over the whole segments.
    /// Stops once the accuracy over every crop seen so far reaches `stop_at`; returns it.
    pub fn train_augmented(
        &mut self,
        prefs: &PreferenceBuffer,
        crop: Augmentation,
        steps: usize,
        stop_at: f64,
        ssl: Option<&SemiSupervised>,
        rng: &mut SimRng,
    ) -> f64 {
        let mut unlabelled = ssl.map(|s| self.unlabelled_cursor(s, rng));
        self.train_by_cursor(prefs.len(), steps, stop_at, rng, |m, pairs, rng| {
            let picks = unlabelled.as_ref().map(Cursor::batch);
            let ssl_picks = ssl.zip(picks.as_deref());
            let counts = m.augmented_step(prefs, pairs, crop, ssl_picks, rng);
            if let Some(c) = unlabelled.as_mut() {
                c.advance(rng);
            }
            counts
        })
    }

    /// SURF's reward training (`semi_train_reward` in its `reward_model_semi_dataaug.py`):
    /// `steps` minibatch steps of `batch` labelled pairs in [`RewardEnsemble::train_by_cursor`]'s
    /// order, every pair cropped afresh at every step, plus the pseudo-label term on
    /// `unlabelled_ratio` × `batch` unlabelled pairs per member in the same order (a cursor of
    /// their own, as SURF's `u_total_batch_index`); no accuracy stop. Returns the accuracy over
    /// every crop seen.
    pub fn train_surf(
        &mut self,
        prefs: &PreferenceBuffer,
        steps: usize,
        ssl: &SemiSupervised,
        rng: &mut SimRng,
    ) -> f64 {
        let mut unlabelled = self.unlabelled_cursor(ssl, rng);
        self.train_by_cursor(prefs.len(), steps, f64::INFINITY, rng, |m, pairs, rng| {
            let views: Vec<Vec<PairView>> = pairs
                .iter()
                .map(|p| {
                    p.iter()
                        .map(|&i| crop_view(i, prefs.pairs[i].first.len(), &ssl.config, rng))
                        .collect()
                })
                .collect();
            let picks = unlabelled.batch();
            let counts = m.step(prefs, &views, Some((ssl, &picks, &mut *rng)));
            unlabelled.advance(rng);
            counts
        })
    }

    /// The unlabelled pairs' minibatch order: `unlabelled_ratio` × `batch` per step.
    fn unlabelled_cursor(&self, ssl: &SemiSupervised, rng: &mut SimRng) -> Cursor {
        let batch = self.config.batch * ssl.config.unlabelled_ratio;
        Cursor::new(
            ssl.unlabelled.len(),
            self.config.members as usize,
            batch,
            rng,
        )
    }

    /// Up to `steps` minibatch steps over `n` labelled pairs in a [`Cursor`]'s order. `step`
    /// trains on `pairs[e]` for member `e` and returns (correct, decided); training stops once
    /// the accuracy so far reaches `stop_at`. Returns that accuracy (1 when nothing was
    /// decided, 0 without pairs).
    fn train_by_cursor(
        &mut self,
        n: usize,
        steps: usize,
        stop_at: f64,
        rng: &mut SimRng,
        mut step: impl FnMut(&mut Self, &[&[usize]], &mut SimRng) -> (f64, usize),
    ) -> f64 {
        if n == 0 {
            return 0.0;
        }
        let mut cursor = Cursor::new(n, self.config.members as usize, self.config.batch, rng);
        let (mut correct, mut decided) = (0.0, 0usize);
        for _ in 0..steps {
            let mb = cursor.batch();
            let mb: Vec<&[usize]> = mb.iter().map(Vec::as_slice).collect();
            let (c, d) = step(self, &mb, rng);
            cursor.advance(rng);
            correct += c;
            decided += d;
            if decided > 0 && correct / decided as f64 >= stop_at {
                break;
            }
        }
        if decided == 0 {
            1.0
        } else {
            correct / decided as f64
        }
    }

    /// One step of [`RewardEnsemble::train_augmented`] on pairs `pairs[e]` for member `e`;
    /// returns (correct, decided) over the crops.
    fn augmented_step(
        &mut self,
        prefs: &PreferenceBuffer,
        pairs: &[&[usize]],
        crop: Augmentation,
        ssl: Option<(&SemiSupervised, &[Vec<usize>])>,
        rng: &mut SimRng,
    ) -> (f64, usize) {
        let (batch, decided) = self.crop_batch(prefs, pairs, crop, rng);
        let (mut loss, correct) = self.crop_loss(&batch);
        if let Some((ssl, picks)) = ssl {
            loss += self.unlabelled_term(ssl, picks, rng);
        }
        self.optimise(loss);
        (correct.double_value(&[]), decided)
    }

    /// The whole segments of `pairs[e]` for member `e` and `crop.tau` fresh crop masks of each
    /// pair, with the number of crops of non-equal pairs.
    pub fn crop_batch(
        &self,
        prefs: &PreferenceBuffer,
        pairs: &[&[usize]],
        crop: Augmentation,
        rng: &mut SimRng,
    ) -> (CropBatch, usize) {
        let (e, b, tau) = (pairs.len() as i64, pairs[0].len() as i64, crop.tau as i64);
        let t = prefs.pairs[pairs[0][0]].first.len();
        let mut x = Vec::with_capacity((e * b) as usize * 2 * t * self.input as usize);
        let mut mask = Vec::with_capacity((e * b * tau) as usize * 2 * t);
        let mut target = Vec::with_capacity((e * b) as usize);
        let mut decided = 0;
        for member in pairs {
            for &i in *member {
                let p = &prefs.pairs[i];
                p.first.append_features(&mut x);
                p.second.append_features(&mut x);
                target.push(p.label.target());
                if p.label != crate::preference::buffer::Label::Equal {
                    decided += crop.tau;
                }
                for _ in 0..crop.tau {
                    let v = crop_between(i, t, crop.min_len, crop.max_len, rng);
                    for s in [v.start0, v.start1] {
                        mask.extend((0..t).map(|k| f32::from(u8::from(k >= s && k < s + v.len))));
                    }
                }
            }
        }
        let t = t as i64;
        let batch = CropBatch {
            x: Tensor::from_slice(&x)
                .view([e, b, 2, t, self.input])
                .to_device(self.device),
            mask: Tensor::from_slice(&mask)
                .view([e, b, tau, 2, t])
                .to_device(self.device),
            target: Tensor::from_slice(&target)
                .view([e, b, 1])
                .to_device(self.device),
        };
        (batch, decided)
    }

    /// Σ over members of the mean cross-entropy over every crop, and the number of crops of
    /// non-equal pairs predicted right.
    pub fn crop_loss(&self, batch: &CropBatch) -> (Tensor, Tensor) {
        let s = batch.x.size();
        let (e, b, t) = (s[0], s[1], s[3]);
        let r = self
            .net
            .forward(&batch.x.reshape([e, b * 2 * t, self.input]))
            .reshape([e, b, 1, 2, t]); // r̂ per step, one forward pass for all τ crops
        let logp = (r * &batch.mask)
            .sum_dim_intlist(-1, false, Kind::Float)
            .log_softmax(-1, Kind::Float); // [E, B, τ, 2]
        let (p0, p1) = (logp.select(-1, 0), logp.select(-1, 1)); // [E, B, τ]
        let y = &batch.target;
        let one_minus_y: Tensor = 1.0 - y;
        let ce = (y * &p1 + one_minus_y * &p0).neg();
        let loss = ce
            .reshape([e, -1])
            .mean_dim(-1, false, Kind::Float)
            .sum(Kind::Float);
        let right = p1.gt_tensor(&p0).to_kind(Kind::Float).eq_tensor(y);
        let correct =
            (right.to_kind(Kind::Float) * y.ne(0.5).to_kind(Kind::Float)).sum(Kind::Float);
        (loss, correct)
    }

    /// One pass over `views` in minibatches, each member on its own shuffle (B-Pref's
    /// `train_reward`). Returns the accuracy over the pass (non-equal labels, all members).
    pub fn train_epoch(
        &mut self,
        prefs: &PreferenceBuffer,
        views: &[PairView],
        rng: &mut SimRng,
    ) -> f64 {
        let n = views.len();
        if n == 0 {
            return 0.0;
        }
        let perms: Vec<Vec<usize>> = (0..self.config.members)
            .map(|_| permutation(n, rng))
            .collect();
        let (mut correct, mut decided) = (0.0, 0usize);
        let mut start = 0;
        while start < n {
            let end = (start + self.config.batch).min(n);
            let mb: Vec<Vec<PairView>> = perms
                .iter()
                .map(|p| p[start..end].iter().map(|&i| views[i]).collect())
                .collect();
            let (c, d) = self.step(prefs, &mb, None);
            correct += c;
            decided += d;
            start = end;
        }
        if decided == 0 {
            1.0
        } else {
            correct / decided as f64
        }
    }

    /// r̂(s, a) of every member: `x` `[N, obs+act]` → `[E, N]`.
    pub fn members_reward(&self, x: &Tensor) -> Tensor {
        self.net.forward_shared(x).squeeze_dim(-1)
    }

    /// The reward the agent learns from: the ensemble mean, `[N, obs+act]` → `[N]`.
    pub fn reward(&self, x: &Tensor) -> Tensor {
        self.members_reward(x).mean_dim(0, false, Kind::Float)
    }

    /// Ensemble mean and std (population, over members) of r̂: `[N, obs+act]` → (`[N]`, `[N]`).
    pub fn reward_and_std(&self, x: &Tensor) -> (Tensor, Tensor) {
        let r = self.members_reward(x);
        (
            r.mean_dim(0, false, Kind::Float),
            r.std_correction(0, 0, false),
        )
    }

    /// Per member, P(τ1 ≻ τ0) for each pair: `[E, B]` (no gradient).
    pub fn preference_probability(&self, pairs: &[(&Segment, &Segment)]) -> Tensor {
        tch::no_grad(|| {
            let t = pairs[0].0.len() as i64;
            let b = pairs.len() as i64;
            let mut x = Vec::with_capacity((b * 2 * t * self.input) as usize);
            for (a, c) in pairs {
                a.append_features(&mut x);
                c.append_features(&mut x);
            }
            let x = Tensor::from_slice(&x)
                .view([1, b, 2, t, self.input])
                .to_device(self.device);
            let e = self.config.members;
            let x = x.expand([e, b, 2, t, self.input], false);
            self.logits(&x, None).softmax(-1, Kind::Float).select(-1, 1)
        })
    }

    pub fn named_tensors(&self) -> Vec<(String, Tensor)> {
        let mut v = self.net.named("reward");
        v.extend(self.opt.named("adam_reward"));
        v
    }

    pub fn adam_step(&self) -> i64 {
        self.opt.step
    }

    pub fn set_adam_step(&mut self, step: i64) {
        self.opt.step = step;
    }
}

/// Minibatches in QPA's and SURF's order (`shuffle_dataset` and a start index): each member on
/// its own shuffle of the `n` items, one cursor for all, `batch` items a step (fewer at the end
/// of a pass), every member reshuffled once a pass ends.
struct Cursor {
    perms: Vec<Vec<usize>>,
    start: usize,
    n: usize,
    batch: usize,
}

impl Cursor {
    fn new(n: usize, members: usize, batch: usize, rng: &mut SimRng) -> Self {
        Cursor {
            perms: (0..members).map(|_| permutation(n, rng)).collect(),
            start: 0,
            n,
            batch,
        }
    }

    /// The current minibatch, one list per member (empty lists when there are no items).
    fn batch(&self) -> Vec<Vec<usize>> {
        let end = (self.start + self.batch).min(self.n);
        self.perms
            .iter()
            .map(|p| p[self.start..end].to_vec())
            .collect()
    }

    /// Moves past the current minibatch, reshuffling when that ends a pass (after the step
    /// that used it, as the reference code does).
    fn advance(&mut self, rng: &mut SimRng) {
        self.start = (self.start + self.batch).min(self.n);
        if self.start == self.n {
            let members = self.perms.len();
            self.perms = (0..members).map(|_| permutation(self.n, rng)).collect();
            self.start = 0;
        }
    }
}

/// A uniformly random permutation of 0..n (Fisher-Yates).
pub fn permutation(n: usize, rng: &mut SimRng) -> Vec<usize> {
    let mut p: Vec<usize> = (0..n).collect();
    for i in (1..n).rev() {
        let j = ((rng.unit() * (i + 1) as f64) as usize).min(i);
        p.swap(i, j);
    }
    p
}

/// The reward model's checkpoint section: the ensemble and its Adam moments as tensors, Adam's
/// step as JSON.
impl Stateful for RewardEnsemble {
    fn save(&self) -> Result<Section, String> {
        Ok(Section {
            tensors: self.named_tensors(),
            ..Section::of_json(&self.opt.step)?
        })
    }

    fn restore(&mut self, section: Section) -> Result<(), String> {
        self.opt.step = section.json_as()?;
        section.copy_tensors_into(&self.named_tensors())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::preference::buffer::Label;

    fn seg(obs: &[f32]) -> Segment {
        Segment {
            obs_dim: 1,
            act_dim: 1,
            obs: obs.to_vec(),
            act: vec![0.0; obs.len()],
            hidden: Vec::new(),
            states: Vec::new(),
        }
    }

    #[test]
    fn bradley_terry_loss_matches_a_hand_computation() {
        tch::manual_seed(0);
        let cfg = RewardConfig {
            members: 2,
            hidden: 8,
            depth: 1,
            lr: 1e-3,
            batch: 4,
        };
        let model = RewardEnsemble::new(cfg, 1, 1, Device::Cpu);
        let mut prefs = PreferenceBuffer::default();
        prefs.push(seg(&[0.1, 0.2]), seg(&[0.3, -0.4]), Label::Second);
        prefs.push(seg(&[0.5, 0.6]), seg(&[-0.7, 0.8]), Label::Equal);
        let v = full_views(&prefs);
        let batch = model.pair_batch(&prefs, &[vec![v[0], v[1]], vec![v[1], v[0]]]);
        let (loss, _) = model.loss(&batch);

        // By hand: per member, returns R0, R1 of each pair from r̂ of each step.
        let mut expected = 0.0;
        for (member, order) in [(0i64, [0usize, 1]), (1, [1, 0])] {
            let mut ce = 0.0;
            for &i in &order {
                let p = &prefs.pairs[i];
                let ret = |s: &Segment| -> f64 {
                    let x = Tensor::from_slice(&s.features()).view([s.len() as i64, 2]);
                    model
                        .members_reward(&x)
                        .get(member)
                        .sum(Kind::Float)
                        .double_value(&[])
                };
                let (r0, r1) = (ret(&p.first), ret(&p.second));
                let p1 = r1.exp() / (r0.exp() + r1.exp());
                let y = p.label.target() as f64;
                ce += -(y * p1.ln() + (1.0 - y) * (1.0 - p1).ln());
            }
            expected += ce / 2.0;
        }
        assert!(
            (loss.double_value(&[]) - expected).abs() < 1e-5,
            "{} vs {expected}",
            loss.double_value(&[])
        );
    }

    #[test]
    fn qpa_crops_are_fresh_35_to_45_per_copy_and_the_loss_sums_only_over_them() {
        tch::manual_seed(4);
        let cfg = RewardConfig {
            members: 1,
            hidden: 8,
            depth: 1,
            lr: 1e-3,
            batch: 4,
        };
        let model = RewardEnsemble::new(cfg, 1, 1, Device::Cpu);
        let mut prefs = PreferenceBuffer::default();
        let obs: Vec<f32> = (0..50).map(|t| (t as f32 * 0.1).sin()).collect();
        let neg: Vec<f32> = obs.iter().map(|x| -x).collect();
        prefs.push(seg(&obs), seg(&neg), Label::First);
        prefs.push(seg(&neg), seg(&obs), Label::Second);
        let crop = Augmentation {
            tau: 20,
            min_len: 35,
            max_len: 45,
        };
        let mut rng = SimRng::seed_from(5);
        let (batch, decided) = model.crop_batch(&prefs, &[&[0, 1]], crop, &mut rng);
        assert_eq!(decided, 40, "20 crops of each of the two decided pairs");
        let mask: Vec<f32> = Vec::try_from(&batch.mask.view([-1])).unwrap();
        let rows: Vec<&[f32]> = mask.chunks(50).collect(); // [pair][copy][segment] rows of T
        assert_eq!(rows.len(), 2 * 20 * 2);
        let span = |r: &[f32]| {
            let start = r.iter().position(|&m| m == 1.0).unwrap();
            let len = r.iter().filter(|&&m| m == 1.0).count();
            assert!(r[start..start + len].iter().all(|&m| m == 1.0), "one run");
            (start, len)
        };
        let (mut lens, mut differ) = (std::collections::BTreeSet::new(), 0);
        for copy in rows.chunks(2) {
            let ((s0, l0), (s1, l1)) = (span(copy[0]), span(copy[1]));
            assert_eq!(l0, l1, "one length per copy, for both segments");
            assert!((35..=45).contains(&l0) && s0 + l0 <= 50 && s1 + l1 <= 50);
            lens.insert(l0);
            differ += usize::from(s0 != s1);
        }
        assert!(lens.len() > 3, "lengths vary: {lens:?}");
        assert!(differ > 30, "a start per segment ({differ} of 40 differ)");
        let (again, _) = model.crop_batch(&prefs, &[&[0, 1]], crop, &mut rng);
        assert!(!again.mask.equal(&batch.mask), "every step crops afresh");

        // By hand: CE of each crop from r̂ summed over the crop's steps, mean over B·τ.
        let (loss, correct) = model.crop_loss(&batch);
        let mut expected = 0.0;
        let mut right = 0.0;
        for (k, copy) in rows.chunks(2).enumerate() {
            let p = &prefs.pairs[k / 20];
            let ret = |s: &Segment, (start, len): (usize, usize)| -> f64 {
                let c = s.crop(start, len);
                let x = Tensor::from_slice(&c.features()).view([len as i64, 2]);
                model.members_reward(&x).sum(Kind::Float).double_value(&[])
            };
            let (r0, r1) = (ret(&p.first, span(copy[0])), ret(&p.second, span(copy[1])));
            let p1 = r1.exp() / (r0.exp() + r1.exp());
            let y = p.label.target() as f64;
            expected += -(y * p1.ln() + (1.0 - y) * (1.0 - p1).ln()) / 40.0;
            right += f64::from(u8::from((r1 > r0) == (y == 1.0)));
        }
        assert!(
            (loss.double_value(&[]) - expected).abs() < 1e-5,
            "{} vs {expected}",
            loss.double_value(&[])
        );
        assert_eq!(correct.double_value(&[]), right);
    }

    /// The minibatch order of QPA's and SURF's labelled pairs and of SURF's unlabelled ones:
    /// per member a permutation walked `batch` at a time (the last minibatch of a pass shorter),
    /// a fresh permutation per member once a pass ends.
    #[test]
    fn cursor_walks_each_members_shuffle_then_reshuffles() {
        let mut rng = SimRng::seed_from(4);
        let mut c = Cursor::new(10, 2, 4, &mut rng);
        let mut passes = vec![Vec::new(), Vec::new()];
        let mut sizes = Vec::new();
        for _ in 0..3 {
            let mb = c.batch();
            sizes.push(mb[0].len());
            for (e, m) in mb.into_iter().enumerate() {
                passes[e].extend(m);
            }
            c.advance(&mut rng);
        }
        assert_eq!(sizes, [4, 4, 2]);
        for p in &passes {
            let mut sorted = p.clone();
            sorted.sort_unstable();
            assert_eq!(
                sorted,
                (0..10).collect::<Vec<_>>(),
                "one pass holds each item once"
            );
        }
        assert_ne!(passes[0], passes[1], "each member has its own shuffle");
        let next = c.batch();
        assert_eq!(
            next[0].len(),
            4,
            "a new pass starts after the short minibatch"
        );
        let empty = Cursor::new(0, 1, 4, &mut rng);
        assert!(empty.batch()[0].is_empty());
    }

    #[test]
    fn qpa_training_steps_stop_at_the_accuracy_target_or_the_step_budget() {
        tch::manual_seed(3);
        let cfg = RewardConfig {
            members: 1,
            hidden: 32,
            depth: 2,
            lr: 3e-3,
            batch: 16,
        };
        let crop = Augmentation {
            tau: 4,
            min_len: 3,
            max_len: 5,
        };
        let mut rng = SimRng::seed_from(8);
        let mut prefs = PreferenceBuffer::default();
        for _ in 0..40 {
            // Constant segments, so that every crop of the second returns more.
            let level = rng.uniform(-1.0, 1.0) as f32;
            let a = vec![level; 6];
            let b = vec![level + 0.5; 6];
            prefs.push(seg(&a), seg(&b), Label::Second);
        }
        let mut model = RewardEnsemble::new(cfg, 1, 1, Device::Cpu);
        model.train_augmented(&prefs, crop, 7, 2.0, None, &mut rng);
        assert_eq!(
            model.steps_taken, 7,
            "an unreachable target: every step of the budget"
        );
        let mut model = RewardEnsemble::new(cfg, 1, 1, Device::Cpu);
        let acc = model.train_augmented(&prefs, crop, 5000, 0.9, None, &mut rng);
        assert!(acc >= 0.9, "accuracy {acc}");
        assert!(
            model.steps_taken < 5000,
            "stopped at the target after {} steps",
            model.steps_taken
        );
    }

    #[test]
    fn surf_pseudo_labels_keep_only_confident_pairs_with_their_argmax() {
        // softmax([0, 5]) = 0.9933 ≥ 0.99; [0, 4] gives 0.982 < 0.99; [7, 0] gives 0.99909.
        let logits =
            Tensor::from_slice(&[0.0f32, 5.0, 0.0, 4.0, 7.0, 0.0, 4.6, 0.0]).view([1, 4, 2]);
        let (ce, mask) = pseudo_label_terms(&logits, 0.99);
        let mask: Vec<f32> = Vec::try_from(&mask.view([-1])).unwrap();
        assert_eq!(
            mask,
            vec![1.0, 0.0, 1.0, 1.0],
            "softmax(4.6) = 0.99005 passes too"
        );
        let ce: Vec<f32> = Vec::try_from(&ce.view([-1])).unwrap();
        let want = |z: f32| (1.0 + (-z).exp()).ln(); // −log σ(z) for the winning logit margin
        for (c, z) in ce.iter().zip([5.0, 4.0, 7.0, 4.6]) {
            assert!((c - want(z)).abs() < 1e-5, "{c} vs {}", want(z));
        }
        let (_, strict) = pseudo_label_terms(&logits, 0.999);
        let strict: Vec<f32> = Vec::try_from(&strict.view([-1])).unwrap();
        assert_eq!(strict, vec![0.0, 0.0, 1.0, 0.0]);
    }

    #[test]
    fn surf_crops_are_45_to_55_with_independent_starts() {
        let mut prefs = PreferenceBuffer::default();
        let s60 = seg(&vec![0.0; 60]);
        prefs.push(s60.clone(), s60, Label::First);
        let c = crate::methods::surf::settings::SurfConfig::default().pseudo_labels();
        let mut rng = SimRng::seed_from(4);
        let mut lens = std::collections::BTreeSet::new();
        let mut differ = 0;
        for _ in 0..2000 {
            let v = crop_view(0, 60, &c, &mut rng);
            assert!((45..=55).contains(&v.len), "{v:?}");
            assert!(v.start0 + v.len <= 60 && v.start1 + v.len <= 60, "{v:?}");
            lens.insert(v.len);
            differ += usize::from(v.start0 != v.start1);
        }
        assert_eq!(lens.len(), 11, "every length 45..=55 occurs");
        assert!(
            differ > 1500,
            "starts drawn per segment ({differ} of 2000 differ)"
        );
    }

    #[test]
    fn training_learns_to_rank_a_simple_reward() {
        tch::manual_seed(1);
        let cfg = RewardConfig {
            members: 3,
            hidden: 32,
            depth: 2,
            lr: 3e-3,
            batch: 16,
        };
        let mut model = RewardEnsemble::new(cfg, 1, 1, Device::Cpu);
        let mut rng = SimRng::seed_from(2);
        // True reward = observation; label by the sum.
        let mut prefs = PreferenceBuffer::default();
        for _ in 0..64 {
            let a: Vec<f32> = (0..5).map(|_| rng.uniform(-1.0, 1.0) as f32).collect();
            let b: Vec<f32> = (0..5).map(|_| rng.uniform(-1.0, 1.0) as f32).collect();
            let label = if a.iter().sum::<f32>() < b.iter().sum::<f32>() {
                Label::Second
            } else {
                Label::First
            };
            prefs.push(seg(&a), seg(&b), label);
        }
        let views = full_views(&prefs);
        let first = model.train_epoch(&prefs, &views, &mut rng);
        let mut acc = first;
        for _ in 0..60 {
            acc = model.train_epoch(&prefs, &views, &mut rng);
        }
        assert!(acc > 0.9 && acc > first, "accuracy {first} -> {acc}");
        let x = Tensor::from_slice(&[-0.8f32, 0.0, 0.8, 0.0]).view([2, 2]);
        let r = Vec::<f32>::try_from(&model.reward(&x)).unwrap();
        assert!(
            r[1] > r[0],
            "higher observation, higher learned reward: {r:?}"
        );
    }

    /// bf16 products (`precision = "bf16"`) must not stop the reward model from fitting: on a
    /// learnable target with 50-step segments (the sums over a segment are where bf16 outputs
    /// broke PyTorch's autocast), held-out pair accuracy stays within 0.05 of f32's.
    #[test]
    fn bf16_products_fit_as_well_as_f32_on_a_learnable_target() {
        let cfg = RewardConfig {
            members: 1,
            hidden: 32,
            depth: 2,
            lr: 3e-3,
            batch: 32,
        };
        let mut data = SimRng::seed_from(4);
        // True reward = sin(3·observation); segments of 50 steps; labels by the sums.
        let mut pair = || {
            let a: Vec<f32> = (0..50).map(|_| data.uniform(-1.0, 1.0) as f32).collect();
            let b: Vec<f32> = (0..50).map(|_| data.uniform(-1.0, 1.0) as f32).collect();
            let ret = |s: &[f32]| s.iter().map(|x| (3.0 * x).sin()).sum::<f32>();
            let label = if ret(&a) < ret(&b) {
                Label::Second
            } else {
                Label::First
            };
            (seg(&a), seg(&b), label)
        };
        let (mut train, mut held_out) = (PreferenceBuffer::default(), Vec::new());
        for _ in 0..96 {
            let (a, b, l) = pair();
            train.push(a, b, l);
        }
        for _ in 0..128 {
            held_out.push(pair());
        }
        let views = full_views(&train);
        let accuracy = |precision: crate::agent::nn::Precision| {
            tch::manual_seed(5);
            let mut model = RewardEnsemble::new(cfg, 1, 1, Device::Cpu);
            model.net.precision = precision;
            let mut rng = SimRng::seed_from(6);
            for _ in 0..60 {
                model.train_epoch(&train, &views, &mut rng);
            }
            let right = held_out
                .iter()
                .filter(|(a, b, l)| {
                    let sum = |s: &Segment| {
                        let x = Tensor::from_slice(&s.obs).view([50, 1]);
                        let x = Tensor::cat(
                            &[&x, &Tensor::zeros([50, 1], (tch::Kind::Float, Device::Cpu))],
                            1,
                        );
                        model.reward(&x).sum(tch::Kind::Float).double_value(&[])
                    };
                    (sum(a) < sum(b)) == (*l == Label::Second)
                })
                .count();
            right as f64 / held_out.len() as f64
        };
        let (f32_acc, bf16_acc) = (
            accuracy(crate::agent::nn::Precision::F32),
            accuracy(crate::agent::nn::Precision::Bf16),
        );
        println!("held-out accuracy: f32 {f32_acc}, bf16 {bf16_acc}");
        assert!(
            f32_acc > 0.8,
            "the target is learnable: f32 held-out accuracy {f32_acc}"
        );
        assert!(
            bf16_acc > f32_acc - 0.05,
            "bf16 held-out accuracy {bf16_acc} against f32's {f32_acc}"
        );
    }
}
