//! Checkpoint files: one file per checkpoint, written to a temporary name, fsync'd and renamed,
//! so a crash mid-write leaves the previous one intact. Layout (little-endian):
//!
//! ```text
//! "PBRLCKP2" | u64 len | JSON metadata | u64 len | tensors (libtorch) | u64 n | n × (u64 len | blob) | u32 CRC-32 of all before
//! ```
//!
//! A truncated or corrupted file fails the CRC or the length checks and is reported by name.

use std::collections::HashMap;
use std::io::Write;
use std::path::{Path, PathBuf};

use tch::Tensor;

use crate::error::{PbrlError, Result, io};

const MAGIC: &[u8; 8] = b"PBRLCKP2";

pub struct CheckpointData {
    pub meta: serde_json::Value,
    pub tensors: HashMap<String, Tensor>,
    /// Opaque byte sections (replay buffer, candidate store, preferences), in the saved order.
    pub blobs: Vec<Vec<u8>>,
}

fn bad(path: &Path, message: impl Into<String>) -> PbrlError {
    PbrlError::Checkpoint {
        path: path.to_path_buf(),
        message: message.into(),
    }
}

/// Writes `bytes` to `path` atomically: temp file in the same folder, fsync, rename, fsync folder.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    let tmp = path.with_extension("tmp");
    {
        let mut f = std::fs::File::create(&tmp).map_err(io(&tmp))?;
        f.write_all(bytes).map_err(io(&tmp))?;
        f.sync_all().map_err(io(&tmp))?;
    }
    std::fs::rename(&tmp, path).map_err(io(path))?;
    if let Some(dir) = path.parent()
        && let Ok(d) = std::fs::File::open(dir)
    {
        let _ = d.sync_all();
    }
    Ok(())
}

pub fn save(
    path: &Path,
    meta: &serde_json::Value,
    tensors: &[(String, Tensor)],
    blobs: &[&[u8]],
) -> Result<()> {
    let mut buf = Vec::with_capacity(blobs.iter().map(|b| b.len()).sum::<usize>() + (1 << 20));
    buf.extend_from_slice(MAGIC);
    let json = serde_json::to_vec(meta).map_err(|e| bad(path, e.to_string()))?;
    let mut tbytes = Vec::new();
    let named: Vec<(&str, &Tensor)> = tensors.iter().map(|(n, t)| (n.as_str(), t)).collect();
    Tensor::save_multi_to_stream(&named, &mut tbytes)?;
    for part in [&json[..], &tbytes[..]] {
        buf.extend_from_slice(&(part.len() as u64).to_le_bytes());
        buf.extend_from_slice(part);
    }
    buf.extend_from_slice(&(blobs.len() as u64).to_le_bytes());
    for part in blobs {
        buf.extend_from_slice(&(part.len() as u64).to_le_bytes());
        buf.extend_from_slice(part);
    }
    let crc = crc32fast::hash(&buf);
    buf.extend_from_slice(&crc.to_le_bytes());
    write_atomic(path, &buf)
}

/// Reads a little-endian u64 at `*pos`, advancing it.
fn read_u64(body: &[u8], pos: &mut usize) -> Option<usize> {
    let v = u64::from_le_bytes(body.get(*pos..*pos + 8)?.try_into().ok()?) as usize;
    *pos += 8;
    Some(v)
}

/// Reads a length-prefixed section at `*pos`, advancing it.
fn read_section<'a>(body: &'a [u8], pos: &mut usize, name: &str, path: &Path) -> Result<&'a [u8]> {
    let len =
        read_u64(body, pos).ok_or_else(|| bad(path, format!("ends before its {name} section")))?;
    let part = body
        .get(*pos..*pos + len)
        .ok_or_else(|| bad(path, format!("{name} section is cut short")))?;
    *pos += len;
    Ok(part)
}

pub fn load(path: &Path) -> Result<CheckpointData> {
    let bytes = std::fs::read(path).map_err(io(path))?;
    if bytes.len() < MAGIC.len() + 4 || &bytes[..MAGIC.len()] != MAGIC {
        return Err(bad(
            path,
            "is not a pbrl checkpoint (bad header); delete it to resume from the previous one",
        ));
    }
    let (body, tail) = bytes.split_at(bytes.len() - 4);
    let stored = u32::from_le_bytes([tail[0], tail[1], tail[2], tail[3]]);
    if crc32fast::hash(body) != stored {
        return Err(bad(
            path,
            format!(
                "is corrupted or truncated ({} bytes, checksum mismatch); delete it to resume from the previous checkpoint",
                bytes.len()
            ),
        ));
    }
    let mut pos = MAGIC.len();
    let meta = serde_json::from_slice(read_section(body, &mut pos, "metadata", path)?)
        .map_err(|e| bad(path, format!("metadata: {e}")))?;
    let tensors = Tensor::load_multi_from_stream(std::io::Cursor::new(read_section(
        body, &mut pos, "tensors", path,
    )?))
    .map_err(|e| bad(path, format!("tensors: {e}")))?
    .into_iter()
    .collect();
    let count = read_u64(body, &mut pos).ok_or_else(|| bad(path, "ends before its blob count"))?;
    let mut blobs = Vec::new();
    for i in 0..count {
        blobs.push(read_section(body, &mut pos, &format!("blob {i}"), path)?.to_vec());
    }
    Ok(CheckpointData {
        meta,
        tensors,
        blobs,
    })
}

/// `checkpoints/step-000123456.pbrl`.
pub fn file_name(step: usize) -> String {
    format!("step-{step:09}.pbrl")
}

/// Checkpoint files in `dir`, oldest first.
pub fn list(dir: &Path) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(dir)
        .map(|rd| rd.filter_map(|e| e.ok().map(|e| e.path())).collect())
        .unwrap_or_default();
    v.retain(|p| p.extension().is_some_and(|e| e == "pbrl"));
    v.sort();
    v
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_and_every_kind_of_damage_is_a_named_error() {
        let dir = std::env::temp_dir().join(format!("pbrl-ckpt-test-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join(file_name(42));
        let t = Tensor::from_slice(&[1.0f32, 2.0, 3.0]);
        save(
            &path,
            &serde_json::json!({"step": 42}),
            &[("x".into(), t)],
            &[&[7, 8, 9], &[]],
        )
        .unwrap();
        let back = load(&path).unwrap();
        assert_eq!(back.meta["step"], 42);
        assert_eq!(back.blobs, vec![vec![7, 8, 9], vec![]]);
        assert_eq!(
            Vec::<f32>::try_from(&back.tensors["x"]).unwrap(),
            vec![1.0, 2.0, 3.0]
        );

        let bytes = std::fs::read(&path).unwrap();
        let cut = dir.join("cut.pbrl");
        std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
        let e = load(&cut).err().unwrap().to_string();
        assert!(e.contains("cut.pbrl") && e.contains("truncated"), "{e}");
        let mut flipped = bytes.clone();
        flipped[20] ^= 0xff;
        std::fs::write(&cut, &flipped).unwrap();
        assert!(load(&cut).err().unwrap().to_string().contains("corrupted"));
        std::fs::write(&cut, b"hello").unwrap();
        assert!(
            load(&cut)
                .err()
                .unwrap()
                .to_string()
                .contains("not a pbrl checkpoint")
        );
        assert_eq!(list(&dir).len(), 2);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
