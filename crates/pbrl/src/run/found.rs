//! Run folders as the reports read them (`pbrl report`, `pbrl plot`, coverage maps): found
//! under the paths given (a run folder, or a folder of them such as a sweep's root or
//! `results/`), each with its resolved config, its config keys flattened, its evaluations and
//! the step its feedback budget ran out. Committed runs (config, meta and CSV logs only) and live
//! run folders read the same.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use crate::error::{PbrlError, Result};
use crate::methods::Config;
use crate::run::{CsvTable, RunDir};

/// What a run's evaluations are measured by in the reports: the true return, or on Meta-World
/// the share of successful evaluation episodes in percent (B-Pref's `success_rate` column of
/// eval.csv), which is what the paper reports for Meta-World tasks.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Metric {
    Return,
    SuccessRate,
}

impl Metric {
    /// How tables and plots name it.
    pub fn name(self) -> &'static str {
        match self {
            Metric::Return => "return",
            Metric::SuccessRate => "success rate %",
        }
    }
}

/// One run folder, read.
#[derive(Debug, Clone)]
pub struct FoundRun {
    pub dir: PathBuf,
    pub config: Config,
    /// Every config key, dotted, with its value as TOML writes it.
    pub keys: BTreeMap<String, String>,
    /// What `evals` and `final_episodes` measure.
    pub metric: Metric,
    /// (step, evaluation return or success rate) rows.
    pub evals: Vec<(usize, f64)>,
    /// The step of the query that spent the feedback budget.
    pub feedback_end: Option<usize>,
    /// The return (success: 0 or 100) of every episode of the last evaluation
    /// (`eval_episodes.csv`); `None` for runs written before pbrl kept that file, or when it
    /// lacks the last evaluation.
    pub final_episodes: Option<Vec<f64>>,
    /// Where and how it was made (its meta.toml).
    pub meta: RunMeta,
    /// The reward model at each query round (queries.csv): its accuracy on the labelled pairs
    /// after the round's training, and its Spearman correlation with the true reward over the
    /// newest episode (NaN where that is undefined). Empty for runs without preferences (SAC).
    pub query_fit: Vec<(f64, f64)>,
}

/// Where and how a run was made, from its meta.toml, so that a table can say when its runs
/// mix machines or precisions (a run's numbers depend on both: libtorch picks its kernels by
/// the CPU's flags).
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord)]
pub struct RunMeta {
    /// The CPU model and the kernel-deciding flags meta recorded: `AMD EPYC (avx2 fma)`, or
    /// `AMD EPYC (flags not recorded)` for runs from before pbrl kept them; a GPU run names
    /// its device first (`cuda on AMD EPYC (…)`).
    pub machine: String,
    /// `f32` or `bf16`. Runs from before the setting existed say nothing and were f32, the
    /// only precision pbrl had.
    pub precision: String,
    /// The git revision, shortened to 7 digits (`-dirty` kept), or `unknown`.
    pub revision: String,
}

impl RunMeta {
    /// `dir`'s meta.toml read; what it lacks (or a missing file) reads as unknown.
    pub fn read(dir: &Path) -> RunMeta {
        let t: toml::Table = std::fs::read_to_string(dir.join(crate::io::files::META))
            .ok()
            .and_then(|s| toml::from_str(&s).ok())
            .unwrap_or_default();
        let text = |k: &str| t.get(k).and_then(|v| v.as_str()).map(str::to_string);
        let cpu = text("cpu").unwrap_or_else(|| "unknown CPU".into());
        let flags = match t.get("cpu_flags").and_then(|v| v.as_array()) {
            Some(a) if a.is_empty() => "no AVX2".to_string(),
            Some(a) => a
                .iter()
                .filter_map(|f| f.as_str())
                .collect::<Vec<_>>()
                .join(" "),
            None => "flags not recorded".to_string(),
        };
        let device = text("device").unwrap_or_else(|| "cpu".into());
        let on = if device == "cpu" {
            String::new()
        } else {
            format!("{device} on ")
        };
        let revision = text("git_revision").map_or("unknown".into(), |r| {
            let dirty = r.ends_with("-dirty");
            let short: String = r.trim_end_matches("-dirty").chars().take(7).collect();
            if dirty {
                format!("{short}-dirty")
            } else {
                short
            }
        });
        RunMeta {
            machine: format!("{on}{cpu} ({flags})"),
            precision: text("precision").unwrap_or_else(|| "f32".into()),
            revision,
        }
    }
}

/// `t`'s keys dotted (`sac.batch`), with their values as TOML writes them, into `out`.
pub fn flatten(t: &toml::Table, prefix: &str, out: &mut BTreeMap<String, String>) {
    for (k, v) in t {
        let name = if prefix.is_empty() {
            k.clone()
        } else {
            format!("{prefix}.{k}")
        };
        match v {
            toml::Value::Table(sub) => flatten(sub, &name, out),
            other => {
                out.insert(name, other.to_string());
            }
        }
    }
}

fn find_runs(p: &Path, out: &mut Vec<PathBuf>) -> Result<()> {
    if p.join(crate::io::files::CONFIG).exists() {
        out.push(p.to_path_buf());
        return Ok(());
    }
    let entries = std::fs::read_dir(p).map_err(|e| PbrlError::RunDir {
        path: p.to_path_buf(),
        message: format!("is neither a run folder nor a folder of runs ({e})"),
    })?;
    let mut dirs: Vec<PathBuf> = entries
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|d| d.is_dir())
        .collect();
    dirs.sort();
    for d in dirs {
        find_runs(&d, out)?;
    }
    Ok(())
}

/// The step at which a run's feedback budget of `max` pairs was spent (from its queries.csv).
pub fn feedback_end(dir: &Path, max: usize) -> Option<usize> {
    let t = CsvTable::read(&dir.join(crate::io::files::QUERIES_CSV)).ok()?;
    let steps = t.values::<usize>("step").ok()?;
    let totals = t.values::<usize>("total_feedback").ok()?;
    steps
        .into_iter()
        .zip(totals)
        .find_map(|(step, total)| (total >= max && max > 0).then_some(step))
}

/// Every evaluated run under `paths`, in path order; an error if there is none.
pub fn load_runs(paths: &[PathBuf]) -> Result<Vec<FoundRun>> {
    let mut dirs = Vec::new();
    for p in paths {
        find_runs(p, &mut dirs)?;
    }
    let mut runs = Vec::new();
    for dir in dirs {
        runs.extend(load_run(&dir)?);
    }
    if runs.is_empty() {
        let given: Vec<String> = paths.iter().map(|p| p.display().to_string()).collect();
        return Err(PbrlError::RunDir {
            path: paths.first().cloned().unwrap_or_default(),
            message: format!("no evaluated runs under {}", given.join(", ")),
        });
    }
    Ok(runs)
}

/// The run folder `dir`, read; `None` when it has not been evaluated yet.
pub fn load_run(dir: &Path) -> Result<Option<FoundRun>> {
    let (_, config) = RunDir::open(dir)?;
    let (metric, evals) = metric_rows(dir)?;
    if evals.is_empty() {
        return Ok(None);
    }
    let mut keys = BTreeMap::new();
    let table: toml::Table = toml::from_str(&config.to_toml()).unwrap_or_default();
    flatten(&table, "", &mut keys);
    let last_step = evals.last().map(|e| e.0);
    Ok(Some(FoundRun {
        feedback_end: feedback_end(dir, config.max_feedback()),
        final_episodes: last_step.and_then(|s| episodes_at(dir, s, metric)),
        meta: RunMeta::read(dir),
        query_fit: query_fit(dir),
        dir: dir.to_path_buf(),
        config,
        keys,
        metric,
        evals,
    }))
}

/// (reward accuracy, Spearman) of each query round in `dir`'s queries.csv; empty without it.
fn query_fit(dir: &Path) -> Vec<(f64, f64)> {
    let Ok(t) = CsvTable::read(&dir.join(crate::io::files::QUERIES_CSV)) else {
        return Vec::new();
    };
    match (
        t.values::<f64>("reward_accuracy"),
        t.values::<f64>("spearman"),
    ) {
        (Ok(acc), Ok(rho)) => acc.into_iter().zip(rho).collect(),
        _ => Vec::new(),
    }
}

/// (step, true return) rows of a run's eval.csv, by column name.
pub fn eval_rows(run: &Path) -> Result<Vec<(usize, f64)>> {
    step_rows(
        &CsvTable::read(&run.join(crate::io::files::EVAL_CSV))?,
        "true_episode_reward",
    )
}

/// (step, `column`) rows of an eval.csv read.
fn step_rows(t: &CsvTable, column: &str) -> Result<Vec<(usize, f64)>> {
    let steps = t.values::<usize>("step")?;
    let values = t.values::<f64>(column)?;
    Ok(steps.into_iter().zip(values).collect())
}

/// The run's evaluations by its metric: (step, success rate) where eval.csv has B-Pref's
/// `success_rate` column (Meta-World), else (step, true return).
pub fn metric_rows(run: &Path) -> Result<(Metric, Vec<(usize, f64)>)> {
    let t = CsvTable::read(&run.join(crate::io::files::EVAL_CSV))?;
    if t.header.iter().any(|h| h == "success_rate") {
        Ok((Metric::SuccessRate, step_rows(&t, "success_rate")?))
    } else {
        Ok((Metric::Return, step_rows(&t, "true_episode_reward")?))
    }
}

/// Each evaluation episode's `metric` at `step` (eval_episodes.csv: its return, or its success
/// as 0 or 100), if the run has them.
pub fn episodes_at(run: &Path, step: usize, metric: Metric) -> Option<Vec<f64>> {
    let t = CsvTable::read(&run.join(crate::io::files::EVAL_EPISODES_CSV)).ok()?;
    let steps = t.values::<usize>("step").ok()?;
    let returns: Vec<f64> = match metric {
        Metric::Return => t.values::<f64>("true_return").ok()?,
        Metric::SuccessRate => t
            .values::<f64>("success")
            .ok()?
            .into_iter()
            .map(|s| 100.0 * s)
            .collect(),
    };
    let at: Vec<f64> = steps
        .into_iter()
        .zip(returns)
        .filter(|&(s, _)| s == step)
        .map(|(_, r)| r)
        .collect();
    (!at.is_empty()).then_some(at)
}
