//! What a sweep is (`pbrl sweep`): the spec from a sweep file and flags, resolved into one job
//! per run folder (task × algorithm × grid point × seed, and the rows of its `[[table]]`s) with
//! its `pbrl train` arguments, and what to do with each folder (start, resume, skip). `pbrl sweep`
//! runs the jobs, `pbrl sweep --on slurm` submits them to Slurm, `pbrl report --sweep` reads
//! their results; all read the plan from this module.

use pbrl::io::files;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use pbrl::run::RunDir;
use serde::Deserialize;

/// What a sweep is: a file and/or flags (`pbrl sweep`'s, which override the file's values).
#[derive(Debug, Clone, Default)]
pub struct SweepSpec {
    /// A sweep file (TOML).
    pub file: Option<PathBuf>,
    pub root: Option<PathBuf>,
    pub preset: Option<String>,
    pub teacher: Option<String>,
    pub tasks: Vec<String>,
    pub algos: Vec<String>,
    /// Seeds: a list (0,1,2) or a range (0-4).
    pub seeds: Option<String>,
    /// Runs at once.
    pub jobs: Option<usize>,
    /// libtorch threads per run.
    pub threads: Option<usize>,
    /// `key=value` overrides for every run.
    pub set: Vec<String>,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SweepFile {
    pub root: Option<PathBuf>,
    pub preset: Option<String>,
    pub teacher: Option<String>,
    pub tasks: Option<Vec<String>>,
    pub algos: Option<Vec<String>>,
    pub seeds: Option<Vec<u64>>,
    pub jobs: Option<usize>,
    pub threads: Option<usize>,
    pub set: Option<Vec<String>>,
    pub grid: Option<BTreeMap<String, Vec<toml::Value>>>,
    pub slurm: Option<SlurmConfig>,
    pub table: Option<Vec<TableSpec>>,
    pub also: Option<Vec<AlsoSpec>>,
}

/// An `[[also]]` of a sweep file: more runs beside the product, `tasks` × `algos` × `seeds`
/// (each the sweep's own where left out) at every grid point, e.g. Table 1's five more seeds for
/// two methods on one task. Its runs are the sweep's like any other: run, skipped when done,
/// reported by `pbrl report --sweep`. `--tasks`, `--algos` and `--seeds` on the command line
/// replace the file's product and also pick from these runs: only those whose task, algorithm
/// and seed are among the ones given. A `[[table]]` row whose algorithm an `[[also]]` names is
/// run by that `[[also]]` alone (at its seeds), not by the sweep's product.
///
/// ```toml
/// [[also]]
/// tasks = ["walker-walk"]
/// algos = ["ppe", "qpa"]
/// seeds = [5, 6, 7, 8, 9]
/// ```
#[derive(Debug, Clone, Default, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AlsoSpec {
    pub tasks: Option<Vec<String>>,
    pub algos: Option<Vec<String>>,
    pub seeds: Option<Vec<u64>>,
}

/// A `[[table]]` of a sweep file: a comparison against one default, as the paper's ablation
/// tables are (Tables 3–7): the `base` algorithm at its defaults, other `algos` at theirs, and
/// the base with one key of `vary` changed at a time (not their product, which `[grid]` is).
/// `pbrl sweep` runs every row on every task and seed of the sweep (with `--algos` given, only
/// the rows whose algorithm is among them: a varied row's algorithm is the base's);
/// `pbrl report --sweep FILE` writes the table with Welch's p of each row against the base row.
///
/// ```toml
/// [[table]]
/// title = "Mixture ratio κ (Table 5)"
/// base = "ppe"
/// vary = { "ppe.kappa" = [0.0, 0.25, 0.75, 1.0] }
/// paper = { "ppe" = "908.09 ± 55.30", "ppe.kappa=0.0" = "722.33 ± 256.97" }
/// ```
///
/// A table over several tasks gives each task's paper numbers as `"TASK/ROW"` keys.
#[derive(Debug, Clone, Default, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TableSpec {
    pub title: String,
    pub base: String,
    #[serde(default)]
    pub algos: Vec<String>,
    #[serde(default)]
    pub vary: BTreeMap<String, Vec<toml::Value>>,
    /// The paper's numbers, printed beside ours: by row label (`"ppe"`) for every task, or by
    /// `"TASK/ROW"` (`"cheetah-run/ppe"`) for one task's, which wins over the other.
    #[serde(default)]
    pub paper: BTreeMap<String, String>,
}

/// One row of a `[[table]]`: the runs of `algo` with the `point` overrides.
#[derive(Debug, Clone, PartialEq)]
pub struct TableRow {
    /// `ppe` for an algorithm at its defaults, `ppe.kappa=0.25` for a varied key.
    pub label: String,
    pub algo: String,
    pub point: Vec<String>,
}

impl TableSpec {
    /// The base row first, then `algos`, then each varied value, in key order.
    pub fn rows(&self) -> Vec<TableRow> {
        let plain = |algo: &str| TableRow {
            label: algo.to_string(),
            algo: algo.to_string(),
            point: Vec::new(),
        };
        let mut rows = vec![plain(&self.base)];
        rows.extend(self.algos.iter().map(|a| plain(a)));
        for (key, values) in &self.vary {
            for v in values {
                let point = vec![format!("{key}={}", value_text(v))];
                rows.push(TableRow {
                    label: point_name(&point),
                    algo: self.base.clone(),
                    point,
                });
            }
        }
        rows
    }

    /// The paper's number for `row` on `task`, if the table gives one.
    pub fn paper_value(&self, task: &str, row: &str) -> Option<&str> {
        self.paper
            .get(&format!("{task}/{row}"))
            .or_else(|| self.paper.get(row))
            .map(String::as_str)
    }

    fn check(&self, tasks: &[String]) -> Result<()> {
        if let Some((key, _)) = self.vary.iter().find(|(_, v)| v.is_empty()) {
            bail!("table {:?}: vary key {key} has no values", self.title);
        }
        let labels: Vec<String> = self.rows().into_iter().map(|r| r.label).collect();
        for key in self.paper.keys() {
            let (task, row) = match key.split_once('/') {
                Some((task, row)) => (Some(task), row),
                None => (None, key.as_str()),
            };
            if !labels.iter().any(|l| l == row) {
                bail!(
                    "table {:?}: paper value for {key:?}, whose row {row:?} is not one of the table's rows ({}); name a row as it is listed",
                    self.title,
                    labels.join(", ")
                );
            }
            // A known task the sweep does not run (a file's tasks narrowed by --tasks) just has
            // no row to show its value; an unknown one is a typo.
            if let Some(task) = task
                .filter(|t| !tasks.iter().any(|x| x == t) && !pbrl_sim::task_names().contains(t))
            {
                bail!(
                    "table {:?}: paper value for {key:?}, whose task {task:?} is neither one of the sweep's tasks ({}) nor a task pbrl knows (`pbrl tasks` lists them)",
                    self.title,
                    tasks.join(", ")
                );
            }
        }
        Ok(())
    }
}

/// One run of the sweep.
#[derive(Debug, Clone, PartialEq)]
pub struct Job {
    pub task: String,
    pub algo: String,
    pub seed: u64,
    /// The grid point: `key=value` overrides, in key order.
    pub point: Vec<String>,
    pub dir: PathBuf,
}

/// The resolved sweep.
#[derive(Debug, Clone, PartialEq)]
pub struct Sweep {
    pub root: PathBuf,
    pub preset: String,
    pub teacher: String,
    pub jobs: usize,
    pub threads: usize,
    pub set: Vec<String>,
    pub runs: Vec<Job>,
    pub slurm: SlurmConfig,
    pub tables: Vec<TableSpec>,
}

/// A job's method as the report names it: the algorithm, with its grid point in parentheses.
pub fn job_method(algo: &str, point: &[String]) -> String {
    if point.is_empty() {
        algo.to_string()
    } else {
        format!("{algo} ({})", point_name(point).replace(',', ", "))
    }
}

pub fn parse_seeds(s: &str) -> Result<Vec<u64>> {
    let bad = || anyhow::anyhow!("--seeds {s:?}: give a list like 0,1,2 or a range like 0-4");
    if let Some((a, b)) = s.split_once('-') {
        let (a, b): (u64, u64) = (
            a.trim().parse().map_err(|_| bad())?,
            b.trim().parse().map_err(|_| bad())?,
        );
        if b < a {
            return Err(bad());
        }
        return Ok((a..=b).collect());
    }
    s.split(',')
        .map(|x| x.trim().parse().map_err(|_| bad()))
        .collect()
}

/// Whether the command line's values (`--tasks`, `--algos`, `--seeds`) take `x`: any value when
/// it gave none.
fn given_takes<T: PartialEq>(given: &[T], x: &T) -> bool {
    given.is_empty() || given.contains(x)
}

/// An `[[also]]`'s own values (the sweep's where it has none), those among `given` when the
/// command line gave any.
fn pick<T: Clone + PartialEq>(own: Option<Vec<T>>, sweep: &[T], given: &[T]) -> Vec<T> {
    own.unwrap_or_else(|| sweep.to_vec())
        .into_iter()
        .filter(|x| given_takes(given, x))
        .collect()
}

/// A TOML value as it is written on a command line (`0.5`, `true`, `"pebble"`).
fn value_text(v: &toml::Value) -> String {
    match v {
        toml::Value::String(s) => format!("\"{s}\""),
        other => other.to_string(),
    }
}

/// The folder name of a grid point: `key=value,…` (strings unquoted).
fn point_name(point: &[String]) -> String {
    point
        .iter()
        .map(|p| p.replace('"', ""))
        .collect::<Vec<_>>()
        .join(",")
}

/// A sweep's spec resolved into its runs, every run's configuration checked before any starts.
pub fn resolve(args: &SweepSpec) -> Result<Sweep> {
    let file = read_file(args.file.as_deref())?;
    let tasks = given_or(&args.tasks, file.tasks);
    let algos = given_or(&args.algos, file.algos);
    // The command line's seeds (none given: empty), which also pick from the [[also]]s.
    let given_seeds = match &args.seeds {
        Some(s) => parse_seeds(s)?,
        None => Vec::new(),
    };
    let seeds = if args.seeds.is_some() {
        given_seeds.clone()
    } else {
        file.seeds.unwrap_or_else(|| vec![0])
    };
    let tables = file.table.unwrap_or_default();
    for t in &tables {
        t.check(&tasks)?;
    }
    if tasks.is_empty() || (algos.is_empty() && tables.is_empty()) || seeds.is_empty() {
        bail!(
            "a sweep needs at least one task, algorithm and seed (--tasks walker-walk --algos ppe,qpa --seeds 0-4, or a sweep file)"
        );
    }
    let jobs = args.jobs.or(file.jobs).unwrap_or(1);
    let threads = args.threads.or(file.threads).unwrap_or(1);
    if jobs == 0 || threads == 0 {
        bail!("--jobs {jobs} --threads {threads}: both must be at least 1");
    }
    let mut set = file.set.unwrap_or_default();
    set.extend(args.set.iter().cloned());
    let points = grid_points(file.grid.unwrap_or_default())?;
    let root = args
        .root
        .clone()
        .or(file.root)
        .unwrap_or_else(|| PathBuf::from("runs/sweep"));
    let product = Block {
        tasks: tasks.clone(),
        combos: product_combos(&algos, &points, &tables, &file.also, &args.algos),
        seeds: seeds.clone(),
    };
    let mut blocks = vec![product];
    // Then each [[also]]'s own tasks × algorithms × seeds at every grid point, as far as the
    // command line's --tasks / --algos / --seeds (when given) pick them.
    for also in file.also.unwrap_or_default() {
        let algos = pick(also.algos, &algos, &args.algos);
        blocks.push(Block {
            tasks: pick(also.tasks, &tasks, &args.tasks),
            combos: combos_at(&algos, &points),
            seeds: pick(also.seeds, &seeds, &given_seeds),
        });
    }
    let sweep = Sweep {
        runs: jobs_of(&root, &blocks),
        root,
        preset: args
            .preset
            .clone()
            .or(file.preset)
            .unwrap_or_else(|| "cpu".into()),
        teacher: args
            .teacher
            .clone()
            .or(file.teacher)
            .unwrap_or_else(|| "oracle".into()),
        jobs,
        threads,
        set,
        slurm: file.slurm.unwrap_or_default(),
        tables,
    };
    check_configs(&sweep)?;
    Ok(sweep)
}

/// The sweep file, or an empty one when none is given.
fn read_file(path: Option<&Path>) -> Result<SweepFile> {
    let Some(p) = path else {
        return Ok(SweepFile::default());
    };
    let text = std::fs::read_to_string(p)
        .with_context(|| format!("cannot read sweep file {}", p.display()))?;
    toml::from_str(&text).with_context(|| format!("sweep file {}", p.display()))
}

/// The command line's values when it gave any, else the file's.
fn given_or(given: &[String], file: Option<Vec<String>>) -> Vec<String> {
    if given.is_empty() {
        file.unwrap_or_default()
    } else {
        given.to_vec()
    }
}

/// The `[grid]`'s cartesian product, keys in order: each point a list of `key=value`.
fn grid_points(grid: BTreeMap<String, Vec<toml::Value>>) -> Result<Vec<Vec<String>>> {
    let mut points: Vec<Vec<String>> = vec![Vec::new()];
    for (key, values) in grid {
        if values.is_empty() {
            bail!("grid key {key} has no values");
        }
        let (key, values) = (&key, &values);
        points = points
            .iter()
            .flat_map(|p| {
                values.iter().map(move |v| {
                    let mut q = p.clone();
                    q.push(format!("{key}={}", value_text(v)));
                    q
                })
            })
            .collect();
    }
    Ok(points)
}

/// An algorithm at a grid point (or a table row's overrides).
type Combo = (String, Vec<String>);

/// Tasks × combos × seeds: the product of a sweep, or of one `[[also]]`.
struct Block {
    tasks: Vec<String>,
    combos: Vec<Combo>,
    seeds: Vec<u64>,
}

/// Every algorithm at every grid point.
fn combos_at(algos: &[String], points: &[Vec<String>]) -> Vec<Combo> {
    algos
        .iter()
        .flat_map(|a| points.iter().map(|p| (a.clone(), p.clone())))
        .collect()
}

/// The sweep's own combos: its algorithms at every grid point, then each table's rows (those of
/// the command line's `--algos`, when given). A row whose algorithm an `[[also]]` names runs
/// there, at that block's tasks and seeds, not here.
fn product_combos(
    algos: &[String],
    points: &[Vec<String>],
    tables: &[TableSpec],
    also: &Option<Vec<AlsoSpec>>,
    given_algos: &[String],
) -> Vec<Combo> {
    let in_also = |algo: &str| {
        also.iter()
            .flatten()
            .any(|b| b.algos.iter().flatten().any(|a| a == algo))
    };
    let mut combos = combos_at(algos, points);
    for row in tables.iter().flat_map(TableSpec::rows) {
        if given_takes(given_algos, &row.algo) && !(row.point.is_empty() && in_also(&row.algo)) {
            combos.push((row.algo, row.point));
        }
    }
    combos
}

/// One job per run folder of the blocks, in order; a folder twice is one job.
fn jobs_of(root: &Path, blocks: &[Block]) -> Vec<Job> {
    let mut runs: Vec<Job> = Vec::new();
    for b in blocks {
        for task in &b.tasks {
            for (algo, point) in &b.combos {
                for &seed in &b.seeds {
                    let mut dir = root.join(task).join(algo);
                    if !point.is_empty() {
                        dir = dir.join(point_name(point));
                    }
                    let dir = dir.join(format!("seed{seed}"));
                    if runs.iter().any(|j| j.dir == dir) {
                        continue;
                    }
                    runs.push(Job {
                        task: task.clone(),
                        algo: algo.clone(),
                        seed,
                        point: point.clone(),
                        dir,
                    });
                }
            }
        }
    }
    runs
}

/// Every run's configuration must be valid before anything starts.
fn check_configs(sweep: &Sweep) -> Result<()> {
    for j in &sweep.runs {
        let mut o = vec![
            format!("task=\"{}\"", j.task),
            format!("algo=\"{}\"", j.algo),
            format!("seed={}", j.seed),
            format!("threads={}", sweep.threads),
        ];
        o.extend(sweep.set.iter().cloned());
        o.extend(j.point.iter().cloned());
        pbrl::run::resolve::load(&sweep.preset, None, &o)
            .with_context(|| format!("run {}", j.dir.display()))?;
    }
    Ok(())
}

/// What the sweep does with a job: its folder holds a finished run (skip), the folder is gone
/// or empty but `results/` keeps a finished copy made with today's config (skip, [`kept`]), the
/// folder holds an interrupted run (resume), or nothing of it exists (start). `pbrl sweep`, its
/// `--dry-run`, `pbrl sweep status` and `--on slurm` all decide with [`plan`].
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Action {
    Skip,
    Kept(PathBuf),
    Resume,
    Start,
}

impl Action {
    /// Whether the job still has training to do (resume or start).
    pub fn pending(&self) -> bool {
        matches!(self, Action::Resume | Action::Start)
    }
}

/// What the sweep does with job `j` (`exe` prints the config it would run today, to compare
/// with a kept copy's).
pub fn plan(sweep: &Sweep, j: &Job, exe: &Path) -> Action {
    if RunDir::is_finished(&j.dir) {
        Action::Skip
    } else if j.dir.join(files::CONFIG).exists() {
        Action::Resume
    } else {
        kept(sweep, j, exe).map_or(Action::Start, Action::Kept)
    }
}

/// The committed copy of a job's run folder (`scripts/keep-runs`: `runs/X` → `results/X`,
/// relative to the working directory), if it holds a finished run whose config is the one this
/// job would run today (its thread count and checkpoint cadence aside): such a job is done, even
/// on a machine whose `runs/` is gone. A kept run with another config (defaults changed since)
/// does not count.
fn kept(sweep: &Sweep, j: &Job, exe: &Path) -> Option<PathBuf> {
    let kept = kept_path(&j.dir)?;
    if !kept.join(files::EVAL_CSV).exists() {
        return None;
    }
    let (_, stored) = RunDir::open(&kept).ok()?;
    let out = std::process::Command::new(exe)
        .args(train_args(sweep, j))
        .arg("--print-config")
        .output()
        .ok()?;
    let mut today: pbrl::Config = toml::from_str(&String::from_utf8_lossy(&out.stdout)).ok()?;
    // The thread count and the checkpoint cadence say how a run was trained and saved, not
    // which run it is (a checkpoint consumes no randomness): a kept run is done whatever
    // `--threads` or `checkpoint_every` the sweep gives its unfinished runs now.
    today.threads = stored.threads;
    today.checkpoint_every = stored.checkpoint_every;
    let last_step = pbrl::run::CsvTable::read(&kept.join(files::EVAL_CSV))
        .ok()?
        .values::<usize>("step")
        .ok()?
        .last()
        .copied();
    (out.status.success() && stored == today && last_step == Some(today.steps)).then_some(kept)
}

/// Where `scripts/keep-runs` keeps a copy of the run folder `dir` (`runs/X` → `results/X`).
pub fn kept_path(dir: &Path) -> Option<PathBuf> {
    Some(Path::new("results").join(dir.strip_prefix("runs").ok()?))
}

/// The `pbrl train` arguments of a job (after the binary).
pub fn train_args(sweep: &Sweep, j: &Job) -> Vec<String> {
    let mut a: Vec<String> = [
        "train",
        "--task",
        &j.task,
        "--algo",
        &j.algo,
        "--teacher",
        &sweep.teacher,
        "--preset",
        &sweep.preset,
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    a.extend([
        "--seed".into(),
        j.seed.to_string(),
        "--threads".into(),
        sweep.threads.to_string(),
        "--out".into(),
        j.dir.display().to_string(),
    ]);
    a.extend(sweep.set.iter().cloned());
    a.extend(j.point.iter().cloned());
    a
}

/// The `[slurm]` table of a sweep file (see `slurm.rs`).
#[derive(Debug, Clone, Default, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SlurmConfig {
    pub cpus: Option<usize>,
    pub gpus: Option<usize>,
    pub mem: Option<String>,
    pub time: Option<String>,
    pub partition: Option<String>,
    pub account: Option<String>,
    pub max_running: Option<usize>,
    pub extra: Option<Vec<String>>,
}

/// The return of a run's newest evaluation (eval.csv's last row).
pub fn final_return(dir: &Path) -> Option<f64> {
    pbrl::run::CsvTable::read(&dir.join(files::EVAL_CSV))
        .ok()?
        .last("true_episode_reward")?
        .parse()
        .ok()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sweep_file(tag: &str, text: &str) -> PathBuf {
        let dir =
            std::env::temp_dir().join(format!("pbrl-report-sweep-{tag}-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("sweep.toml");
        std::fs::write(&path, text).unwrap();
        path
    }

    fn spec(file: &Path) -> SweepSpec {
        SweepSpec {
            file: Some(file.to_path_buf()),
            ..SweepSpec::default()
        }
    }

    fn dirs(s: &Sweep) -> Vec<String> {
        s.runs.iter().map(|j| j.dir.display().to_string()).collect()
    }

    #[test]
    fn seeds_are_a_list_or_an_inclusive_range() {
        assert_eq!(parse_seeds("0-4").unwrap(), vec![0, 1, 2, 3, 4]);
        assert_eq!(parse_seeds("3, 1,2").unwrap(), vec![3, 1, 2]);
        assert_eq!(parse_seeds("7").unwrap(), vec![7]);
        for bad in ["4-1", "a", "1,,2", "-3"] {
            let e = parse_seeds(bad).unwrap_err().to_string();
            assert!(e.contains(bad) && e.contains("0-4"), "{e}");
        }
    }

    #[test]
    fn a_grid_is_the_product_of_its_keys_in_key_order() {
        let f = sweep_file(
            "grid",
            r#"
root = "runs/g"
tasks = ["walker-walk"]
algos = ["ppe"]
seeds = [0, 1]
[grid]
"ppe.kappa" = [0.25, 0.5]
"feedback.segment" = [25]
"#,
        );
        let s = resolve(&spec(&f)).unwrap();
        assert_eq!(
            dirs(&s),
            [
                "runs/g/walker-walk/ppe/feedback.segment=25,ppe.kappa=0.25/seed0",
                "runs/g/walker-walk/ppe/feedback.segment=25,ppe.kappa=0.25/seed1",
                "runs/g/walker-walk/ppe/feedback.segment=25,ppe.kappa=0.5/seed0",
                "runs/g/walker-walk/ppe/feedback.segment=25,ppe.kappa=0.5/seed1",
            ]
        );
        assert_eq!(s.runs[0].point, ["feedback.segment=25", "ppe.kappa=0.25"]);
        assert_eq!(
            job_method("ppe", &s.runs[0].point),
            "ppe (feedback.segment=25, ppe.kappa=0.25)"
        );
        assert_eq!((s.preset.as_str(), s.teacher.as_str()), ("cpu", "oracle"));
    }

    #[test]
    fn flags_override_the_file_and_pick_from_its_also_blocks() {
        let f = sweep_file(
            "also",
            r#"
root = "runs/a"
tasks = ["walker-walk", "cheetah-run"]
algos = ["ppe", "pebble"]
seeds = [0, 1]
jobs = 2
[[also]]
tasks = ["walker-walk"]
algos = ["ppe"]
seeds = [5, 6]
"#,
        );
        let all = resolve(&spec(&f)).unwrap();
        assert_eq!(all.runs.len(), 2 * 2 * 2 + 2);
        assert_eq!(all.jobs, 2);
        assert!(dirs(&all).contains(&"runs/a/walker-walk/ppe/seed6".to_string()));
        let picked = resolve(&SweepSpec {
            algos: vec!["ppe".into()],
            seeds: Some("1,5".into()),
            jobs: Some(3),
            ..spec(&f)
        })
        .unwrap();
        assert_eq!(
            dirs(&picked),
            // The product now runs the given seeds; the [[also]]'s seed 5 is one of its folders.
            [
                "runs/a/walker-walk/ppe/seed1",
                "runs/a/walker-walk/ppe/seed5",
                "runs/a/cheetah-run/ppe/seed1",
                "runs/a/cheetah-run/ppe/seed5",
            ]
        );
        assert_eq!(picked.jobs, 3);
    }

    #[test]
    fn a_table_adds_its_rows_and_a_run_folder_is_one_job() {
        let f = sweep_file(
            "table",
            r#"
root = "runs/t"
tasks = ["walker-walk"]
algos = ["ppe"]
[[table]]
title = "kappa"
base = "ppe"
algos = ["qpa"]
vary = { "ppe.kappa" = [0.0, 1.0] }
paper = { "ppe" = "908", "walker-walk/ppe.kappa=0.0" = "722" }
"#,
        );
        let s = resolve(&spec(&f)).unwrap();
        assert_eq!(
            dirs(&s),
            [
                "runs/t/walker-walk/ppe/seed0",
                "runs/t/walker-walk/qpa/seed0",
                "runs/t/walker-walk/ppe/ppe.kappa=0.0/seed0",
                "runs/t/walker-walk/ppe/ppe.kappa=1.0/seed0",
            ]
        );
        let t = &s.tables[0];
        let labels: Vec<_> = t.rows().into_iter().map(|r| r.label).collect();
        assert_eq!(labels, ["ppe", "qpa", "ppe.kappa=0.0", "ppe.kappa=1.0"]);
        assert_eq!(t.paper_value("walker-walk", "ppe.kappa=0.0"), Some("722"));
        assert_eq!(t.paper_value("cheetah-run", "ppe"), Some("908"));
        assert_eq!(t.paper_value("cheetah-run", "ppe.kappa=0.0"), None);
    }

    #[test]
    fn bad_sweeps_are_refused_naming_what_is_wrong() {
        let cases = [
            ("no-tasks", "algos = [\"ppe\"]\n", "at least one task"),
            (
                "typo",
                "tasks = [\"walker-walk\"]\nalgo = [\"ppe\"]\n",
                "algo",
            ),
            (
                "empty-grid",
                "tasks = [\"walker-walk\"]\nalgos = [\"ppe\"]\n[grid]\n\"ppe.kappa\" = []\n",
                "grid key ppe.kappa has no values",
            ),
            (
                "bad-key",
                "tasks = [\"walker-walk\"]\nalgos = [\"ppe\"]\nset = [\"ppe.kapa=1\"]\n",
                "ppe.kapa",
            ),
            (
                "paper-row",
                "tasks = [\"walker-walk\"]\n[[table]]\ntitle = \"t\"\nbase = \"ppe\"\npaper = { \"qpa\" = \"1\" }\n",
                "row \"qpa\" is not one of the table's rows",
            ),
            (
                "paper-task",
                "tasks = [\"walker-walk\"]\n[[table]]\ntitle = \"t\"\nbase = \"ppe\"\npaper = { \"walker-wlak/ppe\" = \"1\" }\n",
                "task \"walker-wlak\"",
            ),
        ];
        for (tag, text, expected) in cases {
            let e = format!("{:#}", resolve(&spec(&sweep_file(tag, text))).unwrap_err());
            assert!(e.contains(expected), "{tag}: {e}");
        }
        let f = sweep_file(
            "jobs",
            "tasks = [\"walker-walk\"]\nalgos = [\"ppe\"]\njobs = 0\n",
        );
        let e = resolve(&spec(&f)).unwrap_err().to_string();
        assert!(e.contains("--jobs 0"), "{e}");
    }

    #[test]
    fn a_job_trains_with_the_sweep_settings_then_its_own_point() {
        let f = sweep_file(
            "args",
            "root = \"runs/x\"\ntasks = [\"walker-walk\"]\nalgos = [\"ppe\"]\nseeds = [3]\nset = [\"steps=2000\"]\n[grid]\n\"ppe.kappa\" = [0.5]\n",
        );
        let s = resolve(&SweepSpec {
            threads: Some(2),
            preset: Some("cpu-quick".into()),
            ..spec(&f)
        })
        .unwrap();
        let args = train_args(&s, &s.runs[0]).join(" ");
        assert_eq!(
            args,
            "train --task walker-walk --algo ppe --teacher oracle --preset cpu-quick --seed 3 --threads 2 --out runs/x/walker-walk/ppe/ppe.kappa=0.5/seed3 steps=2000 ppe.kappa=0.5"
        );
        assert_eq!(
            kept_path(&s.runs[0].dir).unwrap(),
            Path::new("results/x/walker-walk/ppe/ppe.kappa=0.5/seed3")
        );
        assert_eq!(kept_path(Path::new("/tmp/elsewhere")), None);
    }
}
