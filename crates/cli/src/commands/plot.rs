//! `pbrl plot`: learning curves (mean ± std over seeds of each run group's eval.csv) as PNG and SVG.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use clap::Args;
use plotters::prelude::*;

#[derive(Args)]
pub struct PlotArgs {
    /// Run folders; runs with the same task and algo are one curve (mean ± std over seeds).
    #[arg(required = true)]
    pub runs: Vec<PathBuf>,
    /// Output file stem: writes STEM.png and STEM.svg.
    #[arg(long)]
    pub out: PathBuf,
    #[arg(long, default_value = "")]
    pub title: String,
}

const FONT: &str = "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf";

/// Registers DejaVu Sans as plotters' "sans-serif" (once per process).
pub fn register_font() -> Result<()> {
    static DONE: std::sync::OnceLock<std::result::Result<(), String>> = std::sync::OnceLock::new();
    DONE.get_or_init(|| {
        let bytes = std::fs::read(FONT).map_err(|_| {
            format!("plots need {FONT}: run scripts/setup (it installs fonts-dejavu-core)")
        })?;
        plotters::style::register_font(
            "sans-serif",
            FontStyle::Normal,
            Box::leak(bytes.into_boxed_slice()),
        )
        .map_err(|_| format!("{FONT} is not a usable font"))
    })
    .clone()
    .map_err(|e| anyhow::anyhow!(e))
}

/// (step, value) rows of a run's eval.csv.
pub fn eval_rows(run: &Path) -> Result<Vec<(usize, f64)>> {
    let path = run.join("eval.csv");
    let text = std::fs::read_to_string(&path)
        .with_context(|| format!("cannot read {}", path.display()))?;
    let mut rows = Vec::new();
    for (i, line) in text.lines().enumerate().skip(1) {
        let f: Vec<&str> = line.split(',').collect();
        let parsed = (
            f.get(3).and_then(|s| s.parse().ok()),
            f.get(2).and_then(|s| s.parse().ok()),
        );
        match parsed {
            (Some(step), Some(v)) => rows.push((step, v)),
            _ => bail!(
                "{}:{}: not a row of episode,episode_reward,true_episode_reward,step: {line}",
                path.display(),
                i + 1
            ),
        }
    }
    Ok(rows)
}

fn group_name(run: &Path) -> Result<String> {
    let (_, c) = pbrl::run::RunDir::open(run)?;
    Ok(format!("{} {}", c.algo, c.task))
}

/// One point of a curve: step, mean, std, number of seeds.
pub type Point = (usize, f64, f64, usize);

/// A labelled curve.
pub type Curve = (String, Vec<Point>);

/// Per step: (mean, std, n) over the runs that have that step.
pub fn mean_std(curves: &[Vec<(usize, f64)>]) -> Vec<Point> {
    let mut by_step: BTreeMap<usize, Vec<f64>> = BTreeMap::new();
    for c in curves {
        for &(s, v) in c {
            by_step.entry(s).or_default().push(v);
        }
    }
    by_step
        .into_iter()
        .map(|(s, v)| {
            let n = v.len() as f64;
            let m = v.iter().sum::<f64>() / n;
            let sd = (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / n).sqrt();
            (s, m, sd, v.len())
        })
        .collect()
}

/// Learning curves to `stem`.png and `stem`.svg; `marks[i]`, when given, draws curve i's
/// feedback-end step as a dashed vertical line in its colour.
pub fn save_curves(
    stem: &Path,
    title: &str,
    groups: &[Curve],
    marks: &[Option<f64>],
) -> Result<()> {
    save_curves_with(stem, title, groups, marks, LEARNING_AXES)
}

/// The axis titles of a learning curve.
pub const LEARNING_AXES: (&str, &str) = (
    "environment steps",
    "evaluation return (mean ± std over seeds)",
);

/// [`save_curves`] with other axis titles.
pub fn save_curves_with(
    stem: &Path,
    title: &str,
    groups: &[Curve],
    marks: &[Option<f64>],
    axes: (&str, &str),
) -> Result<()> {
    register_font()?;
    if let Some(dir) = stem.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    }
    let png = stem.with_extension("png");
    let svg = stem.with_extension("svg");
    draw(
        BitMapBackend::new(&png, (800, 500)).into_drawing_area(),
        title,
        groups,
        marks,
        axes,
    )?;
    draw(
        SVGBackend::new(&svg, (800, 500)).into_drawing_area(),
        title,
        groups,
        marks,
        axes,
    )
}

fn draw<DB: DrawingBackend>(
    root: DrawingArea<DB, plotters::coord::Shift>,
    title: &str,
    groups: &[Curve],
    marks: &[Option<f64>],
    axes: (&str, &str),
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE).map_err(|e| anyhow::anyhow!("{e:?}"))?;
    let max_step = groups
        .iter()
        .flat_map(|g| g.1.iter().map(|r| r.0))
        .max()
        .unwrap_or(1) as f64;
    let (lo, hi) = groups
        .iter()
        .flat_map(|g| g.1.iter().flat_map(|r| [r.1 - r.2, r.1 + r.2]))
        .fold((0.0f64, 1.0f64), |(a, b), v| (a.min(v), b.max(v)));
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 22))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(0.0..max_step * 1.02, lo..hi * 1.05)
        .map_err(|e| anyhow::anyhow!("{e:?}"))?;
    chart
        .configure_mesh()
        .x_desc(axes.0)
        .y_desc(axes.1)
        .label_style(("sans-serif", 14))
        .draw()
        .map_err(|e| anyhow::anyhow!("{e:?}"))?;
    for (i, (name, rows)) in groups.iter().enumerate() {
        let colour = Palette99::pick(i).to_rgba();
        let band: Vec<(f64, f64)> = rows
            .iter()
            .map(|r| (r.0 as f64, r.1 + r.2))
            .chain(rows.iter().rev().map(|r| (r.0 as f64, r.1 - r.2)))
            .collect();
        chart
            .draw_series(std::iter::once(Polygon::new(band, colour.mix(0.2))))
            .map_err(|e| anyhow::anyhow!("{e:?}"))?;
        let seeds = rows.iter().map(|r| r.3).max().unwrap_or(0);
        chart
            .draw_series(LineSeries::new(
                rows.iter().map(|r| (r.0 as f64, r.1)),
                colour.stroke_width(2),
            ))
            .map_err(|e| anyhow::anyhow!("{e:?}"))?
            .label(format!("{name} ({seeds} seeds)"))
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(2))
            });
    }
    for (i, m) in marks.iter().enumerate() {
        if let Some(x) = m {
            let colour = Palette99::pick(i).to_rgba();
            let (y0, y1) = (lo, hi * 1.05);
            let n = 40;
            // Dashes: every other of n pieces of the vertical line.
            for k in (0..n).step_by(2) {
                let a = y0 + (y1 - y0) * k as f64 / n as f64;
                let b = y0 + (y1 - y0) * (k + 1) as f64 / n as f64;
                chart
                    .draw_series(std::iter::once(PathElement::new(
                        vec![(*x, a), (*x, b)],
                        colour.stroke_width(1),
                    )))
                    .map_err(|e| anyhow::anyhow!("{e:?}"))?;
            }
        }
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .label_font(("sans-serif", 14))
        .position(SeriesLabelPosition::LowerRight)
        .draw()
        .map_err(|e| anyhow::anyhow!("{e:?}"))?;
    root.present().map_err(|e| anyhow::anyhow!("{e:?}"))?;
    Ok(())
}

pub fn run(args: &PlotArgs) -> Result<()> {
    register_font()?;
    let mut groups: BTreeMap<String, Vec<Vec<(usize, f64)>>> = BTreeMap::new();
    for r in &args.runs {
        groups
            .entry(group_name(r)?)
            .or_default()
            .push(eval_rows(r)?);
    }
    let groups: Vec<Curve> = groups.into_iter().map(|(k, v)| (k, mean_std(&v))).collect();
    if let Some(dir) = args.out.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    }
    save_curves(&args.out, &args.title, &groups, &[])?;
    for (name, rows) in &groups {
        if let Some(last) = rows.last() {
            println!(
                "{name}: final eval at step {}: {:.1} ± {:.1} over {} seed(s)",
                last.0, last.1, last.2, last.3
            );
        }
    }
    println!(
        "wrote {} and {}",
        args.out.with_extension("png").display(),
        args.out.with_extension("svg").display()
    );
    Ok(())
}
