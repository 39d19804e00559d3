//! The replay buffer D: transitions in flat `f32` arrays on the host, sampled uniformly or as
//! QPA's hybrid batch (half uniform, half from the last N episodes), with every stored reward
//! relabelled in place by one batched pass of a reward function.

use pbrl_sim::rng::SimRng;
use tch::{Device, Tensor};

use crate::agent::sac::Batch;
use crate::io::checkpoint::{Section, Stateful};

#[derive(Debug, Clone)]
pub struct ReplayBuffer {
    pub capacity: usize,
    pub obs_dim: usize,
    pub act_dim: usize,
    /// Stored transitions (≤ capacity); the ring's write position is `len % capacity` once full.
    len: usize,
    /// Transitions ever added (the write cursor is `total % capacity`).
    total: usize,
    obs: Vec<f32>,
    action: Vec<f32>,
    reward: Vec<f32>,
    next_obs: Vec<f32>,
    not_done: Vec<f32>,
    /// Episode number of each transition, for "recent episodes" sampling.
    episode: Vec<u64>,
    /// RUNE: the reward ensemble's std of r̂ per transition (relabelled with the reward).
    reward_std: Option<Vec<f32>>,
}

impl ReplayBuffer {
    pub fn new(capacity: usize, obs_dim: usize, act_dim: usize) -> Self {
        ReplayBuffer {
            capacity,
            obs_dim,
            act_dim,
            len: 0,
            total: 0,
            obs: vec![0.0; capacity * obs_dim],
            action: vec![0.0; capacity * act_dim],
            reward: vec![0.0; capacity],
            next_obs: vec![0.0; capacity * obs_dim],
            not_done: vec![0.0; capacity],
            episode: vec![0; capacity],
            reward_std: None,
        }
    }

    /// Keeps a second label per transition, the ensemble's std of r̂ (RUNE's bonus).
    pub fn with_reward_std(mut self) -> Self {
        self.enable_reward_std();
        self
    }

    /// Adds the std column (zeros) to a buffer that has none.
    pub fn enable_reward_std(&mut self) {
        if self.reward_std.is_none() {
            self.reward_std = Some(vec![0.0; self.capacity]);
        }
    }

    pub fn has_reward_std(&self) -> bool {
        self.reward_std.is_some()
    }

    /// Sets the std label of the newest transition.
    pub fn set_last_reward_std(&mut self, std: f32) {
        if let (Some(v), Some(last)) = (self.reward_std.as_mut(), self.total.checked_sub(1)) {
            v[last % self.capacity] = std;
        }
    }

    pub fn reward_std_at(&self, i: usize) -> Option<f32> {
        self.reward_std.as_ref().map(|v| v[i])
    }

    pub fn len(&self) -> usize {
        self.len
    }

    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Adds one transition. `not_done` is 1 unless the episode truly terminated (a time limit
    /// is not a termination: B-Pref's `done_no_max`).
    #[allow(clippy::too_many_arguments)]
    pub fn push(
        &mut self,
        obs: &[f32],
        action: &[f32],
        reward: f32,
        next_obs: &[f32],
        not_done: bool,
        episode: u64,
    ) {
        let i = self.total % self.capacity;
        let (o, a) = (self.obs_dim, self.act_dim);
        self.obs[i * o..(i + 1) * o].copy_from_slice(obs);
        self.action[i * a..(i + 1) * a].copy_from_slice(action);
        self.reward[i] = reward;
        self.next_obs[i * o..(i + 1) * o].copy_from_slice(next_obs);
        self.not_done[i] = if not_done { 1.0 } else { 0.0 };
        self.episode[i] = episode;
        self.total += 1;
        self.len = self.len.max((self.total).min(self.capacity));
    }

    /// `batch` indices drawn uniformly (with replacement) from the stored transitions.
    pub fn sample_uniform(&self, rng: &mut SimRng, batch: usize) -> Vec<usize> {
        (0..batch)
            .map(|_| ((rng.unit() * self.len as f64) as usize).min(self.len - 1))
            .collect()
    }

    /// Indices of the transitions of episodes `>= first_episode`, in storage order.
    pub fn indices_since_episode(&self, first_episode: u64) -> Vec<usize> {
        (0..self.len)
            .filter(|&i| self.episode[i] >= first_episode)
            .collect()
    }

    /// QPA's hybrid batch: `batch − round(ω·batch)` uniform over D, then `round(ω·batch)`
    /// uniform over the transitions added since number `since` (the start of the oldest of the
    /// last N episodes). No index list is built: the recent range is contiguous in the ring.
    pub fn sample_hybrid(
        &self,
        rng: &mut SimRng,
        batch: usize,
        since: usize,
        omega: f64,
    ) -> Vec<usize> {
        let since = since.max(self.total.saturating_sub(self.len));
        let recent = self.total.saturating_sub(since);
        if recent == 0 {
            return self.sample_uniform(rng, batch);
        }
        let n_recent = (omega * batch as f64).round() as usize;
        let mut idx = self.sample_uniform(rng, batch - n_recent);
        idx.extend((0..n_recent).map(|_| {
            let k = ((rng.unit() * recent as f64) as usize).min(recent - 1);
            (since + k) % self.capacity
        }));
        idx
    }

    /// [`ReplayBuffer::batch`] with RUNE's reward r̂ + β·std(r̂) (plain r̂ without a std label).
    pub fn batch_with_bonus(&self, idx: &[usize], device: Device, beta: f64) -> Batch {
        let mut b = self.batch(idx, device);
        if let Some(std) = &self.reward_std {
            let bonus: Vec<f32> = idx.iter().map(|&i| std[i]).collect();
            let bonus = Tensor::from_slice(&bonus)
                .view([idx.len() as i64, 1])
                .to_device(device);
            b.reward += bonus * beta;
        }
        b
    }

    /// Gathers the indexed transitions into tensors on `device`.
    pub fn batch(&self, idx: &[usize], device: Device) -> Batch {
        let (o, a, b) = (self.obs_dim, self.act_dim, idx.len() as i64);
        let gather = |src: &[f32], width: usize| -> Tensor {
            let mut v = Vec::with_capacity(idx.len() * width);
            for &i in idx {
                v.extend_from_slice(&src[i * width..(i + 1) * width]);
            }
            Tensor::from_slice(&v)
                .view([b, width as i64])
                .to_device(device)
        };
        Batch {
            obs: gather(&self.obs, o),
            action: gather(&self.action, a),
            reward: gather(&self.reward, 1),
            next_obs: gather(&self.next_obs, o),
            not_done: gather(&self.not_done, 1),
        }
    }

    /// Replaces every stored reward by `reward_fn(concat(obs, action))`, evaluated in chunks of
    /// `chunk` rows: `reward_fn` maps `[n, obs+act]` to `[n]` or `[n, 1]`.
    pub fn relabel(&mut self, chunk: usize, device: Device, reward_fn: impl Fn(&Tensor) -> Tensor) {
        self.relabel_chunks(chunk, device, |x| (reward_fn(x), None));
    }

    /// Relabels both labels from one pass: `labels_fn` maps `[n, obs+act]` to (r̂ `[n]`,
    /// std `[n]`). Without a std column only r̂ is stored.
    pub fn relabel_with_std(
        &mut self,
        chunk: usize,
        device: Device,
        labels_fn: impl Fn(&Tensor) -> (Tensor, Tensor),
    ) {
        self.relabel_chunks(chunk, device, |x| {
            let (r, sd) = labels_fn(x);
            (r, Some(sd))
        });
    }

    /// The one batched pass both relabels share: r̂ (and, when given and kept, its std) for
    /// every stored (s, a), `chunk` rows at a time.
    fn relabel_chunks(
        &mut self,
        chunk: usize,
        device: Device,
        labels_fn: impl Fn(&Tensor) -> (Tensor, Option<Tensor>),
    ) {
        let (o, a) = (self.obs_dim, self.act_dim);
        let mut start = 0;
        while start < self.len {
            let end = (start + chunk).min(self.len);
            let n = (end - start) as i64;
            let obs = Tensor::from_slice(&self.obs[start * o..end * o]).view([n, o as i64]);
            let act = Tensor::from_slice(&self.action[start * a..end * a]).view([n, a as i64]);
            let x = Tensor::cat(&[obs, act], 1).to_device(device);
            let (r, sd) = tch::no_grad(|| labels_fn(&x));
            let host = |t: Tensor| {
                Vec::<f32>::try_from(&t.to_device(Device::Cpu).reshape([n])).unwrap_or_default()
            };
            let r = host(r);
            self.reward[start..start + r.len()].copy_from_slice(&r);
            if let (Some(v), Some(sd)) = (self.reward_std.as_mut(), sd) {
                let sd = host(sd);
                v[start..start + sd.len()].copy_from_slice(&sd);
            }
            start = end;
        }
    }

    /// The stored observations `[len, obs_dim]`, row-major (the k-NN entropy's buffer).
    pub fn observations(&self) -> &[f32] {
        &self.obs[..self.len * self.obs_dim]
    }

    pub fn reward_at(&self, i: usize) -> f32 {
        self.reward[i]
    }

    pub fn total_added(&self) -> usize {
        self.total
    }

    /// The buffer as bytes for a checkpoint (little-endian; only the filled part).
    pub fn to_bytes(&self) -> Vec<u8> {
        let mut out = Vec::new();
        for v in [
            self.capacity,
            self.obs_dim,
            self.act_dim,
            self.len,
            self.total,
        ] {
            out.extend_from_slice(&(v as u64).to_le_bytes());
        }
        let (n, o, a) = (self.len, self.obs_dim, self.act_dim);
        for (arr, width) in [
            (&self.obs, o),
            (&self.action, a),
            (&self.reward, 1),
            (&self.next_obs, o),
            (&self.not_done, 1),
        ] {
            for x in &arr[..n * width] {
                out.extend_from_slice(&x.to_le_bytes());
            }
        }
        for e in &self.episode[..n] {
            out.extend_from_slice(&e.to_le_bytes());
        }
        if let Some(v) = &self.reward_std {
            for x in &v[..n] {
                out.extend_from_slice(&x.to_le_bytes());
            }
        }
        out
    }

    /// Inverse of [`ReplayBuffer::to_bytes`]; `None` if the bytes are not a buffer of this shape.
    pub fn from_bytes(bytes: &[u8]) -> Option<Self> {
        let mut pos = 0;
        let mut u64_at = |bytes: &[u8]| -> Option<u64> {
            let v = u64::from_le_bytes(bytes.get(pos..pos + 8)?.try_into().ok()?);
            pos += 8;
            Some(v)
        };
        let capacity = u64_at(bytes)? as usize;
        let obs_dim = u64_at(bytes)? as usize;
        let act_dim = u64_at(bytes)? as usize;
        let len = u64_at(bytes)? as usize;
        let total = u64_at(bytes)? as usize;
        if len > capacity || total < len {
            return None;
        }
        let expected = 40 + len * (2 * obs_dim + act_dim + 2) * 4 + len * 8;
        let with_std = bytes.len() == expected + len * 4 && len > 0;
        if bytes.len() != expected && !with_std {
            return None;
        }
        let mut buf = ReplayBuffer::new(capacity, obs_dim, act_dim);
        if with_std {
            buf = buf.with_reward_std();
        }
        buf.len = len;
        buf.total = total;
        let mut p = 40;
        for (arr, width) in [
            (&mut buf.obs, obs_dim),
            (&mut buf.action, act_dim),
            (&mut buf.reward, 1),
            (&mut buf.next_obs, obs_dim),
            (&mut buf.not_done, 1),
        ] {
            for x in arr[..len * width].iter_mut() {
                *x = f32::from_le_bytes(bytes[p..p + 4].try_into().ok()?);
                p += 4;
            }
        }
        for e in buf.episode[..len].iter_mut() {
            *e = u64::from_le_bytes(bytes[p..p + 8].try_into().ok()?);
            p += 8;
        }
        if let Some(v) = buf.reward_std.as_mut() {
            for x in v[..len].iter_mut() {
                *x = f32::from_le_bytes(bytes[p..p + 4].try_into().ok()?);
                p += 4;
            }
        }
        Some(buf)
    }
}

/// The replay buffer's checkpoint section: its filled part as bytes.
impl Stateful for ReplayBuffer {
    fn save(&self) -> Result<Section, String> {
        Ok(Section {
            bytes: self.to_bytes(),
            ..Section::default()
        })
    }

    fn restore(&mut self, section: Section) -> Result<(), String> {
        *self = ReplayBuffer::from_bytes(&section.bytes).ok_or("the replay buffer is malformed")?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn filled(n: usize, cap: usize) -> ReplayBuffer {
        let mut b = ReplayBuffer::new(cap, 2, 1);
        for t in 0..n {
            let x = t as f32;
            b.push(
                &[x, -x],
                &[x / 10.0],
                x,
                &[x + 1.0, -x - 1.0],
                true,
                (t / 10) as u64,
            );
        }
        b
    }

    #[test]
    fn ring_keeps_the_newest_and_round_trips_through_bytes() {
        let b = filled(25, 20);
        assert_eq!(b.len(), 20);
        let rewards: Vec<f32> = (0..20).map(|i| b.reward_at(i)).collect();
        assert!(rewards.contains(&24.0) && !rewards.contains(&4.0));
        let c = ReplayBuffer::from_bytes(&b.to_bytes()).unwrap();
        assert_eq!(c.to_bytes(), b.to_bytes());
        let bytes = b.to_bytes();
        assert!(ReplayBuffer::from_bytes(&bytes[..bytes.len() - 3]).is_none());
    }

    #[test]
    fn hybrid_batch_has_the_split_and_recent_half_is_recent() {
        let b = filled(100, 100);
        let recent = b.indices_since_episode(8); // episodes 8 and 9
        let mut rng = SimRng::seed_from(1);
        let idx = b.sample_hybrid(&mut rng, 64, 80, 0.5);
        assert_eq!(idx.len(), 64);
        assert!(idx[32..].iter().all(|i| recent.contains(i)));
        let old = idx[..32].iter().filter(|i| !recent.contains(i)).count();
        assert!(
            old > 16,
            "the uniform half reaches old episodes too ({old} of 32)"
        );
    }

    #[test]
    fn hybrid_recent_range_follows_the_ring_after_wrapping() {
        // 130 pushes into 100 slots: transitions 120..130 (episode 12) sit at slots 20..30.
        let b = filled(130, 100);
        let mut rng = SimRng::seed_from(2);
        let idx = b.sample_hybrid(&mut rng, 200, 120, 0.5);
        assert!(idx[100..].iter().all(|&i| (20..30).contains(&i)));
        assert!(idx[100..].iter().all(|&i| b.reward_at(i) >= 120.0));
        // A start older than the ring holds is clamped to what is stored.
        let idx = b.sample_hybrid(&mut rng, 10, 0, 1.0);
        assert!(idx.iter().all(|&i| i < 100));
    }

    #[test]
    fn rune_std_labels_are_relabelled_with_the_reward_and_enter_the_batch_as_a_bonus() {
        let mut b = filled(30, 64).with_reward_std();
        b.set_last_reward_std(9.0);
        assert_eq!(b.reward_std_at(29), Some(9.0));
        // A reward model update: both labels come from the new model, in one pass.
        b.relabel_with_std(7, Device::Cpu, |x| {
            (x.select(1, 0) * 2.0, x.select(1, 0) * 0.5 + 1.0)
        });
        for i in 0..30 {
            let t = i as f32;
            assert_eq!(b.reward_at(i), 2.0 * t);
            assert_eq!(b.reward_std_at(i), Some(0.5 * t + 1.0));
        }
        b.relabel_with_std(100, Device::Cpu, |x| {
            (x.select(1, 0) * 0.0, x.select(1, 0) * 0.0 + 3.0)
        });
        assert!(
            (0..30).all(|i| b.reward_std_at(i) == Some(3.0)),
            "recomputed, not kept"
        );
        let batch = b.batch_with_bonus(&[4, 10], Device::Cpu, 0.05);
        let r: Vec<f32> = Vec::try_from(&batch.reward.view([-1])).unwrap();
        assert!(
            r.iter().all(|&v| (v - 0.15).abs() < 1e-6),
            "r̂ + β·std: {r:?}"
        );
        // The std column survives a checkpoint; a buffer without one stays without.
        let c = ReplayBuffer::from_bytes(&b.to_bytes()).unwrap();
        assert_eq!(c.reward_std_at(7), Some(3.0));
        assert!(
            !ReplayBuffer::from_bytes(&filled(30, 64).to_bytes())
                .unwrap()
                .has_reward_std()
        );
    }

    #[test]
    fn relabel_rewrites_every_reward_in_one_pass_per_chunk() {
        let mut b = filled(50, 64);
        b.relabel(16, Device::Cpu, |x| x.select(1, 0) * 2.0 + x.select(1, 2));
        for i in 0..50 {
            let t = i as f32;
            assert!((b.reward_at(i) - (2.0 * t + t / 10.0)).abs() < 1e-5);
        }
    }
}
