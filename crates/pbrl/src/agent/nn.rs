//! Networks: an MLP evaluated for E members at once (one batched matmul per layer, `baddbmm`),
//! so twin critics and reward ensembles are one network, not a loop. E = 1 is a plain MLP.

use serde::{Deserialize, Serialize};
use tch::{Device, Kind, Tensor, nn::Init};

/// Number format of the networks' matrix products (`precision`): `bf16` multiplies bf16 copies
/// of the inputs and weights and carries the product on in f32; biases, activations, losses,
/// gradients of the f32 weights, optimiser state and replay stay f32 (docs/precision.md).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Precision {
    #[default]
    F32,
    Bf16,
}

impl Precision {
    pub fn name(self) -> &'static str {
        match self {
            Precision::F32 => "f32",
            Precision::Bf16 => "bf16",
        }
    }
}

/// `x · w` in `precision`, returned in f32.
fn product(x: &Tensor, w: &Tensor, precision: Precision) -> Tensor {
    match precision {
        Precision::F32 => x.matmul(w),
        Precision::Bf16 => x
            .to_kind(Kind::BFloat16)
            .matmul(&w.to_kind(Kind::BFloat16))
            .to_kind(Kind::Float),
    }
}

/// Hidden-layer non-linearity.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Activation {
    Relu,
    LeakyRelu,
}

/// Output non-linearity.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Output {
    Linear,
    Tanh,
}

/// How a layer's weights and biases start.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LinearInit {
    /// Orthogonal weights (gain 1), zero biases: B-Pref's `utils.weight_init`, which its SAC
    /// actor and critics apply.
    Orthogonal,
    /// PyTorch's `nn.Linear` default: weights and biases uniform in ±1/√fan_in. B-Pref's and
    /// QPA's reward networks (`gen_net`) keep it.
    TorchDefault,
}

/// The shape of an [`EnsembleMlp`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct MlpSpec {
    pub members: i64,
    pub input: i64,
    pub hidden: i64,
    /// Hidden layers.
    pub depth: usize,
    pub output: i64,
    pub activation: Activation,
    pub out: Output,
    pub init: LinearInit,
}

/// `members` MLPs `input → hidden × depth → output`, stored as `[E, in, out]` weights.
#[derive(Debug)]
pub struct EnsembleMlp {
    /// Per layer: weight `[E, in, out]`, bias `[E, 1, out]`, both leaf tensors requiring grad.
    pub weights: Vec<Tensor>,
    pub biases: Vec<Tensor>,
    pub members: i64,
    activation: Activation,
    output: Output,
    /// Number format of the matrix products (f32 unless set).
    pub precision: Precision,
}

impl EnsembleMlp {
    /// Weights and biases as `spec.init` says, each member drawn independently.
    pub fn new(spec: &MlpSpec, device: Device) -> Self {
        let MlpSpec {
            members,
            input,
            hidden,
            depth,
            output,
            activation,
            out,
            init,
        } = *spec;
        let mut dims = vec![input];
        dims.extend(std::iter::repeat_n(hidden, depth));
        dims.push(output);
        let (mut weights, mut biases) = (Vec::new(), Vec::new());
        for pair in dims.windows(2) {
            let (i, o) = (pair[0], pair[1]);
            let (w, b) = match init {
                LinearInit::Orthogonal => {
                    let w: Vec<Tensor> = (0..members)
                        // PyTorch's nn.Linear weight is [out, in]; the batched layout is its
                        // transpose.
                        .map(|_| {
                            tch::nn::init::init(Init::Orthogonal { gain: 1.0 }, &[o, i], device)
                                .tr()
                        })
                        .collect();
                    (
                        Tensor::stack(&w, 0),
                        Tensor::zeros([members, 1, o], (Kind::Float, device)),
                    )
                }
                LinearInit::TorchDefault => {
                    // kaiming_uniform(a = √5) gives the bound 1/√fan_in, the bias's as well.
                    let bound = 1.0 / (i as f64).sqrt();
                    let uniform = |shape: &[i64]| {
                        let mut t = Tensor::zeros(shape, (Kind::Float, device));
                        let _ = t.uniform_(-bound, bound);
                        t
                    };
                    let w: Vec<Tensor> = (0..members).map(|_| uniform(&[o, i]).tr()).collect();
                    let b: Vec<Tensor> = (0..members).map(|_| uniform(&[1, o])).collect();
                    (Tensor::stack(&w, 0), Tensor::stack(&b, 0))
                }
            };
            weights.push(w.set_requires_grad(true));
            biases.push(b.set_requires_grad(true));
        }
        EnsembleMlp {
            weights,
            biases,
            members,
            activation,
            output: out,
            precision: Precision::F32,
        }
    }

    /// `x`: `[E, B, in]` → `[E, B, out]`.
    pub fn forward(&self, x: &Tensor) -> Tensor {
        if self.members == 1 {
            return self.forward_member(0, &x.squeeze_dim(0)).unsqueeze(0);
        }
        if x.device() == Device::Cpu {
            // libtorch's CPU baddbmm is slower than one addmm per member (`pbrl bench
            // reward-update`); the parameters stay one [E, in, out] tensor either way.
            let outs: Vec<Tensor> = (0..self.members)
                .map(|e| self.forward_member(e, &x.get(e)))
                .collect();
            return Tensor::stack(&outs, 0);
        }
        let last = self.weights.len() - 1;
        let mut h = x.shallow_clone();
        for (l, (w, b)) in self.weights.iter().zip(&self.biases).enumerate() {
            h = match self.precision {
                Precision::F32 => b.baddbmm(&h, w, 1, 1),
                p => product(&h, w, p) + b,
            };
            h = if l < last {
                self.hidden_activation(h)
            } else {
                self.output_activation(h)
            };
        }
        h
    }

    fn hidden_activation(&self, h: Tensor) -> Tensor {
        match self.activation {
            Activation::Relu => h.relu(),
            Activation::LeakyRelu => h.leaky_relu(),
        }
    }

    fn output_activation(&self, h: Tensor) -> Tensor {
        match self.output {
            Output::Linear => h,
            Output::Tanh => h.tanh(),
        }
    }

    /// Member `e` as a plain MLP with 2-D `addmm`.
    fn forward_member(&self, e: i64, x: &Tensor) -> Tensor {
        let last = self.weights.len() - 1;
        let mut h = x.shallow_clone();
        for (l, (w, b)) in self.weights.iter().zip(&self.biases).enumerate() {
            h = match self.precision {
                Precision::F32 => b.get(e).addmm(&h, &w.get(e)),
                p => product(&h, &w.get(e), p) + b.get(e),
            };
            h = if l < last {
                self.hidden_activation(h)
            } else {
                self.output_activation(h)
            };
        }
        h
    }

    /// The same input for every member: `x` `[B, in]` → `[E, B, out]`.
    pub fn forward_shared(&self, x: &Tensor) -> Tensor {
        if self.members == 1 {
            return self.forward_member(0, x).unsqueeze(0);
        }
        let (b, i) = x.size2().unwrap_or((0, 0));
        self.forward(&x.unsqueeze(0).expand([self.members, b, i], false))
    }

    /// Parameters in a fixed order (weights then biases per layer), for the optimiser and checkpoints.
    pub fn parameters(&self) -> Vec<&Tensor> {
        self.weights
            .iter()
            .zip(&self.biases)
            .flat_map(|(w, b)| [w, b])
            .collect()
    }

    /// Calls `f(mine, theirs)` for every pair of corresponding parameters, without gradients.
    fn for_each_param_pair(&mut self, other: &EnsembleMlp, f: impl Fn(&mut Tensor, &Tensor)) {
        tch::no_grad(|| {
            let mine = self.weights.iter_mut().chain(self.biases.iter_mut());
            for (d, s) in mine.zip(other.weights.iter().chain(&other.biases)) {
                f(d, s);
            }
        });
    }

    /// Copies every parameter of `other` into `self` (same shapes).
    pub fn copy_from(&mut self, other: &EnsembleMlp) {
        self.for_each_param_pair(other, |d, s| d.copy_(s));
    }

    /// Polyak averaging: `self ← τ·other + (1 − τ)·self`.
    pub fn soft_update_from(&mut self, other: &EnsembleMlp, tau: f64) {
        self.for_each_param_pair(other, |d, s| {
            let _ = d.lerp_(s, tau);
        });
    }

    /// Named tensors for a checkpoint: `{prefix}.w{l}`, `{prefix}.b{l}`.
    pub fn named(&self, prefix: &str) -> Vec<(String, Tensor)> {
        let mut out = Vec::new();
        for (l, (w, b)) in self.weights.iter().zip(&self.biases).enumerate() {
            out.push((format!("{prefix}.w{l}"), w.shallow_clone()));
            out.push((format!("{prefix}.b{l}"), b.shallow_clone()));
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spec(init: LinearInit) -> MlpSpec {
        MlpSpec {
            members: 2,
            input: 64,
            hidden: 256,
            depth: 2,
            output: 1,
            activation: Activation::LeakyRelu,
            out: Output::Tanh,
            init,
        }
    }

    #[test]
    fn torch_default_init_is_uniform_within_one_over_root_fan_in_biases_too() {
        tch::manual_seed(0);
        let net = EnsembleMlp::new(&spec(LinearInit::TorchDefault), Device::Cpu);
        for (w, b) in net.weights.iter().zip(&net.biases) {
            let fan_in = w.size()[1] as f64;
            let bound = 1.0 / fan_in.sqrt();
            for t in [w, b] {
                let max = t.abs().max().double_value(&[]);
                assert!(max <= bound + 1e-7, "{max} > {bound}");
                if t.numel() >= 100 {
                    assert!(max > 0.9 * bound, "fills the range: {max} vs {bound}");
                }
            }
            // U(−b, b) has std b/√3.
            let std = w.std(true).double_value(&[]);
            assert!(
                (std / (bound / 3f64.sqrt()) - 1.0).abs() < 0.05,
                "std {std}"
            );
        }
    }

    #[test]
    fn orthogonal_init_has_orthonormal_rows_and_zero_biases() {
        tch::manual_seed(0);
        let net = EnsembleMlp::new(&spec(LinearInit::Orthogonal), Device::Cpu);
        let w = net.weights[1].get(0); // [in 256, out 256], square
        let gram = w.tr().matmul(&w);
        let eye = Tensor::eye(256, (Kind::Float, Device::Cpu));
        assert!((gram - eye).abs().max().double_value(&[]) < 1e-4);
        assert_eq!(net.biases[0].abs().sum(Kind::Float).double_value(&[]), 0.0);
    }
}
