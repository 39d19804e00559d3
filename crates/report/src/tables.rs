//! The `[[table]]`s of a sweep file as `pbrl report --sweep FILE` writes them: comparisons
//! against one default row, as the paper's ablation tables (Tables 3–7) and its Table 1 row at its
//! own schedule are. Per table and task, each row gives its final return (mean ± std over seeds; the success rate on Meta-World),
//! the paper's statistic (every episode of every seed's last evaluation, pooled), its difference
//! from the base row with Welch's p on the final evaluations and over all evaluations, and the
//! paper's number where the table names one. `tables.md` / `tables.csv`, and one learning-curve
//! plot per table and task (`table-N-TASK.png`/`.svg`, dashed where the feedback ran out). A row
//! within one standard deviation of its base at fewer than 5 seeds is named under its table (and
//! `within_std` in the CSV): such a pair wants 5 seeds.

use std::fmt::Write as _;
use std::path::Path;

use anyhow::Result;
use pbrl::run::found::FoundRun;
use pbrl::study::stats;

use crate::cells::{Cell, curve_of, provenance, task_metric};
use crate::counted;
use crate::sweep::{TableRow, TableSpec, job_method};

/// A row's numbers against its table's base row.
struct Against {
    delta: f64,
    p_final: f64,
    p_all: f64,
}

fn against(row: &Cell, base: &Cell) -> Against {
    Against {
        delta: row.mean - base.mean,
        p_final: stats::welch(&row.finals, &base.finals).2,
        p_all: stats::welch(&row.all, &base.all).2,
    }
}

/// Seeds a row wants when it ends close to its base (3 seeds, 5 where two settings
/// are within a standard deviation of each other).
const CLOSE_SEEDS: usize = 5;

/// A row is close to its base when their final means differ by no more than the larger of the
/// two standard deviations; such a pair is told apart only with more seeds.
fn is_close(row: &Cell, base: &Cell, a: &Against) -> bool {
    a.delta.abs() <= row.std.max(base.std)
}

/// A p-value as every report table prints it: `0.034`, `2.1e-5`, or `–` for a test that is
/// undefined (too few seeds, or no spread).
pub fn fmt_p(p: f64) -> String {
    if p.is_nan() {
        "–".into()
    } else if p < 1e-3 {
        format!("{p:.1e}")
    } else {
        format!("{p:.3}")
    }
}

/// The columns of `tables.csv`.
const CSV_HEADER: &str = "table,title,task,row,method,seeds,mean,std,pooled_mean,pooled_std,pooled_episodes,delta,p_final,p_all,paper,within_std,fit_last_accuracy,fit_last_spearman,fit_accuracy,fit_spearman\n";

/// The note under the tables.
const NOTE: &str = "Final return: the mean over seeds of each run's last evaluation, ± the std over seeds. The paper's statistic pools every episode of every seed's last evaluation. p: Welch's t-test against the base row on the final evaluations (one per seed; – where a side has fewer than 2 seeds); \"all evaluations\" pools every evaluation of every seed as if independent, which one run's are not: a description of how far the curves sit apart, not a test. r̂: the reward model's accuracy on the labelled pairs after a query round's training and its Spearman correlation with the true reward over the newest episode (queries.csv), at the last round and over all rounds, means over seeds.\n";

/// Writes `tables.md`, `tables.csv` and the curves of every table on every task to `out`;
/// returns the markdown. `runs` and `names` are the report's runs and their method names.
pub fn write(
    out: &Path,
    tables: &[TableSpec],
    tasks: &[String],
    cells: &[Cell],
    runs: &[FoundRun],
    names: &[String],
) -> Result<String> {
    let mut page = Page {
        md: String::new(),
        csv: String::from(CSV_HEADER),
    };
    for (i, table) in tables.iter().enumerate() {
        for task in tasks {
            let part = TableOnTask {
                n: i + 1,
                table,
                task,
                cells,
                runs,
                names,
            };
            part.write(out, &mut page)?;
        }
    }
    if !tables.is_empty() {
        page.md.push_str(NOTE);
    }
    std::fs::write(out.join("tables.md"), &page.md)?;
    std::fs::write(out.join("tables.csv"), &page.csv)?;
    Ok(page.md)
}

/// tables.md and tables.csv as they are written.
struct Page {
    md: String,
    csv: String,
}

/// One `[[table]]` on one task: its section of the page and its curves.
struct TableOnTask<'a> {
    n: usize,
    table: &'a TableSpec,
    task: &'a str,
    cells: &'a [Cell],
    runs: &'a [FoundRun],
    names: &'a [String],
}

/// What the rows of one table on one task gather for the lines under it and its plot.
#[derive(Default)]
struct Gathered<'a> {
    curves: Vec<crate::plot::Curve>,
    marks: Vec<Option<f64>>,
    /// Rows within a std of the base that have fewer than CLOSE_SEEDS seeds (row or base).
    short: Vec<String>,
    found: Vec<&'a Cell>,
}

impl<'a> TableOnTask<'a> {
    fn find(&self, algo: &str, point: &[String]) -> Option<&'a Cell> {
        let m = job_method(algo, point);
        self.cells
            .iter()
            .find(|c| c.task == self.task && c.method == m)
    }

    fn has_paper(&self) -> bool {
        !self.table.paper.is_empty()
    }

    /// ` VALUE |` where the table has a paper column, else nothing.
    fn paper_cell(&self, value: &str) -> String {
        if self.has_paper() {
            format!(" {value} |")
        } else {
            String::new()
        }
    }

    fn write(&self, out: &Path, page: &mut Page) -> Result<()> {
        let (t, task, n) = (self.table, self.task, self.n);
        let metric = task_metric(task, self.cells);
        let _ = writeln!(page.md, "### {n}. {} — {task}\n", t.title);
        let _ = writeln!(
            page.md,
            "| row | seeds | final {} | paper's statistic (episodes) | Δ vs {} | p (final) | p (all evaluations, descriptive) | r̂ at the last query: accuracy / Spearman |{}",
            metric.name(),
            t.base,
            if self.has_paper() { " paper |" } else { "" }
        );
        let _ = writeln!(
            page.md,
            "|---|---|---|---|---|---|---|---|{}",
            if self.has_paper() { "---|" } else { "" }
        );
        let base = self.find(&t.base, &[]);
        let mut g = Gathered::default();
        for row in t.rows() {
            self.row(&row, base, &mut g, page);
        }
        page.md.push('\n');
        if !g.found.is_empty() {
            page.md.push_str(&provenance(&g.found));
            page.md.push('\n');
        }
        if !g.short.is_empty() {
            let _ = writeln!(
                page.md,
                "Within one standard deviation of {} with fewer than {CLOSE_SEEDS} seeds, so told apart only with more: {}. The sweep's `--seeds` with the missing seeds adds them.\n",
                t.base,
                g.short.join(", ")
            );
        }
        if !g.curves.is_empty() {
            crate::plot::save_metric_curves(
                &out.join(format!("table-{n}-{task}")),
                &format!("{task}: {} (dashed: feedback spent)", t.title),
                &g.curves,
                &g.marks,
                metric,
            )?;
        }
        Ok(())
    }

    /// One row's line in tables.md and tables.csv, and its curve.
    fn row(&self, row: &TableRow, base: Option<&'a Cell>, g: &mut Gathered<'a>, page: &mut Page) {
        let (n, task) = (self.n, self.task);
        let title = self.table.title.replace('"', "\"\"");
        let label = if row.label == self.table.base {
            format!("{} (base)", row.label)
        } else {
            row.label.clone()
        };
        let paper_value = self.table.paper_value(task, &row.label).unwrap_or("");
        let method = job_method(&row.algo, &row.point);
        let Some(c) = self.find(&row.algo, &row.point) else {
            let _ = writeln!(
                page.md,
                "| {label} | 0 | not run yet | | | | | |{}",
                self.paper_cell(paper_value)
            );
            let _ = writeln!(
                page.csv,
                "{n},\"{title}\",{task},\"{}\",\"{method}\",0,,,,,0,,,,\"{paper_value}\",,,,,",
                row.label
            );
            return;
        };
        g.found.push(c);
        let vs = base.filter(|b| b.method != c.method).map(|b| against(c, b));
        // The base this row is close to, if it is.
        let close_to = base
            .zip(vs.as_ref())
            .filter(|(b, a)| is_close(c, b, a))
            .map(|(b, _)| b);
        if let Some(b) = close_to
            && c.finals.len().min(b.finals.len()) < CLOSE_SEEDS
        {
            g.short.push(format!(
                "{} ({}, base {})",
                row.label,
                counted(c.finals.len(), "seed"),
                b.finals.len()
            ));
        }
        let (delta, p_final, p_all) = vs
            .as_ref()
            .map_or(("".to_string(), "".to_string(), "".to_string()), |a| {
                (format!("{:+.1}", a.delta), fmt_p(a.p_final), fmt_p(a.p_all))
            });
        let _ = writeln!(
            page.md,
            "| {label} | {} | {} | {} | {delta} | {p_final} | {p_all} | {} |{}",
            c.seeds_text(),
            c.final_text(),
            c.pooled_text(),
            c.fit.as_ref().map_or("–".into(), |f| f.text()),
            self.paper_cell(paper_value)
        );
        let pooled = c.pooled_csv();
        let within = if vs.is_some() {
            close_to.is_some().to_string()
        } else {
            String::new()
        };
        let (d, pf, pa) = vs.map_or((String::new(), String::new(), String::new()), |a| {
            (
                a.delta.to_string(),
                a.p_final.to_string(),
                a.p_all.to_string(),
            )
        });
        let _ = writeln!(
            page.csv,
            "{n},\"{title}\",{task},\"{}\",\"{method}\",{},{},{},{pooled},{d},{pf},{pa},\"{paper_value}\",{within},{}",
            row.label,
            c.finals.len(),
            c.mean,
            c.std,
            c.fit.as_ref().map_or(",,,".into(), |f| format!(
                "{},{},{},{}",
                f.last_accuracy, f.last_spearman, f.accuracy, f.spearman
            ))
        );
        let (curve, mark) = curve_of(self.runs, self.names, task, &method);
        g.curves.push((row.label.clone(), curve));
        g.marks.push(mark);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cells::cells;
    use crate::cells::tests::run;

    #[test]
    fn p_values_print_as_three_decimals_small_ones_in_e_notation() {
        assert_eq!(fmt_p(0.03412), "0.034");
        assert_eq!(fmt_p(2.1e-5), "2.1e-5");
        assert_eq!(fmt_p(f64::NAN), "–");
    }

    #[test]
    fn each_row_is_set_against_the_base_and_a_close_row_asks_for_seeds() {
        let spec: TableSpec = toml::from_str(
            r#"
title = "Mixture ratio"
base = "ppe"
vary = { "ppe.kappa" = [0.0, 1.0] }
paper = { "ppe" = "908.09 ± 55.30" }
"#,
        )
        .unwrap();
        let mut runs = Vec::new();
        let mut names = Vec::new();
        for (name, finals) in [
            ("ppe", [500.0, 520.0, 540.0]),
            ("ppe (ppe.kappa=0.0)", [505.0, 515.0, 545.0]),
        ] {
            for f in finals {
                runs.push(run("walker-walk", "ppe", &[(10, f / 2.0), (20, f)], 20));
                names.push(name.to_string());
            }
        }
        // Stds are numpy's (ddof 0), as the authors' scripts print them; p is scipy's
        // ttest_ind(equal_var=False): 0.9252 for these finals.
        let cs = cells(&runs, &names);
        let out = std::env::temp_dir().join(format!("pbrl-report-tables-{}", std::process::id()));
        std::fs::create_dir_all(&out).unwrap();
        let md = write(&out, &[spec], &["walker-walk".into()], &cs, &runs, &names).unwrap();
        assert!(md.contains("### 1. Mixture ratio — walker-walk"), "{md}");
        assert!(
            md.contains(
                "| ppe (base) | 3 | 520.0 ± 16.3 | 520.0 ± 16.4 (6) |  |  |  | – | 908.09 ± 55.30 |"
            ),
            "{md}"
        );
        assert!(md.contains("| ppe.kappa=0.0 | 3 | 521.7 ± 17.0 |"), "{md}");
        assert!(md.contains("| +1.7 | 0.925 | 0.988 |"), "{md}");
        assert!(md.contains("| ppe.kappa=1.0 | 0 | not run yet |"), "{md}");
        assert!(md.contains("Within one standard deviation of ppe with fewer than 5 seeds, so told apart only with more: ppe.kappa=0.0 (3 seeds, base 3)."), "{md}");
        let csv = std::fs::read_to_string(out.join("tables.csv")).unwrap();
        assert_eq!(csv.lines().count(), 4, "header and three rows: {csv}");
        assert!(csv.lines().nth(2).unwrap().contains(",true,"), "{csv}");
        assert!(out.join("table-1-walker-walk.png").exists());
        std::fs::remove_dir_all(&out).unwrap();
    }
}
