//! The files of a run folder, named here and nowhere else: the library writes them through
//! `RunDir` and reads them through `RunDir`, `CsvTable` and `found`; reports and the
//! command line use these names.

/// The resolved settings of the run (every key), from which it is reproduced.
pub const CONFIG: &str = "config.toml";
/// Who made the run: pbrl's revision, the machine (CPU model and flags), the start time.
pub const META: &str = "meta.toml";
/// One row per training episode.
pub const TRAIN_CSV: &str = "train.csv";
/// One row per evaluation: the mean return (and success rate) over its episodes.
pub const EVAL_CSV: &str = "eval.csv";
/// Every evaluation episode's return (eval.csv has their mean): what the paper's statistic,
/// the mean and std over the final evaluation's episodes of all seeds pooled, is computed
/// from.
pub const EVAL_EPISODES_CSV: &str = "eval_episodes.csv";
/// One row per query round: labels so far, the reward model's fit, its agreement with the
/// true reward.
pub const QUERIES_CSV: &str = "queries.csv";
/// A finished PbRL run's labelled pairs in half precision (`PreferenceBuffer::write_f16`):
/// what a report's coverage maps read once the run's checkpoints are gone.
pub const PREFERENCES_F16: &str = "preferences.f16";
/// The file a process holds locked (flock) for as long as it trains in the folder.
pub const LOCK: &str = "run.lock";
/// The folder of the run's checkpoints, `step-N.pbrl`.
pub const CHECKPOINTS: &str = "checkpoints";
/// The human teacher's label store (SQLite), written by runs with `--teacher human`.
pub const LABELS: &str = "labels.sqlite";
