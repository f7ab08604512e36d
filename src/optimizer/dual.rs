//! Scalars for the prediction model: plain `f64`, and a forward-mode dual number with four
//! tangents ([`D4`]; [`Dual`] in general) that gives the exact Jacobian of one model step with respect to
//! (v, ω₁, ω₂, T_m) in a single evaluation.
//!
//! The model step and the stage outputs are written once, generic over [`Real`]; the rollout
//! runs them on `f64`, the gradient pass on [`D4`]. The horizon is then differentiated by the
//! hand-written backward (adjoint) sweep in [`super::ocp`], so a gradient costs O(N) no matter
//! how many inputs there are (forward-mode over the whole horizon would cost O(N²)).

use std::ops::{Add, Div, Mul, Neg, Sub};

/// The operations the prediction model needs.
pub trait Real:
    Copy
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
    + Add<f64, Output = Self>
    + Sub<f64, Output = Self>
    + Mul<f64, Output = Self>
    + Div<f64, Output = Self>
{
    /// A constant (zero tangents).
    fn cst(x: f64) -> Self;
    /// The value part.
    fn val(self) -> f64;
    /// Square root √x.
    fn sqrt(self) -> Self;
    /// Arc tangent, rad.
    fn atan(self) -> Self;
    /// (sin x, cos x).
    fn sin_cos(self) -> (Self, Self);
    /// f(a, b) for a function whose value `f` and partials `dfa`, `dfb` at (a, b) are known.
    fn chain2(f: f64, dfa: f64, dfb: f64, a: Self, b: Self) -> Self;
}

impl Real for f64 {
    #[inline(always)]
    fn cst(x: f64) -> Self {
        x
    }
    #[inline(always)]
    fn val(self) -> f64 {
        self
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        f64::sqrt(self)
    }
    #[inline(always)]
    fn atan(self) -> Self {
        f64::atan(self)
    }
    #[inline(always)]
    fn sin_cos(self) -> (Self, Self) {
        f64::sin_cos(self)
    }
    #[inline(always)]
    fn chain2(f: f64, _dfa: f64, _dfb: f64, _a: Self, _b: Self) -> Self {
        f
    }
}

/// Dual number x + Σ dᵢ·εᵢ with `K` independent infinitesimals (εᵢεⱼ = 0). Every tangent is
/// computed by the same operations as the value's derivative, tangent by tangent, so the
/// result does not depend on `K` beyond which tangents exist.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Dual<const K: usize> {
    /// Value part x.
    pub v: f64,
    /// Tangents d₀…d_{K−1}: the partials with respect to the K independent variables.
    pub d: [f64; K],
}

/// Four tangents: (v, ω₁, ω₂, T_m) in the paper's OCP ([`super::ocp`]).
pub type D4 = Dual<4>;
/// Seven tangents: (v, ω₁, ω₂, T_m, T_f1, T_m,cmd, T_f1,cmd) in the actuator-aware OCP
/// ([`super::actuator_ocp`]).
pub type D7 = Dual<7>;

impl<const K: usize> Default for Dual<K> {
    fn default() -> Self {
        Self { v: 0.0, d: [0.0; K] }
    }
}

impl<const K: usize> Dual<K> {
    /// The independent variable number `k` (0..K) with value `v`.
    #[inline(always)]
    pub fn var(v: f64, k: usize) -> Self {
        let mut d = [0.0; K];
        d[k] = 1.0;
        Self { v, d }
    }
    #[inline(always)]
    fn scale(self, f: f64, v: f64) -> Self {
        let mut d = self.d;
        for dk in d.iter_mut() {
            *dk *= f;
        }
        Self { v, d }
    }
}

impl<const K: usize> Add for Dual<K> {
    type Output = Self;
    #[inline(always)]
    fn add(self, o: Self) -> Self {
        let mut d = self.d;
        for (dk, ok) in d.iter_mut().zip(o.d) {
            *dk += ok;
        }
        Self { v: self.v + o.v, d }
    }
}
impl<const K: usize> Sub for Dual<K> {
    type Output = Self;
    #[inline(always)]
    fn sub(self, o: Self) -> Self {
        let mut d = self.d;
        for (dk, ok) in d.iter_mut().zip(o.d) {
            *dk -= ok;
        }
        Self { v: self.v - o.v, d }
    }
}
impl<const K: usize> Mul for Dual<K> {
    type Output = Self;
    #[inline(always)]
    fn mul(self, o: Self) -> Self {
        let mut d = [0.0; K];
        for (k, dk) in d.iter_mut().enumerate() {
            *dk = self.d[k] * o.v + self.v * o.d[k];
        }
        Self { v: self.v * o.v, d }
    }
}
impl<const K: usize> Div for Dual<K> {
    type Output = Self;
    #[inline(always)]
    fn div(self, o: Self) -> Self {
        let inv = 1.0 / o.v;
        let q = self.v * inv;
        let mut d = [0.0; K];
        for (k, dk) in d.iter_mut().enumerate() {
            *dk = (self.d[k] - q * o.d[k]) * inv;
        }
        Self { v: q, d }
    }
}
impl<const K: usize> Neg for Dual<K> {
    type Output = Self;
    #[inline(always)]
    fn neg(self) -> Self {
        self.scale(-1.0, -self.v)
    }
}
impl<const K: usize> Add<f64> for Dual<K> {
    type Output = Self;
    #[inline(always)]
    fn add(self, c: f64) -> Self {
        Self {
            v: self.v + c,
            d: self.d,
        }
    }
}
impl<const K: usize> Sub<f64> for Dual<K> {
    type Output = Self;
    #[inline(always)]
    fn sub(self, c: f64) -> Self {
        Self {
            v: self.v - c,
            d: self.d,
        }
    }
}
impl<const K: usize> Mul<f64> for Dual<K> {
    type Output = Self;
    #[inline(always)]
    fn mul(self, c: f64) -> Self {
        self.scale(c, self.v * c)
    }
}
impl<const K: usize> Div<f64> for Dual<K> {
    type Output = Self;
    #[inline(always)]
    fn div(self, c: f64) -> Self {
        let inv = 1.0 / c;
        self.scale(inv, self.v * inv)
    }
}

impl<const K: usize> Real for Dual<K> {
    #[inline(always)]
    fn cst(x: f64) -> Self {
        Self { v: x, d: [0.0; K] }
    }
    #[inline(always)]
    fn val(self) -> f64 {
        self.v
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        let r = self.v.sqrt();
        self.scale(0.5 / r, r)
    }
    #[inline(always)]
    fn atan(self) -> Self {
        self.scale(1.0 / (1.0 + self.v * self.v), self.v.atan())
    }
    #[inline(always)]
    fn sin_cos(self) -> (Self, Self) {
        let (s, c) = self.v.sin_cos();
        (self.scale(c, s), self.scale(-s, c))
    }
    #[inline(always)]
    fn chain2(f: f64, dfa: f64, dfb: f64, a: Self, b: Self) -> Self {
        let mut d = [0.0; K];
        for (k, dk) in d.iter_mut().enumerate() {
            *dk = dfa * a.d[k] + dfb * b.d[k];
        }
        Self { v: f, d }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A test function using every operation.
    fn f<S: Real>(x: S, y: S) -> S {
        let (s, c) = (x * y).sin_cos();
        let q = (x * x + 2.0).sqrt() / (y + 3.0) - s * c.atan() + x * 0.5 - y / 4.0;
        -q + S::chain2(x.val() * y.val(), y.val(), x.val(), x, y) - 1.0
    }

    #[test]
    fn dual_tangents_match_central_differences() {
        let (x, y) = (0.7, -1.3);
        let out = f(D4::var(x, 0), D4::var(y, 2));
        let h = 1e-6;
        let fx = (f(x + h, y) - f(x - h, y)) / (2.0 * h);
        let fy = (f(x, y + h) - f(x, y - h)) / (2.0 * h);
        assert!((out.v - f(x, y)).abs() < 1e-15);
        assert!((out.d[0] - fx).abs() < 1e-8, "{} vs {fx}", out.d[0]);
        assert!((out.d[2] - fy).abs() < 1e-8, "{} vs {fy}", out.d[2]);
        assert_eq!(out.d[1], 0.0);
        assert_eq!(out.d[3], 0.0);
    }
}
