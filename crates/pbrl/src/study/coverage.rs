//! The coverage study of the PPE paper's §3.1 (Figure 1): a Bradley-Terry reward model trained on
//! preference pairs from a small region of the grid world ranks trajectories well inside that
//! region and badly outside it, and the ensemble's variance barely tells inside from outside.
//! pbrl adds the Morse network's M as a second in/out detector.
//!
//! For each training region X and repeat: 1000 pairs of 3-cell random walks inside X (with
//! replacement), labelled by true return (ties 0.5/0.5), train an ensemble of 5 reward nets on
//! the cells' coordinates, then score every 6-cell trajectory of each evaluation region Y and take
//! Spearman(proxy return, true return). The Morse network is trained on the (cell, move) pairs of
//! the same preference buffer.

use pbrl_sim::gridworld::{self, Cell, GridWorld, MOVES, SIZE, Step};
use pbrl_sim::rng::SimRng;
use tch::{Device, Kind, Tensor};

use crate::agent::adam::Adam;
use crate::agent::nn::{Activation, EnsembleMlp, MlpSpec, Output};
use crate::methods::ppe::morse::{MorseNet, MorseSpec};
use crate::study::stats::{auroc, mean, spearman};

#[derive(Debug, Clone, PartialEq)]
pub struct CoverageConfig {
    pub seed: u64,
    pub repeats: usize,
    /// Training regions studied (Figure 1: 1..=9).
    pub train_regions: Vec<usize>,
    /// Preference pairs per training region (the paper: 1000) and their trajectory length (3).
    pub pairs: usize,
    pub train_len: usize,
    /// Length of the evaluated trajectories (6).
    pub eval_len: usize,
    /// Reward ensemble: members (5), hidden width and layers, epochs, minibatch, Adam rate.
    pub members: i64,
    pub hidden: i64,
    pub depth: usize,
    pub epochs: usize,
    pub batch: usize,
    pub lr: f64,
    /// Figure 1(d): feedback counts, for these training (= evaluation) regions.
    pub feedback_counts: Vec<usize>,
    pub feedback_regions: Vec<usize>,
    /// Morse network: iterations of Eq. 2 (128 pairs × 4 uniform actions each), 3×`morse_hidden`.
    pub morse_iterations: usize,
    pub morse_hidden: i64,
}

impl Default for CoverageConfig {
    fn default() -> Self {
        CoverageConfig {
            seed: 0,
            repeats: 3,
            train_regions: (1..=SIZE).collect(),
            pairs: 1000,
            train_len: 3,
            eval_len: 6,
            members: 5,
            hidden: 64,
            depth: 3,
            epochs: 40,
            batch: 128,
            lr: 1e-3,
            feedback_counts: vec![10, 30, 100, 300, 1000],
            feedback_regions: vec![3, 5, 7, 9],
            morse_iterations: 400,
            morse_hidden: 256,
        }
    }
}

/// Mean and std (population) over repeats.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Stat {
    pub mean: f64,
    pub std: f64,
}

impl Stat {
    pub fn of(xs: &[f64]) -> Stat {
        let xs: Vec<f64> = xs.iter().copied().filter(|x| x.is_finite()).collect();
        if xs.is_empty() {
            return Stat {
                mean: f64::NAN,
                std: f64::NAN,
            };
        }
        let n = xs.len() as f64;
        let mean = xs.iter().sum::<f64>() / n;
        let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n;
        Stat {
            mean,
            std: var.sqrt(),
        }
    }
}

/// Per training region X (index X − 1).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct RegionResult {
    pub region: usize,
    /// Spearman on every evaluation region Y = 1..9 (region 1 holds one trajectory: NaN).
    pub spearman: Vec<Stat>,
    /// Ensemble variance of r̂ per cell, inside and outside X (NaN outside for X = 9).
    pub variance_in: Stat,
    pub variance_out: Stat,
    /// Mean M over (cell, move) pairs inside and outside X, and the AUROC of M and of the
    /// ensemble variance as detectors of "outside".
    pub morse_in: Stat,
    pub morse_out: Stat,
    pub auroc_morse: Stat,
    pub auroc_variance: Stat,
}

#[derive(Debug, Clone, PartialEq, Default)]
pub struct CoverageResult {
    pub regions: Vec<RegionResult>,
    /// (region, feedback count, Spearman on the region itself).
    pub feedback: Vec<(usize, usize, Stat)>,
}

/// A cell's coordinates scaled to [−1, 1].
fn coords(c: Cell) -> [f32; 2] {
    let s = |v: usize| (2.0 * v as f64 / (SIZE - 1) as f64 - 1.0) as f32;
    [s(c.0), s(c.1)]
}

struct Ensemble {
    net: EnsembleMlp,
    opt: Adam,
}

impl Ensemble {
    fn new(c: &CoverageConfig) -> Self {
        let net = EnsembleMlp::new(
            &MlpSpec {
                members: c.members,
                input: 2,
                hidden: c.hidden,
                depth: c.depth,
                output: 1,
                activation: Activation::LeakyRelu,
                out: Output::Tanh,
                init: crate::agent::nn::LinearInit::Orthogonal,
            },
            Device::Cpu,
        );
        let opt = Adam::new(&net.parameters(), c.lr, 0.9, 0.999);
        Ensemble { net, opt }
    }

    /// Bradley-Terry training on `x` `[N, 2, L, 2]` with targets `[N]` = P(second ≻ first),
    /// each member on its own shuffle.
    fn train(&mut self, x: &Tensor, target: &Tensor, c: &CoverageConfig, rng: &mut SimRng) {
        let n = x.size()[0] as usize;
        let l = x.size()[2];
        for _ in 0..c.epochs {
            let perms: Vec<Vec<usize>> = (0..c.members)
                .map(|_| crate::preference::reward::permutation(n, rng))
                .collect();
            let mut start = 0;
            while start < n {
                let end = (start + c.batch).min(n);
                let b = (end - start) as i64;
                let (xs, ts): (Vec<Tensor>, Vec<Tensor>) = perms
                    .iter()
                    .map(|p| {
                        let idx: Vec<i64> = p[start..end].iter().map(|&i| i as i64).collect();
                        let idx = Tensor::from_slice(&idx);
                        (x.index_select(0, &idx), target.index_select(0, &idx))
                    })
                    .unzip();
                let xb = Tensor::stack(&xs, 0).view([c.members, b * 2 * l, 2]);
                let tb = Tensor::stack(&ts, 0); // [E, B]
                let r = self.net.forward(&xb).view([c.members, b, 2, l]);
                let logp = r
                    .sum_dim_intlist(-1, false, Kind::Float)
                    .log_softmax(-1, Kind::Float);
                let t1 = tb.unsqueeze(-1);
                let t = Tensor::cat(&[1.0 - &t1, t1], -1);
                let loss = -(t * logp)
                    .sum_dim_intlist(-1, false, Kind::Float)
                    .mean_dim(-1, false, Kind::Float)
                    .sum(Kind::Float);
                let params = self.net.parameters();
                Adam::zero_grad(&params);
                loss.backward();
                self.opt.step(&params);
                start = end;
            }
        }
    }

    /// r̂ of every cell per member: `[E][81]`, cell index y·9 + x.
    fn cell_rewards(&self) -> Vec<Vec<f64>> {
        let cells: Vec<f32> = (0..SIZE * SIZE)
            .flat_map(|i| coords((i % SIZE, i / SIZE)))
            .collect();
        let x = Tensor::from_slice(&cells).view([(SIZE * SIZE) as i64, 2]);
        let r = tch::no_grad(|| self.net.forward_shared(&x)).squeeze_dim(-1);
        (0..self.net.members)
            .map(|e| Vec::<f64>::try_from(&r.get(e).to_kind(Kind::Double)).unwrap_or_default())
            .collect()
    }
}

/// `n` labelled pairs of walks in `region`: features `[n, 2, L, 2]`, targets, and the walks.
fn preference_pairs(
    world: &GridWorld,
    region: usize,
    n: usize,
    len: usize,
    rng: &mut SimRng,
) -> (Tensor, Tensor, Vec<Step>) {
    let (mut x, mut t, mut steps) = (Vec::new(), Vec::new(), Vec::new());
    for _ in 0..n {
        let a = gridworld::random_walk(region, len, rng);
        let b = gridworld::random_walk(region, len, rng);
        let (ra, rb) = (world.ret(&a), world.ret(&b));
        t.push(if rb > ra {
            1.0f32
        } else if rb < ra {
            0.0
        } else {
            0.5
        });
        for s in a.iter().chain(&b) {
            x.extend(coords(s.cell));
        }
        steps.extend(a);
        steps.extend(b);
    }
    (
        Tensor::from_slice(&x).view([n as i64, 2, len as i64, 2]),
        Tensor::from_slice(&t),
        steps,
    )
}

/// Spearman of the ensemble-mean proxy return against the true return over every
/// `len`-cell trajectory of `region`.
fn spearman_on(world: &GridWorld, mean_reward: &[f64], region: usize, len: usize) -> f64 {
    let paths = gridworld::all_paths(region, len);
    if paths.len() < 2 {
        return f64::NAN;
    }
    let idx = |c: &Cell| c.1 * SIZE + c.0;
    let proxy: Vec<f64> = paths
        .iter()
        .map(|p| p.iter().map(|c| mean_reward[idx(c)]).sum())
        .collect();
    let truth: Vec<f64> = paths
        .iter()
        .map(|p| p.iter().map(|c| world.reward(*c)).sum())
        .collect();
    spearman(&proxy, &truth)
}

/// One training region, one repeat: (Spearman per evaluation region, variance in/out, Morse
/// in/out, AUROC of M, AUROC of the variance).
struct Trial {
    spearman: Vec<f64>,
    var_in: f64,
    var_out: f64,
    m_in: f64,
    m_out: f64,
    auroc_m: f64,
    auroc_var: f64,
}

fn trial(
    world: &GridWorld,
    c: &CoverageConfig,
    region: usize,
    pairs: usize,
    rng: &mut SimRng,
    morse: bool,
) -> Trial {
    let (x, t, steps) = preference_pairs(world, region, pairs, c.train_len, rng);
    let mut ens = Ensemble::new(c);
    ens.train(&x, &t, c, rng);
    let members = ens.cell_rewards();
    let e = members.len() as f64;
    let cells = SIZE * SIZE;
    let mean_r: Vec<f64> = (0..cells)
        .map(|i| members.iter().map(|m| m[i]).sum::<f64>() / e)
        .collect();
    let var: Vec<f64> = (0..cells)
        .map(|i| {
            members
                .iter()
                .map(|m| (m[i] - mean_r[i]).powi(2))
                .sum::<f64>()
                / e
        })
        .collect();
    let inside = |i: usize| gridworld::in_region((i % SIZE, i / SIZE), region);
    let (v_in, v_out): (Vec<f64>, Vec<f64>) = {
        let a: Vec<f64> = (0..cells).filter(|&i| inside(i)).map(|i| var[i]).collect();
        let b: Vec<f64> = (0..cells).filter(|&i| !inside(i)).map(|i| var[i]).collect();
        (a, b)
    };
    let spearman = (1..=SIZE)
        .map(|y| spearman_on(world, &mean_r, y, c.eval_len))
        .collect();
    let mut out = Trial {
        spearman,
        var_in: mean(&v_in),
        var_out: mean(&v_out),
        m_in: f64::NAN,
        m_out: f64::NAN,
        auroc_m: f64::NAN,
        auroc_var: f64::NAN,
    };
    if !morse || region == SIZE {
        return out;
    }
    // The Morse network on D^p's (cell, move) pairs, moves as (dx, dy) in [−1, 1]².
    let feature = |cell: Cell, a: usize| {
        let [px, py] = coords(cell);
        [px, py, MOVES[a].0 as f32, MOVES[a].1 as f32]
    };
    let data: Vec<f32> = steps
        .iter()
        .flat_map(|s| feature(s.cell, s.action))
        .collect();
    let data = Tensor::from_slice(&data).view([steps.len() as i64, 4]);
    let mut net = MorseNet::new(
        MorseSpec {
            obs_dim: 2,
            act_dim: 2,
            hidden: c.morse_hidden,
            depth: 3,
            lambda: 5.0,
            lr: 3e-4,
        },
        Device::Cpu,
    );
    net.train(&data, c.morse_iterations, 128, 4, rng);
    let all: Vec<(usize, usize)> = (0..cells)
        .flat_map(|i| (0..4).map(move |a| (i, a)))
        .collect();
    let feats: Vec<f32> = all
        .iter()
        .flat_map(|&(i, a)| feature((i % SIZE, i / SIZE), a))
        .collect();
    let m = net.m_of_features(&feats, all.len());
    let (mut m_in, mut m_out, mut var_in, mut var_out) = (vec![], vec![], vec![], vec![]);
    for (k, &(i, _)) in all.iter().enumerate() {
        if inside(i) {
            m_in.push(m[k]);
            var_in.push(var[i] as f32);
        } else {
            m_out.push(m[k]);
            var_out.push(var[i] as f32);
        }
    }
    let f64s = |v: &[f32]| v.iter().map(|&x| f64::from(x)).collect::<Vec<f64>>();
    out.m_in = mean(&f64s(&m_in));
    out.m_out = mean(&f64s(&m_out));
    out.auroc_m = auroc(&m_out, &m_in);
    out.auroc_var = auroc(&var_out, &var_in);
    out
}

/// The whole study. `progress` gets a line per finished training.
pub fn run(c: &CoverageConfig, progress: &mut dyn FnMut(String)) -> CoverageResult {
    let world = GridWorld::new(c.seed);
    let mut result = CoverageResult::default();
    for &region in &c.train_regions {
        let trials: Vec<Trial> = (0..c.repeats)
            .map(|r| {
                let mut rng = SimRng::derived(c.seed, &format!("coverage-{region}-{r}"));
                tch::manual_seed(
                    pbrl_sim::rng::episode_seed(c.seed, region as u64, r as u64) as i64
                );
                trial(&world, c, region, c.pairs, &mut rng, true)
            })
            .collect();
        let col = |f: &dyn Fn(&Trial) -> f64| Stat::of(&trials.iter().map(f).collect::<Vec<_>>());
        let r = RegionResult {
            region,
            spearman: (0..SIZE).map(|y| col(&|t: &Trial| t.spearman[y])).collect(),
            variance_in: col(&|t| t.var_in),
            variance_out: col(&|t| t.var_out),
            morse_in: col(&|t| t.m_in),
            morse_out: col(&|t| t.m_out),
            auroc_morse: col(&|t| t.auroc_m),
            auroc_variance: col(&|t| t.auroc_var),
        };
        progress(format!(
            "training region {region}: Spearman on itself {:.3}, on the full grid {:.3}; AUROC M {:.3}, variance {:.3}",
            r.spearman[region - 1].mean,
            r.spearman[SIZE - 1].mean,
            r.auroc_morse.mean,
            r.auroc_variance.mean
        ));
        result.regions.push(r);
    }
    for &region in &c.feedback_regions {
        for &n in &c.feedback_counts {
            let s: Vec<f64> = (0..c.repeats)
                .map(|r| {
                    let mut rng =
                        SimRng::derived(c.seed, &format!("coverage-feedback-{region}-{n}-{r}"));
                    tch::manual_seed(pbrl_sim::rng::episode_seed(
                        c.seed,
                        100 + region as u64,
                        (n * 10 + r) as u64,
                    ) as i64);
                    trial(&world, c, region, n, &mut rng, false).spearman[region - 1]
                })
                .collect();
            let stat = Stat::of(&s);
            progress(format!(
                "region {region}, {n} feedbacks: Spearman {:.3} ± {:.3}",
                stat.mean, stat.std
            ));
            result.feedback.push((region, n, stat));
        }
    }
    result
}
