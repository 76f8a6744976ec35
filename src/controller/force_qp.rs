//! The force distribution of the stance and landing controllers: the ground forces on the feet in
//! contact that best produce a desired wrench on the body, inside friction pyramids and
//! normal-force bounds. It is the quadratic program of the MIT balance controller,
//!
//! ```text
//! minimise  (A f - w)^T S (A f - w) + alpha |f - f_ref|^2
//! s.t.      fz_min <= f_z,i <= fz_max,   |f_x,i| <= mu f_z,i,   |f_y,i| <= mu f_z,i   (feet in contact)
//!           f_i = 0                                                                  (the others)
//! ```
//!
//! with `A = [I ... I; [r_1]x ... [r_4]x]` (r_i: foot i from the CoM, world) and `w` the wrench
//! (force, moment about the CoM; world), solved by OSQP (the `osqp` crate). The problem is set up
//! once with the controller; a tick writes new numbers into it (P, q and the bounds, same
//! sparsity) and solves, warm-started from the last solution, without allocating. (Clarabel, the
//! other maintained solver, allocates in every solve for its timers.)
use nalgebra::{Matrix3, SMatrix, Vector3, Vector6};
use osqp::{CscMatrix, Problem, Settings, Status};
use std::borrow::Cow;

use crate::robot::NUM_LEGS;

/// Constraint rows per foot: four pyramid faces and the normal force.
const ROWS_PER_FOOT: usize = 5;
const N_VARS: usize = 3 * NUM_LEGS;
const N_ROWS: usize = ROWS_PER_FOOT * NUM_LEGS;
/// Entries of the upper triangle of P.
const P_NZ: usize = N_VARS * (N_VARS + 1) / 2;
/// ADMM iterations at most per solve (a warm-started solve takes a few tens).
const MAX_ITERATIONS: u32 = 400;

/// The weights of the QP.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct QpWeights {
    /// Weight of the force error (x, y, z), per N^2.
    pub force: [f64; 3],
    /// Weight of the moment error (x, y, z), per (N m)^2.
    pub moment: [f64; 3],
    /// Weight of the distance to the reference forces, per N^2.
    pub regularization: f64,
}

impl Default for QpWeights {
    fn default() -> Self {
        Self {
            force: [1.0, 1.0, 1.0],
            moment: [20.0, 20.0, 20.0],
            regularization: 1e-3,
        }
    }
}

/// Why the QP could not be set up.
#[derive(Debug, thiserror::Error)]
#[error("force QP: {0}")]
pub struct QpError(String);

/// The force-distribution QP.
pub struct ForceQp {
    problem: Problem,
    mu: f64,
    fz_min_n: f64,
    p_indptr: [usize; N_VARS + 1],
    p_indices: [usize; P_NZ],
    p_data: [f64; P_NZ],
    q: [f64; N_VARS],
    lower: [f64; N_ROWS],
    upper: [f64; N_ROWS],
}

impl std::fmt::Debug for ForceQp {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ForceQp")
            .field("mu", &self.mu)
            .field("fz_min_n", &self.fz_min_n)
            .finish_non_exhaustive()
    }
}

/// The sparsity of P: the dense upper triangle, column by column.
fn upper_pattern() -> ([usize; N_VARS + 1], [usize; P_NZ]) {
    let mut indptr = [0; N_VARS + 1];
    let mut indices = [0; P_NZ];
    let mut k = 0;
    for j in 0..N_VARS {
        for (i, slot) in (0..=j).zip(k..) {
            indices[slot] = i;
        }
        k += j + 1;
        indptr[j + 1] = k;
    }
    (indptr, indices)
}

impl ForceQp {
    /// The QP for friction coefficient `mu` and a smallest normal force `fz_min_n` of a foot in
    /// contact.
    pub fn new(mu: f64, fz_min_n: f64) -> Result<Self, QpError> {
        if !(mu.is_finite() && mu > 0.0 && fz_min_n.is_finite() && fz_min_n >= 0.0) {
            return Err(QpError(format!(
                "mu {mu} must be > 0 and fz_min {fz_min_n} N >= 0"
            )));
        }
        let (p_indptr, p_indices) = upper_pattern();
        let mut p_data = [0.0; P_NZ];
        for j in 0..N_VARS {
            // The diagonal entry closes each column.
            p_data[p_indptr[j + 1] - 1] = 1.0;
        }
        // Per foot: fx - mu fz <= 0, fx + mu fz >= 0, fy - mu fz <= 0, fy + mu fz >= 0, fz.
        let mut a = [[0.0; N_VARS]; N_ROWS];
        for foot in 0..NUM_LEGS {
            let (r, c) = (ROWS_PER_FOOT * foot, 3 * foot);
            a[r][c] = 1.0;
            a[r][c + 2] = -mu;
            a[r + 1][c] = 1.0;
            a[r + 1][c + 2] = mu;
            a[r + 2][c + 1] = 1.0;
            a[r + 2][c + 2] = -mu;
            a[r + 3][c + 1] = 1.0;
            a[r + 3][c + 2] = mu;
            a[r + 4][c + 2] = 1.0;
        }
        let p = CscMatrix {
            nrows: N_VARS,
            ncols: N_VARS,
            indptr: Cow::Owned(p_indptr.to_vec()),
            indices: Cow::Owned(p_indices.to_vec()),
            data: Cow::Owned(p_data.to_vec()),
        };
        let (lower, upper) = Self::bounds([false; NUM_LEGS], 0.0, fz_min_n);
        let settings = Settings::default()
            .verbose(false)
            .polish(false)
            .warm_start(true)
            .eps_abs(1e-5)
            .eps_rel(1e-5)
            .max_iter(MAX_ITERATIONS)
            // A fixed interval: the automatic one is a fraction of the measured setup time, which
            // would make the controller's output depend on the machine's load.
            .adaptive_rho_interval(Some(25));
        let problem = Problem::new(
            p,
            &[0.0; N_VARS],
            CscMatrix::from(&a[..]),
            &lower,
            &upper,
            &settings,
        )
        .map_err(|e| QpError(e.to_string()))?;
        Ok(Self {
            problem,
            mu,
            fz_min_n,
            p_indptr,
            p_indices,
            p_data,
            q: [0.0; N_VARS],
            lower,
            upper,
        })
    }

    /// Constraint bounds for the contact set: pyramids open for the feet in contact, the normal
    /// force in [fz_min, fz_max]; everything zero for the others.
    fn bounds(
        contact: [bool; NUM_LEGS],
        fz_max_n: f64,
        fz_min_n: f64,
    ) -> ([f64; N_ROWS], [f64; N_ROWS]) {
        let inf = f64::INFINITY;
        let mut lower = [0.0; N_ROWS];
        let mut upper = [0.0; N_ROWS];
        for (foot, &c) in contact.iter().enumerate() {
            let r = ROWS_PER_FOOT * foot;
            if c {
                lower[r..r + 5].copy_from_slice(&[-inf, 0.0, -inf, 0.0, fz_min_n]);
                upper[r..r + 5].copy_from_slice(&[0.0, inf, 0.0, inf, fz_max_n.max(fz_min_n)]);
            }
        }
        (lower, upper)
    }

    /// Forces (world, from the ground on the feet) of the feet in `contact` for the desired
    /// `wrench` (force, moment about the CoM; world), each foot at `r_world_m[leg]` from the CoM,
    /// within `fz_max_n`; `f_ref` are the forces the solution is pulled towards. Feet out of contact
    /// get zero. Returns false, and leaves `out` at `f_ref` for the feet in contact, when no foot is
    /// in contact or the solver did not converge.
    #[allow(clippy::too_many_arguments)]
    pub fn solve(
        &mut self,
        r_world_m: &[Vector3<f64>; NUM_LEGS],
        contact: [bool; NUM_LEGS],
        wrench: &Vector6<f64>,
        f_ref: &[Vector3<f64>; NUM_LEGS],
        fz_max_n: f64,
        weights: &QpWeights,
        out: &mut [Vector3<f64>; NUM_LEGS],
    ) -> bool {
        for leg in 0..NUM_LEGS {
            out[leg] = if contact[leg] {
                f_ref[leg]
            } else {
                Vector3::zeros()
            };
        }
        if !contact.iter().any(|&c| c) {
            return false;
        }
        let mut a = SMatrix::<f64, 6, N_VARS>::zeros();
        for leg in (0..NUM_LEGS).filter(|&l| contact[l]) {
            let c = 3 * leg;
            a.fixed_view_mut::<3, 3>(0, c)
                .copy_from(&Matrix3::identity());
            a.fixed_view_mut::<3, 3>(3, c)
                .copy_from(&r_world_m[leg].cross_matrix());
        }
        let s = [
            weights.force[0],
            weights.force[1],
            weights.force[2],
            weights.moment[0],
            weights.moment[1],
            weights.moment[2],
        ];
        let alpha = weights.regularization;
        // The objective is 1/2 x^T P x + q^T x: P = 2 (A^T S A + alpha I), q = -2 (A^T S w + alpha f_ref).
        for j in 0..N_VARS {
            for (slot, i) in (self.p_indptr[j]..self.p_indptr[j + 1]).zip(0..) {
                let mut v = 0.0;
                for (r, sr) in s.iter().enumerate() {
                    v += a[(r, i)] * sr * a[(r, j)];
                }
                if i == j {
                    v += alpha;
                }
                self.p_data[slot] = 2.0 * v;
            }
            let mut v = 0.0;
            for (r, sr) in s.iter().enumerate() {
                v += a[(r, j)] * sr * wrench[r];
            }
            self.q[j] = -2.0 * (v + alpha * f_ref[j / 3][j % 3]);
        }
        (self.lower, self.upper) = Self::bounds(contact, fz_max_n, self.fz_min_n);
        self.problem.update_P(CscMatrix {
            nrows: N_VARS,
            ncols: N_VARS,
            indptr: Cow::Borrowed(&self.p_indptr[..]),
            indices: Cow::Borrowed(&self.p_indices[..]),
            data: Cow::Borrowed(&self.p_data[..]),
        });
        self.problem.update_lin_cost(&self.q);
        self.problem.update_bounds(&self.lower, &self.upper);
        let x = match self.problem.solve() {
            Status::Solved(s) | Status::SolvedInaccurate(s) | Status::MaxIterationsReached(s) => {
                s.x()
            }
            _ => return false,
        };
        if x.len() != N_VARS || x.iter().any(|v| !v.is_finite()) {
            return false;
        }
        for leg in (0..NUM_LEGS).filter(|&l| contact[l]) {
            out[leg] = Vector3::new(x[3 * leg], x[3 * leg + 1], x[3 * leg + 2]);
        }
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn square_feet() -> [Vector3<f64>; NUM_LEGS] {
        [
            Vector3::new(0.2, -0.15, -0.28),
            Vector3::new(0.2, 0.15, -0.28),
            Vector3::new(-0.2, -0.15, -0.28),
            Vector3::new(-0.2, 0.15, -0.28),
        ]
    }

    /// Standing on four symmetric feet, the weight is shared equally with no tangential force.
    #[test]
    fn four_symmetric_feet_share_the_weight() {
        let mut qp = ForceQp::new(0.5, 1.0).unwrap();
        let w = Vector6::new(0.0, 0.0, 87.0, 0.0, 0.0, 0.0);
        let mut f = [Vector3::zeros(); NUM_LEGS];
        assert!(qp.solve(
            &square_feet(),
            [true; 4],
            &w,
            &[Vector3::new(0.0, 0.0, 21.75); 4],
            200.0,
            &QpWeights::default(),
            &mut f
        ));
        for fi in &f {
            assert!((fi - Vector3::new(0.0, 0.0, 21.75)).norm() < 1e-3, "{f:?}");
        }
    }

    /// A wrench that asks for more tangential force than the cone allows gets the cone's edge,
    /// and a foot out of contact gets nothing.
    #[test]
    fn the_cone_and_the_contact_set_bound_the_forces() {
        let mut qp = ForceQp::new(0.5, 1.0).unwrap();
        let w = Vector6::new(80.0, 0.0, 87.0, 0.0, 0.0, 0.0);
        let mut f = [Vector3::zeros(); NUM_LEGS];
        let contact = [true, true, true, false];
        assert!(qp.solve(
            &square_feet(),
            contact,
            &w,
            &[Vector3::zeros(); 4],
            200.0,
            &QpWeights::default(),
            &mut f
        ));
        assert_eq!(f[3], Vector3::zeros());
        let (fx, fz): (f64, f64) = f.iter().fold((0.0, 0.0), |(a, b), v| (a + v.x, b + v.z));
        for fi in &f[..3] {
            assert!(fi.x.abs() <= 0.5 * fi.z + 1e-4, "{fi:?}");
            assert!(fi.z >= 1.0 - 1e-4, "{fi:?}");
        }
        // Unreachable: at most mu times the normal force, and the normal force is near 87 N.
        assert!(fx <= 0.5 * fz + 1e-3 && fx > 0.45 * fz, "fx {fx} fz {fz}");
    }

    /// The moment is produced: a pitch moment loads the front feet more than the rear.
    #[test]
    fn a_moment_shifts_the_load() {
        let mut qp = ForceQp::new(0.5, 1.0).unwrap();
        // Nose-down moment about +y is positive; with feet below the CoM, front feet (x > 0)
        // pushing up make a moment -x f_z about y: a nose-up (negative y) moment loads the front.
        let w = Vector6::new(0.0, 0.0, 87.0, 0.0, -5.0, 0.0);
        let mut f = [Vector3::zeros(); NUM_LEGS];
        assert!(qp.solve(
            &square_feet(),
            [true; 4],
            &w,
            &[Vector3::zeros(); 4],
            200.0,
            &QpWeights::default(),
            &mut f
        ));
        let r = square_feet();
        let mut moment = Vector3::zeros();
        let mut force = Vector3::zeros();
        for leg in 0..4 {
            moment += r[leg].cross(&f[leg]);
            force += f[leg];
        }
        // The regularisation towards zero costs alpha |f|^2 ~ 1e-3 * 4 * 22^2 against unit weights
        // on the wrench: it moves the wrench by about alpha |f| = 0.02-0.05 N.
        assert!(
            (force - Vector3::new(0.0, 0.0, 87.0)).norm() < 0.05,
            "{force:?}"
        );
        assert!(
            (moment - Vector3::new(0.0, -5.0, 0.0)).norm() < 0.05,
            "{moment:?}"
        );
        assert!(f[0].z > f[2].z + 5.0, "{f:?}");
    }
}
