//! First-order dual numbers `x + ε ẋ` with `ε² = 0`.
//!
//! Evaluating a smooth function on `Dual { re: x, du: ẋ }` returns
//! `Dual { re: f(x), du: f'(x) ẋ }`; with `ẋ` set to the velocity of every input this is the
//! exact total time derivative of `f` along the motion, with no step size.

use std::ops::{Add, AddAssign, Div, DivAssign, Mul, MulAssign, Neg, Sub, SubAssign};

/// The operations the generic kinematics/dynamics kernel needs from its number type.
pub trait Scalar:
    nalgebra::Scalar
    + Copy
    + num_traits::Zero
    + num_traits::One
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
    + AddAssign
    + SubAssign
    + MulAssign
    + DivAssign
{
    /// Whether the type is the plain real numbers (no derivative part): a computation whose
    /// real-number result is already known may then be reused instead of repeated.
    const REAL: bool = false;
    /// A constant (zero derivative).
    fn cst(x: f64) -> Self;
    /// Sine.
    fn sin(self) -> Self;
    /// Cosine.
    fn cos(self) -> Self;
    /// Square root (argument must be positive).
    fn sqrt(self) -> Self;
    /// The real part.
    fn re(self) -> f64;
    /// `g(self)` for a function `g` with value `g0` and slope `g1` at the real part: on dual
    /// numbers the tangent becomes `g1 · du` (the chain rule).
    fn lift(self, g0: f64, g1: f64) -> Self;
    /// Arc cosine (argument in [−1, 1]; the slope is infinite at the ends).
    fn acos(self) -> Self {
        let r = self.re();
        self.lift(r.acos(), -1.0 / (1.0 - r * r).sqrt())
    }
    /// Four-quadrant arc tangent of `self / x`.
    fn atan2(self, x: Self) -> Self;
}

impl Scalar for f64 {
    const REAL: bool = true;
    fn cst(x: f64) -> Self {
        x
    }
    fn sin(self) -> Self {
        f64::sin(self)
    }
    fn cos(self) -> Self {
        f64::cos(self)
    }
    fn sqrt(self) -> Self {
        f64::sqrt(self)
    }
    fn re(self) -> f64 {
        self
    }
    fn lift(self, g0: f64, _g1: f64) -> Self {
        g0
    }
    fn atan2(self, x: Self) -> Self {
        f64::atan2(self, x)
    }
}

/// A dual number `re + ε du`.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct Dual {
    /// Value.
    pub re: f64,
    /// Derivative (tangent) part.
    pub du: f64,
}

impl Dual {
    /// `re + ε du`.
    pub fn new(re: f64, du: f64) -> Self {
        Dual { re, du }
    }
}

impl num_traits::Zero for Dual {
    fn zero() -> Self {
        Dual::new(0.0, 0.0)
    }
    fn is_zero(&self) -> bool {
        self.re == 0.0 && self.du == 0.0
    }
}

impl num_traits::One for Dual {
    fn one() -> Self {
        Dual::new(1.0, 0.0)
    }
}

impl Add for Dual {
    type Output = Dual;
    fn add(self, o: Dual) -> Dual {
        Dual::new(self.re + o.re, self.du + o.du)
    }
}
impl Sub for Dual {
    type Output = Dual;
    fn sub(self, o: Dual) -> Dual {
        Dual::new(self.re - o.re, self.du - o.du)
    }
}
impl Mul for Dual {
    type Output = Dual;
    fn mul(self, o: Dual) -> Dual {
        Dual::new(self.re * o.re, self.re * o.du + self.du * o.re)
    }
}
impl Div for Dual {
    type Output = Dual;
    fn div(self, o: Dual) -> Dual {
        let inv = 1.0 / o.re;
        Dual::new(self.re * inv, (self.du * o.re - self.re * o.du) * inv * inv)
    }
}
impl Neg for Dual {
    type Output = Dual;
    fn neg(self) -> Dual {
        Dual::new(-self.re, -self.du)
    }
}
impl AddAssign for Dual {
    fn add_assign(&mut self, o: Dual) {
        *self = *self + o;
    }
}
impl SubAssign for Dual {
    fn sub_assign(&mut self, o: Dual) {
        *self = *self - o;
    }
}
impl MulAssign for Dual {
    fn mul_assign(&mut self, o: Dual) {
        *self = *self * o;
    }
}
impl DivAssign for Dual {
    fn div_assign(&mut self, o: Dual) {
        *self = *self / o;
    }
}

impl Scalar for Dual {
    fn cst(x: f64) -> Self {
        Dual::new(x, 0.0)
    }
    fn sin(self) -> Self {
        Dual::new(self.re.sin(), self.du * self.re.cos())
    }
    fn cos(self) -> Self {
        Dual::new(self.re.cos(), -self.du * self.re.sin())
    }
    fn sqrt(self) -> Self {
        let s = self.re.sqrt();
        Dual::new(s, self.du / (2.0 * s))
    }
    fn re(self) -> f64 {
        self.re
    }
    fn lift(self, g0: f64, g1: f64) -> Self {
        Dual::new(g0, g1 * self.du)
    }
    fn atan2(self, x: Self) -> Self {
        // d atan2(y, x) = (x dy − y dx) / (x² + y²).
        let r2 = self.re * self.re + x.re * x.re;
        Dual::new(self.re.atan2(x.re), (x.re * self.du - self.re * x.du) / r2)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn derivative_of_composite_matches_analytic() {
        // f(x) = sin(x) * sqrt(x) / (1 + x)
        let x = 0.7;
        let d = Dual::new(x, 1.0);
        let f = d.sin() * d.sqrt() / (Dual::cst(1.0) + d);
        let fx = |x: f64| x.sin() * x.sqrt() / (1.0 + x);
        let h = 1e-6;
        let fd = (fx(x + h) - fx(x - h)) / (2.0 * h);
        assert!((f.re - fx(x)).abs() < 1e-15);
        assert!((f.du - fd).abs() < 1e-8, "{} vs {}", f.du, fd);
    }
}
