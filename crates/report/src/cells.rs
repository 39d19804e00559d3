//! A method's results on one task as the report's tables read them: each seed's final
//! evaluation, every evaluation, and the episodes of every seed's last evaluation pooled.
//! `page.rs` (Tables 1 and 2) and `tables.rs` (a sweep file's `[[table]]`s) share it.

use std::collections::{BTreeMap, BTreeSet};

use pbrl::run::found::{FoundRun, Metric, RunMeta};
use pbrl::study::stats;

/// One cell of Table 1.
#[derive(Debug, Clone, PartialEq)]
pub struct Cell {
    pub task: String,
    pub method: String,
    pub finals: Vec<f64>,
    pub mean: f64,
    pub std: f64,
    /// Every evaluation of every seed (Table 2's samples).
    pub all: Vec<f64>,
    /// The paper's statistic: every episode of every seed's last evaluation, pooled; `None`
    /// when a seed lacks eval_episodes.csv.
    pub pooled: Option<Vec<f64>>,
    pub last_steps: BTreeSet<usize>,
    /// Runs whose last evaluation is before their configured `steps` (still running, or
    /// stopped): their last evaluation counts as their final one.
    pub unfinished: usize,
    /// What the numbers measure (the return; the success rate on Meta-World).
    pub metric: Metric,
    /// Each run's machine, precision and revision (meta.toml).
    pub metas: Vec<RunMeta>,
    /// The reward model's fit, where the runs have queries.csv.
    pub fit: Option<Fit>,
}

/// How well a method's reward models fit, from queries.csv, each a mean over seeds: accuracy on
/// the labelled pairs after training and Spearman with the true reward, at the last query round,
/// and averaged over every round of a run. NaN Spearman rounds (undefined) are left out.
#[derive(Debug, Clone, PartialEq)]
pub struct Fit {
    pub last_accuracy: f64,
    pub last_spearman: f64,
    pub accuracy: f64,
    pub spearman: f64,
}

/// The mean of the values that are not NaN (NaN when none is).
fn nan_mean(x: impl Iterator<Item = f64>) -> f64 {
    let v: Vec<f64> = x.filter(|v| !v.is_nan()).collect();
    if v.is_empty() {
        f64::NAN
    } else {
        stats::mean(&v)
    }
}

impl Fit {
    /// The fit of runs' query rounds; `None` when no run has any.
    fn of(runs: &[&FoundRun]) -> Option<Fit> {
        let with: Vec<&Vec<(f64, f64)>> = runs
            .iter()
            .map(|r| &r.query_fit)
            .filter(|q| !q.is_empty())
            .collect();
        if with.is_empty() {
            return None;
        }
        let last =
            |f: fn(&(f64, f64)) -> f64| nan_mean(with.iter().filter_map(|q| q.last().map(f)));
        let all =
            |f: fn(&(f64, f64)) -> f64| nan_mean(with.iter().map(|q| nan_mean(q.iter().map(f))));
        Some(Fit {
            last_accuracy: last(|q| q.0),
            last_spearman: last(|q| q.1),
            accuracy: all(|q| q.0),
            spearman: all(|q| q.1),
        })
    }

    /// `0.980 / 0.42 (all rounds 0.975 / 0.31)`.
    pub fn text(&self) -> String {
        format!(
            "{:.3} / {:.2} (all rounds {:.3} / {:.2})",
            self.last_accuracy, self.last_spearman, self.accuracy, self.spearman
        )
    }
}

impl Cell {
    /// The paper's statistic as CSV columns `mean,std,episodes` (`,,0` without it).
    pub fn pooled_csv(&self) -> String {
        self.pooled.as_ref().map_or(",,0".to_string(), |p| {
            format!("{},{},{}", stats::mean(p), stats::std(p), p.len())
        })
    }

    /// The paper's statistic as text, `250.0 ± 111.8 (4)` with the episodes, or `–`.
    pub fn pooled_text(&self) -> String {
        self.pooled.as_ref().map_or("–".to_string(), |p| {
            format!("{:.1} ± {:.1} ({})", stats::mean(p), stats::std(p), p.len())
        })
    }

    /// The final return as the tables print it, mean ± std over seeds (`190.5 ± 83.3`); one
    /// seed's alone (`97.0`), since a std over one seed is no spread.
    pub fn final_text(&self) -> String {
        if self.finals.len() >= 2 {
            format!("{:.1} ± {:.1}", self.mean, self.std)
        } else {
            format!("{:.1}", self.mean)
        }
    }

    /// `5`, or `5 (2 unfinished)`: the seeds, and how many have not reached their last step.
    pub fn seeds_text(&self) -> String {
        match self.unfinished {
            0 => self.finals.len().to_string(),
            n => format!("{} ({n} unfinished)", self.finals.len()),
        }
    }

    /// The first and last final step when the runs end at different steps (an unfinished sweep).
    pub fn mixed_steps(&self) -> Option<(usize, usize)> {
        match (self.last_steps.first(), self.last_steps.last()) {
            (Some(&a), Some(&b)) if a != b => Some((a, b)),
            _ => None,
        }
    }
}

pub fn cells(runs: &[FoundRun], names: &[String]) -> Vec<Cell> {
    let mut groups: BTreeMap<(String, String), Vec<&FoundRun>> = BTreeMap::new();
    for (r, n) in runs.iter().zip(names) {
        groups
            .entry((r.config.task.clone(), n.clone()))
            .or_default()
            .push(r);
    }
    groups
        .into_iter()
        .map(|((task, method), rs)| {
            let finals: Vec<f64> = rs
                .iter()
                .filter_map(|r| r.evals.last().map(|e| e.1))
                .collect();
            Cell {
                metric: rs.first().map_or(Metric::Return, |r| r.metric),
                mean: stats::mean(&finals),
                std: stats::std(&finals),
                all: rs
                    .iter()
                    .flat_map(|r| r.evals.iter().map(|e| e.1))
                    .collect(),
                last_steps: rs
                    .iter()
                    .filter_map(|r| r.evals.last().map(|e| e.0))
                    .collect(),
                unfinished: rs
                    .iter()
                    .filter(|r| r.evals.last().is_some_and(|e| e.0 < r.config.steps))
                    .count(),
                pooled: rs
                    .iter()
                    .map(|r| r.final_episodes.clone())
                    .collect::<Option<Vec<Vec<f64>>>>()
                    .map(|v| v.concat()),
                metas: rs.iter().map(|r| r.meta.clone()).collect(),
                fit: Fit::of(&rs),
                finals,
                task,
                method,
            }
        })
        .collect()
}

/// `n` things counted by value, most first: `d4c802c (5), 6ebe509 (2)`.
fn tally<'a>(values: impl Iterator<Item = &'a str>) -> String {
    let mut n: BTreeMap<&str, usize> = BTreeMap::new();
    for v in values {
        *n.entry(v).or_default() += 1;
    }
    let mut v: Vec<(&str, usize)> = n.into_iter().collect();
    v.sort_by(|a, b| b.1.cmp(&a.1).then(a.0.cmp(b.0)));
    let parts: Vec<String> = v.iter().map(|(k, c)| format!("{k} ({c})")).collect();
    parts.join(", ")
}

/// Where a table's runs were made, for the lines under it (a table that mixes
/// precisions or machines says so). One sentence when every run shares one precision and one
/// machine; else a warning and, per cell, how many of its runs ran where. The revisions follow
/// either way: different revisions are one code behaviour only where the code in between did not
/// change what a run computes, which the docs say.
pub fn provenance(cells: &[&Cell]) -> String {
    let metas: Vec<&RunMeta> = cells.iter().flat_map(|c| &c.metas).collect();
    let kind = |m: &RunMeta| format!("{} on {}", m.precision, m.machine);
    let kinds: BTreeSet<String> = metas.iter().map(|m| kind(m)).collect();
    let revisions = tally(metas.iter().map(|m| m.revision.as_str()));
    if kinds.len() <= 1 {
        let runs = match metas.len() {
            1 => "The one run".to_string(),
            n => format!("All {n} runs"),
        };
        let kind = kinds.first().map_or("–", String::as_str);
        return format!("{runs}: precision {kind}; revisions {revisions}.\n");
    }
    let count = |f: fn(&RunMeta) -> &str| metas.iter().map(|m| f(m)).collect::<BTreeSet<_>>().len();
    let what = match (count(|m| &m.machine) > 1, count(|m| &m.precision) > 1) {
        (true, true) => "machines and precisions",
        (true, false) => "machines",
        _ => "precisions",
    };
    let mut s = format!(
        "**These runs mix {what}** ({} kinds): a run's numbers depend on the CPU it ran on (libtorch picks its kernels by the CPU's flags) and on its precision, so part of a difference between cells can be theirs rather than the method's. Per cell:\n\n",
        kinds.len()
    );
    for c in cells {
        let kinds: Vec<String> = c.metas.iter().map(kind).collect();
        s.push_str(&format!(
            "- {} {}: {}\n",
            c.task,
            c.method,
            tally(kinds.iter().map(String::as_str))
        ));
    }
    s.push_str(&format!("\nRevisions: {revisions}.\n"));
    s
}

/// A task as a table names it: `walker-walk`, or `door-open (success rate %)` where its numbers
/// are success rates.
pub fn task_label(task: &str, cells: &[Cell]) -> String {
    match task_metric(task, cells) {
        Metric::SuccessRate => format!("{task} ({})", Metric::SuccessRate.name()),
        Metric::Return => task.to_string(),
    }
}

/// What `task`'s numbers measure (the return unless its runs report success rates).
pub fn task_metric(task: &str, cells: &[Cell]) -> Metric {
    cells
        .iter()
        .find(|c| c.task == task)
        .map_or(Metric::Return, |c| c.metric)
}

/// The learning curve of `method` on `task` (mean ± std over its seeds) and the step at which
/// its feedback ran out (the latest over its seeds), for the plots.
pub fn curve_of(
    runs: &[FoundRun],
    names: &[String],
    task: &str,
    method: &str,
) -> (Vec<crate::plot::Point>, Option<f64>) {
    let of: Vec<&FoundRun> = runs
        .iter()
        .zip(names)
        .filter(|(r, n)| r.config.task == task && *n == method)
        .map(|(r, _)| r)
        .collect();
    let evals: Vec<Vec<(usize, f64)>> = of.iter().map(|r| r.evals.clone()).collect();
    let end = of.iter().filter_map(|r| r.feedback_end).max();
    (crate::plot::mean_std(&evals), end.map(|s| s as f64))
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use pbrl::Config;
    use std::path::PathBuf;

    /// A run of `algo` on `task` with these (step, return) evaluations, configured for `steps`.
    pub(crate) fn run(task: &str, algo: &str, evals: &[(usize, f64)], steps: usize) -> FoundRun {
        FoundRun {
            dir: PathBuf::from(format!("runs/{task}/{algo}")),
            config: Config {
                task: task.into(),
                algo: algo.parse().unwrap(),
                steps,
                ..Config::default()
            },
            keys: BTreeMap::new(),
            metric: Metric::Return,
            evals: evals.to_vec(),
            feedback_end: None,
            final_episodes: evals.last().map(|e| vec![e.1 - 1.0, e.1 + 1.0]),
            meta: RunMeta {
                machine: "AMD EPYC (avx2 fma)".into(),
                precision: "f32".into(),
                revision: "abc1234".into(),
            },
            query_fit: Vec::new(),
        }
    }

    pub(crate) fn named(runs: &[FoundRun]) -> Vec<String> {
        runs.iter().map(|r| r.config.algo.to_string()).collect()
    }

    #[test]
    fn a_cell_holds_each_seed_s_last_evaluation_and_counts_the_unfinished() {
        let runs = vec![
            run("walker-walk", "ppe", &[(10, 1.0), (20, 4.0)], 20),
            run("walker-walk", "ppe", &[(10, 2.0), (20, 6.0)], 20),
            run("walker-walk", "ppe", &[(10, 3.0)], 20),
            run("cheetah-run", "ppe", &[(20, 9.0)], 20),
        ];
        let cells = cells(&runs, &named(&runs));
        assert_eq!(cells.len(), 2, "one cell per task and method");
        let c = cells.iter().find(|c| c.task == "walker-walk").unwrap();
        assert_eq!(c.finals, [4.0, 6.0, 3.0]);
        assert!((c.mean - 13.0 / 3.0).abs() < 1e-12);
        assert_eq!(c.all.len(), 5);
        assert_eq!(c.unfinished, 1);
        assert_eq!(c.seeds_text(), "3 (1 unfinished)");
        assert_eq!(c.mixed_steps(), Some((10, 20)));
        assert_eq!(c.pooled.as_ref().unwrap().len(), 6);
        let one = cells.iter().find(|c| c.task == "cheetah-run").unwrap();
        assert_eq!(one.final_text(), "9.0", "no ± over one seed");
        assert_eq!(one.pooled_text(), "9.0 ± 1.0 (2)", "numpy's std, ddof 0");
        assert_eq!(one.mixed_steps(), None);
    }

    #[test]
    fn a_seed_without_its_episodes_leaves_the_pooled_statistic_out() {
        let mut runs = vec![
            run("walker-walk", "qpa", &[(20, 4.0)], 20),
            run("walker-walk", "qpa", &[(20, 6.0)], 20),
        ];
        runs[1].final_episodes = None;
        let c = &cells(&runs, &named(&runs))[0];
        assert_eq!(c.final_text(), "5.0 ± 1.0");
        assert_eq!((c.pooled.clone(), c.pooled_text()), (None, "–".to_string()));
        assert_eq!(c.pooled_csv(), ",,0");
    }

    #[test]
    fn the_fit_averages_over_seeds_leaving_undefined_spearman_out() {
        let mut runs = vec![
            run("walker-walk", "ppe", &[(20, 4.0)], 20),
            run("walker-walk", "ppe", &[(20, 6.0)], 20),
            run("walker-walk", "ppe", &[(20, 5.0)], 20),
        ];
        runs[0].query_fit = vec![(0.8, 0.2), (0.9, f64::NAN)];
        runs[1].query_fit = vec![(1.0, 0.6)];
        let fit = cells(&runs, &named(&runs))[0].fit.clone().unwrap();
        assert!((fit.last_accuracy - 0.95).abs() < 1e-12);
        assert!((fit.last_spearman - 0.6).abs() < 1e-12, "NaN left out");
        assert!((fit.accuracy - (0.85 + 1.0) / 2.0).abs() < 1e-12);
        assert!((fit.spearman - 0.4).abs() < 1e-12);
        let sac = vec![run("walker-walk", "sac", &[(20, 1.0)], 20)];
        assert_eq!(cells(&sac, &named(&sac))[0].fit, None);
    }

    #[test]
    fn provenance_warns_when_cells_mix_machines() {
        let mut runs = vec![
            run("walker-walk", "ppe", &[(20, 4.0)], 20),
            run("walker-walk", "qpa", &[(20, 6.0)], 20),
        ];
        let cs = cells(&runs, &named(&runs));
        let same = provenance(&cs.iter().collect::<Vec<_>>());
        assert_eq!(
            same,
            "All 2 runs: precision f32 on AMD EPYC (avx2 fma); revisions abc1234 (2).\n"
        );
        runs[1].meta.machine = "AMD EPYC (avx2 fma avx512f avx512_bf16)".into();
        let cs = cells(&runs, &named(&runs));
        let mixed = provenance(&cs.iter().collect::<Vec<_>>());
        assert!(
            mixed.starts_with("**These runs mix machines** (2 kinds)"),
            "{mixed}"
        );
        assert!(
            mixed.contains("- walker-walk qpa: f32 on AMD EPYC (avx2 fma avx512f avx512_bf16) (1)")
        );
    }
}
