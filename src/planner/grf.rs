//! Polynomials in time for the ground reaction forces of the stance phases (the paper's
//! equation (15)) and the closed forms that turn boundary states into their coefficients. Fixed-size
//! arrays only: this runs in every fitness evaluation.

/// Highest degree a [`Poly`] can hold (the pitch of the two-feet phase reaches degree 8).
pub const MAX_DEGREE: usize = 11;

/// A polynomial `sum c[k] t^k` in the local time of a phase.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Poly {
    pub c: [f64; MAX_DEGREE + 1],
}

impl Default for Poly {
    fn default() -> Self {
        Poly::ZERO
    }
}

impl Poly {
    pub const ZERO: Poly = Poly {
        c: [0.0; MAX_DEGREE + 1],
    };

    /// From the lowest-order coefficients.
    pub fn from_coeffs(coeffs: &[f64]) -> Poly {
        let mut p = Poly::ZERO;
        p.c[..coeffs.len()].copy_from_slice(coeffs);
        p
    }

    #[inline]
    pub fn eval(&self, t: f64) -> f64 {
        let mut acc = 0.0;
        for &ck in self.c.iter().rev() {
            acc = acc * t + ck;
        }
        acc
    }

    /// First derivative.
    pub fn derivative(&self) -> Poly {
        let mut d = Poly::ZERO;
        for k in 1..=MAX_DEGREE {
            d.c[k - 1] = self.c[k] * k as f64;
        }
        d
    }

    /// Antiderivative with the given value at t = 0. The top coefficient must be zero.
    pub fn integral(&self, at_zero: f64) -> Poly {
        debug_assert!(self.c[MAX_DEGREE] == 0.0);
        let mut p = Poly::ZERO;
        p.c[0] = at_zero;
        for k in 0..MAX_DEGREE {
            p.c[k + 1] = self.c[k] / (k + 1) as f64;
        }
        p
    }

    pub fn add(&self, other: &Poly) -> Poly {
        let mut p = *self;
        for k in 0..=MAX_DEGREE {
            p.c[k] += other.c[k];
        }
        p
    }

    pub fn scale(&self, s: f64) -> Poly {
        let mut p = *self;
        for v in p.c.iter_mut() {
            *v *= s;
        }
        p
    }

    /// Product; the degrees must sum to at most [`MAX_DEGREE`].
    pub fn mul(&self, other: &Poly) -> Poly {
        let mut p = Poly::ZERO;
        for i in 0..=MAX_DEGREE {
            if self.c[i] == 0.0 {
                continue;
            }
            for j in 0..=(MAX_DEGREE - i) {
                p.c[i + j] += self.c[i] * other.c[j];
            }
            debug_assert!((MAX_DEGREE - i + 1..=MAX_DEGREE).all(|j| other.c[j] == 0.0));
        }
        p
    }
}

/// Boundary states of one coordinate over a phase: from (p0, v0) to (p1, v1).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Move1d {
    pub p0: f64,
    pub v0: f64,
    pub p1: f64,
    pub v1: f64,
}

/// A force linear in the phase time, `f(t) = a + b t`, that moves one coordinate of a body of mass
/// `mass` (or one rotation of inertia `mass`) from (p0, v0) to (p1, v1) in time `d`, with a
/// constant external acceleration `g_acc` (-9.81 for z, 0 otherwise). Returns (a, b).
///
/// From  m (v1 - v0) = a d + b d^2 / 2 + m g d  and
///       m (p1 - p0 - v0 d) = a d^2 / 2 + b d^3 / 6 + m g d^2 / 2.
pub fn linear_force(mass: f64, g_acc: f64, d: f64, mv: Move1d) -> (f64, f64) {
    let Move1d { p0, v0, p1, v1 } = mv;
    let i0 = mass * (v1 - v0) - mass * g_acc * d; // integral of f
    let i1 = mass * (p1 - p0 - v0 * d) - mass * g_acc * d * d / 2.0; // integral of (d - t) f
                                                                     // i0 = a d + b d^2/2 ; i1 = a d^2/2 + b d^3/6  =>
    let b = (6.0 * i0 * d - 12.0 * i1) / (d * d * d);
    let a = (i0 - b * d * d / 2.0) / d;
    (a, b)
}

/// A force quadratic in the phase time with a given end value `f_end` = f(d) that moves one
/// coordinate from (p0, v0) to (p1, v1) in time `d` under the constant acceleration `g_acc`.
/// Written with its values at the start, the middle and the end (f0, fm, fe) (Simpson's rule is
/// exact up to cubics):  i0 = d (f0 + 4 fm + fe) / 6 = integral of f,
/// integral of t f = d^2 (2 fm + fe) / 6 = d i0 - i1.  Returns the polynomial.
pub fn quadratic_force(mass: f64, g_acc: f64, d: f64, mv: Move1d, f_end: f64) -> Poly {
    let Move1d { p0, v0, p1, v1 } = mv;
    let i0 = mass * (v1 - v0) - mass * g_acc * d;
    let i1 = mass * (p1 - p0 - v0 * d) - mass * g_acc * d * d / 2.0;
    let fe = f_end;
    let fm = 3.0 * (d * i0 - i1) / (d * d) - fe / 2.0;
    let f0 = 6.0 * i0 / d - 4.0 * fm - fe;
    // Lagrange values at 0, d/2, d to monomial coefficients.
    let c0 = f0;
    let c1 = (-3.0 * f0 + 4.0 * fm - fe) / d;
    let c2 = (2.0 * f0 - 4.0 * fm + 2.0 * fe) / (d * d);
    Poly::from_coeffs(&[c0, c1, c2])
}

/// The position polynomial of a coordinate pushed by `force` from (p0, v0) under `g_acc`.
pub fn position_from_force(force: &Poly, mass: f64, g_acc: f64, p0: f64, v0: f64) -> Poly {
    let acc = force.scale(1.0 / mass).add(&Poly::from_coeffs(&[g_acc]));
    acc.integral(v0).integral(p0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn linear_force_reaches_the_boundary_state() {
        let (m, g, d) = (10.4, -9.81, 0.23);
        let (a, b) = linear_force(
            m,
            g,
            d,
            Move1d {
                p0: 0.2,
                v0: 0.1,
                p1: 0.31,
                v1: 1.7,
            },
        );
        let p = position_from_force(&Poly::from_coeffs(&[a, b]), m, g, 0.2, 0.1);
        assert!((p.eval(d) - 0.31).abs() < 1e-12);
        assert!((p.derivative().eval(d) - 1.7).abs() < 1e-12);
        assert!((p.eval(0.0) - 0.2).abs() < 1e-15);
    }

    #[test]
    fn quadratic_force_reaches_the_boundary_state_and_end_value() {
        let (m, g, d) = (10.4, -9.81, 0.17);
        let f = quadratic_force(
            m,
            g,
            d,
            Move1d {
                p0: 0.3,
                v0: 0.8,
                p1: 0.42,
                v1: 2.1,
            },
            12.0,
        );
        assert!((f.eval(d) - 12.0).abs() < 1e-9);
        let p = position_from_force(&f, m, g, 0.3, 0.8);
        assert!((p.eval(d) - 0.42).abs() < 1e-12);
        assert!((p.derivative().eval(d) - 2.1).abs() < 1e-11);
    }

    #[test]
    fn product_and_integral_agree_with_direct_evaluation() {
        let a = Poly::from_coeffs(&[1.0, -2.0, 0.5, 0.25]);
        let b = Poly::from_coeffs(&[0.3, 4.0, -1.0]);
        let ab = a.mul(&b);
        for t in [0.0, 0.1, 0.7, -1.3] {
            assert!((ab.eval(t) - a.eval(t) * b.eval(t)).abs() < 1e-12);
        }
        // Integral by the trapezoid rule on a fine grid.
        let ia = a.integral(0.0);
        let n = 20000;
        let h = 0.9 / n as f64;
        let trap: f64 = (0..n)
            .map(|k| 0.5 * h * (a.eval(k as f64 * h) + a.eval((k + 1) as f64 * h)))
            .sum();
        assert!((ia.eval(0.9) - trap).abs() < 1e-7);
    }
}
