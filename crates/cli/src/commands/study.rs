//! `pbrl study coverage`: the PPE paper's Figure 1 (§3.1) on the 9×9 grid world, plus the Morse
//! network as an in/out detector. Writes CSV files and PNG/SVG panels into `--out`.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use clap::{Args, Subcommand};
use pbrl::study::coverage::{CoverageConfig, CoverageResult, Stat};
use plotters::prelude::*;

#[derive(Subcommand)]
pub enum StudyCommand {
    /// Reward-model quality vs preference-buffer coverage in the grid world (Figure 1).
    Coverage(CoverageArgs),
}

#[derive(Args)]
pub struct CoverageArgs {
    /// Folder for the CSV files and the panels.
    #[arg(long, default_value = "docs/coverage")]
    pub out: PathBuf,
    /// Seed of the grid's rewards and of every draw.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Repeats per setting (mean ± std over them).
    #[arg(long, default_value_t = 3)]
    pub repeats: usize,
    /// Preference pairs per training region (the paper: 1000).
    #[arg(long, default_value_t = 1000)]
    pub pairs: usize,
    /// Reward-model epochs over the pairs.
    #[arg(long, default_value_t = 40)]
    pub epochs: usize,
    /// Morse-network iterations per training region.
    #[arg(long, default_value_t = 400)]
    pub morse_iterations: usize,
    /// Feedback counts for panel (d), comma-separated.
    #[arg(long, default_value = "10,30,100,300,1000", value_delimiter = ',')]
    pub feedback: Vec<usize>,
    /// Training regions for panel (d), comma-separated.
    #[arg(long, default_value = "3,5,7,9", value_delimiter = ',')]
    pub feedback_regions: Vec<usize>,
    #[arg(long, default_value_t = 1)]
    pub threads: usize,
}

pub fn run(cmd: &StudyCommand) -> Result<()> {
    match cmd {
        StudyCommand::Coverage(a) => coverage(a),
    }
}

fn err<E: std::fmt::Debug>(e: E) -> anyhow::Error {
    anyhow::anyhow!("{e:?}")
}

fn coverage(a: &CoverageArgs) -> Result<()> {
    if a.repeats == 0 || a.pairs == 0 || a.threads == 0 {
        bail!("--repeats, --pairs and --threads must be at least 1");
    }
    if let Some(r) = a.feedback_regions.iter().find(|r| !(1..=9).contains(*r)) {
        bail!("--feedback-regions {r}: regions are 1..=9");
    }
    if a.feedback.contains(&0) {
        bail!("--feedback 0: every feedback count must be at least 1");
    }
    tch::set_num_threads(a.threads as i32);
    let c = CoverageConfig {
        seed: a.seed,
        repeats: a.repeats,
        pairs: a.pairs,
        epochs: a.epochs,
        morse_iterations: a.morse_iterations,
        feedback_counts: a.feedback.clone(),
        feedback_regions: a.feedback_regions.clone(),
        ..CoverageConfig::default()
    };
    let started = std::time::Instant::now();
    println!(
        "pbrl study coverage: seed {}, {} repeats, {} pairs of 3-cell walks per region, ensemble of {} ({}x{}), {} epochs, Morse 3x{} for {} iterations",
        c.seed,
        c.repeats,
        c.pairs,
        c.members,
        c.depth,
        c.hidden,
        c.epochs,
        c.morse_hidden,
        c.morse_iterations
    );
    let result = pbrl::study::coverage::run(&c, &mut |line| println!("  {line}"));
    std::fs::create_dir_all(&a.out)
        .with_context(|| format!("cannot create {}", a.out.display()))?;
    write_csvs(&a.out, &result)?;
    pbrl_report::plot::register_font()?;
    panels(&a.out, &result)?;
    println!(
        "wrote {}/{{spearman,variance,morse,feedback}}.csv and fig1b-variance, fig1c-spearman, fig1d-feedback, fig1e-morse (.png, .svg) in {:.1} s",
        a.out.display(),
        started.elapsed().as_secs_f64()
    );
    Ok(())
}

fn write_csvs(out: &Path, r: &CoverageResult) -> Result<()> {
    let write = |name: &str, text: String| -> Result<()> {
        let p = out.join(name);
        std::fs::write(&p, text).with_context(|| format!("cannot write {}", p.display()))
    };
    let mut s = String::from("train_region,eval_region,spearman_mean,spearman_std\n");
    for reg in &r.regions {
        for (y, st) in reg.spearman.iter().enumerate() {
            let _ = writeln!(s, "{},{},{},{}", reg.region, y + 1, st.mean, st.std);
        }
    }
    write("spearman.csv", s)?;
    let mut s = String::from(
        "train_region,variance_in_mean,variance_in_std,variance_out_mean,variance_out_std\n",
    );
    for reg in &r.regions {
        let (i, o) = (reg.variance_in, reg.variance_out);
        let _ = writeln!(
            s,
            "{},{},{},{},{}",
            reg.region, i.mean, i.std, o.mean, o.std
        );
    }
    write("variance.csv", s)?;
    let mut s = String::from(
        "train_region,morse_in_mean,morse_in_std,morse_out_mean,morse_out_std,auroc_morse_mean,auroc_morse_std,auroc_variance_mean,auroc_variance_std\n",
    );
    for reg in &r.regions {
        let _ = writeln!(
            s,
            "{},{},{},{},{},{},{},{},{}",
            reg.region,
            reg.morse_in.mean,
            reg.morse_in.std,
            reg.morse_out.mean,
            reg.morse_out.std,
            reg.auroc_morse.mean,
            reg.auroc_morse.std,
            reg.auroc_variance.mean,
            reg.auroc_variance.std
        );
    }
    write("morse.csv", s)?;
    let mut s = String::from("region,feedback,spearman_mean,spearman_std\n");
    for (reg, n, st) in &r.feedback {
        let _ = writeln!(s, "{reg},{n},{},{}", st.mean, st.std);
    }
    write("feedback.csv", s)
}

type Series = (String, Vec<(f64, Stat)>);

/// A coverage-study panel: a [`pbrl_report::plot::LineChart`] with dots, the study's size and fonts.
fn panel<'a>(
    title: &'a str,
    axes: (&'a str, &'a str),
    series: Vec<Series>,
    log_x: bool,
    y_range: (f64, f64),
) -> pbrl_report::plot::LineChart<'a> {
    pbrl_report::plot::LineChart {
        title,
        axes,
        lines: series
            .into_iter()
            .map(|(name, pts)| pbrl_report::plot::Line {
                name,
                points: pts
                    .iter()
                    .map(|p| (p.0, p.1.mean, p.1.mean - p.1.std, p.1.mean + p.1.std))
                    .collect(),
            })
            .collect(),
        marks: Vec::new(),
        log_x,
        y_range: Some(y_range),
        x_from_zero: false,
        dots: true,
        x_decimals: 0,
        steps_axis: false,
        size: (760, 480),
        caption_size: 20,
        legend_size: 13,
    }
}

fn heatmap<DB: DrawingBackend>(
    root: DrawingArea<DB, plotters::coord::Shift>,
    r: &CoverageResult,
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE).map_err(err)?;
    let n = r.regions.len() as i32;
    let mut chart = ChartBuilder::on(&root)
        .caption(
            "Spearman(proxy, true return): training × evaluation region",
            ("sans-serif", 18),
        )
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(50)
        .build_cartesian_2d(1..n + 1, 1..n + 1)
        .map_err(err)?;
    chart
        .configure_mesh()
        .disable_mesh()
        .x_desc("evaluation region")
        .y_desc("training region")
        .x_label_offset(25)
        .y_label_offset(-20)
        .x_labels(n as usize + 1)
        .y_labels(n as usize + 1)
        .x_label_formatter(&|v| if *v > n { String::new() } else { v.to_string() })
        .y_label_formatter(&|v| if *v > n { String::new() } else { v.to_string() })
        .label_style(("sans-serif", 14))
        .draw()
        .map_err(err)?;
    for reg in &r.regions {
        for (y, st) in reg.spearman.iter().enumerate() {
            let (ex, tr) = (y as i32 + 1, reg.region as i32);
            let v = st.mean;
            // Blue for −1 … white for 0 … red for +1; grey where undefined (region 1).
            let colour = if !v.is_finite() {
                RGBColor(200, 200, 200)
            } else if v >= 0.0 {
                let f = 1.0 - v.min(1.0);
                RGBColor(255, (255.0 * f) as u8, (255.0 * f) as u8)
            } else {
                let f = 1.0 + v.max(-1.0);
                RGBColor((255.0 * f) as u8, (255.0 * f) as u8, 255)
            };
            chart
                .draw_series(std::iter::once(Rectangle::new(
                    [(ex, tr), (ex + 1, tr + 1)],
                    colour.filled(),
                )))
                .map_err(err)?;
            let label = if v.is_finite() {
                format!("{v:.2}")
            } else {
                "-".into()
            };
            chart
                .draw_series(std::iter::once(Text::new(
                    label,
                    (ex, tr + 1),
                    ("sans-serif", 13).into_font(),
                )))
                .map_err(err)?;
        }
    }
    root.present().map_err(err)?;
    Ok(())
}

fn panels(out: &Path, r: &CoverageResult) -> Result<()> {
    let regions = |f: &dyn Fn(&pbrl::study::coverage::RegionResult) -> Stat| -> Vec<(f64, Stat)> {
        r.regions.iter().map(|g| (g.region as f64, f(g))).collect()
    };
    let var_max = r
        .regions
        .iter()
        .flat_map(|g| [g.variance_in, g.variance_out])
        .filter(|s| s.mean.is_finite())
        .map(|s| s.mean + s.std)
        .fold(0.0f64, f64::max);
    panel(
        "(b) ensemble variance of r̂: inside vs outside the training region",
        ("training region size", "variance over 5 members"),
        vec![
            ("inside".into(), regions(&|g| g.variance_in)),
            ("outside".into(), regions(&|g| g.variance_out)),
        ],
        false,
        (0.0, var_max * 1.1 + 1e-9),
    )
    .save(&out.join("fig1b-variance"))?;
    let png = out.join("fig1c-spearman.png");
    heatmap(BitMapBackend::new(&png, (700, 620)).into_drawing_area(), r)?;
    let svg = out.join("fig1c-spearman.svg");
    heatmap(SVGBackend::new(&svg, (700, 620)).into_drawing_area(), r)?;
    let mut by_region: Vec<Series> = Vec::new();
    for &(reg, n, st) in &r.feedback {
        let name = format!("region {reg}");
        match by_region.iter_mut().find(|s| s.0 == name) {
            Some(s) => s.1.push((n as f64, st)),
            None => by_region.push((name, vec![(n as f64, st)])),
        }
    }
    panel(
        "(d) Spearman on the training region vs feedback",
        ("preference pairs (log scale)", "Spearman"),
        by_region,
        true,
        (-0.2, 1.0),
    )
    .save(&out.join("fig1d-feedback"))?;
    panel(
        "(e) in/out detection: Morse M and ensemble variance",
        ("training region size", "mean M, or AUROC for outside"),
        vec![
            ("M inside".into(), regions(&|g| g.morse_in)),
            ("M outside".into(), regions(&|g| g.morse_out)),
            ("AUROC of M".into(), regions(&|g| g.auroc_morse)),
            ("AUROC of variance".into(), regions(&|g| g.auroc_variance)),
        ],
        false,
        (0.0, 1.05),
    )
    .save(&out.join("fig1e-morse"))
}
