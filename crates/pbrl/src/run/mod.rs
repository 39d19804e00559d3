//! A run is a directory (docs/design.md, rule 2):
//!
//! ```text
//! RUN/config.toml      the resolved configuration (what `pbrl resume RUN` reads back)
//! RUN/meta.toml        pbrl version, git revision, seed, threads, device, start time, command
//! RUN/train.csv        one row per training episode: episode, episode_reward, true_episode_reward, step
//! RUN/eval.csv         one row per evaluation, same columns (B-Pref's)
//! RUN/eval_episodes.csv one row per evaluation episode: step, episode, true_return (+ success)
//! RUN/queries.csv      one row per query round (PbRL methods): feedback, labels, r̂'s accuracy
//! RUN/events.out.tfevents.*  the same numbers and SAC's losses for TensorBoard (`log.tensorboard`)
//! RUN/checkpoints/     step-NNNNNNNNN.pbrl, the newest two kept
//! RUN/run.lock         locked by the one process training in the folder (its pid and host inside)
//! ```

pub mod found;
pub mod resolve;

use std::fs::{File, OpenOptions};
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use crate::error::{PbrlError, Result, io};
use crate::io::{checkpoint, files};
use crate::methods::Config;

pub const CSV_HEADER: &str = "episode,episode_reward,true_episode_reward,step";

/// The text a lock file holds ("pid N on HOST"), for messages.
fn holder_text(lock: &Path) -> String {
    std::fs::read_to_string(lock)
        .ok()
        .map(|t| t.trim().to_string())
        .filter(|t| !t.is_empty())
        .unwrap_or_else(|| "a pbrl process".into())
}

/// The pbrl revision a run folder's meta.toml names, for error messages.
fn written_by(path: &Path) -> String {
    std::fs::read_to_string(path.join(files::META))
        .ok()
        .and_then(|t| {
            t.lines()
                .find(|l| l.starts_with("git_revision"))
                .and_then(|l| l.split('"').nth(1).map(|r| format!("pbrl at {r}")))
        })
        .unwrap_or_else(|| "an unknown pbrl (no meta.toml)".into())
}

pub struct RunDir {
    pub path: PathBuf,
}

/// A run folder taken by this process for training ([`RunDir::lock`]). The kernel lets go of it
/// when the process ends, however it ends (a SIGKILL leaves no stale lock behind).
#[derive(Debug)]
pub struct RunLock {
    _file: File,
}

/// The human-label store of `folder` (`labels.sqlite`, written by runs with `--teacher human`;
/// any folder holding one will do), for serving, exporting and importing labels.
pub fn open_labels(folder: &Path) -> Result<pbrl_human::store::LabelStore> {
    use files::LABELS;
    let path = folder.join(LABELS);
    if !path.exists() {
        return Err(run_err(
            folder,
            format!("has no {LABELS}: it is written by runs with --teacher human"),
        ));
    }
    pbrl_human::store::LabelStore::open(&path).map_err(|e| run_err(&path, e.to_string()))
}

/// The feedback budget (`feedback.max_feedback`) of the run in `folder`, from its
/// config.toml; 0 when the folder holds no readable run config or the budget is unset.
pub fn feedback_budget(folder: &Path) -> i64 {
    std::fs::read_to_string(folder.join(files::CONFIG))
        .ok()
        .and_then(|t| t.parse::<toml::Table>().ok())
        .and_then(|t| t.get("feedback")?.get("max_feedback")?.as_integer())
        .unwrap_or(0)
}

fn run_err(path: &Path, message: impl Into<String>) -> PbrlError {
    PbrlError::RunDir {
        path: path.to_path_buf(),
        message: message.into(),
    }
}

impl RunDir {
    /// Makes a new run folder; refuses one that already holds a run.
    pub fn create(path: &Path, config: &Config, meta: &str) -> Result<Self> {
        if path.join(files::CONFIG).exists() {
            return Err(run_err(
                path,
                "already holds a run; continue it with `pbrl resume`, or pick another --out",
            ));
        }
        std::fs::create_dir_all(path.join(files::CHECKPOINTS)).map_err(io(path))?;
        checkpoint::write_atomic(&path.join(files::CONFIG), config.to_toml().as_bytes())?;
        checkpoint::write_atomic(&path.join(files::META), meta.as_bytes())?;
        // Meta-World adds B-Pref's success columns: the episode's success (any step succeeded)
        // in train.csv, the percentage of successful evaluation episodes in eval.csv.
        let mw = pbrl_sim::is_metaworld(&config.task);
        for (name, extra) in [
            (files::TRAIN_CSV, ",true_episode_success"),
            (files::EVAL_CSV, ",success_rate"),
        ] {
            let extra = if mw { extra } else { "" };
            checkpoint::write_atomic(
                &path.join(name),
                format!("{CSV_HEADER}{extra}\n").as_bytes(),
            )?;
        }
        let dir = RunDir {
            path: path.to_path_buf(),
        };
        dir.ensure_eval_episodes_log(mw)?;
        Ok(dir)
    }

    /// Writes [`files::EVAL_EPISODES_CSV`]'s header unless the file exists: `step, episode,
    /// true_return`, and on Meta-World `success` (0 or 1).
    pub fn ensure_eval_episodes_log(&self, metaworld: bool) -> Result<()> {
        let path = self.path.join(files::EVAL_EPISODES_CSV);
        if path.exists() {
            return Ok(());
        }
        let success = if metaworld { ",success" } else { "" };
        checkpoint::write_atomic(
            &path,
            format!("step,episode,true_return{success}\n").as_bytes(),
        )
    }

    /// Opens an existing run and reads its configuration.
    pub fn open(path: &Path) -> Result<(Self, Config)> {
        let file = path.join(files::CONFIG);
        let text = std::fs::read_to_string(&file).map_err(|e| {
            run_err(
                path,
                format!("has no readable config.toml ({e}); is it a pbrl run folder?"),
            )
        })?;
        let mut table: toml::Table = toml::from_str(&text)
            .map_err(|e| run_err(&file, format!("config.toml: {}", e.message())))?;
        crate::config::migrate(&mut table);
        crate::methods::migrate(&mut table);
        let config: Config =
            toml::Value::Table(table)
                .try_into()
                .map_err(|e: toml::de::Error| {
                    run_err(
                        &file,
                        format!(
                            "config.toml: {} (written by {}; this is pbrl {})",
                            e.message(),
                            written_by(path),
                            env!("CARGO_PKG_VERSION")
                        ),
                    )
                })?;
        config.validate()?;
        Ok((
            RunDir {
                path: path.to_path_buf(),
            },
            config,
        ))
    }

    /// Whether the run folder at `path` holds a finished run: its checkpoint at the final step
    /// exists (written when the loop ends).
    pub fn is_finished(path: &Path) -> bool {
        RunDir::open(path).is_ok_and(|(run, config)| {
            run.checkpoints()
                .join(checkpoint::file_name(config.steps))
                .exists()
        })
    }

    pub fn checkpoints(&self) -> PathBuf {
        self.path.join(files::CHECKPOINTS)
    }

    /// Takes the run folder for this process's training, so that a second `pbrl resume` (or a
    /// second sweep) cannot write the same logs and checkpoints at once: fails, naming the
    /// process that has it, while another process trains here.
    pub fn lock(&self) -> Result<RunLock> {
        let path = self.path.join(files::LOCK);
        let mut file = OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(false)
            .open(&path)
            .map_err(io(&path))?;
        match file.try_lock() {
            Ok(()) => {
                let host = std::fs::read_to_string("/proc/sys/kernel/hostname")
                    .map_or_else(|_| "this machine".into(), |h| h.trim().to_string());
                file.set_len(0).map_err(io(&path))?;
                writeln!(file, "pid {} on {host}", std::process::id()).map_err(io(&path))?;
                Ok(RunLock { _file: file })
            }
            Err(std::fs::TryLockError::WouldBlock) => Err(run_err(
                &self.path,
                format!(
                    "is being trained by another process ({}, from {}); wait for it to end or stop it (SIGTERM writes a checkpoint), then run this again",
                    holder_text(&path),
                    files::LOCK
                ),
            )),
            Err(std::fs::TryLockError::Error(e)) => Err(io(&path)(e)),
        }
    }

    /// Who trains in the run folder at `path` right now (the lock file's text), if anyone.
    pub fn trained_by(path: &Path) -> Option<String> {
        let lock = path.join(files::LOCK);
        let file = File::open(&lock).ok()?;
        match file.try_lock_shared() {
            Ok(()) => None,
            Err(std::fs::TryLockError::WouldBlock) => Some(holder_text(&lock)),
            Err(std::fs::TryLockError::Error(_)) => None,
        }
    }

    pub fn latest_checkpoint(&self) -> Option<PathBuf> {
        checkpoint::list(&self.checkpoints()).pop()
    }

    /// The preference buffer D^p of the run's newest checkpoint, in labelling order (`config`:
    /// the run's, from [`RunDir::open`]).
    pub fn preferences(
        &self,
        config: &Config,
    ) -> Result<crate::preference::buffer::PreferenceBuffer> {
        if !crate::config::learns_reward(&config.algo) {
            return Err(run_err(
                &self.path,
                format!("is a `{}` run: it has no preferences", config.algo),
            ));
        }
        let Some(ckpt) = self.latest_checkpoint() else {
            // A kept run: no checkpoints, but the pairs it wrote when it finished.
            let kept = self.path.join(files::PREFERENCES_F16);
            if kept.exists() {
                return crate::preference::buffer::PreferenceBuffer::read_f16(&kept);
            }
            return Err(run_err(
                &self.path,
                format!("has no checkpoint yet and no {}", files::PREFERENCES_F16),
            ));
        };
        // The preferences of checkpoints written by an earlier pbrl are read too.
        let bytes = checkpoint::preferences(&ckpt)?;
        let pairs = serde_json::from_slice(&bytes).map_err(|e| PbrlError::Checkpoint {
            path: ckpt.clone(),
            message: format!("preferences: {e}"),
        })?;
        Ok(crate::preference::buffer::PreferenceBuffer { pairs })
    }

    /// Removes all but the newest `keep` checkpoints.
    pub fn prune_checkpoints(&self, keep: usize) {
        let all = checkpoint::list(&self.checkpoints());
        for old in &all[..all.len().saturating_sub(keep)] {
            let _ = std::fs::remove_file(old);
        }
    }

    pub fn csv(&self, name: &str) -> Result<CsvLog> {
        CsvLog::open(&self.path.join(name))
    }
}

/// An append-only CSV log with B-Pref's columns.
pub struct CsvLog {
    path: PathBuf,
    out: BufWriter<File>,
}

impl CsvLog {
    fn open(path: &Path) -> Result<Self> {
        let f = OpenOptions::new()
            .append(true)
            .open(path)
            .map_err(io(path))?;
        Ok(CsvLog {
            path: path.to_path_buf(),
            out: BufWriter::new(f),
        })
    }

    /// One row; `success` (Meta-World) is the fifth column.
    pub fn row(
        &mut self,
        episode: u64,
        episode_reward: f64,
        true_episode_reward: f64,
        step: usize,
        success: Option<f64>,
    ) -> Result<()> {
        let extra = success.map_or(String::new(), |s| format!(",{s}"));
        writeln!(
            self.out,
            "{episode},{episode_reward},{true_episode_reward},{step}{extra}"
        )
        .map_err(io(&self.path))
    }

    /// One row of another log's columns (already joined by commas).
    pub fn line(&mut self, cells: &str) -> Result<()> {
        writeln!(self.out, "{cells}").map_err(io(&self.path))
    }

    /// Flushes and fsyncs, so the rows survive a crash.
    pub fn sync(&mut self) -> Result<()> {
        self.out.flush().map_err(io(&self.path))?;
        self.out.get_ref().sync_data().map_err(io(&self.path))
    }

    /// Drops every row whose `step` column is after `step`: a resumed run rewrites them
    /// identically.
    pub fn truncate_after(path: &Path, step: usize) -> Result<()> {
        let text = std::fs::read_to_string(path).map_err(io(path))?;
        let column = text
            .lines()
            .next()
            .and_then(|h| h.split(',').position(|c| c == "step"))
            .ok_or_else(|| run_err(path, "has no `step` column in its header"))?;
        let mut kept = String::new();
        for (i, line) in text.lines().enumerate() {
            let row_step = line
                .split(',')
                .nth(column)
                .and_then(|s| s.parse::<usize>().ok());
            if i == 0 || row_step.is_some_and(|s| s <= step) {
                kept.push_str(line);
                kept.push('\n');
            }
        }
        checkpoint::write_atomic(path, kept.as_bytes())
    }
}

/// A CSV log read back by column name (train.csv, eval.csv, queries.csv). pbrl writes these
/// files itself with numbers only (no quoting, no commas inside cells), so a reader that splits
/// on commas is exact; what it adds over splitting by hand is that every cell is found by its
/// header's name, and a bad cell is an error naming the file, line and column.
#[derive(Debug, Clone)]
pub struct CsvTable {
    pub path: PathBuf,
    pub header: Vec<String>,
    pub rows: Vec<Vec<String>>,
}

impl CsvTable {
    pub fn read(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path).map_err(io(path))?;
        let mut lines = text.lines();
        let header: Vec<String> = lines
            .next()
            .ok_or_else(|| run_err(path, "is empty (no header row)"))?
            .split(',')
            .map(String::from)
            .collect();
        let rows = lines
            .filter(|l| !l.is_empty())
            .map(|l| l.split(',').map(String::from).collect())
            .collect();
        Ok(CsvTable {
            path: path.to_path_buf(),
            header,
            rows,
        })
    }

    fn index(&self, name: &str) -> Result<usize> {
        self.header.iter().position(|h| h == name).ok_or_else(|| {
            run_err(
                &self.path,
                format!(
                    "has no column `{name}` (its columns: {})",
                    self.header.join(", ")
                ),
            )
        })
    }

    /// Every row's value in column `name`; an empty cell is `None` (a column a row leaves out,
    /// as PPE's columns of a QPA run).
    pub fn column<T: std::str::FromStr>(&self, name: &str) -> Result<Vec<Option<T>>> {
        let i = self.index(name)?;
        self.rows
            .iter()
            .enumerate()
            .map(|(n, row)| match row.get(i).map(String::as_str) {
                None | Some("") => Ok(None),
                Some(cell) => cell.parse().map(Some).map_err(|_| {
                    run_err(
                        &self.path,
                        format!("line {}: `{name}` = {cell:?} is not a number", n + 2),
                    )
                }),
            })
            .collect()
    }

    /// Column `name` where every row must have a value.
    pub fn values<T: std::str::FromStr>(&self, name: &str) -> Result<Vec<T>> {
        self.column(name)?
            .into_iter()
            .enumerate()
            .map(|(n, v)| {
                v.ok_or_else(|| run_err(&self.path, format!("line {}: `{name}` is empty", n + 2)))
            })
            .collect()
    }

    /// The last row's cell of column `name`, if the table has rows and that column.
    pub fn last(&self, name: &str) -> Option<&str> {
        let i = self.index(name).ok()?;
        self.rows.last()?.get(i).map(String::as_str)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn csv_tables_read_by_column_name_and_name_bad_cells() {
        let dir = std::env::temp_dir().join(format!("pbrl-csv-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("eval.csv");
        std::fs::write(
            &p,
            "episode,episode_reward,step,extra\n1,2.5,1000,\n2,3.5,2000,7\n",
        )
        .unwrap();
        let t = CsvTable::read(&p).unwrap();
        assert_eq!(t.values::<usize>("step").unwrap(), vec![1000, 2000]);
        assert_eq!(t.column::<f64>("extra").unwrap(), vec![None, Some(7.0)]);
        assert_eq!(t.last("episode_reward"), Some("3.5"));
        let err = t.values::<f64>("extra").unwrap_err().to_string();
        assert!(err.contains("line 2") && err.contains("extra"), "{err}");
        let err = t
            .values::<f64>("true_episode_reward")
            .unwrap_err()
            .to_string();
        assert!(err.contains("no column `true_episode_reward`"), "{err}");
        std::fs::write(&p, "step\nabc\n").unwrap();
        let err = CsvTable::read(&p)
            .unwrap()
            .values::<usize>("step")
            .unwrap_err()
            .to_string();
        assert!(err.contains("\"abc\" is not a number"), "{err}");
        std::fs::write(&p, "episode,step\n1,1000\n2,2000\n").unwrap();
        CsvLog::truncate_after(&p, 1999).unwrap();
        assert_eq!(
            std::fs::read_to_string(&p).unwrap(),
            "episode,step\n1,1000\n"
        );
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn a_config_with_the_earlier_surf_judged_key_loads_as_its_window() {
        let dir = std::env::temp_dir().join(format!("pbrl-migrate-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let config = crate::run::resolve::load("cpu", None, &["algo=\"surf\"".into()]).unwrap();
        let text = config.to_toml().replace("window = 5", "judged = 50");
        assert!(text.contains("judged = 50"), "the test writes the old key");
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(dir.join("config.toml"), &text).unwrap();
        let (_, loaded) = RunDir::open(&dir).unwrap();
        assert_eq!(loaded, config, "judged 50 of 60 is window 5");

        // A key no migration knows: the message names the pbrl that wrote the folder.
        std::fs::write(
            dir.join("config.toml"),
            format!("{text}\n[future]\nx = 1\n"),
        )
        .unwrap();
        std::fs::write(dir.join("meta.toml"), "git_revision = \"abc1234\"\n").unwrap();
        let err = RunDir::open(&dir)
            .err()
            .map(|e| e.to_string())
            .unwrap_or_default();
        assert!(err.contains("written by pbrl at abc1234"), "{err}");
        let _ = std::fs::remove_dir_all(&dir);
    }
}
