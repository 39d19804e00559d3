//! B-Pref's scripted teachers (`reward_model.py`, `get_label`), in B-Pref's order:
//!
//! 1. **skip**: keep only pairs with max(R0, R1) > θ_skip (undiscounted returns);
//! 2. mark **equal** pairs, |R0 − R1| < θ_equal (undiscounted);
//! 3. **myopic**: R = Σ_t γ^(H−1−t) r_t;
//! 4. **stochastic**: β > 0 → label ~ Bernoulli(softmax(β·[R0, R1])[1]); else R0 < R1;
//! 5. **mistake**: flip with probability ε;
//! 6. the pairs marked in 2 get the label "equal".
//!
//! θ = mean of the last 10 training returns · H/T · ε_skip (or ε_equal). B-Pref multiplies by ε
//! once more from the second query on; that is a bug and pbrl does not copy it.

use pbrl_sim::OracleKey;
use pbrl_sim::rng::SimRng;
use serde::{Deserialize, Serialize};

use crate::io::checkpoint::{SavedRng, Section, Stateful};
use crate::preference::buffer::Label;
use crate::preference::segments::Segment;

/// The teacher's parameters; the defaults are the perfectly rational "oracle".
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TeacherConfig {
    /// Rationality β of the Bradley-Terry teacher; 0 = deterministic (R0 < R1).
    pub beta: f64,
    /// Myopia γ: weight γ^(H−1−t) on step t (1 = not myopic).
    pub gamma: f64,
    /// Probability of flipping a label.
    pub eps_mistake: f64,
    /// ε_skip: skip pairs whose better return is below this fraction of a typical one (0 = off).
    pub eps_skip: f64,
    /// ε_equal: call pairs closer than this fraction of a typical return equal (0 = off).
    pub eps_equal: f64,
    /// A person answers through the labelling page (`[human]`) instead of this script.
    pub human: bool,
}

impl TeacherConfig {
    /// This section's problems, each as "key = value: must be …".
    pub fn validate(&self, errs: &mut Vec<String>) {
        let mut need = |ok: bool, key: &str, value: String, allowed: &str| {
            crate::error::need(errs, ok, key, value, allowed)
        };
        need(
            self.beta >= 0.0 && self.beta.is_finite(),
            "teacher.beta",
            self.beta.to_string(),
            ">= 0 and finite (0: the rational teacher; noisy: 1)",
        );
        need(
            self.gamma > 0.0 && self.gamma <= 1.0,
            "teacher.gamma",
            self.gamma.to_string(),
            "in (0, 1] (1: not myopic; myopic: 0.9)",
        );
        for (key, v) in [
            ("teacher.eps_mistake", self.eps_mistake),
            ("teacher.eps_skip", self.eps_skip),
            ("teacher.eps_equal", self.eps_equal),
        ] {
            need(
                (0.0..=1.0).contains(&v),
                key,
                v.to_string(),
                "in [0, 1] (B-Pref: 0.1)",
            );
        }
    }
}

impl Default for TeacherConfig {
    fn default() -> Self {
        TeacherConfig {
            beta: 0.0,
            gamma: 1.0,
            eps_mistake: 0.0,
            eps_skip: 0.0,
            eps_equal: 0.0,
            human: false,
        }
    }
}

/// B-Pref's six teachers.
pub const TEACHERS: [(&str, &str); 8] = [
    ("oracle", "perfectly rational"),
    ("noisy", "stochastic, beta = 1"),
    ("mistake", "flips 10% of labels"),
    ("skip", "skips pairs below 10% of a typical return"),
    ("myopic", "discounts early steps, gamma = 0.9"),
    ("equal", "calls pairs within 10% of a typical return equal"),
    (
        "human",
        "a person on the labelling page (127.0.0.1:8377 unless human.bind); training pauses per query",
    ),
    (
        "terminal",
        "a person at this terminal: each pair's clip is written to a file, the answer typed (0, 1, =)",
    ),
];

pub fn teacher_preset(name: &str) -> Option<TeacherConfig> {
    let d = TeacherConfig::default();
    Some(match name {
        "oracle" => d,
        "noisy" => TeacherConfig { beta: 1.0, ..d },
        "mistake" => TeacherConfig {
            eps_mistake: 0.1,
            ..d
        },
        "skip" => TeacherConfig { eps_skip: 0.1, ..d },
        "myopic" => TeacherConfig { gamma: 0.9, ..d },
        "equal" => TeacherConfig {
            eps_equal: 0.1,
            ..d
        },
        "human" | "terminal" => TeacherConfig { human: true, ..d },
        _ => return None,
    })
}

/// A teacher's answer for one pair.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Answer {
    Label(Label),
    /// Not labelled (the skip teacher); not stored as a preference.
    Skipped,
}

pub struct ScriptedTeacher {
    pub config: TeacherConfig,
    thres_skip: f64,
    thres_equal: f64,
    pub(crate) rng: SimRng,
    key: OracleKey,
}

impl ScriptedTeacher {
    pub fn new(config: TeacherConfig, rng: SimRng) -> Self {
        ScriptedTeacher {
            config,
            thres_skip: 0.0,
            thres_equal: 0.0,
            rng,
            key: OracleKey::for_teacher_or_evaluator(),
        }
    }

    /// θ from the mean true return of recent training episodes: mean · H / T · ε.
    pub fn set_thresholds(
        &mut self,
        mean_recent_return: f64,
        segment_len: usize,
        episode_len: usize,
    ) {
        let margin = mean_recent_return * segment_len as f64 / episode_len as f64;
        self.thres_skip = margin * self.config.eps_skip;
        self.thres_equal = margin * self.config.eps_equal;
    }

    pub fn thresholds(&self) -> (f64, f64) {
        (self.thres_skip, self.thres_equal)
    }

    fn myopic_return(&self, r: &[f64]) -> f64 {
        let h = r.len();
        r.iter()
            .enumerate()
            .map(|(t, x)| self.config.gamma.powi((h - 1 - t) as i32) * x)
            .sum()
    }

    /// Labels every pair, in B-Pref's order.
    pub fn label(&mut self, pairs: &[(&Segment, &Segment)]) -> Vec<Answer> {
        let mut rng = self.rng.clone();
        let answers = self.label_with(pairs, &mut || rng.unit());
        self.rng = rng;
        answers
    }

    /// [`ScriptedTeacher::label`] with the uniform draws in [0, 1) taken from `draw`: per pair
    /// that is not skipped, one for the Bradley-Terry label when β > 0, then one for the
    /// mistake. The differential harness (`pbrl diff teacher`) records them.
    pub fn label_with(
        &self,
        pairs: &[(&Segment, &Segment)],
        draw: &mut dyn FnMut() -> f64,
    ) -> Vec<Answer> {
        let c = self.config;
        let mut out = Vec::with_capacity(pairs.len());
        for (a, b) in pairs {
            let (ra, rb) = (a.true_rewards(&self.key), b.true_rewards(&self.key));
            let (sa, sb): (f64, f64) = (ra.iter().sum(), rb.iter().sum());
            if self.thres_skip > 0.0 && sa.max(sb) <= self.thres_skip {
                out.push(Answer::Skipped);
                continue;
            }
            let equal = (sa - sb).abs() < self.thres_equal;
            let (ma, mb) = (self.myopic_return(&ra), self.myopic_return(&rb));
            let mut second = if c.beta > 0.0 {
                // softmax(β·[R0, R1])[1] = σ(β (R1 − R0))
                let p = 1.0 / (1.0 + (-c.beta * (mb - ma)).exp());
                draw() < p
            } else {
                ma < mb
            };
            if draw() < c.eps_mistake {
                second = !second;
            }
            out.push(Answer::Label(if equal {
                Label::Equal
            } else if second {
                Label::Second
            } else {
                Label::First
            }));
        }
        out
    }
}

/// The scripted teacher's checkpoint section: its RNG (the noisy teachers' draws).
impl Stateful for ScriptedTeacher {
    fn save(&self) -> Result<Section, String> {
        Section::of_json(&SavedRng::of(&self.rng))
    }

    fn restore(&mut self, section: Section) -> Result<(), String> {
        let saved: SavedRng = section.json_as()?;
        self.rng = saved
            .restore()
            .ok_or("the teacher's RNG state is malformed")?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use pbrl_sim::Hidden;

    fn seg(rewards: &[f64]) -> Segment {
        Segment {
            obs_dim: 1,
            act_dim: 1,
            obs: vec![0.0; rewards.len()],
            act: vec![0.0; rewards.len()],
            hidden: rewards.iter().map(|&r| Hidden::seal(r, None)).collect(),
            states: Vec::new(),
        }
    }

    fn teacher(name: &str) -> ScriptedTeacher {
        ScriptedTeacher::new(teacher_preset(name).unwrap(), SimRng::seed_from(0))
    }

    #[test]
    fn oracle_prefers_the_higher_return() {
        let (lo, hi) = (seg(&[0.1, 0.2]), seg(&[0.3, 0.1]));
        let mut t = teacher("oracle");
        assert_eq!(
            t.label(&[(&lo, &hi), (&hi, &lo)]),
            vec![Answer::Label(Label::Second), Answer::Label(Label::First)]
        );
    }

    #[test]
    fn myopic_weights_late_steps_more() {
        // Undiscounted, [1.0, 0.0] = 1.0 beats [0.0, 0.95] = 0.95; with γ = 0.9 over H = 2
        // steps the early reward counts 0.9·1.0 = 0.9 and loses to 0.95.
        let (early, late) = (seg(&[1.0, 0.0]), seg(&[0.0, 0.95]));
        assert_eq!(
            teacher("oracle").label(&[(&early, &late)]),
            vec![Answer::Label(Label::First)]
        );
        assert_eq!(
            teacher("myopic").label(&[(&early, &late)]),
            vec![Answer::Label(Label::Second)]
        );
    }

    #[test]
    fn skip_and_equal_use_undiscounted_thresholds() {
        let mut t = teacher("skip");
        t.set_thresholds(100.0, 50, 1000); // margin 5, θ_skip 0.5
        assert_eq!(t.thresholds().0, 0.5);
        let (a, b, c) = (seg(&[0.2, 0.2]), seg(&[0.1, 0.3]), seg(&[0.6, 0.0]));
        assert_eq!(
            t.label(&[(&a, &b), (&a, &c)]),
            vec![Answer::Skipped, Answer::Label(Label::Second)]
        );

        // Equal is decided on undiscounted returns even for a myopic teacher.
        let cfg = TeacherConfig {
            gamma: 0.5,
            eps_equal: 0.1,
            ..TeacherConfig::default()
        };
        let mut t = ScriptedTeacher::new(cfg, SimRng::seed_from(0));
        t.set_thresholds(100.0, 50, 1000); // θ_equal 0.5
        let (x, y) = (seg(&[1.0, 0.0]), seg(&[0.0, 1.2]));
        assert_eq!(t.label(&[(&x, &y)]), vec![Answer::Label(Label::Equal)]);
    }

    #[test]
    fn mistakes_flip_about_eps_and_are_overridden_by_equal() {
        let (lo, hi) = (seg(&[0.0]), seg(&[1.0]));
        let mut t = teacher("mistake");
        let pairs = vec![(&lo, &hi); 5000];
        let flipped = t
            .label(&pairs)
            .iter()
            .filter(|a| **a == Answer::Label(Label::First))
            .count();
        assert!((400..600).contains(&flipped), "{flipped} of 5000 flipped");
        // A pair marked equal is written "equal" even when the mistake draw fires.
        let cfg = TeacherConfig {
            eps_mistake: 1.0,
            eps_equal: 0.1,
            ..TeacherConfig::default()
        };
        let mut t = ScriptedTeacher::new(cfg, SimRng::seed_from(1));
        t.set_thresholds(1000.0, 1, 1); // θ_equal 100
        assert_eq!(t.label(&[(&lo, &hi)]), vec![Answer::Label(Label::Equal)]);
    }

    #[test]
    fn noisy_teacher_follows_the_bradley_terry_probability() {
        let (a, b) = (seg(&[0.0]), seg(&[1.0]));
        let mut t = teacher("noisy");
        let n = 20_000;
        let second = t
            .label(&vec![(&a, &b); n])
            .iter()
            .filter(|x| **x == Answer::Label(Label::Second))
            .count();
        let p = 1.0 / (1.0 + (-1.0f64).exp()); // 0.731
        assert!(
            ((second as f64 / n as f64) - p).abs() < 0.015,
            "{second} of {n}"
        );
    }
}
