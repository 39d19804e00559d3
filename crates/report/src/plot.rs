//! Plots: learning curves (mean ± std over seeds of each run group's eval.csv) as PNG and SVG.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use plotters::prelude::*;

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

/// Learning curves of `metric` (`pbrl report`): return or success-rate axes.
pub fn save_metric_curves(
    stem: &Path,
    title: &str,
    groups: &[Curve],
    marks: &[Option<f64>],
    metric: pbrl::run::found::Metric,
) -> Result<()> {
    let y = format!("evaluation {} (mean ± std over seeds)", metric.name());
    save_curves_with(stem, title, groups, marks, (LEARNING_AXES.0, &y))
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
    let lines = groups
        .iter()
        .map(|(name, rows)| {
            let seeds = rows.iter().map(|r| r.3).max().unwrap_or(0);
            Line {
                name: format!("{name} ({})", crate::counted(seeds, "seed")),
                points: rows
                    .iter()
                    .map(|r| (r.0 as f64, r.1, r.1 - r.2, r.1 + r.2))
                    .collect(),
            }
        })
        .collect();
    LineChart {
        title,
        axes,
        lines,
        marks: marks.to_vec(),
        ..LineChart::learning_curve()
    }
    .save(stem)
}

/// (x, mean, std).
/// (x, y, band's lower edge, band's upper edge).
type BandPoint = (f64, f64, f64, f64);

/// An axis label: a whole number without decimals (`250`), others with up to three (`0.25`).
fn whole_or_decimals(v: f64) -> String {
    if (v - v.round()).abs() < 1e-9 {
        format!("{:.0}", v.round())
    } else {
        let text = format!("{v:.3}");
        text.trim_end_matches('0').to_string()
    }
}

/// Okabe and Ito's colour-blind-safe palette, without its yellow (unreadable on white).
const PALETTE: [RGBColor; 7] = [
    RGBColor(0, 114, 178),   // blue
    RGBColor(230, 159, 0),   // orange
    RGBColor(0, 158, 115),   // bluish green
    RGBColor(213, 94, 0),    // vermillion
    RGBColor(204, 121, 167), // reddish purple
    RGBColor(86, 180, 233),  // sky blue
    RGBColor(0, 0, 0),       // black
];

/// Line `i`'s colour.
pub fn colour(i: usize) -> RGBAColor {
    PALETTE[i % PALETTE.len()].to_rgba()
}

/// An environment-step axis label: 0, 500, 5k, 12.5k, 1M.
pub fn step_label(v: f64) -> String {
    let a = v.abs();
    let (scaled, unit) = if a >= 1e6 {
        (v / 1e6, "M")
    } else if a >= 1e3 {
        (v / 1e3, "k")
    } else {
        (v, "")
    };
    let text = format!("{scaled:.1}");
    let text = text.strip_suffix(".0").unwrap_or(&text);
    format!("{text}{unit}")
}

/// One line of a [`LineChart`]: (x, y, lower, upper) points, drawn as y with a band from lower
/// to upper (± std, or an interval).
pub struct Line {
    pub name: String,
    pub points: Vec<BandPoint>,
}

/// A line chart with ± std bands, written as PNG and SVG: the learning curves of `pbrl plot` and
/// `pbrl report`, and the coverage study's panels.
pub struct LineChart<'a> {
    pub title: &'a str,
    /// (x, y) axis titles.
    pub axes: (&'a str, &'a str),
    pub lines: Vec<Line>,
    /// `marks[i]`: line i's dashed vertical mark (the step its feedback ran out), in its colour.
    pub marks: Vec<Option<f64>>,
    /// Logarithmic x axis (labels show the values).
    pub log_x: bool,
    /// Fixed y range; `None`: the data's, always including 0 and 1, with 5% headroom on top.
    pub y_range: Option<(f64, f64)>,
    /// x from 0 to the largest step (learning curves), else from the smallest x to the largest.
    pub x_from_zero: bool,
    /// A dot at every point.
    pub dots: bool,
    /// Decimals of the x labels (a log axis shows the values, without decimals).
    pub x_decimals: usize,
    /// The x axis counts environment steps: labels 5k, 10k (x_decimals unused).
    pub steps_axis: bool,
    pub size: (u32, u32),
    pub caption_size: u32,
    pub legend_size: u32,
}

impl LineChart<'_> {
    /// The look of a learning curve; fill in title, axes, lines and marks.
    pub fn learning_curve() -> LineChart<'static> {
        LineChart {
            title: "",
            axes: LEARNING_AXES,
            lines: Vec::new(),
            marks: Vec::new(),
            log_x: false,
            y_range: None,
            x_from_zero: true,
            dots: false,
            x_decimals: 1,
            steps_axis: true,
            size: (800, 500),
            caption_size: 22,
            legend_size: 14,
        }
    }

    fn x(&self, v: f64) -> f64 {
        if self.log_x { v.log10() } else { v }
    }

    /// `stem`.png and `stem`.svg (the folder is made if needed).
    pub fn save(&self, stem: &Path) -> Result<()> {
        register_font()?;
        if let Some(dir) = stem.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir)
                .with_context(|| format!("cannot create {}", dir.display()))?;
        }
        let png = stem.with_extension("png");
        self.draw(BitMapBackend::new(&png, self.size).into_drawing_area())?;
        let svg = stem.with_extension("svg");
        self.draw(SVGBackend::new(&svg, self.size).into_drawing_area())
    }

    /// The title's font size: `caption_size`, or smaller (down to 12 px) for a title wider than
    /// the image less its margins.
    fn caption_fitting<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, plotters::coord::Shift>,
    ) -> Result<u32>
    where
        DB::ErrorType: 'static,
    {
        let width = self.size.0.saturating_sub(24);
        let mut size = self.caption_size;
        while size > 12 {
            let style = ("sans-serif", size).into_text_style(root);
            let (w, _) = root
                .estimate_text_size(self.title, &style)
                .map_err(|e| anyhow::anyhow!("{e:?}"))?;
            if w <= width {
                break;
            }
            size -= 1;
        }
        Ok(size)
    }

    /// Each line's points with a finite mean, on the chart's x scale.
    fn finite_lines(&self) -> Vec<(&str, Vec<BandPoint>)> {
        self.lines
            .iter()
            .map(|l| {
                let pts = l
                    .points
                    .iter()
                    .filter(|p| p.1.is_finite())
                    .map(|p| (self.x(p.0), p.1, p.2, p.3))
                    .collect();
                (l.name.as_str(), pts)
            })
            .collect()
    }

    /// The axes' ranges: x over the points (from zero where asked), y over the bands from 0 (or
    /// the range given) with room above.
    fn ranges(&self, lines: &[(&str, Vec<BandPoint>)]) -> ((f64, f64), (f64, f64)) {
        let xs = lines.iter().flat_map(|l| l.1.iter().map(|p| p.0));
        let (x0, x1) = xs.fold((f64::MAX, f64::MIN), |(a, b), x| (a.min(x), b.max(x)));
        let x = if self.x_from_zero {
            (0.0, if x1 > 0.0 { x1 * 1.02 } else { 1.0 })
        } else if x1 > x0 {
            (x0, x1)
        } else {
            (x0 - 1.0, x0 + 1.0)
        };
        let y = self.y_range.unwrap_or_else(|| {
            let (lo, hi) = lines
                .iter()
                .flat_map(|l| l.1.iter().flat_map(|p| [p.2, p.3]))
                .fold((0.0f64, 1.0f64), |(a, b), v| (a.min(v), b.max(v)));
            (lo, hi * 1.05)
        });
        (x, y)
    }

    fn draw<DB: DrawingBackend>(&self, root: DrawingArea<DB, plotters::coord::Shift>) -> Result<()>
    where
        DB::ErrorType: 'static,
    {
        let e = |e: DrawingAreaErrorKind<DB::ErrorType>| anyhow::anyhow!("{e:?}");
        root.fill(&WHITE).map_err(e)?;
        let lines = self.finite_lines();
        let ((x0, x1), (y0, y1)) = self.ranges(&lines);
        let caption = self.caption_fitting(&root)?;
        let mut chart = ChartBuilder::on(&root)
            .caption(self.title, ("sans-serif", caption))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(60)
            .build_cartesian_2d(x0..x1, y0..y1)
            .map_err(e)?;
        let (log_x, decimals, steps) = (self.log_x, self.x_decimals, self.steps_axis);
        chart
            .configure_mesh()
            .x_desc(self.axes.0)
            .y_desc(self.axes.1)
            .bold_line_style(RGBColor(215, 215, 215))
            .light_line_style(RGBColor(240, 240, 240))
            .x_label_formatter(&|v| {
                if log_x {
                    format!("{:.0}", 10f64.powf(*v))
                } else if steps {
                    step_label(*v)
                } else {
                    format!("{v:.decimals$}")
                }
            })
            .y_label_formatter(&|v| whole_or_decimals(*v))
            .label_style(("sans-serif", 14))
            .draw()
            .map_err(e)?;
        for (i, (name, pts)) in lines.iter().enumerate() {
            let colour = colour(i);
            let band: Vec<(f64, f64)> = pts
                .iter()
                .map(|p| (p.0, p.3))
                .chain(pts.iter().rev().map(|p| (p.0, p.2)))
                .collect();
            chart
                .draw_series(std::iter::once(Polygon::new(band, colour.mix(0.2))))
                .map_err(e)?;
            chart
                .draw_series(LineSeries::new(
                    pts.iter().map(|p| (p.0, p.1)),
                    colour.stroke_width(2),
                ))
                .map_err(e)?
                .label(name.to_string())
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(2))
                });
            if self.dots {
                chart
                    .draw_series(
                        pts.iter()
                            .map(|p| Circle::new((p.0, p.1), 3, colour.filled())),
                    )
                    .map_err(e)?;
            }
        }
        if self.marks.iter().any(Option::is_some) {
            // One legend entry says what the dashed lines are (each in its method's colour).
            chart
                .draw_series(std::iter::empty::<PathElement<(f64, f64)>>())
                .map_err(e)?
                .label("dashed: all feedback spent")
                .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 6, y)], BLACK.stroke_width(1)));
        }
        for (i, m) in self.marks.iter().enumerate() {
            if let Some(x) = m {
                let colour = colour(i);
                let n = 40;
                // Dashes: every other of n pieces of the vertical line.
                for k in (0..n).step_by(2) {
                    let a = y0 + (y1 - y0) * k as f64 / n as f64;
                    let b = y0 + (y1 - y0) * (k + 1) as f64 / n as f64;
                    chart
                        .draw_series(std::iter::once(PathElement::new(
                            vec![(self.x(*x), a), (self.x(*x), b)],
                            colour.stroke_width(1),
                        )))
                        .map_err(e)?;
                }
            }
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .label_font(("sans-serif", self.legend_size))
            .position(SeriesLabelPosition::LowerRight)
            .draw()
            .map_err(e)?;
        root.present().map_err(e)?;
        Ok(())
    }
}

/// Learning curves of `runs` (runs with the same task and algorithm are one curve, mean ± std
/// over seeds; dashed where the group's feedback was spent) to `out`.png and `out`.svg; returns
/// one line per curve with its final evaluation, then the files written.
pub fn curves_of_runs(runs: &[PathBuf], out: &Path, title: &str) -> Result<Vec<String>> {
    register_font()?;
    // Per group: each run's (step, return) rows, and the step its feedback was spent.
    type Group = (Vec<Vec<(usize, f64)>>, Option<usize>);
    let mut groups: BTreeMap<String, Group> = BTreeMap::new();
    for r in runs {
        let (_, config) = pbrl::run::RunDir::open(r)?;
        let end = pbrl::run::found::feedback_end(r, config.max_feedback());
        let g = groups
            .entry(format!("{} {}", config.algo, config.task))
            .or_default();
        g.0.push(pbrl::run::found::eval_rows(r)?);
        // The group's mark: where the last of its runs spent its feedback.
        g.1 = g.1.max(end);
    }
    let marks: Vec<Option<f64>> = groups.values().map(|g| g.1.map(|s| s as f64)).collect();
    let groups: Vec<Curve> = groups
        .into_iter()
        .map(|(k, (v, _))| (k, mean_std(&v)))
        .collect();
    if let Some(dir) = out.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    }
    save_curves(out, title, &groups, &marks)?;
    let mut lines = Vec::new();
    for (name, rows) in &groups {
        if let Some(last) = rows.last() {
            let seeds = crate::counted(last.3, "seed");
            lines.push(if last.3 >= 2 {
                format!(
                    "{name}: final eval at step {}: {:.1} ± {:.1} over {seeds}",
                    last.0, last.1, last.2
                )
            } else {
                format!(
                    "{name}: final eval at step {}: {:.1} ({seeds})",
                    last.0, last.1
                )
            });
        }
    }
    lines.push(format!(
        "wrote {} and {}",
        out.with_extension("png").display(),
        out.with_extension("svg").display()
    ));
    Ok(lines)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn whole_numbers_are_labelled_without_decimals() {
        assert_eq!(whole_or_decimals(250.0), "250");
        assert_eq!(whole_or_decimals(0.0), "0");
        assert_eq!(whole_or_decimals(0.25), "0.25");
        assert_eq!(whole_or_decimals(0.1), "0.1");
    }

    /// A title that fits keeps its size; a longer one is set smaller, and then fits.
    #[test]
    fn a_long_title_is_set_smaller_until_it_fits() {
        register_font().unwrap();
        let mut chart = LineChart::learning_curve();
        let mut buf = vec![0u8; (chart.size.0 * chart.size.1 * 3) as usize];
        let root = BitMapBackend::with_buffer(&mut buf, chart.size).into_drawing_area();
        chart.title = "walker-walk: evaluation return";
        assert_eq!(chart.caption_fitting(&root).unwrap(), 22);
        chart.title =
            "door-open: evaluation success rate %, mean ± std over seeds (dashed: feedback spent)";
        let size = chart.caption_fitting(&root).unwrap();
        let style = ("sans-serif", size).into_text_style(&root);
        let (w, _) = root.estimate_text_size(chart.title, &style).unwrap();
        let style = ("sans-serif", 22).into_text_style(&root);
        let (w22, _) = root.estimate_text_size(chart.title, &style).unwrap();
        assert!(
            w22 > 776 && size < 22 && w <= 776,
            "{size} px: {w} (22 px: {w22})"
        );
    }
}
