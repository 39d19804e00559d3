//! A report (`pbrl report RUN_DIRS…`): the paper's tables from run folders. Runs are grouped by task and
//! method (the algorithm, plus every config key whose value differs between runs of that
//! algorithm on that task: a swept κ becomes `ppe (ppe.kappa=0.25)`); seeds are the repeats.
//!
//! - `table.md`/`table.csv` (Table 1): per task × method, mean ± std over seeds of each run's final
//!   evaluation (the mean of its `eval_episodes` episodes at its last evaluation step; on
//!   Meta-World the success rate in %, eval.csv's `success_rate`, as the paper reports); the best
//!   mean per task in bold, chosen among the methods with two or more seeds where the task has
//!   any (one seed's return has no spread to weigh it by, and it prints without a ± std). The
//!   std is the population std over seeds, as the curves' bands.
//!   Below it, the paper's statistic (§4: "the mean and standard deviation of the final 10
//!   evaluation episodes aggregated across all random seeds"): every episode of each seed's last
//!   evaluation pooled (`eval_episodes.csv`), mean and population std over them; its std also
//!   holds the spread within a policy, so it is not comparable with the per-seed std.
//! - `pvalues.md`/`pvalues.csv` (Table 2): Welch's t-test of the best method (the bold one)
//!   against each other one, over all their evaluations (every evaluation row of every seed),
//!   two-sided; and the same test on the final evaluations alone (one number per seed:
//!   `p_final`).
//! - `ablation-KEY.md`: for each key that varies within an algorithm, mean ± std per value.
//! - `curve-TASK.png`/`.svg`: learning curves, mean ± std over seeds, a dashed line where each
//!   method's feedback budget ran out.
//! - `coverage.csv`, `coverage-TASK`, `coverage-map-TASK` (Appendix E.7), see [`crate::coverage`].
//!
//! `pbrl report --sweep FILE` reports exactly the runs of a sweep file instead (each from its run
//! folder, or from the copy `scripts/keep-runs` committed under `results/`), names each method
//! by its algorithm and grid point, and writes the file's `[[table]]`s ([`crate::tables`]).

use pbrl::io::files;
use std::collections::{BTreeMap, BTreeSet};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use pbrl::run::RunDir;
use pbrl::run::found::{FoundRun, load_run, load_runs};
use pbrl::study::stats;

use crate::cells::{Cell, cells, curve_of, provenance, task_label, task_metric};
use crate::counted;
use crate::sweep::{Sweep, SweepSpec, job_method, kept_path, resolve};
use crate::tables::fmt_p;

/// The runs a report is of.
pub enum Source {
    /// Run folders, or folders to search for them (a sweep's root).
    Runs(Vec<PathBuf>),
    /// A sweep file: its runs (a finished run folder, else its copy kept under `results/`,
    /// else the unfinished folder), and its `[[table]]`s.
    Sweep(PathBuf),
}

/// What a report found worth saying: warnings (runs without evaluations, runs ending at
/// different steps) and the text to show (its tables and the files it wrote).
pub struct Written {
    pub warnings: Vec<String>,
    pub text: String,
}

/// Keys that never make two runs different methods.
const NOT_A_METHOD: [&str; 4] = ["seed", "threads", "device", "checkpoint_every"];

/// Method name of each run: its algorithm, plus the keys that vary among the runs of that
/// algorithm on that task.
pub fn methods(runs: &[FoundRun]) -> (Vec<String>, BTreeMap<String, BTreeSet<String>>) {
    let mut varying: BTreeMap<(String, String), BTreeSet<String>> = BTreeMap::new();
    let mut seen: BTreeMap<(String, String, String), BTreeSet<String>> = BTreeMap::new();
    for r in runs {
        for (k, v) in &r.keys {
            if NOT_A_METHOD.contains(&k.as_str()) {
                continue;
            }
            seen.entry((r.config.task.clone(), r.config.algo.to_string(), k.clone()))
                .or_default()
                .insert(v.clone());
        }
    }
    for ((task, algo, key), values) in &seen {
        if values.len() > 1 {
            varying
                .entry((task.clone(), algo.clone()))
                .or_default()
                .insert(key.clone());
        }
    }
    let mut per_algo: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    let names = runs
        .iter()
        .map(|r| {
            let keys = varying
                .get(&(r.config.task.clone(), r.config.algo.to_string()))
                .cloned()
                .unwrap_or_default();
            per_algo
                .entry(r.config.algo.to_string())
                .or_default()
                .extend(keys.iter().cloned());
            if keys.is_empty() {
                r.config.algo.to_string()
            } else {
                let kv: Vec<String> = keys
                    .iter()
                    .map(|k| format!("{k}={}", r.keys[k].replace('"', "")))
                    .collect();
                format!("{} ({})", r.config.algo, kv.join(", "))
            }
        })
        .collect();
    (names, per_algo)
}

/// (task, best method, other method, t, df, p over all evaluations, p over final evaluations)
/// for each task with two or more methods.
pub type PValueRow = (String, String, String, f64, f64, f64, f64);

/// The methods a task's best is chosen from: those with two or more seeds where the task has
/// any, so that one seed's lucky return is neither bold nor what every other method is tested
/// against (its test on the final evaluations would be undefined); else all of them.
fn contenders<'a>(row: &[&'a Cell]) -> Vec<&'a Cell> {
    let spread: Vec<&Cell> = row
        .iter()
        .copied()
        .filter(|c| c.finals.len() >= 2)
        .collect();
    if spread.is_empty() {
        row.to_vec()
    } else {
        spread
    }
}

pub fn pvalues(cells: &[Cell]) -> Vec<PValueRow> {
    let tasks: BTreeSet<&str> = cells.iter().map(|c| c.task.as_str()).collect();
    let mut out = Vec::new();
    for t in tasks {
        let row: Vec<&Cell> = cells.iter().filter(|c| c.task == t).collect();
        let Some(best) = contenders(&row)
            .into_iter()
            .max_by(|a, b| a.mean.total_cmp(&b.mean))
        else {
            continue;
        };
        for c in &row {
            if c.method != best.method {
                let (tt, df, p) = stats::welch(&best.all, &c.all);
                let p_final = if best.finals.len() >= 2 && c.finals.len() >= 2 {
                    stats::welch(&best.finals, &c.finals).2
                } else {
                    f64::NAN
                };
                out.push((
                    t.to_string(),
                    best.method.clone(),
                    c.method.clone(),
                    tt,
                    df,
                    p,
                    p_final,
                ));
            }
        }
    }
    out
}

fn fmt_cell(c: &Cell, best: bool) -> String {
    let s = c.final_text();
    if best { format!("**{s}**") } else { s }
}

/// A markdown table's header: the task column and one per method.
fn header_row(methods: &BTreeSet<&str>) -> String {
    let mut s = String::from("| task |");
    for m in methods {
        let _ = write!(s, " {m} |");
    }
    s.push_str("\n|---|");
    for _ in methods {
        s.push_str("---|");
    }
    s.push('\n');
    s
}

/// Table 1 as markdown: tasks as rows, methods as columns.
pub fn table_markdown(cells: &[Cell]) -> String {
    let methods: BTreeSet<&str> = cells.iter().map(|c| c.method.as_str()).collect();
    let tasks: BTreeSet<&str> = cells.iter().map(|c| c.task.as_str()).collect();
    let mut s = header_row(&methods);
    for t in tasks {
        let row: Vec<&Cell> = cells.iter().filter(|c| c.task == t).collect();
        // The highest mean is bold; methods tied with it (all at 0 % success, say) are too. A
        // method with one seed is bold only where no method has two.
        let lead = contenders(&row);
        let best = lead
            .iter()
            .map(|c| c.mean)
            .fold(f64::NEG_INFINITY, f64::max);
        let _ = write!(s, "| {} |", task_label(t, cells));
        for m in &methods {
            match row.iter().find(|c| c.method == *m) {
                Some(c) => {
                    // Runs that end at different steps (an unfinished sweep) say so in the cell.
                    let steps = c
                        .mixed_steps()
                        .map_or(String::new(), |(a, b)| format!(", final steps {a}–{b}"));
                    let unfinished = match c.unfinished {
                        0 => String::new(),
                        n => format!(", {n} unfinished"),
                    };
                    let _ = write!(
                        s,
                        " {} ({}{steps}{unfinished}) |",
                        fmt_cell(
                            c,
                            c.mean == best && lead.iter().any(|l| l.method == c.method)
                        ),
                        counted(c.finals.len(), "seed")
                    );
                }
                None => s.push_str(" – |"),
            }
        }
        s.push('\n');
    }
    if cells.iter().any(|c| c.pooled.is_some()) {
        s.push_str(
            "\nThe paper's statistic: mean ± std over the episodes of every seed's final evaluation, pooled (episodes in parentheses; – where a seed has no eval_episodes.csv). Its std includes the spread between episodes of one policy, so it is smaller or larger than the per-seed std above, not comparable with it.\n\n",
        );
        s.push_str(&header_row(&methods));
        for t in cells
            .iter()
            .map(|c| c.task.as_str())
            .collect::<BTreeSet<_>>()
        {
            let _ = write!(s, "| {} |", task_label(t, cells));
            for m in &methods {
                let cell = cells.iter().find(|c| c.task == t && c.method == *m);
                let _ = write!(s, " {} |", cell.map_or("–".into(), Cell::pooled_text));
            }
            s.push('\n');
        }
    }
    s.push('\n');
    s.push_str(&provenance(&cells.iter().collect::<Vec<_>>()));
    s
}

/// The runs of a sweep file's jobs, each named by its algorithm and grid point, and the sweep;
/// a warning naming the jobs without an evaluation yet.
fn sweep_runs(
    file: &Path,
    warnings: &mut Vec<String>,
) -> Result<(Vec<FoundRun>, Vec<String>, Sweep)> {
    let sweep = resolve(&SweepSpec {
        file: Some(file.to_path_buf()),
        ..SweepSpec::default()
    })?;
    let (mut runs, mut names, mut missing) = (Vec::new(), Vec::new(), Vec::new());
    for j in &sweep.runs {
        let kept = kept_path(&j.dir).filter(|k| k.join(files::CONFIG).exists());
        let dir = if RunDir::is_finished(&j.dir) {
            Some(j.dir.clone())
        } else {
            kept.or_else(|| j.dir.join(files::CONFIG).exists().then(|| j.dir.clone()))
        };
        match dir.map(|d| load_run(&d)).transpose()?.flatten() {
            Some(r) => {
                runs.push(r);
                names.push(job_method(&j.algo, &j.point));
            }
            None => missing.push(j.dir.display().to_string()),
        }
    }
    if !missing.is_empty() {
        warnings.push(format!(
            "{} of the sweep's {} runs have no evaluation yet (run `pbrl sweep --file {}`): {}{}",
            missing.len(),
            sweep.runs.len(),
            file.display(),
            missing[..missing.len().min(5)].join(", "),
            if missing.len() > 5 { ", …" } else { "" }
        ));
    }
    if runs.is_empty() {
        anyhow::bail!(
            "no run of the sweep {} has an evaluation yet, in runs/ or kept in results/",
            file.display()
        );
    }
    Ok((runs, names, sweep))
}

/// The runs of a report, named as methods, with the keys that vary within each algorithm
/// (its ablations) and the sweep they come from.
struct Runs {
    runs: Vec<FoundRun>,
    names: Vec<String>,
    per_algo: BTreeMap<String, BTreeSet<String>>,
    sweep: Option<Sweep>,
}

impl Runs {
    fn of(source: &Source, warnings: &mut Vec<String>) -> Result<Runs> {
        Ok(match source {
            Source::Sweep(file) => {
                let (runs, names, sweep) = sweep_runs(file, warnings)?;
                Runs {
                    runs,
                    names,
                    per_algo: BTreeMap::new(),
                    sweep: Some(sweep),
                }
            }
            Source::Runs(dirs) => {
                let runs = load_runs(dirs)?;
                let (names, per_algo) = methods(&runs);
                Runs {
                    runs,
                    names,
                    per_algo,
                    sweep: None,
                }
            }
        })
    }

    fn tasks(&self) -> BTreeSet<String> {
        self.runs.iter().map(|r| r.config.task.clone()).collect()
    }
}

/// Writes `text` to `out/name`.
fn put(out: &Path, name: &str, text: &str) -> Result<()> {
    let p = out.join(name);
    std::fs::write(&p, text).with_context(|| format!("cannot write {}", p.display()))
}

/// table.csv: one line per cell.
fn table_csv(cells: &[Cell]) -> String {
    let mut csv = String::from(
        "task,method,seeds,mean,std,final_steps,pooled_mean,pooled_std,pooled_episodes\n",
    );
    for c in cells {
        let steps: Vec<String> = c.last_steps.iter().map(usize::to_string).collect();
        let pooled = c.pooled_csv();
        let _ = writeln!(
            csv,
            "{},\"{}\",{},{},{},{},{pooled}",
            c.task,
            c.method,
            c.finals.len(),
            c.mean,
            c.std,
            steps.join(" ")
        );
    }
    csv
}

/// runs.csv: each run's final evaluation.
fn runs_csv(runs: &Runs) -> String {
    let mut per_run = String::from("dir,task,method,seed,final_step,final_return\n");
    for (r, n) in runs.runs.iter().zip(&runs.names) {
        if let Some(&(step, v)) = r.evals.last() {
            let _ = writeln!(
                per_run,
                "{},{},\"{n}\",{},{step},{v}",
                r.dir.display(),
                r.config.task,
                r.config.seed
            );
        }
    }
    per_run
}

/// pvalues.md and pvalues.csv: Welch's test of each task's best method against the others.
fn pvalue_tables(cells: &[Cell]) -> (String, String) {
    let pv = pvalues(cells);
    let mut md = String::from(
        "| task | best | vs | t | df | p (all evaluations, descriptive) | p (final evaluations) |\n|---|---|---|---|---|---|---|\n",
    );
    let mut csv = String::from("task,best,other,t,df,p,p_final\n");
    // A test that is undefined prints as – in the markdown (NaN in the CSV).
    let num = |x: f64, text: String| if x.is_nan() { "–".to_string() } else { text };
    for (t, b, o, tt, df, p, pf) in &pv {
        let _ = writeln!(
            md,
            "| {t} | {b} | {o} | {} | {} | {} | {} |",
            num(*tt, format!("{tt:.3}")),
            num(*df, format!("{df:.1}")),
            fmt_p(*p),
            fmt_p(*pf)
        );
        let _ = writeln!(csv, "{t},\"{b}\",\"{o}\",{tt},{df},{p},{pf}");
    }
    md.push_str(
        "\np (final evaluations): Welch's t-test on one value per seed, the test to read. p (all \
         evaluations, descriptive) pools every evaluation of every seed as if they were \
         independent samples, which the evaluations of one run are not: it describes how far \
         the curves sit apart, it is not a test.\n",
    );
    if pv.iter().any(|r| r.5.is_nan() || r.6.is_nan()) {
        md.push_str(
            "\n–: Welch's test is undefined there: a method with fewer than two seeds, or no spread in either (every seed the same, e.g. 0 % success).\n",
        );
    }
    (md, csv)
}

/// ablation-ALGO-KEY.md: for each key that varies within an algorithm, its cells by value.
fn write_ablations(out: &Path, runs: &Runs, cells: &[Cell]) -> Result<()> {
    for (algo, keys) in &runs.per_algo {
        for key in keys {
            let mut sub: Vec<Cell> = Vec::new();
            for c in cells
                .iter()
                .filter(|c| c.method.starts_with(&format!("{algo} (")))
            {
                let value = runs
                    .runs
                    .iter()
                    .zip(&runs.names)
                    .find(|(_, n)| **n == c.method)
                    .map(|(r, _)| r.keys[key].replace('"', ""))
                    .unwrap_or_default();
                let mut c = c.clone();
                c.method = format!("{key}={value}");
                sub.push(c);
            }
            let mut md = format!(
                "Ablation of `{key}` for `{algo}` (final evaluation, mean ± std over seeds)\n\n"
            );
            md.push_str(&table_markdown(&sub));
            put(out, &format!("ablation-{algo}-{key}.md"), &md)?;
        }
    }
    Ok(())
}

/// curve-TASK.png/.svg: each method's learning curve on the task.
fn write_curves(out: &Path, runs: &Runs, cells: &[Cell]) -> Result<()> {
    for task in &runs.tasks() {
        let methods: BTreeSet<&String> = runs
            .runs
            .iter()
            .zip(&runs.names)
            .filter(|(r, _)| &r.config.task == task)
            .map(|(_, n)| n)
            .collect();
        let (mut curves, mut marks) = (Vec::new(), Vec::new());
        for m in methods {
            let (curve, mark) = curve_of(&runs.runs, &runs.names, task, m);
            curves.push((m.clone(), curve));
            marks.push(mark);
        }
        let metric = task_metric(task, cells);
        crate::plot::save_metric_curves(
            &out.join(format!("curve-{task}")),
            &format!(
                "{task}: evaluation {}, mean ± std over seeds (dashed: feedback spent)",
                metric.name()
            ),
            &curves,
            &marks,
            metric,
        )?;
    }
    Ok(())
}

/// Writes the report of `source` into `out`: table.md/.csv, pvalues.md/.csv, robust.md/.csv
/// with its profiles, runs.csv, ablations, curves, coverage files, and a sweep's tables.
pub fn write(source: &Source, out: &Path) -> Result<Written> {
    let mut warnings = Vec::new();
    let runs = Runs::of(source, &mut warnings)?;
    let cells = cells(&runs.runs, &runs.names);
    for c in cells.iter().filter(|c| c.mixed_steps().is_some()) {
        let steps: Vec<String> = c.last_steps.iter().map(usize::to_string).collect();
        warnings.push(format!(
            "warning: {} {}: runs end at different steps ({}); the unfinished ones count with their last evaluation (finish them with `pbrl sweep` or `pbrl resume RUN`)",
            c.task,
            c.method,
            steps.join(", ")
        ));
    }
    std::fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))?;
    let table = table_markdown(&cells);
    put(out, "table.md", &table)?;
    put(out, "table.csv", &table_csv(&cells))?;
    put(out, "runs.csv", &runs_csv(&runs))?;
    let (pvalues_md, pvalues_csv) = pvalue_tables(&cells);
    put(out, "pvalues.md", &pvalues_md)?;
    put(out, "pvalues.csv", &pvalues_csv)?;
    // Robust statistics: PPE (or the sweep's first table's base) against the others.
    let base = runs
        .sweep
        .as_ref()
        .and_then(|s| s.tables.first().map(|t| t.base.clone()))
        .or_else(|| runs.names.iter().find(|n| *n == "ppe").cloned());
    let robust_md = crate::robust::write(out, &cells, base.as_deref())?;
    write_ablations(out, &runs, &cells)?;
    write_curves(out, &runs, &cells)?;
    let coverage = crate::coverage::write(out, &runs.runs, &runs.names)?;
    let mut text = format!("{table}\n{pvalues_md}\n{robust_md}");
    if let Some(sweep) = runs.sweep.as_ref().filter(|s| !s.tables.is_empty()) {
        let tasks: Vec<String> = runs.tasks().into_iter().collect();
        let md = crate::tables::write(out, &sweep.tables, &tasks, &cells, &runs.runs, &runs.names)?;
        let _ = write!(text, "\n{md}wrote tables.md/.csv and table-*.png/.svg\n");
    }
    let _ = writeln!(
        text,
        "wrote table.md/.csv, pvalues.md/.csv, robust.md/.csv, profile-*.png/.svg, runs.csv, {}curve-*.png/.svg and coverage files for {} runs in {}",
        if runs.per_algo.is_empty() {
            ""
        } else {
            "ablation-*.md, "
        },
        runs.runs.len(),
        out.display()
    );
    for l in coverage {
        let _ = writeln!(text, "{l}");
    }
    Ok(Written { warnings, text })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cells::tests::{named, run};

    fn seeds(algo: &str, finals: &[f64]) -> Vec<FoundRun> {
        finals
            .iter()
            .map(|&f| run("walker-walk", algo, &[(10, f / 2.0), (20, f)], 20))
            .collect()
    }

    #[test]
    fn the_best_method_with_two_seeds_is_bold_and_tested_against_the_others() {
        let mut runs = seeds("ppe", &[500.0, 520.0, 540.0]);
        runs.extend(seeds("qpa", &[400.0, 410.0, 430.0]));
        runs.extend(seeds("surf", &[900.0]));
        let cells = cells(&runs, &named(&runs));
        let md = table_markdown(&cells);
        assert!(md.contains("| **520.0 ± 16.3** (3 seeds) |"), "{md}");
        assert!(
            md.contains("| 900.0 (1 seed) |"),
            "one seed is not bold: {md}"
        );
        let p = pvalues(&cells);
        assert_eq!(p.len(), 2);
        assert!(p.iter().all(|r| r.1 == "ppe"), "{p:?}");
        let qpa = p.iter().find(|r| r.2 == "qpa").unwrap();
        let (_, _, p_final) = stats::welch(&[500.0, 520.0, 540.0], &[400.0, 410.0, 430.0]);
        assert_eq!(qpa.6, p_final);
        assert!(qpa.6 < 0.01, "{}", qpa.6);
        let surf = p.iter().find(|r| r.2 == "surf").unwrap();
        assert!(surf.6.is_nan(), "no test on the finals against one seed");
    }

    #[test]
    fn methods_that_differ_by_a_setting_are_named_by_it() {
        let mut runs = seeds("ppe", &[1.0, 2.0]);
        for (r, (kappa, seed)) in runs.iter_mut().zip([("0.25", "0"), ("0.5", "1")]) {
            r.keys.insert("ppe.kappa".into(), kappa.into());
            r.keys.insert("seed".into(), seed.into());
        }
        let (names, _) = methods(&runs);
        assert_eq!(names, ["ppe (ppe.kappa=0.25)", "ppe (ppe.kappa=0.5)"]);
    }
}
