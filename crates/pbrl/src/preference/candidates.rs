//! The query-candidate store D^cp: the last `capacity` complete episodes of (s, a) with their
//! sealed true rewards (PEBBLE: 100 episodes; QPA: 10). Queries cut segments from them.

use std::collections::VecDeque;

use pbrl_sim::Hidden;
use pbrl_sim::rng::SimRng;

use crate::io::checkpoint::{Section, Stateful};
use crate::preference::segments::{Segment, SegmentBuilder};

#[derive(Debug, Clone)]
pub struct CandidateStore {
    pub capacity: usize,
    /// Keep each step's physics state (a human teacher's clips are rendered from them).
    pub record_states: bool,
    episodes: VecDeque<Segment>,
    current: SegmentBuilder,
}

impl CandidateStore {
    pub fn new(capacity: usize, obs_dim: usize, act_dim: usize) -> Self {
        CandidateStore {
            capacity,
            record_states: false,
            episodes: VecDeque::new(),
            current: SegmentBuilder::new(obs_dim, act_dim),
        }
    }

    pub fn push(&mut self, obs: &[f32], act: &[f32], hidden: Hidden) {
        self.current.push(obs, act, hidden);
    }

    /// The physics state the newest step started from (kept when `record_states`).
    pub fn push_state(&mut self, state: Vec<f64>) {
        if self.record_states {
            self.current.push_state(state);
        }
    }

    /// Closes the current episode; the oldest is dropped past capacity. False if there was
    /// nothing to close.
    pub fn end_episode(&mut self) -> bool {
        if self.current.is_empty() {
            return false;
        }
        self.episodes.push_back(self.current.take());
        while self.episodes.len() > self.capacity {
            self.episodes.pop_front();
        }
        true
    }

    pub fn episodes(&self) -> usize {
        self.episodes.len()
    }

    pub fn episode(&self, i: usize) -> &Segment {
        &self.episodes[i]
    }

    /// Whether some complete episode is at least `len` steps long (pairs can be drawn).
    pub fn can_sample(&self, len: usize) -> bool {
        self.episodes.iter().any(|e| e.len() >= len)
    }

    /// `n` random pairs of `len`-step segments: each from an episode drawn with replacement, at
    /// a uniformly random start among the first T − len of an episode of T steps, as B-Pref's
    /// and QPA's `get_queries` draw it (`np.random.choice(len_traj - size_segment)`: the last
    /// window, start T − len, is never drawn; an episode of exactly `len` steps gives start 0).
    /// Empty if no complete episode is long enough.
    pub fn sample_pairs(&self, n: usize, len: usize, rng: &mut SimRng) -> Vec<(Segment, Segment)> {
        let eligible: Vec<&Segment> = self.episodes.iter().filter(|e| e.len() >= len).collect();
        if eligible.is_empty() {
            return Vec::new();
        }
        let mut draw = || {
            let e =
                eligible[((rng.unit() * eligible.len() as f64) as usize).min(eligible.len() - 1)];
            let starts = (e.len() - len).max(1);
            let s = ((rng.unit() * starts as f64) as usize).min(starts - 1);
            e.crop(s, len)
        };
        (0..n).map(|_| (draw(), draw())).collect()
    }

    /// All episodes and the one in progress, as bytes for a checkpoint.
    pub fn to_bytes(&self) -> Vec<u8> {
        let mut out = Vec::new();
        let mut put = |s: &Segment| {
            out.extend_from_slice(&(s.len() as u64).to_le_bytes());
            for x in s.obs.iter().chain(&s.act) {
                out.extend_from_slice(&x.to_le_bytes());
            }
            for h in &s.hidden {
                let (bits, succ) = h.to_sealed_bits();
                out.extend_from_slice(&bits.to_le_bytes());
                out.push(succ);
            }
        };
        for e in &self.episodes {
            put(e);
        }
        let current = self.current.clone().take();
        put(&current);
        // Physics states, when kept: per segment, count and width, then the values.
        if self.record_states {
            for s in self.episodes.iter().chain(std::iter::once(&current)) {
                let width = s.states.first().map_or(0, Vec::len);
                out.extend_from_slice(&(s.states.len() as u64).to_le_bytes());
                out.extend_from_slice(&(width as u64).to_le_bytes());
                for st in &s.states {
                    for x in st {
                        out.extend_from_slice(&x.to_le_bytes());
                    }
                }
            }
        }
        let mut head = Vec::new();
        for v in [
            self.capacity,
            self.current.obs_dim,
            self.current.act_dim,
            self.episodes.len(),
        ] {
            head.extend_from_slice(&(v as u64).to_le_bytes());
        }
        head.extend(out);
        head
    }

    pub fn from_bytes(bytes: &[u8]) -> Option<Self> {
        let mut pos = 0usize;
        let u64_next = |pos: &mut usize| -> Option<u64> {
            let v = u64::from_le_bytes(bytes.get(*pos..*pos + 8)?.try_into().ok()?);
            *pos += 8;
            Some(v)
        };
        let capacity = u64_next(&mut pos)? as usize;
        let obs_dim = u64_next(&mut pos)? as usize;
        let act_dim = u64_next(&mut pos)? as usize;
        let n = u64_next(&mut pos)? as usize;
        let mut store = CandidateStore::new(capacity, obs_dim, act_dim);
        for i in 0..=n {
            let len = u64_next(&mut pos)? as usize;
            let mut b = SegmentBuilder::new(obs_dim, act_dim);
            let f32_at = |p: usize| -> Option<f32> {
                Some(f32::from_le_bytes(bytes.get(p..p + 4)?.try_into().ok()?))
            };
            let obs_start = pos;
            let act_start = obs_start + len * obs_dim * 4;
            let hid_start = act_start + len * act_dim * 4;
            for t in 0..len {
                let o: Option<Vec<f32>> = (0..obs_dim)
                    .map(|k| f32_at(obs_start + (t * obs_dim + k) * 4))
                    .collect();
                let a: Option<Vec<f32>> = (0..act_dim)
                    .map(|k| f32_at(act_start + (t * act_dim + k) * 4))
                    .collect();
                let h0 = hid_start + t * 9;
                let bits = u64::from_le_bytes(bytes.get(h0..h0 + 8)?.try_into().ok()?);
                let succ = *bytes.get(h0 + 8)?;
                b.push(&o?, &a?, Hidden::from_sealed_bits((bits, succ)));
            }
            pos = hid_start + len * 9;
            if i < n {
                store.episodes.push_back(b.take());
            } else {
                store.current = b;
            }
        }
        if pos < bytes.len() {
            store.record_states = true;
            let mut current = store.current.clone().take();
            for i in 0..=n {
                let count = u64_next(&mut pos)? as usize;
                let width = u64_next(&mut pos)? as usize;
                let mut states = Vec::with_capacity(count);
                for _ in 0..count {
                    let st: Option<Vec<f64>> = (0..width)
                        .map(|k| {
                            let p = pos + k * 8;
                            Some(f64::from_le_bytes(bytes.get(p..p + 8)?.try_into().ok()?))
                        })
                        .collect();
                    states.push(st?);
                    pos += width * 8;
                }
                if i < n {
                    store.episodes[i].states = states;
                } else {
                    current.states = states;
                }
            }
            // Rebuild the episode in progress with its states.
            let mut b = SegmentBuilder::new(obs_dim, act_dim);
            for t in 0..current.len() {
                b.push(
                    &current.obs[t * obs_dim..(t + 1) * obs_dim],
                    &current.act[t * act_dim..(t + 1) * act_dim],
                    current.hidden[t],
                );
                if let Some(s) = current.states.get(t) {
                    b.push_state(s.clone());
                }
            }
            store.current = b;
        }
        (pos == bytes.len()).then_some(store)
    }
}

/// The candidate store's checkpoint section: every stored episode as bytes. Whether it records
/// physics states is the run's setting, kept as configured.
impl Stateful for CandidateStore {
    fn save(&self) -> Result<Section, String> {
        Ok(Section {
            bytes: self.to_bytes(),
            ..Section::default()
        })
    }

    fn restore(&mut self, section: Section) -> Result<(), String> {
        let record_states = self.record_states;
        *self =
            CandidateStore::from_bytes(&section.bytes).ok_or("the candidate store is malformed")?;
        self.record_states |= record_states;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keeps_only_the_last_episodes_and_round_trips() {
        let mut s = CandidateStore::new(3, 2, 1);
        for e in 0..5 {
            for t in 0..20 {
                let x = (e * 100 + t) as f32;
                s.push(&[x, -x], &[0.5], Hidden::seal(x as f64, None));
            }
            s.end_episode();
        }
        s.push(&[1.0, 2.0], &[0.1], Hidden::seal(7.0, Some(true)));
        assert_eq!(s.episodes(), 3);
        assert_eq!(s.episode(0).obs[0], 200.0, "episodes 0 and 1 were dropped");
        let mut rng = SimRng::seed_from(0);
        for (a, b) in s.sample_pairs(50, 10, &mut rng) {
            assert_eq!((a.len(), b.len()), (10, 10));
            assert!(
                a.obs[0] >= 200.0 && b.obs[0] >= 200.0,
                "only stored episodes are sampled"
            );
            assert_eq!(a.obs[2] - a.obs[0], 1.0, "a segment is consecutive steps");
        }
        let back = CandidateStore::from_bytes(&s.to_bytes()).unwrap();
        assert_eq!(back.to_bytes(), s.to_bytes());
        let key = pbrl_sim::OracleKey::for_teacher_or_evaluator();
        assert_eq!(back.episode(2).true_rewards(&key)[3], 403.0);
    }

    /// Starts are uniform over 0..T − len, as B-Pref's `np.random.choice(len_traj -
    /// size_segment)`: a 60-step episode gives 50-step segments starting at 0 to 9, never 10.
    #[test]
    fn segment_starts_are_those_b_pref_draws() {
        let mut s = CandidateStore::new(1, 1, 1);
        for t in 0..60 {
            s.push(&[t as f32], &[0.0], Hidden::seal(0.0, None));
        }
        s.end_episode();
        let mut rng = SimRng::seed_from(3);
        let mut seen = [0usize; 11];
        for (a, b) in s.sample_pairs(2000, 50, &mut rng) {
            seen[a.obs[0] as usize] += 1;
            seen[b.obs[0] as usize] += 1;
        }
        assert_eq!(seen[10], 0, "the last window is never drawn: {seen:?}");
        assert!(seen[..10].iter().all(|&n| n > 300), "{seen:?}");
        let mut exact = CandidateStore::new(1, 1, 1);
        for _ in 0..50 {
            exact.push(&[0.0], &[0.0], Hidden::seal(0.0, None));
        }
        exact.end_episode();
        assert_eq!(
            exact.sample_pairs(3, 50, &mut rng).len(),
            3,
            "T = len: start 0"
        );
    }
}
