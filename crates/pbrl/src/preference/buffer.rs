//! The preference buffer D^p: labelled pairs (τ0, τ1, y), y ∈ {0, 1, equal}. Saved in the run
//! folder and shareable as JSONL, one pair per line.

use std::io::BufRead;
use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::error::{PbrlError, Result, io};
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
        crate::run::checkpoint::write_atomic(path, &out)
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

    /// Counts of (first, second, equal) labels.
    pub fn counts(&self) -> (usize, usize, usize) {
        let c = |l| self.pairs.iter().filter(|p| p.label == l).count();
        (c(Label::First), c(Label::Second), c(Label::Equal))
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
}
