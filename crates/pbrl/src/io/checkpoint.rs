//! Checkpoint files: one file per checkpoint, written to a temporary name, fsync'd and renamed,
//! so a crash mid-write leaves the previous one intact. Layout (little-endian):
//!
//! ```text
//! "PBRLCKP4" | u64 n | n × section | u64 len | tensors (libtorch) | u32 CRC-32 of all before
//! section = u64 len | name (UTF-8) | u64 len | JSON | u64 len | bytes
//! ```
//!
//! Each part of a run that has state (the loop, the environment, SAC, the replay buffer, the
//! reward model, the candidate store, the preference buffer, the feedback schedule, each plugin)
//! is [`Stateful`]: it writes its own [`Section`] under its own name and reads it back. A
//! section's tensors are stored in the one libtorch blob as `SECTION/TENSOR`. Loading refuses a
//! file with a duplicate section name, and [`Checkpoint::restore`] refuses one that lacks a
//! section the run needs or holds one it has no part for, naming them. A truncated or corrupted
//! file fails the CRC or the length checks and is reported by name; a file of an older format
//! says which.

use std::collections::{BTreeMap, HashMap};
use std::io::Write;
use std::path::{Path, PathBuf};

use pbrl_sim::rng::{RngState, SimRng};
use serde::{Deserialize, Serialize};
use tch::Tensor;

use crate::error::{PbrlError, Result, io};

const MAGIC: &[u8; 8] = b"PBRLCKP4";
/// The header of format 3 (one JSON metadata block for the loop, named byte sections).
const MAGIC_3: &[u8; 8] = b"PBRLCKP3";
/// The header of format 2 (positional sections, before the methods were modules).
const MAGIC_2: &[u8; 8] = b"PBRLCKP2";

/// One part's state: JSON for small values (counters, RNG states), raw bytes for large ones
/// (the replay buffer), and named tensors (networks, optimiser moments).
#[derive(Default)]
pub struct Section {
    pub json: serde_json::Value,
    pub bytes: Vec<u8>,
    pub tensors: Vec<(String, Tensor)>,
}

impl Section {
    /// A section holding `value` as JSON.
    pub fn of_json(value: &impl Serialize) -> std::result::Result<Section, String> {
        Ok(Section {
            json: serde_json::to_value(value).map_err(|e| e.to_string())?,
            ..Section::default()
        })
    }

    /// Its JSON as a `T`.
    pub fn json_as<T: serde::de::DeserializeOwned>(&self) -> std::result::Result<T, String> {
        T::deserialize(&self.json).map_err(|e| e.to_string())
    }

    /// Copies its tensors into `into` by name, checking that every one is there with the same
    /// shape.
    pub fn copy_tensors_into(&self, into: &[(String, Tensor)]) -> std::result::Result<(), String> {
        let saved: HashMap<&str, &Tensor> =
            self.tensors.iter().map(|(n, t)| (n.as_str(), t)).collect();
        tch::no_grad(|| {
            for (name, t) in into {
                let src = saved
                    .get(name.as_str())
                    .ok_or_else(|| format!("has no tensor {name}"))?;
                if src.size() != t.size() {
                    return Err(format!(
                        "tensor {name} has shape {:?}, the config makes {:?}",
                        src.size(),
                        t.size()
                    ));
                }
                t.shallow_clone().copy_(&src.to_device(t.device()));
            }
            Ok(())
        })
    }
}

/// A part of a run that saves its own state in its own checkpoint section.
pub trait Stateful {
    /// Its state now.
    fn save(&self) -> std::result::Result<Section, String>;
    /// Puts back what [`Stateful::save`] wrote.
    fn restore(&mut self, section: Section) -> std::result::Result<(), String>;
}

/// [`Stateful`] for a part that keeps no state between rounds (its settings and the step decide
/// what it does): it saves an empty section and restores from it. `crate::stateless!(Rune);`
#[macro_export]
macro_rules! stateless {
    ($part:ty) => {
        impl $crate::io::checkpoint::Stateful for $part {
            fn save(&self) -> ::std::result::Result<$crate::io::checkpoint::Section, String> {
                Ok($crate::io::checkpoint::Section::default())
            }

            fn restore(
                &mut self,
                _section: $crate::io::checkpoint::Section,
            ) -> ::std::result::Result<(), String> {
                Ok(())
            }
        }
    };
}

/// A part reached through a borrow (`Box::new(&mut run.sac)` in a [`Parts`] list).
impl<T: Stateful + ?Sized> Stateful for &mut T {
    fn save(&self) -> std::result::Result<Section, String> {
        (**self).save()
    }

    fn restore(&mut self, section: Section) -> std::result::Result<(), String> {
        (**self).restore(section)
    }
}

/// The parts of a run with their section names, in the order they are saved and restored.
pub type Parts<'a> = Vec<(String, Box<dyn Stateful + 'a>)>;

/// A loaded checkpoint: its sections by name.
pub struct Checkpoint {
    sections: BTreeMap<String, Section>,
    path: PathBuf,
}

impl Checkpoint {
    /// Takes the section called `name` out, or an error naming the file and the section.
    pub fn take(&mut self, name: &str) -> Result<Section> {
        self.sections
            .remove(name)
            .ok_or_else(|| bad(&self.path, format!("has no {name} section")))
    }

    /// The names of the sections it holds.
    pub fn names(&self) -> Vec<&str> {
        self.sections.keys().map(String::as_str).collect()
    }

    /// Restores each of `parts` from its section. Every part must find its section and every
    /// section its part: a missing or unknown one is an error naming all of them, before any
    /// part is touched.
    pub fn restore(mut self, parts: Parts<'_>) -> Result<()> {
        let missing: Vec<&str> = parts
            .iter()
            .map(|(n, _)| n.as_str())
            .filter(|n| !self.sections.contains_key(*n))
            .collect();
        let unknown: Vec<&str> = self
            .sections
            .keys()
            .map(String::as_str)
            .filter(|n| !parts.iter().any(|(p, _)| p == n))
            .collect();
        if !missing.is_empty() || !unknown.is_empty() {
            let mut why = Vec::new();
            if !missing.is_empty() {
                why.push(format!(
                    "lacks the section(s) {} this run needs",
                    missing.join(", ")
                ));
            }
            if !unknown.is_empty() {
                why.push(format!(
                    "holds section(s) {} that this run has no part for",
                    unknown.join(", ")
                ));
            }
            return Err(bad(
                &self.path,
                format!(
                    "{}: it was written by a run of another configuration; resume the run \
                     whose checkpoints these are",
                    why.join(" and ")
                ),
            ));
        }
        for (name, mut part) in parts {
            let section = self.take(&name)?;
            part.restore(section)
                .map_err(|m| bad(&self.path, format!("{name}: {m}")))?;
        }
        Ok(())
    }
}

fn bad(path: &Path, message: impl Into<String>) -> PbrlError {
    PbrlError::Checkpoint {
        path: path.to_path_buf(),
        message: message.into(),
    }
}

/// Writes `bytes` to `path` atomically: temp file in the same folder, fsync, rename, fsync folder.
/// A write that fails (a full disk, say) removes its temp file: no partial file is left, and
/// the file at `path`, if any, is untouched.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    let tmp = path.with_extension("tmp");
    let written = (|| -> Result<()> {
        let mut f = std::fs::File::create(&tmp).map_err(io(&tmp))?;
        f.write_all(bytes).map_err(io(&tmp))?;
        f.sync_all().map_err(io(&tmp))?;
        std::fs::rename(&tmp, path).map_err(io(path))
    })();
    if written.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    written?;
    if let Some(dir) = path.parent()
        && let Ok(d) = std::fs::File::open(dir)
    {
        let _ = d.sync_all();
    }
    Ok(())
}

fn push_part(buf: &mut Vec<u8>, part: &[u8]) {
    buf.extend_from_slice(&(part.len() as u64).to_le_bytes());
    buf.extend_from_slice(part);
}

/// Saves each part's state under its name; a name used twice is an error naming it.
pub fn save(path: &Path, parts: &Parts<'_>) -> Result<()> {
    let mut sections = Vec::with_capacity(parts.len());
    for (name, part) in parts {
        if sections.iter().any(|(n, _): &(&str, Section)| n == name) {
            return Err(bad(path, format!("two parts of the run save as {name}")));
        }
        let section = part.save().map_err(|m| bad(path, format!("{name}: {m}")))?;
        sections.push((name.as_str(), section));
    }
    write_sections(path, &sections)
}

fn write_sections(path: &Path, sections: &[(&str, Section)]) -> Result<()> {
    let mut buf =
        Vec::with_capacity(sections.iter().map(|s| s.1.bytes.len()).sum::<usize>() + (1 << 20));
    buf.extend_from_slice(MAGIC);
    buf.extend_from_slice(&(sections.len() as u64).to_le_bytes());
    let mut named: Vec<(String, &Tensor)> = Vec::new();
    for (name, section) in sections {
        let json = serde_json::to_vec(&section.json).map_err(|e| bad(path, e.to_string()))?;
        for part in [name.as_bytes(), &json, &section.bytes] {
            push_part(&mut buf, part);
        }
        named.extend(
            section
                .tensors
                .iter()
                .map(|(n, t)| (format!("{name}/{n}"), t)),
        );
    }
    let named: Vec<(&str, &Tensor)> = named.iter().map(|(n, t)| (n.as_str(), *t)).collect();
    let mut tbytes = Vec::new();
    Tensor::save_multi_to_stream(&named, &mut tbytes)?;
    push_part(&mut buf, &tbytes);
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

/// The file's bytes before its CRC, once the CRC matches.
fn checked_body<'a>(path: &Path, bytes: &'a [u8]) -> Result<&'a [u8]> {
    if bytes.len() < MAGIC.len() + 4 {
        return Err(bad(path, "is too short to be a pbrl checkpoint"));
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
    Ok(body)
}

/// The preference buffer (JSON pairs) of a checkpoint of any format pbrl has written, so that
/// runs made by an earlier pbrl can still be read (`pbrl prefs export`, the coverage maps of
/// `pbrl report`) though only the current format resumes.
pub fn preferences(path: &Path) -> Result<Vec<u8>> {
    let bytes = std::fs::read(path).map_err(io(path))?;
    if bytes.starts_with(MAGIC) {
        return Ok(load(path)?.take("preferences")?.bytes);
    }
    let old = bytes.starts_with(MAGIC_2) || bytes.starts_with(MAGIC_3);
    if !old {
        return Err(bad(path, "is not a pbrl checkpoint (bad header)"));
    }
    let body = checked_body(path, &bytes)?;
    let mut pos = MAGIC_2.len();
    read_section(body, &mut pos, "metadata", path)?;
    read_section(body, &mut pos, "tensors", path)?;
    let count = read_u64(body, &mut pos).ok_or_else(|| bad(path, "ends before its blob count"))?;
    for i in 0..count {
        // Format 2: positional blobs, the preferences third; format 3: (name, bytes) pairs.
        let (name, part) = if bytes.starts_with(MAGIC_2) {
            let part = read_section(body, &mut pos, &format!("blob {i}"), path)?;
            ((i == 2).then_some("preferences"), part)
        } else {
            let name = read_section(body, &mut pos, &format!("name of section {i}"), path)?;
            (
                (name == b"preferences").then_some("preferences"),
                read_section(body, &mut pos, "preferences", path)?,
            )
        };
        if name.is_some() {
            return Ok(part.to_vec());
        }
    }
    Err(bad(
        path,
        format!(
            "is a checkpoint of an earlier format with {count} sections: it holds no preferences"
        ),
    ))
}

pub fn load(path: &Path) -> Result<Checkpoint> {
    let bytes = std::fs::read(path).map_err(io(path))?;
    for (magic, format) in [(MAGIC_2, 2), (MAGIC_3, 3)] {
        if bytes.starts_with(magic) {
            return Err(bad(
                path,
                format!(
                    "was written by an earlier pbrl (checkpoint format {format}; this pbrl \
                     reads format 4, where each part of the run saves its own section): \
                     continue the run with the pbrl of the git revision in its meta.toml, or \
                     train it again"
                ),
            ));
        }
    }
    if bytes.len() < MAGIC.len() + 4 || &bytes[..MAGIC.len()] != MAGIC {
        return Err(bad(
            path,
            "is not a pbrl checkpoint (bad header); delete it to resume from the previous one",
        ));
    }
    let body = checked_body(path, &bytes)?;
    let mut pos = MAGIC.len();
    let count =
        read_u64(body, &mut pos).ok_or_else(|| bad(path, "ends before its section count"))?;
    let mut sections = BTreeMap::new();
    for i in 0..count {
        let name = read_section(body, &mut pos, &format!("name of section {i}"), path)?;
        let name = String::from_utf8(name.to_vec())
            .map_err(|_| bad(path, format!("section {i} has a name that is not UTF-8")))?;
        let json = serde_json::from_slice(read_section(body, &mut pos, &name, path)?)
            .map_err(|e| bad(path, format!("{name}: {e}")))?;
        let bytes = read_section(body, &mut pos, &name, path)?.to_vec();
        let section = Section {
            json,
            bytes,
            tensors: Vec::new(),
        };
        if sections.insert(name.clone(), section).is_some() {
            return Err(bad(path, format!("holds two sections named {name}")));
        }
    }
    let tensors = Tensor::load_multi_from_stream(std::io::Cursor::new(read_section(
        body, &mut pos, "tensors", path,
    )?))
    .map_err(|e| bad(path, format!("tensors: {e}")))?;
    for (full, t) in tensors {
        let (name, tensor) = full
            .split_once('/')
            .ok_or_else(|| bad(path, format!("tensor {full} names no section")))?;
        let section = sections
            .get_mut(name)
            .ok_or_else(|| bad(path, format!("tensor {full} belongs to no section")))?;
        section.tensors.push((tensor.to_string(), t));
    }
    Ok(Checkpoint {
        sections,
        path: path.to_path_buf(),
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

    /// A write that fails after its temp file exists (here the rename, onto a folder; a full
    /// disk fails the same way a step earlier) leaves neither a partial file nor the temp file.
    #[test]
    fn a_failed_atomic_write_leaves_no_partial_file() {
        let dir = std::env::temp_dir().join(format!("pbrl-atomic-{}", std::process::id()));
        let target = dir.join("step-000000010.pbrl");
        std::fs::create_dir_all(target.join("occupied")).unwrap();
        assert!(write_atomic(&target, b"checkpoint bytes").is_err());
        assert!(
            !target.with_extension("tmp").exists(),
            "the temp file was left behind"
        );
        assert!(target.is_dir(), "what stood at the path is untouched");
        let _ = std::fs::remove_dir_all(&dir);
    }

    /// A part with a counter (JSON), a blob (bytes) and a tensor.
    struct Part {
        n: u64,
        blob: Vec<u8>,
        w: Tensor,
    }

    impl Part {
        fn new(n: u64) -> Part {
            Part {
                n,
                blob: vec![n as u8; 3],
                w: Tensor::from_slice(&[n as f32, 2.0, 3.0]),
            }
        }
    }

    impl Stateful for Part {
        fn save(&self) -> std::result::Result<Section, String> {
            Ok(Section {
                bytes: self.blob.clone(),
                tensors: vec![("w".into(), self.w.shallow_clone())],
                ..Section::of_json(&self.n)?
            })
        }

        fn restore(&mut self, section: Section) -> std::result::Result<(), String> {
            self.n = section.json_as()?;
            self.blob = section.bytes.clone();
            section.copy_tensors_into(&[("w".into(), self.w.shallow_clone())])
        }
    }

    fn parts<'a>(named: Vec<(&str, &'a mut Part)>) -> Parts<'a> {
        named
            .into_iter()
            .map(|(n, p)| (n.to_string(), Box::new(p) as Box<dyn Stateful + 'a>))
            .collect()
    }

    fn temp_dir(tag: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("pbrl-ckpt-{tag}-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        dir
    }

    #[test]
    fn each_part_gets_back_its_own_section() {
        let dir = temp_dir("round");
        let path = dir.join(file_name(42));
        let (mut a, mut b) = (Part::new(1), Part::new(2));
        save(&path, &parts(vec![("a", &mut a), ("b", &mut b)])).unwrap();
        let (mut a2, mut b2) = (Part::new(0), Part::new(0));
        let ckpt = load(&path).unwrap();
        assert_eq!(ckpt.names(), ["a", "b"]);
        ckpt.restore(parts(vec![("b", &mut b2), ("a", &mut a2)]))
            .unwrap();
        for (got, want) in [(&a2, &a), (&b2, &b)] {
            assert_eq!((got.n, &got.blob), (want.n, &want.blob));
            assert_eq!(
                Vec::<f32>::try_from(&got.w).unwrap(),
                Vec::<f32>::try_from(&want.w).unwrap()
            );
        }
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn duplicate_missing_and_unknown_sections_are_refused_by_name() {
        let dir = temp_dir("names");
        let path = dir.join(file_name(1));
        let (mut a, mut b) = (Part::new(1), Part::new(2));
        let e = save(&path, &parts(vec![("a", &mut a), ("a", &mut b)]))
            .err()
            .unwrap()
            .to_string();
        assert!(e.contains("two parts of the run save as a"), "{e}");
        assert!(!path.exists(), "a refused save wrote a file");

        save(&path, &parts(vec![("a", &mut a), ("b", &mut b)])).unwrap();
        let (mut x, mut y) = (Part::new(0), Part::new(0));
        let e = load(&path)
            .unwrap()
            .restore(parts(vec![("a", &mut x), ("c", &mut y)]))
            .err()
            .unwrap()
            .to_string();
        assert!(
            e.contains("lacks the section(s) c") && e.contains("holds section(s) b"),
            "{e}"
        );
        assert_eq!(x.n, 0, "a part was restored from a refused checkpoint");

        // A file with the same name twice (hand-made: save refuses to write one).
        let mut raw = MAGIC.to_vec();
        raw.extend_from_slice(&2u64.to_le_bytes());
        for _ in 0..2 {
            for part in [&b"a"[..], b"1", b""] {
                push_part(&mut raw, part);
            }
        }
        let mut tensors = Vec::new();
        let none: &[(&str, &Tensor)] = &[];
        Tensor::save_multi_to_stream(none, &mut tensors).unwrap();
        push_part(&mut raw, &tensors);
        let crc = crc32fast::hash(&raw);
        raw.extend_from_slice(&crc.to_le_bytes());
        std::fs::write(&path, &raw).unwrap();
        let e = load(&path).err().unwrap().to_string();
        assert!(e.contains("two sections named a"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn every_kind_of_damage_is_a_named_error() {
        let dir = temp_dir("damage");
        let path = dir.join(file_name(42));
        let mut a = Part::new(1);
        save(&path, &parts(vec![("a", &mut a)])).unwrap();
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
        for (magic, format) in [(MAGIC_2, "format 2"), (MAGIC_3, "format 3")] {
            let mut old = bytes.clone();
            old[..8].copy_from_slice(magic);
            std::fs::write(&cut, &old).unwrap();
            let e = load(&cut).err().unwrap().to_string();
            assert!(e.contains(format) && e.contains("meta.toml"), "{e}");
        }
        assert_eq!(list(&dir).len(), 2);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    /// A file of an earlier format: metadata, tensors, then the blobs, positional (format 2)
    /// or named (format 3).
    fn old_file(magic: &[u8; 8], blobs: &[(&str, &[u8])]) -> Vec<u8> {
        let mut b = magic.to_vec();
        for part in [&b"{\"step\":5}"[..], &[1, 2, 3][..]] {
            push_part(&mut b, part);
        }
        b.extend_from_slice(&(blobs.len() as u64).to_le_bytes());
        for (name, part) in blobs {
            if magic == MAGIC_3 {
                push_part(&mut b, name.as_bytes());
            }
            push_part(&mut b, part);
        }
        let crc = crc32fast::hash(&b);
        b.extend_from_slice(&crc.to_le_bytes());
        b
    }

    #[test]
    fn the_preferences_of_every_format_are_read() {
        let dir = temp_dir("prefs");
        let path = dir.join(file_name(5));
        let blobs = [
            ("replay", &b"r"[..]),
            ("candidates", b"c"),
            ("preferences", b"[1,2]"),
        ];
        for magic in [MAGIC_2, MAGIC_3] {
            std::fs::write(&path, old_file(magic, &blobs)).unwrap();
            assert_eq!(preferences(&path).unwrap(), b"[1,2]");
        }
        let mut prefs = crate::preference::buffer::PreferenceBuffer::default();
        let v4 = dir.join(file_name(6));
        save(
            &v4,
            &vec![(
                "preferences".to_string(),
                Box::new(&mut prefs) as Box<dyn Stateful>,
            )],
        )
        .unwrap();
        assert_eq!(preferences(&v4).unwrap(), b"[]");
        let mut bytes = old_file(MAGIC_2, &blobs);
        bytes[12] ^= 0xff;
        std::fs::write(&path, &bytes).unwrap();
        let e = preferences(&path).err().unwrap().to_string();
        assert!(e.contains("checksum mismatch"), "{e}");
        std::fs::write(&path, old_file(MAGIC_3, &blobs[..1])).unwrap();
        let e = preferences(&path).err().unwrap().to_string();
        assert!(
            e.contains("1 sections") && e.contains("no preferences"),
            "{e}"
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }
}

/// [`RngState`] in JSON (u128 and byte arrays as strings).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct SavedRng {
    seed: String,
    stream: u64,
    word_pos: String,
}

impl SavedRng {
    pub fn of(rng: &SimRng) -> Self {
        let s = rng.state();
        SavedRng {
            seed: s.seed.iter().map(|b| format!("{b:02x}")).collect(),
            stream: s.stream,
            word_pos: s.word_pos.to_string(),
        }
    }

    pub fn restore(&self) -> Option<SimRng> {
        let mut seed = [0u8; 32];
        for (i, b) in seed.iter_mut().enumerate() {
            *b = u8::from_str_radix(self.seed.get(2 * i..2 * i + 2)?, 16).ok()?;
        }
        Some(SimRng::from_state(&RngState {
            seed,
            stream: self.stream,
            word_pos: self.word_pos.parse().ok()?,
        }))
    }
}

/// `#[serde(with = "checkpoint::rng")]`: a [`SimRng`] field saved as its [`SavedRng`].
pub mod rng {
    use pbrl_sim::rng::SimRng;
    use serde::{Deserialize, Deserializer, Serialize, Serializer};

    use super::SavedRng;

    pub fn serialize<S: Serializer>(rng: &SimRng, s: S) -> Result<S::Ok, S::Error> {
        SavedRng::of(rng).serialize(s)
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<SimRng, D::Error> {
        SavedRng::deserialize(d)?
            .restore()
            .ok_or_else(|| serde::de::Error::custom("an RNG state is malformed"))
    }
}
