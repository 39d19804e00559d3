pub mod bench;
pub mod bench_ppe;
pub mod config;
pub mod coverage_maps;
pub mod demo;
pub mod labels;
pub mod plot;
pub mod prefs;
pub mod render;
pub mod report;
pub mod slurm;
pub mod study;
pub mod sweep;
pub mod sweep_plan;
pub mod tasks;
pub mod timing;
pub mod train;

use pbrl_sim::rng::SimRng;

/// A uniform random action in [-1, 1]^dim.
pub fn random_action(rng: &mut SimRng, dim: usize) -> Vec<f64> {
    (0..dim).map(|_| rng.uniform(-1.0, 1.0)).collect()
}
