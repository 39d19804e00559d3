//! `pbrl report`'s robust statistics (`robust.md`, `robust.csv`, `profile-*.png/.svg`): the
//! library's IQM, probability of improvement and score distributions
//! ([`stats`]) over the report's cells, for each set of tasks some methods share.

pub mod stats;

use std::collections::{BTreeMap, BTreeSet};
use std::fmt::Write as _;
use std::path::Path;

use self::stats::{Interval, REPS};
use anyhow::{Context, Result};
use pbrl::run::found::Metric;
use pbrl_sim::rng::SimRng;

use crate::cells::Cell;

/// The bootstrap's seed: the same report writes the same intervals.
const SEED: u64 = 0;
/// Resamples for a performance profile's bands (rliable's default for profiles).
const PROFILE_REPS: usize = 2000;

/// A final score on [0, 1]: a DMC return over 1000, a Meta-World success rate (%) over 100.
fn normalised(value: f64, metric: Metric) -> f64 {
    match metric {
        Metric::Return => value / 1000.0,
        Metric::SuccessRate => value / 100.0,
    }
}

/// Per method, per task of `tasks`, its runs' normalised final scores.
fn scores(cells: &[Cell], method: &str, tasks: &[String]) -> Vec<Vec<f64>> {
    tasks
        .iter()
        .map(|t| {
            cells
                .iter()
                .find(|c| c.task == *t && c.method == method)
                .map(|c| c.finals.iter().map(|&v| normalised(v, c.metric)).collect())
                .unwrap_or_default()
        })
        .collect()
}

fn fmt_interval(i: &Interval) -> String {
    format!("{:.3} [{:.3}, {:.3}]", i.point, i.low, i.high)
}

/// The sets of tasks to aggregate over: each method's own set, largest first; a set's rows are
/// every method that ran all of its tasks.
fn groups(cells: &[Cell]) -> Vec<(Vec<String>, Vec<String>)> {
    let mut of: BTreeMap<&str, BTreeSet<String>> = BTreeMap::new();
    for c in cells {
        of.entry(&c.method).or_default().insert(c.task.clone());
    }
    let mut sets: Vec<BTreeSet<String>> = of.values().cloned().collect();
    sets.sort_by(|a, b| b.len().cmp(&a.len()).then(a.cmp(b)));
    sets.dedup();
    sets.into_iter()
        .map(|set| {
            let methods = of
                .iter()
                .filter(|(_, t)| t.is_superset(&set))
                .map(|(m, _)| m.to_string())
                .collect();
            (set.into_iter().collect(), methods)
        })
        .collect()
}

/// Writes robust.md, robust.csv and one performance profile per task set into `out`; returns
/// the markdown. `base` is the method the others are compared with (PPE where present).
pub fn write(out: &Path, cells: &[Cell], base: Option<&str>) -> Result<String> {
    let mut md = String::from(
        "Robust statistics of the final evaluations (Agarwal et al. 2021, as the `rliable` \
         package computes them): scores are returns / 1000 on DMC and success rates / 100 on \
         Meta-World; IQM is the mean of the middle half of all runs of all tasks; P(base > X) is \
         the probability that a run of the base beats a run of X on a task, averaged over tasks \
         (ties count half). [95 % stratified-bootstrap intervals, percentile method, 50 000 \
         resamples, seed 0; runs are resampled within each task.] Small samples make wide \
         intervals: with 2–5 runs a task, read them as such.\n",
    );
    let mut csv = String::from(
        "tasks,method,runs,iqm,iqm_low,iqm_high,median,mean,base,p_improve,p_low,p_high\n",
    );
    let mut rng = SimRng::seed_from(SEED);
    for (tasks, methods) in groups(cells) {
        let base = base.filter(|b| methods.iter().any(|m| m == b));
        let _ = write!(
            md,
            "\n### Tasks: {}\n\n| method | runs | IQM [95 % CI] | median | mean |{}\n|---|---|---|---|---|{}\n",
            tasks.join(", "),
            base.map_or(String::new(), |b| format!(" P({b} > method) [95 % CI] |")),
            if base.is_some() { "---|" } else { "" }
        );
        // The base first, then the others; profiles up to the best score (a tenth above it).
        let mut methods = methods;
        if let Some(b) = base {
            methods.sort_by_key(|m| m != b);
        }
        let best = methods
            .iter()
            .flat_map(|m| scores(cells, m, &tasks).into_iter().flatten())
            .fold(0.0f64, f64::max);
        let top = ((best * 10.0).ceil() / 10.0).clamp(0.1, 1.0);
        let mut profiles = Vec::new();
        for m in &methods {
            let s = scores(cells, m, &tasks);
            let runs: usize = s.iter().map(Vec::len).sum();
            let all: Vec<f64> = s.iter().flatten().copied().collect();
            let iqm = stats::bootstrap(&s, stats::iqm, REPS, &mut rng);
            let median = stats::percentile(&sorted(&all), 50.0);
            let mean = all.iter().sum::<f64>() / all.len().max(1) as f64;
            let improve = base.filter(|b| b != m).map(|b| {
                let x = scores(cells, b, &tasks);
                stats::bootstrap_pair(&x, &s, stats::probability_of_improvement, REPS, &mut rng)
            });
            let _ = write!(
                md,
                "| {m} | {runs} | {} | {median:.3} | {mean:.3} |",
                fmt_interval(&iqm)
            );
            if base.is_some() {
                let _ = write!(
                    md,
                    " {} |",
                    improve.as_ref().map_or("–".into(), fmt_interval)
                );
            }
            md.push('\n');
            let (p, lo, hi) =
                improve.map_or((f64::NAN, f64::NAN, f64::NAN), |i| (i.point, i.low, i.high));
            let _ = writeln!(
                csv,
                "\"{}\",\"{m}\",{runs},{},{},{},{median},{mean},{},{p},{lo},{hi}",
                tasks.join(" "),
                iqm.point,
                iqm.low,
                iqm.high,
                base.unwrap_or("")
            );
            profiles.push((m.clone(), profile(&s, top, &mut rng)));
        }
        let stem = out.join(format!("profile-{}", tasks.join("+")));
        save_profile(&stem, &tasks, &profiles)?;
        let _ = writeln!(
            md,
            "\n![performance profile]({})",
            stem.file_name()
                .map(|f| f.to_string_lossy().into_owned())
                .unwrap_or_default()
                + ".png"
        );
    }
    for (name, text) in [("robust.md", &md), ("robust.csv", &csv)] {
        let p = out.join(name);
        std::fs::write(&p, text).with_context(|| format!("cannot write {}", p.display()))?;
    }
    Ok(md)
}

fn sorted(v: &[f64]) -> Vec<f64> {
    let mut v = v.to_vec();
    v.sort_by(f64::total_cmp);
    v
}

/// The score distribution at 51 τ from 0 to `top` with its bootstrap band.
fn profile(scores: &[Vec<f64>], top: f64, rng: &mut SimRng) -> Vec<(f64, Interval)> {
    (0..=50)
        .map(|k| {
            let tau = top * k as f64 / 50.0;
            let i = stats::bootstrap(
                scores,
                |s| stats::score_distribution(s, tau),
                PROFILE_REPS,
                rng,
            );
            (tau, i)
        })
        .collect()
}

fn save_profile(
    stem: &Path,
    tasks: &[String],
    profiles: &[(String, Vec<(f64, Interval)>)],
) -> Result<()> {
    let lines = profiles
        .iter()
        .map(|(name, pts)| crate::plot::Line {
            name: name.clone(),
            points: pts
                .iter()
                .map(|(t, i)| (*t, i.point, i.low, i.high))
                .collect(),
        })
        .collect();
    let title = format!(
        "Performance profile: {} (95 % bootstrap bands)",
        tasks.join(", ")
    );
    crate::plot::LineChart {
        title: &title,
        axes: ("normalised score τ", "fraction of runs with score > τ"),
        lines,
        marks: Vec::new(),
        y_range: Some((0.0, 1.02)),
        x_from_zero: false,
        steps_axis: false,
        x_decimals: 1,
        ..crate::plot::LineChart::learning_curve()
    }
    .save(stem)
}
