//! TensorBoard event files: `RUN/events.out.tfevents.<start>.pbrl`, so that
//! `tensorboard --logdir runs/` shows a run or a whole sweep (each run named by its folder,
//! `walker-walk/qpa/seed0`) as B-Pref's and CleanRL's logs do.
//!
//! The file is TFRecord framing around `tensorflow.Event` protocol buffers: per record the
//! payload length (u64 little-endian), its masked CRC-32C, the payload, the payload's masked
//! CRC-32C. pbrl writes three kinds of event, and encodes them here: the file-version header
//! (`Event.file_version`, field 3), and scalars (`Event.summary` field 5 → `Summary.value`
//! field 1 → `Value{tag: 1, simple_value: 2}`), each with `wall_time` (field 1, double) and
//! `step` (field 2, int64). No maintained crate writes these (docs/dependencies.md).
//!
//! Resuming: a checkpoint records how many bytes of the file existed when it was taken
//! ([`EventLog::len`]); a resumed run cuts the file back to that length, so every event after the
//! checkpoint is written once, by the resumed run, as the CSV logs are.

use std::fs::{File, OpenOptions};
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::time::{SystemTime, UNIX_EPOCH};

use crate::error::{Result, io};

const CASTAGNOLI: crc::Crc<u32> = crc::Crc::<u32>::new(&crc::CRC_32_ISCSI);

/// TFRecord's masked CRC-32C (a checksum of data that holds checksums stays distinguishable).
fn masked_crc(data: &[u8]) -> u32 {
    let c = CASTAGNOLI.checksum(data);
    c.rotate_right(15).wrapping_add(0xa282_ead8)
}

fn varint(out: &mut Vec<u8>, mut v: u64) {
    while v >= 0x80 {
        out.push((v as u8) | 0x80);
        v >>= 7;
    }
    out.push(v as u8);
}

/// A length-delimited field (wire type 2).
fn bytes_field(out: &mut Vec<u8>, field: u32, data: &[u8]) {
    varint(out, u64::from(field << 3 | 2));
    varint(out, data.len() as u64);
    out.extend_from_slice(data);
}

/// An `Event` with `wall_time`, `step` and one more already-encoded field.
fn event(wall_time: f64, step: u64, body: impl FnOnce(&mut Vec<u8>)) -> Vec<u8> {
    let mut e = Vec::with_capacity(64);
    varint(&mut e, 1 << 3 | 1); // wall_time: fixed64
    e.extend_from_slice(&wall_time.to_le_bytes());
    varint(&mut e, 2 << 3); // step: varint
    varint(&mut e, step);
    body(&mut e);
    e
}

fn scalar_event(wall_time: f64, step: u64, tag: &str, value: f32) -> Vec<u8> {
    event(wall_time, step, |e| {
        let mut v = Vec::with_capacity(tag.len() + 8);
        bytes_field(&mut v, 1, tag.as_bytes());
        varint(&mut v, 2 << 3 | 5); // simple_value: fixed32
        v.extend_from_slice(&value.to_le_bytes());
        let mut summary = Vec::with_capacity(v.len() + 2);
        bytes_field(&mut summary, 1, &v);
        bytes_field(e, 5, &summary);
    })
}

fn record(payload: &[u8]) -> Vec<u8> {
    let len = (payload.len() as u64).to_le_bytes();
    let mut r = Vec::with_capacity(payload.len() + 16);
    r.extend_from_slice(&len);
    r.extend_from_slice(&masked_crc(&len).to_le_bytes());
    r.extend_from_slice(payload);
    r.extend_from_slice(&masked_crc(payload).to_le_bytes());
    r
}

fn now() -> f64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0.0, |d| d.as_secs_f64())
}

/// A run's event file, appended to as the run logs.
pub struct EventLog {
    path: PathBuf,
    out: BufWriter<File>,
    len: u64,
}

impl EventLog {
    /// Opens the run's event file, or starts one (with its file-version header) if the run has
    /// none. `keep`: the length a checkpoint recorded, to which an existing file is cut back.
    pub fn open(run: &Path, keep: Option<u64>) -> Result<Self> {
        let existing = std::fs::read_dir(run)
            .map_err(io(run))?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| {
                p.file_name()
                    .and_then(|n| n.to_str())
                    .is_some_and(|n| n.starts_with("events.out.tfevents."))
            })
            .min();
        let path = existing.unwrap_or_else(|| {
            let start = now() as u64;
            run.join(format!("events.out.tfevents.{start}.pbrl"))
        });
        let f = OpenOptions::new()
            .create(true)
            .read(true)
            .write(true)
            .truncate(false)
            .open(&path)
            .map_err(io(&path))?;
        let mut len = f.metadata().map_err(io(&path))?.len();
        if let Some(keep) = keep.filter(|&k| k < len) {
            f.set_len(keep).map_err(io(&path))?;
            len = keep;
        }
        let mut log = EventLog {
            out: BufWriter::new(f),
            path,
            len,
        };
        std::io::Seek::seek(log.out.get_mut(), std::io::SeekFrom::Start(len))
            .map_err(io(&log.path))?;
        if len == 0 {
            let header = event(now(), 0, |e| bytes_field(e, 3, b"brain.Event:2"));
            log.write(&header)?;
        }
        Ok(log)
    }

    fn write(&mut self, payload: &[u8]) -> Result<()> {
        let r = record(payload);
        self.out.write_all(&r).map_err(io(&self.path))?;
        self.len += r.len() as u64;
        Ok(())
    }

    /// One scalar per tag at `step`. Non-finite values are written as they are (TensorBoard
    /// shows NaN), so a diverging loss is visible.
    pub fn scalars(&mut self, step: usize, values: &[(&str, f64)]) -> Result<()> {
        let t = now();
        for (tag, v) in values {
            self.write(&scalar_event(t, step as u64, tag, *v as f32))?;
        }
        Ok(())
    }

    /// Bytes written so far (what a checkpoint records), after flushing them to the file.
    pub fn len(&mut self) -> Result<u64> {
        self.out.flush().map_err(io(&self.path))?;
        Ok(self.len)
    }

    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    pub fn flush(&mut self) -> Result<()> {
        self.out.flush().map_err(io(&self.path))
    }

    pub fn path(&self) -> &Path {
        &self.path
    }
}

/// The scalars of an event file, as (step, tag, value), checking every record's framing and
/// checksums: the unit tests' reader (the Python `tensorboard` package reads the same files in
/// `crates/cli/tests/resume.rs`).
pub fn read_scalars(path: &Path) -> Result<Vec<(u64, String, f32)>> {
    let data = std::fs::read(path).map_err(io(path))?;
    let bad = |m: &str| crate::error::PbrlError::Checkpoint {
        path: path.to_path_buf(),
        message: format!("not a TensorBoard event file: {m}"),
    };
    let mut out = Vec::new();
    let mut at = 0;
    while at < data.len() {
        let head = data
            .get(at..at + 12)
            .ok_or_else(|| bad("truncated header"))?;
        let (len_bytes, crc) = head.split_at(8);
        if masked_crc(len_bytes).to_le_bytes() != crc {
            return Err(bad("length checksum"));
        }
        let len = u64::from_le_bytes(len_bytes.try_into().map_err(|_| bad("length"))?) as usize;
        let payload = data
            .get(at + 12..at + 12 + len)
            .ok_or_else(|| bad("truncated record"))?;
        let crc = data
            .get(at + 12 + len..at + 16 + len)
            .ok_or_else(|| bad("truncated record"))?;
        if masked_crc(payload).to_le_bytes() != crc {
            return Err(bad("record checksum"));
        }
        if let Some(s) = decode_scalar(payload) {
            out.push(s);
        }
        at += 16 + len;
    }
    Ok(out)
}

struct Fields<'a> {
    data: &'a [u8],
    at: usize,
}

enum Wire<'a> {
    Varint(u64),
    /// A double (`wall_time`): skipped.
    Fixed64,
    Fixed32([u8; 4]),
    Bytes(&'a [u8]),
}

impl<'a> Fields<'a> {
    fn varint(&mut self) -> Option<u64> {
        let mut v = 0u64;
        for shift in (0..64).step_by(7) {
            let b = *self.data.get(self.at)?;
            self.at += 1;
            v |= u64::from(b & 0x7f) << shift;
            if b < 0x80 {
                return Some(v);
            }
        }
        None
    }
}

impl<'a> Iterator for Fields<'a> {
    type Item = (u64, Wire<'a>);
    fn next(&mut self) -> Option<Self::Item> {
        if self.at >= self.data.len() {
            return None;
        }
        let key = self.varint()?;
        let wire = match key & 7 {
            0 => Wire::Varint(self.varint()?),
            1 => {
                self.data.get(self.at..self.at + 8)?;
                self.at += 8;
                Wire::Fixed64
            }
            5 => {
                let b = self.data.get(self.at..self.at + 4)?.try_into().ok()?;
                self.at += 4;
                Wire::Fixed32(b)
            }
            2 => {
                let n = self.varint()? as usize;
                let b = self.data.get(self.at..self.at + n)?;
                self.at += n;
                Wire::Bytes(b)
            }
            _ => return None,
        };
        Some((key >> 3, wire))
    }
}

fn fields(data: &[u8]) -> Fields<'_> {
    Fields { data, at: 0 }
}

fn decode_scalar(event: &[u8]) -> Option<(u64, String, f32)> {
    let (mut step, mut summary) = (0, None);
    for (field, w) in fields(event) {
        match (field, w) {
            (2, Wire::Varint(s)) => step = s,
            (5, Wire::Bytes(b)) => summary = Some(b),
            _ => {}
        }
    }
    let value = fields(summary?).find_map(|(f, w)| match (f, w) {
        (1, Wire::Bytes(b)) => Some(b),
        _ => None,
    })?;
    let (mut tag, mut v) = (None, None);
    for (field, w) in fields(value) {
        match (field, w) {
            (1, Wire::Bytes(b)) => tag = Some(String::from_utf8_lossy(b).into_owned()),
            (2, Wire::Fixed32(b)) => v = Some(f32::from_le_bytes(b)),
            _ => {}
        }
    }
    Some((step, tag?, v?))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn masked_crc_matches_tfrecord() {
        // CRC-32C("123456789") = 0xE3069283 (the catalogue's check value); TFRecord's mask,
        // ((c >> 15) | (c << 17)) + 0xa282ead8, worked by hand: 0xC78AB0E5.
        assert_eq!(CASTAGNOLI.checksum(b"123456789"), 0xE306_9283);
        assert_eq!(masked_crc(b"123456789"), 0xC78A_B0E5);
    }

    #[test]
    fn scalars_read_back_and_resume_cuts_back() {
        let dir = std::env::temp_dir().join(format!("pbrl-tb-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let mut log = EventLog::open(&dir, None).unwrap();
        log.scalars(5, &[("eval/episode_reward", 1.5), ("a/b", -2.0)])
            .unwrap();
        let kept = log.len().unwrap();
        log.scalars(300, &[("eval/episode_reward", 7.0)]).unwrap();
        log.flush().unwrap();
        let path = log.path().to_path_buf();
        drop(log);
        assert_eq!(read_scalars(&path).unwrap().len(), 3);
        let mut log = EventLog::open(&dir, Some(kept)).unwrap();
        log.scalars(301, &[("x", f64::from(u32::MAX) * 4.0)])
            .unwrap();
        log.flush().unwrap();
        let got = read_scalars(&path).unwrap();
        assert_eq!(
            got,
            vec![
                (5, "eval/episode_reward".into(), 1.5),
                (5, "a/b".into(), -2.0),
                (301, "x".into(), (f64::from(u32::MAX) * 4.0) as f32),
            ]
        );
        let mut bytes = std::fs::read(&path).unwrap();
        let last = bytes.len() - 1;
        bytes[last] ^= 1;
        std::fs::write(&path, &bytes).unwrap();
        assert!(
            read_scalars(&path).is_err(),
            "a flipped bit must fail the checksum"
        );
        let _ = std::fs::remove_dir_all(&dir);
    }
}
