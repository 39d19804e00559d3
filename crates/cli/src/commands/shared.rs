//! The helpers several commands share: counts in words (`1 seed`, `2 runs`), random actions
//! (demo, benches) and the `pbrl bench` timing helpers (medians of repeated runs and the
//! machine's load, printed beside every number). Run folders are read through `pbrl::run`, sweeps resolved by `pbrl_report::sweep`.

use std::time::Instant;

use pbrl_sim::rng::SimRng;

pub use pbrl_report::counted;

/// The CPU's vector and matrix features that decide libtorch's kernels, those of
/// `avx2 fma avx512f avx512_bf16 amx_bf16` it has. Two machines with the same model name (`AMD
/// EPYC`) can differ here, and with them a run's numbers.
pub fn cpu_kernel_flags() -> Vec<&'static str> {
    let text = std::fs::read_to_string("/proc/cpuinfo").unwrap_or_default();
    let flags: std::collections::HashSet<&str> = text
        .lines()
        .find(|l| l.starts_with("flags"))
        .map(|l| l.split_whitespace().collect())
        .unwrap_or_default();
    ["avx2", "fma", "avx512f", "avx512_bf16", "amx_bf16"]
        .into_iter()
        .filter(|f| flags.contains(f))
        .collect()
}

/// A uniform random action in [-1, 1]^dim.
pub fn random_action(rng: &mut SimRng, dim: usize) -> Vec<f64> {
    (0..dim).map(|_| rng.uniform(-1.0, 1.0)).collect()
}

/// The median (upper median for an even count).
pub fn median(mut xs: Vec<f64>) -> f64 {
    xs.sort_by(f64::total_cmp);
    xs[xs.len() / 2]
}

/// The machine's load while a benchmark ran, which every benchmark prints beside its numbers.
pub fn load_line() -> String {
    let load = std::fs::read_to_string("/proc/loadavg").unwrap_or_default();
    let load: Vec<&str> = load.split_whitespace().take(3).collect();
    let cores = std::thread::available_parallelism()
        .map(|n| n.get())
        .unwrap_or(1);
    format!("load average {} on {cores} cores", load.join(" "))
}

/// Median of `iters` timed calls of `f` after `warmup` untimed ones, in ms.
pub fn time_ms(warmup: usize, iters: usize, mut f: impl FnMut()) -> f64 {
    for _ in 0..warmup {
        f();
    }
    median(
        (0..iters)
            .map(|_| {
                let t0 = Instant::now();
                f();
                t0.elapsed().as_secs_f64() * 1000.0
            })
            .collect(),
    )
}
