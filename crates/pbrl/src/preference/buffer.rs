//! The preference buffer D^p: labelled pairs (τ0, τ1, y), y ∈ {0, 1, equal}. Saved in the run
//! folder and shareable as JSONL, one pair per line.

use std::io::BufRead;
use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::error::{PbrlError, Result, io};
use crate::io::checkpoint::{Section, Stateful};
use crate::preference::segments::Segment;

/// Which segment the teacher preferred.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Label {
    /// τ0 ≻ τ1 (B-Pref label 0).
    First,
    /// τ1 ≻ τ0 (B-Pref label 1).
    Second,
    /// Equally good: trained as a 0.5/0.5 target.
    Equal,
}

impl Label {
    /// The Bradley-Terry target P(τ1 ≻ τ0).
    pub fn target(self) -> f32 {
        match self {
            Label::First => 0.0,
            Label::Second => 1.0,
            Label::Equal => 0.5,
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Preference {
    pub first: Segment,
    pub second: Segment,
    pub label: Label,
}

/// The first bytes of [`PreferenceBuffer::write_f16`]'s files.
const F16_MAGIC: &[u8] = b"PBRLPREF16";

#[derive(Debug, Clone, Default)]
pub struct PreferenceBuffer {
    pub pairs: Vec<Preference>,
}

impl PreferenceBuffer {
    pub fn len(&self) -> usize {
        self.pairs.len()
    }

    pub fn is_empty(&self) -> bool {
        self.pairs.is_empty()
    }

    pub fn push(&mut self, first: Segment, second: Segment, label: Label) {
        self.pairs.push(Preference {
            first,
            second,
            label,
        });
    }

    /// Writes one JSON object per line (segments without their sealed true rewards).
    pub fn export_jsonl(&self, path: &Path) -> Result<()> {
        let mut out = Vec::new();
        for p in &self.pairs {
            serde_json::to_writer(&mut out, p).map_err(|e| PbrlError::Io {
                path: path.into(),
                source: e.into(),
            })?;
            out.push(b'\n');
        }
        crate::io::checkpoint::write_atomic(path, &out)
    }

    /// Reads what [`PreferenceBuffer::export_jsonl`] wrote; a bad line is an error naming it.
    pub fn import_jsonl(path: &Path) -> Result<Self> {
        let f = std::fs::File::open(path).map_err(io(path))?;
        let mut pairs = Vec::new();
        for (i, line) in std::io::BufReader::new(f).lines().enumerate() {
            let line = line.map_err(io(path))?;
            if line.trim().is_empty() {
                continue;
            }
            let p: Preference = serde_json::from_str(&line).map_err(|e| PbrlError::RunDir {
                path: path.into(),
                message: format!("line {}: not a preference pair ({e})", i + 1),
            })?;
            if p.first.len() != p.second.len()
                || p.first.obs_dim != p.second.obs_dim
                || p.first.act_dim != p.second.act_dim
            {
                return Err(PbrlError::RunDir {
                    path: path.into(),
                    message: format!("line {}: the two segments differ in shape", i + 1),
                });
            }
            pairs.push(p);
        }
        Ok(PreferenceBuffer { pairs })
    }

    /// Writes the pairs' observations, actions and labels in half precision, a few hundred KB
    /// for a run's 100 pairs: what a report's coverage maps read from a run whose checkpoints
    /// are gone. Layout (little-endian): `PBRLPREF16`, u32 pairs, obs_dim, act_dim, segment
    /// length; then per pair one label byte (0 first, 1 second, 2 equal) and both segments'
    /// observations then actions as f16.
    pub fn write_f16(&self, path: &Path) -> Result<()> {
        let shape = self.pairs.first().map_or((0, 0, 0), |p| {
            (p.first.obs_dim, p.first.act_dim, p.first.len())
        });
        let mut out = Vec::from(F16_MAGIC);
        for v in [self.pairs.len(), shape.0, shape.1, shape.2] {
            out.extend_from_slice(&(v as u32).to_le_bytes());
        }
        for p in &self.pairs {
            out.push(match p.label {
                Label::First => 0,
                Label::Second => 1,
                Label::Equal => 2,
            });
            for s in [&p.first, &p.second] {
                if (s.obs_dim, s.act_dim, s.len()) != shape {
                    return Err(PbrlError::RunDir {
                        path: path.into(),
                        message: "the pairs' segments differ in shape".into(),
                    });
                }
                for x in s.obs.iter().chain(&s.act) {
                    out.extend_from_slice(&half::f16::from_f32(*x).to_le_bytes());
                }
            }
        }
        crate::io::checkpoint::write_atomic(path, &out)
    }

    /// Reads what [`PreferenceBuffer::write_f16`] wrote (segments without true rewards).
    pub fn read_f16(path: &Path) -> Result<Self> {
        let bytes = std::fs::read(path).map_err(io(path))?;
        let bad = |m: &str| PbrlError::RunDir {
            path: path.into(),
            message: m.to_string(),
        };
        let body = bytes
            .strip_prefix(F16_MAGIC)
            .ok_or_else(|| bad("is not a half-precision preference file"))?;
        let word = |i: usize| -> Result<usize> {
            let b = body
                .get(4 * i..4 * i + 4)
                .ok_or_else(|| bad("is cut short"))?;
            Ok(u32::from_le_bytes([b[0], b[1], b[2], b[3]]) as usize)
        };
        let (n, o, a, t) = (word(0)?, word(1)?, word(2)?, word(3)?);
        let per_segment = t * (o + a);
        let mut rest = &body[16..];
        let mut take = |k: usize| -> Result<&[u8]> {
            let (head, tail) = rest
                .split_at_checked(k)
                .ok_or_else(|| bad("is cut short"))?;
            rest = tail;
            Ok(head)
        };
        let mut pairs = Vec::with_capacity(n);
        for _ in 0..n {
            let label = match take(1)?[0] {
                0 => Label::First,
                1 => Label::Second,
                2 => Label::Equal,
                _ => return Err(bad("holds a label that is not 0, 1 or 2")),
            };
            let mut segment = || -> Result<Segment> {
                let v: Vec<f32> = take(2 * per_segment)?
                    .chunks_exact(2)
                    .map(|c| half::f16::from_le_bytes([c[0], c[1]]).to_f32())
                    .collect();
                Ok(Segment {
                    obs_dim: o,
                    act_dim: a,
                    obs: v[..t * o].to_vec(),
                    act: v[t * o..].to_vec(),
                    hidden: Vec::new(),
                    states: Vec::new(),
                })
            };
            let (first, second) = (segment()?, segment()?);
            pairs.push(Preference {
                first,
                second,
                label,
            });
        }
        Ok(PreferenceBuffer { pairs })
    }

    /// Counts of (first, second, equal) labels.
    pub fn counts(&self) -> (usize, usize, usize) {
        let c = |l| self.pairs.iter().filter(|p| p.label == l).count();
        (c(Label::First), c(Label::Second), c(Label::Equal))
    }
}

/// The preference buffer's checkpoint section: its pairs as JSON bytes (what
/// [`crate::io::checkpoint::preferences`] reads from checkpoints of every format).
impl Stateful for PreferenceBuffer {
    fn save(&self) -> std::result::Result<Section, String> {
        Ok(Section {
            bytes: serde_json::to_vec(&self.pairs).map_err(|e| e.to_string())?,
            ..Section::default()
        })
    }

    fn restore(&mut self, section: Section) -> std::result::Result<(), String> {
        self.pairs = serde_json::from_slice(&section.bytes).map_err(|e| e.to_string())?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn seg(x: f32) -> Segment {
        Segment {
            obs_dim: 2,
            act_dim: 1,
            obs: vec![x, x + 1.0, x + 2.0, x + 3.0],
            act: vec![0.5, -0.5],
            hidden: Vec::new(),
            states: Vec::new(),
        }
    }

    #[test]
    fn jsonl_round_trip_and_bad_line_is_named() {
        let mut b = PreferenceBuffer::default();
        b.push(seg(0.0), seg(1.0), Label::Second);
        b.push(seg(2.0), seg(3.0), Label::Equal);
        let path = std::env::temp_dir().join(format!("pbrl-pref-{}.jsonl", std::process::id()));
        b.export_jsonl(&path).unwrap();
        let back = PreferenceBuffer::import_jsonl(&path).unwrap();
        assert_eq!(back.pairs, b.pairs);
        assert_eq!(back.counts(), (0, 1, 1));
        std::fs::write(&path, "{\"first\": 3}\n").unwrap();
        let e = PreferenceBuffer::import_jsonl(&path)
            .unwrap_err()
            .to_string();
        assert!(e.contains("line 1"), "{e}");
        let _ = std::fs::remove_file(&path);
    }

    #[test]
    fn half_precision_round_trip_keeps_labels_and_rounds_values() {
        let mut b = PreferenceBuffer::default();
        b.push(seg(0.1), seg(1.0), Label::Second);
        b.push(seg(2.0), seg(3.0), Label::Equal);
        let path = std::env::temp_dir().join(format!("pbrl-pref16-{}.f16", std::process::id()));
        b.write_f16(&path).unwrap();
        let back = PreferenceBuffer::read_f16(&path).unwrap();
        assert_eq!(back.counts(), (0, 1, 1));
        assert_eq!(
            back.pairs[1].first.obs, b.pairs[1].first.obs,
            "whole numbers are exact"
        );
        let (x, y) = (back.pairs[0].first.obs[0], b.pairs[0].first.obs[0]);
        assert!((x - y).abs() < 1e-3 && x != y, "0.1 rounds to f16: {x}");
        std::fs::write(&path, &std::fs::read(&path).unwrap()[..30]).unwrap();
        let e = PreferenceBuffer::read_f16(&path).unwrap_err().to_string();
        assert!(e.contains("cut short"), "{e}");
        let _ = std::fs::remove_file(&path);
    }
}
