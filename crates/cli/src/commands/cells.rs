//! A method's results on one task as the report's tables read them: each seed's final
//! evaluation, every evaluation, and the episodes of every seed's last evaluation pooled.
//! `report.rs` (Tables 1 and 2) and `report_tables.rs` (a sweep file's `[[table]]`s) share it.

use std::collections::{BTreeMap, BTreeSet};

use pbrl::run::found::{FoundRun, Metric};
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
                finals,
                task,
                method,
            }
        })
        .collect()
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
) -> (Vec<super::plot::Point>, Option<f64>) {
    let of: Vec<&FoundRun> = runs
        .iter()
        .zip(names)
        .filter(|(r, n)| r.config.task == task && *n == method)
        .map(|(r, _)| r)
        .collect();
    let evals: Vec<Vec<(usize, f64)>> = of.iter().map(|r| r.evals.clone()).collect();
    let end = of.iter().filter_map(|r| r.feedback_end).max();
    (super::plot::mean_std(&evals), end.map(|s| s as f64))
}
