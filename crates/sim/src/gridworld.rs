//! The grid world of the PPE paper's motivating example (§3.1, Appendix G): 9×9 cells, moves
//! up/down/left/right, a fixed ground-truth reward per cell, and a trajectory's return = the sum
//! of the rewards of the cells it visits. "Region X" is the X×X square with its corner at the
//! origin: cells (x, y) with x < X and y < X.
//!
//! Our choices where the paper is silent: cell rewards are drawn i.i.d. uniform in [0, 1] from a
//! seed (no spatial structure, so nothing outside the training region can be inferred from inside
//! it); a trajectory of length L visits L cells (L − 1 moves); a random walk confined to a region
//! picks one of the four moves uniformly and stays in place when the move would leave the region.

use crate::rng::SimRng;

pub const SIZE: usize = 9;

/// A cell (x, y), 0 ≤ x, y < 9, x growing rightwards and y upwards.
pub type Cell = (usize, usize);

/// Up, down, left, right as (dx, dy).
pub const MOVES: [(i64, i64); 4] = [(0, 1), (0, -1), (-1, 0), (1, 0)];

#[derive(Debug, Clone, PartialEq)]
pub struct GridWorld {
    /// Ground-truth reward of each cell, `reward[y * 9 + x]`.
    pub reward: Vec<f64>,
}

/// One visit: the cell and the move taken from it (the last cell's move is the one the walk
/// would take next; it does not change the return).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Step {
    pub cell: Cell,
    pub action: usize,
}

impl GridWorld {
    pub fn new(seed: u64) -> Self {
        let mut rng = SimRng::derived(seed, "gridworld-rewards");
        GridWorld {
            reward: (0..SIZE * SIZE).map(|_| rng.unit()).collect(),
        }
    }

    pub fn reward(&self, c: Cell) -> f64 {
        self.reward[c.1 * SIZE + c.0]
    }

    pub fn ret(&self, path: &[Step]) -> f64 {
        path.iter().map(|s| self.reward(s.cell)).sum()
    }
}

pub fn in_region(c: Cell, region: usize) -> bool {
    c.0 < region && c.1 < region
}

/// The cell `action` leads to from `c` within `region` (the same cell at the region's edge).
pub fn moved(c: Cell, action: usize, region: usize) -> Cell {
    let (dx, dy) = MOVES[action];
    let (x, y) = (c.0 as i64 + dx, c.1 as i64 + dy);
    if x < 0 || y < 0 || x >= region as i64 || y >= region as i64 {
        c
    } else {
        (x as usize, y as usize)
    }
}

/// A random walk of `len` cells confined to `region`, from a uniform start cell in it.
pub fn random_walk(region: usize, len: usize, rng: &mut SimRng) -> Vec<Step> {
    let pick = |rng: &mut SimRng, n: usize| ((rng.unit() * n as f64) as usize).min(n - 1);
    let mut c = (pick(rng, region), pick(rng, region));
    let mut out = Vec::with_capacity(len);
    for _ in 0..len {
        let a = pick(rng, 4);
        out.push(Step { cell: c, action: a });
        c = moved(c, a, region);
    }
    out
}

/// Every distinct sequence of `len` cells a walk confined to `region` can visit (over every
/// start and every action sequence), in a fixed order.
pub fn all_paths(region: usize, len: usize) -> Vec<Vec<Cell>> {
    let mut out = std::collections::BTreeSet::new();
    let mut stack: Vec<Vec<Cell>> = Vec::new();
    for x in 0..region {
        for y in 0..region {
            stack.push(vec![(x, y)]);
        }
    }
    while let Some(p) = stack.pop() {
        if p.len() == len {
            out.insert(p);
            continue;
        }
        let last = *p.last().unwrap_or(&(0, 0));
        let mut next: Vec<Cell> = (0..4).map(|a| moved(last, a, region)).collect();
        next.sort_unstable();
        next.dedup();
        for c in next {
            let mut q = p.clone();
            q.push(c);
            stack.push(q);
        }
    }
    out.into_iter().collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn walks_stay_in_their_region_and_paths_are_complete() {
        let mut rng = SimRng::seed_from(1);
        for region in 1..=SIZE {
            for _ in 0..50 {
                let w = random_walk(region, 6, &mut rng);
                assert!(w.iter().all(|s| in_region(s.cell, region)));
                for p in w.windows(2) {
                    assert_eq!(p[1].cell, moved(p[0].cell, p[0].action, region));
                }
            }
        }
        // Region 1: one cell, one path. Region 2, 2 cells long: 4 starts × (itself + 2 neighbours).
        assert_eq!(all_paths(1, 6), vec![vec![(0, 0); 6]]);
        assert_eq!(all_paths(2, 2).len(), 12);
        let g = GridWorld::new(3);
        assert_eq!(g, GridWorld::new(3), "rewards are fixed by the seed");
        assert_ne!(g, GridWorld::new(4));
        assert!(g.reward.iter().all(|r| (0.0..1.0).contains(r)));
    }
}
