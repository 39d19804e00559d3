//! Preference-buffer coverage as in the paper's Appendix E.7: the (s, a) of every run's D^p on a
//! task, pooled, clustered by k-means into 10 state and 20 action clusters; a run's coverage after
//! n labelled pairs is the share of the 10 × 20 (state cluster, action cluster) cells its first n
//! pairs reach. Writes `coverage.csv`, `coverage-TASK` curves (mean ± std over seeds per method)
//! and `coverage-map-TASK` heatmaps (one seed per method at a third, two thirds and all pairs).

use std::collections::{BTreeMap, BTreeSet};
use std::fmt::Write as _;
use std::path::Path;

use anyhow::Result;
use pbrl::preference::buffer::PreferenceBuffer;
use pbrl::study::kmeans;
use pbrl_sim::rng::SimRng;
use plotters::prelude::*;

use pbrl::run::found::FoundRun;

pub const STATE_CLUSTERS: usize = 10;
pub const ACTION_CLUSTERS: usize = 20;
/// Rows used to fit the clusters (an even subsample beyond this).
const FIT_ROWS: usize = 60_000;

fn err<E: std::fmt::Debug>(e: E) -> anyhow::Error {
    anyhow::anyhow!("{e:?}")
}

/// Per pair in labelling order, the set of cells its two segments reach.
fn pair_cells(
    prefs: &PreferenceBuffer,
    states: &[Vec<f32>],
    actions: &[Vec<f32>],
) -> Vec<Vec<(usize, usize)>> {
    prefs
        .pairs
        .iter()
        .map(|p| {
            let mut cells = Vec::new();
            for s in [&p.first, &p.second] {
                for t in 0..s.len() {
                    let o = &s.obs[t * s.obs_dim..(t + 1) * s.obs_dim];
                    let a = &s.act[t * s.act_dim..(t + 1) * s.act_dim];
                    cells.push((kmeans::nearest(states, o), kmeans::nearest(actions, a)));
                }
            }
            cells
        })
        .collect()
}

fn fit_rows(rows: &[f32], dim: usize, k: usize) -> Vec<Vec<f32>> {
    let n = rows.len() / dim;
    let stride = n.div_ceil(FIT_ROWS).max(1);
    let sample: Vec<f32> = (0..n)
        .step_by(stride)
        .flat_map(|i| rows[i * dim..(i + 1) * dim].iter().copied())
        .collect();
    kmeans::fit(&sample, dim, k, 60, &mut SimRng::seed_from(0))
}

/// Coverage maps for every task whose runs hold preferences; returns one line per task. The
/// preferences are in a run's checkpoints, or, for a run kept in `results/`, in its
/// `preferences.f16`: when some runs that learn a reward have neither and `out` already holds
/// coverage files (made where they had them), those files are left as they are rather than
/// remade from fewer runs.
pub fn write(out: &Path, runs: &[FoundRun], names: &[String]) -> Result<Vec<String>> {
    let learns = |r: &FoundRun| pbrl::config::learns_reward(&r.config.algo);
    let prefs: Vec<Option<PreferenceBuffer>> = runs
        .iter()
        .map(|r| {
            let p = learns(r).then(|| {
                pbrl::run::RunDir::open(&r.dir)
                    .and_then(|(d, c)| d.preferences(&c))
                    .ok()
            });
            p.flatten().filter(|p| !p.is_empty())
        })
        .collect();
    let without: Vec<String> = runs
        .iter()
        .zip(names)
        .zip(&prefs)
        .filter(|((r, _), p)| learns(r) && p.is_none())
        .map(|((r, n), _)| format!("{} {n} seed {}", r.config.task, r.config.seed))
        .collect();
    if !without.is_empty() && out.join("coverage.csv").exists() {
        return Ok(vec![format!(
            "coverage: {} run(s) without preferences here (no checkpoint and no preferences.f16), first {}: \
             the coverage files in {} are left as they are",
            without.len(),
            without[0],
            out.display()
        )]);
    }
    let mut lines = Vec::new();
    let mut csv = String::from("task,method,seed,pairs,coverage\n");
    let tasks: BTreeSet<&str> = runs.iter().map(|r| r.config.task.as_str()).collect();
    for task in tasks {
        let loaded: Vec<(&FoundRun, &String, &PreferenceBuffer)> = runs
            .iter()
            .zip(names)
            .zip(&prefs)
            .filter(|((r, _), _)| r.config.task == task)
            .filter_map(|((r, n), p)| Some((r, n, p.as_ref()?)))
            .collect();
        if loaded.is_empty() {
            continue;
        }
        let (mut obs, mut act, mut od, mut ad) = (Vec::new(), Vec::new(), 0, 0);
        for (_, _, p) in &loaded {
            for pair in &p.pairs {
                for s in [&pair.first, &pair.second] {
                    obs.extend_from_slice(&s.obs);
                    act.extend_from_slice(&s.act);
                    (od, ad) = (s.obs_dim, s.act_dim);
                }
            }
        }
        let states = fit_rows(&obs, od, STATE_CLUSTERS);
        let actions = fit_rows(&act, ad, ACTION_CLUSTERS);
        // Coverage after each pair, per run.
        let mut by_method: BTreeMap<&String, Vec<Vec<(usize, f64)>>> = BTreeMap::new();
        let mut maps: BTreeMap<&String, Vec<(usize, Vec<usize>)>> = BTreeMap::new();
        for (r, name, p) in &loaded {
            let (curve, snapshots) = coverage_curve(p, &states, &actions);
            for &(i, cov) in &curve {
                let _ = writeln!(csv, "{task},\"{name}\",{},{i},{cov}", r.config.seed);
            }
            by_method.entry(name).or_default().push(curve);
            maps.entry(name).or_insert(snapshots);
        }
        let curves: Vec<crate::plot::Curve> = by_method
            .iter()
            .map(|(n, v)| ((*n).clone(), crate::plot::mean_std(v)))
            .collect();
        for (n, c) in &curves {
            if let Some(last) = c.last() {
                lines.push(format!(
                    "{task} {n}: coverage {:.3} ± {:.3} of the {STATE_CLUSTERS}x{ACTION_CLUSTERS} grid after {} pairs ({} seeds)",
                    last.1, last.2, last.0, last.3
                ));
            }
        }
        crate::plot::save_curves_with(
            &out.join(format!("coverage-{task}")),
            &format!("{task}: preference-buffer coverage (mean ± std over seeds)"),
            &curves,
            &[],
            (
                "labelled pairs",
                "share of the 10x20 clustered (s, a) cells covered",
            ),
        )?;
        let png = out.join(format!("coverage-map-{task}.png"));
        let rows = maps.len();
        heatmaps(
            BitMapBackend::new(&png, (1200, 260 * rows as u32)).into_drawing_area(),
            &maps,
        )?;
        let svg = out.join(format!("coverage-map-{task}.svg"));
        heatmaps(
            SVGBackend::new(&svg, (1200, 260 * rows as u32)).into_drawing_area(),
            &maps,
        )?;
    }
    std::fs::write(out.join("coverage.csv"), csv)?;
    Ok(lines)
}

/// The grid's counts after that many pairs.
type Snapshot = (usize, Vec<usize>);

/// A run's coverage of the clustered (s, a) grid after each labelled pair, and the grid's counts
/// after a third, two thirds and all of its pairs (Figure 6's maps).
fn coverage_curve(
    p: &PreferenceBuffer,
    states: &[Vec<f32>],
    actions: &[Vec<f32>],
) -> (Vec<(usize, f64)>, Vec<Snapshot>) {
    let cells = pair_cells(p, states, actions);
    let total = (STATE_CLUSTERS * ACTION_CLUSTERS) as f64;
    let mut seen = BTreeSet::new();
    let mut curve = Vec::new();
    let mut counts = vec![0usize; STATE_CLUSTERS * ACTION_CLUSTERS];
    let marks = [
        cells.len().div_ceil(3),
        (2 * cells.len()).div_ceil(3),
        cells.len(),
    ];
    let mut snapshots: Vec<Snapshot> = Vec::new();
    for (i, c) in cells.iter().enumerate() {
        for &(s, a) in c {
            seen.insert((s, a));
            counts[s * ACTION_CLUSTERS + a] += 1;
        }
        curve.push((i + 1, seen.len() as f64 / total));
        if marks.contains(&(i + 1)) && !snapshots.iter().any(|s| s.0 == i + 1) {
            snapshots.push((i + 1, counts.clone()));
        }
    }
    (curve, snapshots)
}

type Snapshots<'a> = BTreeMap<&'a String, Vec<(usize, Vec<usize>)>>;

fn heatmaps<DB: DrawingBackend>(
    root: DrawingArea<DB, plotters::coord::Shift>,
    maps: &Snapshots,
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE).map_err(err)?;
    let panels = root.split_evenly((maps.len(), 3));
    let max = maps
        .values()
        .flat_map(|s| s.iter().flat_map(|c| c.1.iter().copied()))
        .max()
        .unwrap_or(1)
        .max(1) as f64;
    for (row, (name, snaps)) in maps.iter().enumerate() {
        for (col, (pairs, counts)) in snaps.iter().enumerate().take(3) {
            let area = &panels[row * 3 + col];
            let covered = counts.iter().filter(|&&c| c > 0).count();
            let mut chart = ChartBuilder::on(area)
                .caption(
                    format!("{name}: {pairs} pairs, {covered}/200 cells"),
                    ("sans-serif", 14),
                )
                .margin(6)
                .x_label_area_size(22)
                .y_label_area_size(26)
                .build_cartesian_2d(0..ACTION_CLUSTERS as i32, 0..STATE_CLUSTERS as i32)
                .map_err(err)?;
            chart
                .configure_mesh()
                .disable_mesh()
                .x_desc("action cluster")
                .y_desc("state cluster")
                .label_style(("sans-serif", 10))
                .draw()
                .map_err(err)?;
            for s in 0..STATE_CLUSTERS {
                for a in 0..ACTION_CLUSTERS {
                    let c = counts[s * ACTION_CLUSTERS + a];
                    // White for empty, darker blue for more (log scale).
                    let f = if c == 0 {
                        0.0
                    } else {
                        0.15 + 0.85 * (c as f64).ln_1p() / max.ln_1p()
                    };
                    let v = (255.0 * (1.0 - f)) as u8;
                    chart
                        .draw_series(std::iter::once(Rectangle::new(
                            [(a as i32, s as i32), (a as i32 + 1, s as i32 + 1)],
                            RGBColor(v, v, 255).filled(),
                        )))
                        .map_err(err)?;
                }
            }
        }
    }
    root.present().map_err(err)?;
    Ok(())
}
