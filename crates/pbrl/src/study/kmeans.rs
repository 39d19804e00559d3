//! k-means (k-means++ seeding, then Lloyd's iterations) on rows of a flat `f32` matrix, for the
//! preference-buffer coverage maps of the paper's Appendix E.7.

use pbrl_sim::rng::SimRng;

fn dist2(a: &[f32], b: &[f32]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (f64::from(*x) - f64::from(*y)).powi(2))
        .sum()
}

/// `k` centres of the `n = data.len() / dim` rows, `iterations` Lloyd steps at most.
pub fn fit(
    data: &[f32],
    dim: usize,
    k: usize,
    iterations: usize,
    rng: &mut SimRng,
) -> Vec<Vec<f32>> {
    let n = data.len() / dim.max(1);
    if n == 0 || k == 0 {
        return Vec::new();
    }
    let row = |i: usize| &data[i * dim..(i + 1) * dim];
    // k-means++: each next centre drawn with probability ∝ squared distance to the nearest one.
    let mut centres: Vec<Vec<f32>> =
        vec![row(((rng.unit() * n as f64) as usize).min(n - 1)).to_vec()];
    let mut near: Vec<f64> = (0..n).map(|i| dist2(row(i), &centres[0])).collect();
    while centres.len() < k.min(n) {
        let total: f64 = near.iter().sum();
        let pick = if total <= 0.0 {
            ((rng.unit() * n as f64) as usize).min(n - 1)
        } else {
            let mut x = rng.unit() * total;
            let mut i = 0;
            while i + 1 < n && x >= near[i] {
                x -= near[i];
                i += 1;
            }
            i
        };
        centres.push(row(pick).to_vec());
        let c = centres.last().cloned().unwrap_or_default();
        for (i, d) in near.iter_mut().enumerate() {
            *d = d.min(dist2(row(i), &c));
        }
    }
    let mut assign = vec![usize::MAX; n];
    for _ in 0..iterations {
        let mut changed = false;
        for (i, a) in assign.iter_mut().enumerate() {
            let best = nearest(&centres, row(i));
            if best != *a {
                *a = best;
                changed = true;
            }
        }
        if !changed {
            break;
        }
        let mut sums = vec![vec![0.0f64; dim]; centres.len()];
        let mut counts = vec![0usize; centres.len()];
        for (i, &a) in assign.iter().enumerate() {
            counts[a] += 1;
            for (s, v) in sums[a].iter_mut().zip(row(i)) {
                *s += f64::from(*v);
            }
        }
        for ((c, s), &m) in centres.iter_mut().zip(&sums).zip(&counts) {
            if m > 0 {
                for (cv, sv) in c.iter_mut().zip(s) {
                    *cv = (sv / m as f64) as f32;
                }
            }
        }
    }
    centres
}

/// Index of the centre nearest to `x`.
pub fn nearest(centres: &[Vec<f32>], x: &[f32]) -> usize {
    let mut best = (0, f64::INFINITY);
    for (j, c) in centres.iter().enumerate() {
        let d = dist2(x, c);
        if d < best.1 {
            best = (j, d);
        }
    }
    best.0
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn finds_well_separated_clusters() {
        let mut rng = SimRng::seed_from(1);
        let centres = [[0.0f32, 0.0], [10.0, 0.0], [0.0, 10.0]];
        let mut data = Vec::new();
        for i in 0..300 {
            let c = centres[i % 3];
            data.push(c[0] + rng.normal() as f32 * 0.3);
            data.push(c[1] + rng.normal() as f32 * 0.3);
        }
        let found = fit(&data, 2, 3, 50, &mut rng);
        for c in centres {
            let j = nearest(&found, &c);
            assert!(dist2(&found[j], &c) < 0.1, "{found:?}");
        }
        // Every point goes to the centre of its own cluster.
        for i in 0..300 {
            let want = nearest(&found, &centres[i % 3]);
            assert_eq!(nearest(&found, &data[2 * i..2 * i + 2]), want);
        }
    }
}
