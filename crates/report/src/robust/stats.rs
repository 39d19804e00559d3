//! Robust aggregate statistics of final scores (Agarwal et al., "Deep Reinforcement Learning at
//! the Edge of the Statistical Precipice", NeurIPS 2021; the `rliable` package): the
//! interquartile mean over runs and tasks, the probability that one method improves on another,
//! score distributions (performance profiles), each with a 95 % stratified-bootstrap confidence
//! interval. The definitions are rliable's, so that the numbers can be checked against it
//! (`crates/cli/tests/robust.rs`):
//!
//! - IQM: scipy's `trim_mean(scores, 0.25)` over every run of every task (`aggregate_iqm`);
//! - P(X > Y): per task, the Mann-Whitney U of X against Y over n·m (ties count one half),
//!   averaged over tasks (`probability_of_improvement`);
//! - score distribution at τ: the share of all scores above τ (`score_distributions`);
//! - intervals: percentile bootstrap. A resample draws, within each task, as many runs as the
//!   task has, with replacement (`StratifiedBootstrap`); for P(X > Y) the two methods' runs are
//!   drawn independently (`StratifiedIndependentBootstrap`).
//!
//! Scores are normalised by the caller: DMC returns divided by 1000, Meta-World success in
//! [0, 1]. Tasks may hold different numbers of runs; rliable needs the same number for all, and
//! with it the two agree.

use pbrl_sim::rng::SimRng;

/// A method's final scores, one list of runs per task.
pub type Scores = [Vec<f64>];

/// rliable's default number of bootstrap resamples for intervals of aggregates.
pub const REPS: usize = 50_000;

/// An estimate with its confidence interval.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Interval {
    pub point: f64,
    pub low: f64,
    pub high: f64,
}

/// scipy's `trim_mean(x, proportiontocut)`: the mean after cutting ⌊p·n⌋ values from each end.
pub fn trimmed_mean(values: &[f64], proportion: f64) -> f64 {
    let mut v: Vec<f64> = values.to_vec();
    v.sort_by(f64::total_cmp);
    let cut = (proportion * v.len() as f64) as usize;
    let kept = &v[cut..v.len() - cut];
    if kept.is_empty() {
        return f64::NAN;
    }
    kept.iter().sum::<f64>() / kept.len() as f64
}

/// The interquartile mean of every score of every task.
pub fn iqm(scores: &Scores) -> f64 {
    let all: Vec<f64> = scores.iter().flatten().copied().collect();
    trimmed_mean(&all, 0.25)
}

/// The share of all scores above `tau`.
pub fn score_distribution(scores: &Scores, tau: f64) -> f64 {
    let all: Vec<f64> = scores.iter().flatten().copied().collect();
    if all.is_empty() {
        return f64::NAN;
    }
    all.iter().filter(|&&s| s > tau).count() as f64 / all.len() as f64
}

/// P(X > Y) averaged over the tasks: per task, the share of (x, y) run pairs with x > y, ties
/// counting one half. `x` and `y` list the same tasks in the same order.
pub fn probability_of_improvement(x: &Scores, y: &Scores) -> f64 {
    let per_task: Vec<f64> = x
        .iter()
        .zip(y)
        .filter(|(a, b)| !a.is_empty() && !b.is_empty())
        .map(|(a, b)| {
            let wins: f64 = a
                .iter()
                .flat_map(|xa| {
                    b.iter().map(move |yb| match xa.total_cmp(yb) {
                        std::cmp::Ordering::Greater => 1.0,
                        std::cmp::Ordering::Equal => 0.5,
                        std::cmp::Ordering::Less => 0.0,
                    })
                })
                .sum();
            wins / (a.len() * b.len()) as f64
        })
        .collect();
    if per_task.is_empty() {
        return f64::NAN;
    }
    per_task.iter().sum::<f64>() / per_task.len() as f64
}

/// numpy's default percentile (linear interpolation between the closest ranks) of sorted values.
pub fn percentile(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let pos = q / 100.0 * (sorted.len() - 1) as f64;
    let (lo, hi) = (pos.floor() as usize, pos.ceil() as usize);
    sorted[lo] + (sorted[hi] - sorted[lo]) * (pos - lo as f64)
}

/// The percentile interval (2.5 %, 97.5 %) of bootstrap statistics, around `point`.
fn interval(point: f64, mut stats: Vec<f64>) -> Interval {
    stats.retain(|v| !v.is_nan());
    stats.sort_by(f64::total_cmp);
    Interval {
        point,
        low: percentile(&stats, 2.5),
        high: percentile(&stats, 97.5),
    }
}

/// `scores` resampled within each task by `draw(task, runs)`, which gives the run indices.
pub fn resample(
    scores: &Scores,
    mut draw: impl FnMut(usize, usize) -> Vec<usize>,
) -> Vec<Vec<f64>> {
    scores
        .iter()
        .enumerate()
        .map(|(t, runs)| draw(t, runs.len()).into_iter().map(|i| runs[i]).collect())
        .collect()
}

/// `n` run indices below `n`, uniform with replacement.
fn draw_runs(n: usize, rng: &mut SimRng) -> Vec<usize> {
    (0..n)
        .map(|_| ((rng.unit() * n as f64) as usize).min(n.saturating_sub(1)))
        .collect()
}

/// `stat` of `scores` with its stratified-bootstrap interval from `reps` resamples.
pub fn bootstrap(
    scores: &Scores,
    stat: impl Fn(&Scores) -> f64,
    reps: usize,
    rng: &mut SimRng,
) -> Interval {
    let stats = (0..reps)
        .map(|_| stat(&resample(scores, |_, n| draw_runs(n, rng))))
        .collect();
    interval(stat(scores), stats)
}

/// `stat` of two methods' scores with the interval of independent stratified resamples of each.
pub fn bootstrap_pair(
    x: &Scores,
    y: &Scores,
    stat: impl Fn(&Scores, &Scores) -> f64,
    reps: usize,
    rng: &mut SimRng,
) -> Interval {
    let stats = (0..reps)
        .map(|_| {
            let rx = resample(x, |_, n| draw_runs(n, rng));
            let ry = resample(y, |_, n| draw_runs(n, rng));
            stat(&rx, &ry)
        })
        .collect();
    interval(stat(x, y), stats)
}

/// [`bootstrap`] on resamples given as run indices: `indices[r][t]` lists resample r's runs of
/// task t (the differential check against rliable hands it rliable's own draws).
pub fn bootstrap_given(
    scores: &Scores,
    stat: impl Fn(&Scores) -> f64,
    indices: &[Vec<Vec<usize>>],
) -> Interval {
    let stats = indices
        .iter()
        .map(|r| stat(&resample(scores, |t, _| r[t].clone())))
        .collect();
    interval(stat(scores), stats)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn iqm_is_scipys_quarter_trimmed_mean() {
        // 10 values: 2 cut from each end, the mean of the middle 6.
        let s = vec![
            vec![1.0, 9.0, 2.0, 8.0, 3.0],
            vec![7.0, 4.0, 6.0, 5.0, 100.0],
        ];
        assert_eq!(iqm(&s), (3.0 + 4.0 + 5.0 + 6.0 + 7.0 + 8.0) / 6.0);
        // 3 values: nothing cut.
        assert_eq!(trimmed_mean(&[1.0, 2.0, 6.0], 0.25), 3.0);
    }

    #[test]
    fn improvement_counts_ties_as_half_and_averages_tasks() {
        let x = vec![vec![1.0, 3.0], vec![5.0]];
        let y = vec![vec![2.0, 3.0], vec![1.0]];
        // Task 0: pairs (1,2) 0, (1,3) 0, (3,2) 1, (3,3) ½ → 1.5 / 4; task 1: 1.
        assert_eq!(probability_of_improvement(&x, &y), (1.5 / 4.0 + 1.0) / 2.0);
        assert_eq!(probability_of_improvement(&x, &x), 0.5);
    }

    #[test]
    fn percentile_interpolates_as_numpy() {
        let v = [1.0, 2.0, 3.0, 4.0];
        assert_eq!(percentile(&v, 50.0), 2.5);
        assert_eq!(percentile(&v, 2.5), 1.075);
        assert_eq!(percentile(&v, 100.0), 4.0);
    }

    #[test]
    fn bootstrap_is_seeded_and_brackets_the_estimate() {
        let s = vec![vec![0.1, 0.5, 0.9, 0.4, 0.6], vec![0.2, 0.3, 0.8]];
        let a = bootstrap(&s, iqm, 2000, &mut SimRng::seed_from(7));
        let b = bootstrap(&s, iqm, 2000, &mut SimRng::seed_from(7));
        assert_eq!(a, b, "the same seed gives the same interval");
        assert!(
            a.low <= a.point && a.point <= a.high && a.low < a.high,
            "{a:?}"
        );
        // Resampling within tasks keeps each task's values: a one-run task never moves.
        let one = vec![vec![0.7]];
        let i = bootstrap(&one, iqm, 100, &mut SimRng::seed_from(1));
        assert_eq!((i.low, i.high), (0.7, 0.7));
    }

    #[test]
    fn score_distribution_is_the_share_above_tau() {
        let s = vec![vec![0.1, 0.5], vec![0.9, 0.5]];
        assert_eq!(score_distribution(&s, 0.5), 0.25);
        assert_eq!(score_distribution(&s, 0.0), 1.0);
    }
}
