//! Adam, written out so its state (moments, step count) can be checkpointed and restored exactly
//! (tch's optimiser wrapper cannot export it). The arithmetic is PyTorch's single-tensor Adam
//! (`torch/optim/adam.py`, no weight decay, no amsgrad); only the last multiply-divide is grouped
//! differently, so results agree with PyTorch to rounding, not bit for bit.

use tch::Tensor;

#[derive(Debug)]
pub struct Adam {
    pub lr: f64,
    pub beta1: f64,
    pub beta2: f64,
    pub eps: f64,
    pub step: i64,
    /// First and second moments, one per parameter, in the parameters' order.
    pub exp_avg: Vec<Tensor>,
    pub exp_avg_sq: Vec<Tensor>,
}

impl Adam {
    pub fn new(params: &[&Tensor], lr: f64, beta1: f64, beta2: f64) -> Self {
        Adam {
            lr,
            beta1,
            beta2,
            eps: 1e-8,
            step: 0,
            exp_avg: params.iter().map(|p| p.zeros_like()).collect(),
            exp_avg_sq: params.iter().map(|p| p.zeros_like()).collect(),
        }
    }

    /// Clears the gradients of `params` (PyTorch's `zero_grad(set_to_none=True)`).
    pub fn zero_grad(params: &[&Tensor]) {
        for p in params {
            let mut g = p.grad();
            if g.defined() {
                let _ = g.detach_();
                let _ = g.zero_();
            }
        }
    }

    /// One update of `params` from their `.grad()`.
    pub fn step(&mut self, params: &[&Tensor]) {
        self.step += 1;
        let bias_correction1 = 1.0 - self.beta1.powi(self.step as i32);
        let bias_correction2 = 1.0 - self.beta2.powi(self.step as i32);
        let step_size = self.lr / bias_correction1;
        let bias_correction2_sqrt = bias_correction2.sqrt();
        tch::no_grad(|| {
            for ((p, m), v) in params
                .iter()
                .zip(&mut self.exp_avg)
                .zip(&mut self.exp_avg_sq)
            {
                let g = p.grad();
                if !g.defined() {
                    continue;
                }
                let _ = m.lerp_(&g, 1.0 - self.beta1);
                let _ = v
                    .g_mul_scalar_(self.beta2)
                    .addcmul_(&g, &g.g_mul_scalar(1.0 - self.beta2));
                let denom = (v.sqrt() / bias_correction2_sqrt).g_add_scalar(self.eps);
                let mut p = p.shallow_clone();
                let _ = p.g_sub_(&(&*m / &denom).g_mul_scalar(step_size));
            }
        });
    }

    pub fn named(&self, prefix: &str) -> Vec<(String, Tensor)> {
        let mut out = Vec::new();
        for (i, (m, v)) in self.exp_avg.iter().zip(&self.exp_avg_sq).enumerate() {
            out.push((format!("{prefix}.m{i}"), m.shallow_clone()));
            out.push((format!("{prefix}.v{i}"), v.shallow_clone()));
        }
        out
    }
}
