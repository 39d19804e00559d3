//! dm_control's `rewards.tolerance` (dm_control/utils/rewards.py), ported once for every task.

/// The shape of the fall-off outside the bounds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Sigmoid {
    Gaussian,
    Hyperbolic,
    LongTail,
    Reciprocal,
    Cosine,
    Linear,
    Quadratic,
    TanhSquared,
}

/// dm_control's default `value_at_margin`.
pub const DEFAULT_VALUE_AT_MARGIN: f64 = 0.1;

/// `_sigmoids(x, value_at_1, sigmoid)`: 1 at x = 0, `value_at_1` at |x| = 1.
fn sigmoid(x: f64, value_at_1: f64, kind: Sigmoid) -> f64 {
    use std::f64::consts::PI;
    match kind {
        Sigmoid::Gaussian => {
            let scale = (-2.0 * value_at_1.ln()).sqrt();
            (-0.5 * (x * scale).powi(2)).exp()
        }
        Sigmoid::Hyperbolic => {
            let scale = (1.0 / value_at_1).acosh();
            1.0 / (x * scale).cosh()
        }
        Sigmoid::LongTail => {
            let scale = (1.0 / value_at_1 - 1.0).sqrt();
            1.0 / ((x * scale).powi(2) + 1.0)
        }
        Sigmoid::Reciprocal => {
            let scale = 1.0 / value_at_1 - 1.0;
            1.0 / (x.abs() * scale + 1.0)
        }
        Sigmoid::Cosine => {
            let scale = (2.0 * value_at_1 - 1.0).acos() / PI;
            let sx = x * scale;
            if sx.abs() < 1.0 {
                (1.0 + (PI * sx).cos()) / 2.0
            } else {
                0.0
            }
        }
        Sigmoid::Linear => {
            let sx = x * (1.0 - value_at_1);
            if sx.abs() < 1.0 { 1.0 - sx } else { 0.0 }
        }
        Sigmoid::Quadratic => {
            let sx = x * (1.0 - value_at_1).sqrt();
            if sx.abs() < 1.0 { 1.0 - sx * sx } else { 0.0 }
        }
        Sigmoid::TanhSquared => {
            let scale = (1.0 - value_at_1).sqrt().atanh();
            1.0 - (x * scale).tanh().powi(2)
        }
    }
}

/// The arguments of `rewards.tolerance` other than `x`.
#[derive(Debug, Clone, Copy)]
pub struct Tolerance {
    pub lower: f64,
    pub upper: f64,
    pub margin: f64,
    pub sigmoid: Sigmoid,
    pub value_at_margin: f64,
}

impl Tolerance {
    /// `bounds=(lower, upper)`, `margin=0`, gaussian, value_at_margin 0.1: the defaults.
    pub const fn bounds(lower: f64, upper: f64) -> Self {
        Tolerance {
            lower,
            upper,
            margin: 0.0,
            sigmoid: Sigmoid::Gaussian,
            value_at_margin: DEFAULT_VALUE_AT_MARGIN,
        }
    }
    pub const fn margin(mut self, margin: f64) -> Self {
        self.margin = margin;
        self
    }
    pub const fn sigmoid(mut self, sigmoid: Sigmoid) -> Self {
        self.sigmoid = sigmoid;
        self
    }
    pub const fn value_at_margin(mut self, v: f64) -> Self {
        self.value_at_margin = v;
        self
    }

    /// 1 inside `[lower, upper]`, falling off with the sigmoid over `margin` outside.
    pub fn eval(&self, x: f64) -> f64 {
        debug_assert!(self.lower <= self.upper && self.margin >= 0.0);
        let in_bounds = self.lower <= x && x <= self.upper;
        if in_bounds {
            1.0
        } else if self.margin == 0.0 {
            0.0
        } else {
            let d = if x < self.lower {
                self.lower - x
            } else {
                x - self.upper
            } / self.margin;
            sigmoid(d, self.value_at_margin, self.sigmoid)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn value_at_margin_holds_for_every_sigmoid() {
        for kind in [
            Sigmoid::Gaussian,
            Sigmoid::Hyperbolic,
            Sigmoid::LongTail,
            Sigmoid::Reciprocal,
            Sigmoid::Cosine,
            Sigmoid::Linear,
            Sigmoid::Quadratic,
            Sigmoid::TanhSquared,
        ] {
            let t = Tolerance::bounds(1.0, 2.0)
                .margin(0.5)
                .sigmoid(kind)
                .value_at_margin(0.3);
            assert_eq!(t.eval(1.5), 1.0, "{kind:?} inside");
            assert!(
                (t.eval(0.5) - 0.3).abs() < 1e-12,
                "{kind:?} below: {}",
                t.eval(0.5)
            );
            assert!(
                (t.eval(2.5) - 0.3).abs() < 1e-12,
                "{kind:?} above: {}",
                t.eval(2.5)
            );
            assert!(
                t.eval(0.9) > t.eval(0.6),
                "{kind:?} decreasing away from the bound"
            );
        }
    }

    #[test]
    fn zero_margin_is_an_indicator_and_linear_reaches_zero() {
        let t = Tolerance::bounds(0.0, 0.0);
        assert_eq!(t.eval(0.0), 1.0);
        assert_eq!(t.eval(1e-9), 0.0);
        let lin = Tolerance::bounds(10.0, f64::INFINITY)
            .margin(10.0)
            .sigmoid(Sigmoid::Linear)
            .value_at_margin(0.0);
        assert_eq!(lin.eval(0.0), 0.0);
        assert!((lin.eval(5.0) - 0.5).abs() < 1e-12);
        assert_eq!(lin.eval(1e6), 1.0);
    }
}
