//! pbrl's reports, from run folders alone (the `pbrl sweep`, `pbrl report` and `pbrl plot`
//! commands parse their arguments, call this crate and print):
//!
//! - [`sweep`]: what a sweep is, its file and flags resolved into one job per run folder, and
//!   what to do with each folder (start, resume, skip);
//! - [`cells`]: a method's results on a task, the unit every table is made of;
//! - [`page`]: the report of a set of runs or of a sweep (Table 1, Welch's p, ablations, curves);
//! - [`tables`]: a sweep file's `[[table]]`s, each row against its base;
//! - [`robust`]: IQM, probability of improvement and performance profiles with stratified
//!   bootstrap intervals ([`robust::stats`], checked against rliable), and their page;
//! - [`coverage`]: the paper's Figure 6, where each method's labelled pairs lie;
//! - [`plot`]: learning curves and line charts as PNG and SVG.

pub mod cells;
pub mod coverage;
pub mod page;
pub mod plot;
pub mod robust;
pub mod sweep;
pub mod tables;

/// `1 seed`, `3 seeds`: a count and its noun, singular for one.
pub fn counted(n: usize, noun: &str) -> String {
    format!("{n} {noun}{}", if n == 1 { "" } else { "s" })
}
