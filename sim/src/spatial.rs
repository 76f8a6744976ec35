//! Spatial (6D) vector algebra in Featherstone's convention: motion and force vectors are
//! `[angular; linear]`, Plücker transforms map coordinates from a parent frame to a child frame.
//! Everything is fixed-size so that the dynamics never allocate.
use nalgebra::{Matrix3, Matrix6, Vector3, Vector6};

/// Skew-symmetric cross-product matrix: `skew(a) * b == a.cross(&b)`.
#[inline]
pub fn skew(a: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -a.z, a.y, a.z, 0.0, -a.x, -a.y, a.x, 0.0)
}

/// Angular part of a spatial vector.
#[inline]
pub fn ang(v: &Vector6<f64>) -> Vector3<f64> {
    Vector3::new(v[0], v[1], v[2])
}

/// Linear part of a spatial vector.
#[inline]
pub fn lin(v: &Vector6<f64>) -> Vector3<f64> {
    Vector3::new(v[3], v[4], v[5])
}

/// Builds `[a; l]`.
#[inline]
pub fn join(a: &Vector3<f64>, l: &Vector3<f64>) -> Vector6<f64> {
    Vector6::new(a.x, a.y, a.z, l.x, l.y, l.z)
}

/// Motion cross product `v x m` (Featherstone's `crm(v) * m`).
#[inline]
pub fn cross_motion(v: &Vector6<f64>, m: &Vector6<f64>) -> Vector6<f64> {
    let (w, vl) = (ang(v), lin(v));
    let (mw, ml) = (ang(m), lin(m));
    join(&w.cross(&mw), &(w.cross(&ml) + vl.cross(&mw)))
}

/// Force cross product `v x* f` (Featherstone's `crf(v) * f`).
#[inline]
pub fn cross_force(v: &Vector6<f64>, f: &Vector6<f64>) -> Vector6<f64> {
    let (w, vl) = (ang(v), lin(v));
    let (fn_, fl) = (ang(f), lin(f));
    join(&(w.cross(&fn_) + vl.cross(&fl)), &w.cross(&fl))
}

/// A Plücker coordinate transform from frame A to frame B: `e` rotates A coordinates into B
/// coordinates and `r` is the origin of B in A coordinates. As a matrix: `[E 0; -E r^ E]`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Xform {
    pub e: Matrix3<f64>,
    pub r: Vector3<f64>,
}

impl Xform {
    #[inline]
    pub fn identity() -> Self {
        Self {
            e: Matrix3::identity(),
            r: Vector3::zeros(),
        }
    }

    #[inline]
    pub fn new(e: Matrix3<f64>, r: Vector3<f64>) -> Self {
        Self { e, r }
    }

    /// The 6x6 motion transform.
    #[inline]
    pub fn to_matrix(&self) -> Matrix6<f64> {
        let mut m = Matrix6::zeros();
        let er = -self.e * skew(&self.r);
        m.fixed_view_mut::<3, 3>(0, 0).copy_from(&self.e);
        m.fixed_view_mut::<3, 3>(3, 3).copy_from(&self.e);
        m.fixed_view_mut::<3, 3>(3, 0).copy_from(&er);
        m
    }

    /// Motion vector from A coordinates to B coordinates.
    #[inline]
    pub fn apply_motion(&self, v: &Vector6<f64>) -> Vector6<f64> {
        let w = ang(v);
        let vl = lin(v) - self.r.cross(&w);
        join(&(self.e * w), &(self.e * vl))
    }

    /// Force vector from B coordinates back to A coordinates (`X^T f`).
    #[inline]
    pub fn apply_force_transpose(&self, f: &Vector6<f64>) -> Vector6<f64> {
        let n = self.e.transpose() * ang(f);
        let fl = self.e.transpose() * lin(f);
        join(&(n + self.r.cross(&fl)), &fl)
    }

    /// `X^T M X` for a symmetric spatial inertia `m` in B coordinates: the same inertia in A
    /// coordinates, computed on 3x3 blocks.
    #[inline]
    pub fn inertia_to_parent(&self, m: &Matrix6<f64>) -> Matrix6<f64> {
        let et = self.e.transpose();
        let a = m.fixed_view::<3, 3>(0, 0).into_owned();
        let b = m.fixed_view::<3, 3>(0, 3).into_owned();
        let c = m.fixed_view::<3, 3>(3, 3).into_owned();
        let a1 = et * a * self.e;
        let b1 = et * b * self.e;
        let c1 = et * c * self.e;
        let rs = skew(&self.r);
        let b2 = b1 + rs * c1;
        let tl = a1 + rs * b1.transpose() - b2 * rs;
        let mut out = Matrix6::zeros();
        out.fixed_view_mut::<3, 3>(0, 0).copy_from(&tl);
        out.fixed_view_mut::<3, 3>(0, 3).copy_from(&b2);
        out.fixed_view_mut::<3, 3>(3, 0).copy_from(&b2.transpose());
        out.fixed_view_mut::<3, 3>(3, 3).copy_from(&c1);
        out
    }

    /// Composition: `self * other` (first `other` from A to B, then `self` from B to C).
    #[inline]
    pub fn compose(&self, other: &Xform) -> Xform {
        Xform {
            e: self.e * other.e,
            r: other.r + other.e.transpose() * self.r,
        }
    }
}

/// `E x` for the rotation `E = R_AX(q) diag(t)` of a revolute link's transform (`R_AX` the
/// coordinate rotation about axis `AX`, 0 x or 1 y, at `(cos q, sin q)`; `t` the signed diagonal
/// of the tree rotation): the two products that mix, nothing else. The fast paths of the
/// articulated-body recursion use it in place of the 3x3 product.
#[inline(always)]
fn rev_rotate<const AX: usize>(c: f64, s: f64, t: &Vector3<f64>, x: &Vector3<f64>) -> Vector3<f64> {
    let (y0, y1, y2) = (t.x * x.x, t.y * x.y, t.z * x.z);
    if AX == 0 {
        Vector3::new(y0, c * y1 + s * y2, c * y2 - s * y1)
    } else {
        Vector3::new(c * y0 - s * y2, y1, s * y0 + c * y2)
    }
}

/// `E^T x` for the `E` of [`rev_rotate`].
#[inline(always)]
fn rev_rotate_t<const AX: usize>(
    c: f64,
    s: f64,
    t: &Vector3<f64>,
    x: &Vector3<f64>,
) -> Vector3<f64> {
    let y = if AX == 0 {
        Vector3::new(x.x, c * x.y - s * x.z, s * x.y + c * x.z)
    } else {
        Vector3::new(c * x.x + s * x.z, x.y, c * x.z - s * x.x)
    };
    Vector3::new(t.x * y.x, t.y * y.y, t.z * y.z)
}

/// [`Xform::apply_motion`] for the transform `X = XJ(q) Xtree` of a revolute joint about axis
/// `AX` (0 x, 1 y) at `(cos q, sin q)`, with the tree rotation the signed diagonal `t` and the
/// tree translation `r`.
#[inline(always)]
pub fn rev_apply_motion<const AX: usize>(
    c: f64,
    s: f64,
    t: &Vector3<f64>,
    r: &Vector3<f64>,
    v: &Vector6<f64>,
) -> Vector6<f64> {
    let w = ang(v);
    let vl = lin(v) - r.cross(&w);
    join(
        &rev_rotate::<AX>(c, s, t, &w),
        &rev_rotate::<AX>(c, s, t, &vl),
    )
}

/// [`Xform::apply_force_transpose`] for the revolute transform of [`rev_apply_motion`].
#[inline(always)]
pub fn rev_apply_force_transpose<const AX: usize>(
    c: f64,
    s: f64,
    t: &Vector3<f64>,
    r: &Vector3<f64>,
    f: &Vector6<f64>,
) -> Vector6<f64> {
    let n = rev_rotate_t::<AX>(c, s, t, &ang(f));
    let fl = rev_rotate_t::<AX>(c, s, t, &lin(f));
    join(&(n + r.cross(&fl)), &fl)
}

/// [`Xform::apply_motion`] for a transform whose rotation is the signed diagonal `t` (the rotor
/// frames).
#[inline(always)]
pub fn diag_apply_motion(t: &Vector3<f64>, r: &Vector3<f64>, v: &Vector6<f64>) -> Vector6<f64> {
    let w = ang(v);
    let vl = lin(v) - r.cross(&w);
    join(&t.component_mul(&w), &t.component_mul(&vl))
}

/// [`Xform::apply_force_transpose`] for a transform whose rotation is the signed diagonal `t`.
#[inline(always)]
pub fn diag_apply_force_transpose(
    t: &Vector3<f64>,
    r: &Vector3<f64>,
    f: &Vector6<f64>,
) -> Vector6<f64> {
    let fl = t.component_mul(&lin(f));
    join(&(t.component_mul(&ang(f)) + r.cross(&fl)), &fl)
}

/// The parent-coordinates inertia `X^T M X` of a revolute link whose transform is `X = XJ(q) *
/// Xtree`, with the joint rotation about coordinate axis `axis` (0 x, 1 y, 2 z) at angle `q`
/// given as `(cos q, sin q)`, and a tree transform whose rotation is diagonal (entries +-1):
/// the fast path of [`Xform::inertia_to_parent`] for the legs.
///
/// The axis is a const parameter so that every index is known at compile time (no bounds
/// checks). Always inlined, so that
/// it is compiled for the caller's target features (the AVX2 physics step).
#[inline(always)]
pub fn inertia_to_parent_revolute(
    m: &Matrix6<f64>,
    axis: usize,
    cos_q: f64,
    sin_q: f64,
    tree_diag: &Vector3<f64>,
    tree_r: &Vector3<f64>,
) -> Matrix6<f64> {
    match axis {
        0 => revolute_congruence::<1, 2>(m, cos_q, sin_q, tree_diag, tree_r),
        1 => revolute_congruence::<2, 0>(m, cos_q, sin_q, tree_diag, tree_r),
        _ => revolute_congruence::<0, 1>(m, cos_q, sin_q, tree_diag, tree_r),
    }
}

type Block = [[f64; 3]; 3];

/// `R^T X R` for the rotation `R` mixing coordinates `I` and `J` (row-major block).
#[inline(always)]
fn rotate_block<const I: usize, const J: usize>(x: &mut Block, c: f64, s: f64) {
    // X R: new column I = c col I - s col J, new column J = s col I + c col J.
    for row in x.iter_mut() {
        let (xi, xj) = (row[I], row[J]);
        row[I] = c * xi - s * xj;
        row[J] = s * xi + c * xj;
    }
    // R^T (.): the same combination of rows.
    let (ri, rj) = (x[I], x[J]);
    for k in 0..3 {
        x[I][k] = c * ri[k] - s * rj[k];
        x[J][k] = s * ri[k] + c * rj[k];
    }
}

/// [`inertia_to_parent_revolute`] for the rotation mixing coordinates `I` and `J`.
#[inline(always)]
fn revolute_congruence<const I: usize, const J: usize>(
    m: &Matrix6<f64>,
    c: f64,
    s: f64,
    t: &Vector3<f64>,
    r: &Vector3<f64>,
) -> Matrix6<f64> {
    let (tl, b2, cc) =
        congruence_blocks::<I, J, TRANSLATION_XYZ, TREE_ROTATION_ANY, false>(m, c, s, t, r);
    let mut out = [[0.0; 6]; 6];
    for row in 0..3 {
        for col in 0..3 {
            out[col][row] = tl[row][col];
            out[3 + col][row] = b2[row][col];
            out[col][3 + row] = b2[col][row];
            out[3 + col][3 + row] = cc[row][col];
        }
    }
    Matrix6::from_data(nalgebra::ArrayStorage(out))
}

/// Which components of a tree translation may be nonzero, bit `k` for component `k`: the
/// thighs' translations lie along y and the shanks' along z by construction (`Model::new`
/// checks it), so the fused fold skips the products with the zero components.
pub const TRANSLATION_XYZ: u8 = 0b111;
pub const TRANSLATION_Y: u8 = 0b010;
pub const TRANSLATION_Z: u8 = 0b100;

/// What a tree rotation (a signed diagonal) is known to be: anything (its diagonal is read),
/// the identity (the ab/ad and knee joints) or the turn by pi about z (the hip joints), both by
/// construction (`Model::new` checks it).
pub const TREE_ROTATION_ANY: u8 = 0;
pub const TREE_ROTATION_IDENTITY: u8 = 1;
pub const TREE_ROTATION_HALF_TURN_Z: u8 = 2;

/// `p - q` where `p` or `q` may be known to be zero (`P`, `Q` false): the zero term is not
/// formed.
#[inline(always)]
fn diff_known(p_on: bool, q_on: bool, p: impl FnOnce() -> f64, q: impl FnOnce() -> f64) -> f64 {
    match (p_on, q_on) {
        (true, true) => p() - q(),
        (true, false) => p(),
        (false, true) => -q(),
        (false, false) => 0.0,
    }
}

/// `r^ X` (row-major: column k is `r x X[:, k]`) for a translation `r` whose components outside
/// `MASK` are zero; those products are not formed.
#[inline(always)]
fn skew_times_sparse<const MASK: u8>(r: &[f64; 3], x: &Block) -> Block {
    let on = [MASK & 1 != 0, MASK & 2 != 0, MASK & 4 != 0];
    let mut o = [[0.0; 3]; 3];
    for k in 0..3 {
        let (x0, x1, x2) = (x[0][k], x[1][k], x[2][k]);
        o[0][k] = diff_known(on[1], on[2], || r[1] * x2, || r[2] * x1);
        o[1][k] = diff_known(on[2], on[0], || r[2] * x0, || r[0] * x2);
        o[2][k] = diff_known(on[0], on[1], || r[0] * x1, || r[1] * x0);
    }
    o
}

/// [`rotate_block`] for a symmetric block: row and column `K` (the axis) only turn as a vector,
/// and the 2x2 block `(I, J)` is turned from one triangle; the result is symmetric.
#[inline(always)]
fn rotate_sym<const I: usize, const J: usize>(x: &mut Block, c: f64, s: f64) {
    let k = 3 - I - J;
    let (xki, xkj) = (x[k][I], x[k][J]);
    let yki = c * xki - s * xkj;
    let ykj = s * xki + c * xkj;
    let (xii, xij, xjj) = (x[I][I], x[I][J], x[J][J]);
    let (zii, zij) = (c * xii - s * xij, s * xii + c * xij);
    let (zji, zjj) = (c * xij - s * xjj, s * xij + c * xjj);
    let yii = c * zii - s * zji;
    let yij = c * zij - s * zjj;
    let yjj = s * zij + c * zjj;
    x[k][I] = yki;
    x[I][k] = yki;
    x[k][J] = ykj;
    x[J][k] = ykj;
    x[I][I] = yii;
    x[I][J] = yij;
    x[J][I] = yij;
    x[J][J] = yjj;
}

/// The 3x3 blocks `[TL B2; B2^T C]` of the revolute congruence `X^T M X` of
/// [`inertia_to_parent_revolute`], for the rotation mixing coordinates `I` and `J`: each block of
/// `M = [A B; B^T C]` turned by the joint rotation (it mixes two rows and two columns), signs
/// flipped by the signed-diagonal tree rotation, then the tree translation:
/// `TL = A + r^ B^T - B2 r^` with `B2 = B + r^ C`. With `SYM` the symmetric blocks `A` and `C`
/// are turned by [`rotate_sym`] from one triangle; the translation's components outside `MASK`
/// are known to be zero and their products are not formed, and `ROT` says what the tree
/// rotation is known to be. Without `SYM`, with all of `MASK` and any rotation, this is the
/// fixed steps' computation, bitwise as it was.
#[inline(always)]
fn congruence_blocks<
    const I: usize,
    const J: usize,
    const MASK: u8,
    const ROT: u8,
    const SYM: bool,
>(
    m: &Matrix6<f64>,
    c: f64,
    s: f64,
    t: &Vector3<f64>,
    r: &Vector3<f64>,
) -> (Block, Block, Block) {
    let d = &m.data.0;
    let mut a: Block = [[0.0; 3]; 3];
    let mut b: Block = [[0.0; 3]; 3];
    let mut cc: Block = [[0.0; 3]; 3];
    for row in 0..3 {
        for col in 0..3 {
            a[row][col] = d[col][row];
            b[row][col] = d[3 + col][row];
            cc[row][col] = d[3 + col][3 + row];
        }
    }
    if SYM {
        rotate_sym::<I, J>(&mut a, c, s);
        rotate_sym::<I, J>(&mut cc, c, s);
    } else {
        rotate_block::<I, J>(&mut a, c, s);
        rotate_block::<I, J>(&mut cc, c, s);
    }
    rotate_block::<I, J>(&mut b, c, s);
    match ROT {
        TREE_ROTATION_IDENTITY => {}
        TREE_ROTATION_HALF_TURN_Z => {
            // diag(-1, -1, 1) on both sides: the entries with exactly one index 2 change sign.
            for x in [&mut a, &mut b, &mut cc] {
                let (top, bottom) = x.split_at_mut(2);
                for (k, row) in top.iter_mut().enumerate() {
                    row[2] = -row[2];
                    bottom[0][k] = -bottom[0][k];
                }
            }
        }
        _ => {
            if t.x != 1.0 || t.y != 1.0 || t.z != 1.0 {
                let t = [t.x, t.y, t.z];
                for row in 0..3 {
                    for col in 0..3 {
                        let f = t[row] * t[col];
                        a[row][col] *= f;
                        b[row][col] *= f;
                        cc[row][col] *= f;
                    }
                }
            }
        }
    }
    let r = [r.x, r.y, r.z];
    let rc = skew_times_sparse::<MASK>(&r, &cc);
    let mut b2 = b;
    for row in 0..3 {
        for col in 0..3 {
            b2[row][col] += rc[row][col];
        }
    }
    let bt = transpose3(&b);
    let b2t = transpose3(&b2);
    let rbt = skew_times_sparse::<MASK>(&r, &bt);
    let rb2t = skew_times_sparse::<MASK>(&r, &b2t);
    let mut tl: Block = [[0.0; 3]; 3];
    for row in 0..3 {
        for col in 0..3 {
            tl[row][col] = a[row][col] + rbt[row][col] + rb2t[col][row];
        }
    }
    (tl, b2, cc)
}

#[inline(always)]
fn transpose3(x: &Block) -> Block {
    [
        [x[0][0], x[1][0], x[2][0]],
        [x[0][1], x[1][1], x[2][1]],
        [x[0][2], x[1][2], x[2][2]],
    ]
}

/// The articulated-body fold of a revolute child into its parent, fused with the congruence:
/// `dst = base + X^T m X - u u^T inv_d`, or `dst += X^T m X - u u^T inv_d` without `base`, for
/// the transform of [`inertia_to_parent_revolute`]. `m` and the result are symmetric, so only
/// the lower triangle is formed and mirrored (the result is symmetric to the last bit), and the
/// child's parent-coordinates inertia is never stored. `tree_r` must be zero outside `MASK`
/// (see [`TRANSLATION_XYZ`]) and the tree rotation `diag(tree_diag)` what `ROT` says (see
/// [`TREE_ROTATION_ANY`]).
#[inline(always)]
#[allow(clippy::too_many_arguments)]
pub fn fold_revolute_child<const MASK: u8, const ROT: u8>(
    dst: &mut Matrix6<f64>,
    base: Option<&Matrix6<f64>>,
    m: &Matrix6<f64>,
    axis: usize,
    cos_q: f64,
    sin_q: f64,
    tree_diag: &Vector3<f64>,
    tree_r: &Vector3<f64>,
    u: &Vector6<f64>,
    inv_d: f64,
) {
    let (tl, b2, cc) = match axis {
        0 => congruence_blocks::<1, 2, MASK, ROT, true>(m, cos_q, sin_q, tree_diag, tree_r),
        1 => congruence_blocks::<2, 0, MASK, ROT, true>(m, cos_q, sin_q, tree_diag, tree_r),
        _ => congruence_blocks::<0, 1, MASK, ROT, true>(m, cos_q, sin_q, tree_diag, tree_r),
    };
    let w = u * inv_d;
    let mut put = |col: usize, row: usize, v: f64| {
        let prev = match base {
            Some(b) => b.data.0[col][row],
            None => dst.data.0[col][row],
        };
        let x = prev + (v - w[col] * u[row]);
        dst.data.0[col][row] = x;
        dst.data.0[row][col] = x;
    };
    for col in 0..6 {
        for row in col..6 {
            let v = match (row < 3, col < 3) {
                (true, _) => tl[row][col],
                (false, true) => b2[col][row - 3],
                (false, false) => cc[row - 3][col - 3],
            };
            put(col, row, v);
        }
    }
}

/// Spatial inertia of a rigid body of mass `m`, centre of mass `c` and rotational inertia `i_com`
/// about the centre of mass, all in the body frame.
#[inline]
pub fn spatial_inertia(m: f64, c: &Vector3<f64>, i_com: &Matrix3<f64>) -> Matrix6<f64> {
    let cs = skew(c);
    let mut out = Matrix6::zeros();
    out.fixed_view_mut::<3, 3>(0, 0)
        .copy_from(&(i_com + m * cs * cs.transpose()));
    out.fixed_view_mut::<3, 3>(0, 3).copy_from(&(m * cs));
    out.fixed_view_mut::<3, 3>(3, 0)
        .copy_from(&(m * cs.transpose()));
    out.fixed_view_mut::<3, 3>(3, 3)
        .copy_from(&(Matrix3::identity() * m));
    out
}

/// Coordinate rotation (A to B) of a frame B turned by `angle` about the x axis of A.
#[inline]
pub fn rot_x(angle: f64) -> Matrix3<f64> {
    let (s, c) = angle.sin_cos();
    Matrix3::new(1.0, 0.0, 0.0, 0.0, c, s, 0.0, -s, c)
}

/// Coordinate rotation (A to B) of a frame B turned by `angle` about the y axis of A.
#[inline]
pub fn rot_y(angle: f64) -> Matrix3<f64> {
    let (s, c) = angle.sin_cos();
    Matrix3::new(c, 0.0, -s, 0.0, 1.0, 0.0, s, 0.0, c)
}

/// Coordinate rotation (A to B) of a frame B turned by `angle` about the z axis of A.
#[inline]
pub fn rot_z(angle: f64) -> Matrix3<f64> {
    let (s, c) = angle.sin_cos();
    Matrix3::new(c, s, 0.0, -s, c, 0.0, 0.0, 0.0, 1.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample_xform() -> Xform {
        Xform::new(
            rot_x(0.3) * rot_y(-0.7) * rot_z(1.1),
            Vector3::new(0.1, -0.2, 0.35),
        )
    }

    #[test]
    fn block_forms_match_the_6x6_matrix() {
        let x = sample_xform();
        let m = x.to_matrix();
        let v = Vector6::new(0.3, -1.0, 2.0, 0.5, 0.25, -0.75);
        assert!((x.apply_motion(&v) - m * v).norm() < 1e-12);
        assert!((x.apply_force_transpose(&v) - m.transpose() * v).norm() < 1e-12);
        let i = spatial_inertia(
            1.3,
            &Vector3::new(0.01, 0.03, -0.02),
            &Matrix3::new(0.02, 0.001, 0.0, 0.001, 0.03, 0.002, 0.0, 0.002, 0.01),
        );
        let want = m.transpose() * i * m;
        assert!((x.inertia_to_parent(&i) - want).norm() < 1e-12);
        let y = Xform::new(rot_y(0.4), Vector3::new(0.0, 0.2, -0.1));
        let c = x.compose(&y);
        assert!((c.to_matrix() - m * y.to_matrix()).norm() < 1e-12);
    }

    #[test]
    fn revolute_fast_paths_match_the_generic_transform() {
        let i = spatial_inertia(
            1.3,
            &Vector3::new(0.01, 0.03, -0.02),
            &Matrix3::new(0.02, 0.001, 0.0, 0.001, 0.03, 0.002, 0.0, 0.002, 0.01),
        );
        // A general symmetric matrix, like an articulated inertia.
        let u = Vector6::new(0.3, -0.1, 0.2, 0.5, -0.4, 0.1);
        let m = i - u * u.transpose() * 0.7;
        let r = Vector3::new(0.02, -0.062, -0.209);
        for (axis, rot) in [
            (0usize, rot_x as fn(f64) -> Matrix3<f64>),
            (1, rot_y),
            (2, rot_z),
        ] {
            for diag in [Vector3::new(1.0, 1.0, 1.0), Vector3::new(-1.0, -1.0, 1.0)] {
                let q = 0.83;
                let x = Xform::new(rot(q) * Matrix3::from_diagonal(&diag), r);
                let want = x.inertia_to_parent(&m);
                let got = inertia_to_parent_revolute(&m, axis, q.cos(), q.sin(), &diag, &r);
                assert!((got - want).norm() < 1e-14, "axis {axis}");
                // The fused fold: onto a base, and accumulated, against the generic congruence
                // and the rank-one update.
                let base = i * 2.0;
                let w = Vector6::new(0.1, 0.2, -0.3, 0.05, 0.4, -0.2);
                let want = base + want - w * w.transpose() * 1.7;
                let (c, s) = (q.cos(), q.sin());
                let mut got = Matrix6::zeros();
                fold_revolute_child::<TRANSLATION_XYZ, TREE_ROTATION_ANY>(
                    &mut got,
                    Some(&base),
                    &m,
                    axis,
                    c,
                    s,
                    &diag,
                    &r,
                    &w,
                    1.7,
                );
                assert!((got - want).norm() < 1e-14, "axis {axis}");
                assert_eq!(got, got.transpose());
                let mut acc = base;
                fold_revolute_child::<TRANSLATION_XYZ, TREE_ROTATION_ANY>(
                    &mut acc, None, &m, axis, c, s, &diag, &r, &w, 1.7,
                );
                assert!((acc - want).norm() < 1e-14, "axis {axis}");
                // The tree rotation known at compile time.
                let mut known = base;
                if diag.x == 1.0 {
                    fold_revolute_child::<TRANSLATION_XYZ, TREE_ROTATION_IDENTITY>(
                        &mut known, None, &m, axis, c, s, &diag, &r, &w, 1.7,
                    );
                } else {
                    fold_revolute_child::<TRANSLATION_XYZ, TREE_ROTATION_HALF_TURN_Z>(
                        &mut known, None, &m, axis, c, s, &diag, &r, &w, 1.7,
                    );
                }
                assert!((known - want).norm() < 1e-14, "axis {axis}, known rotation");
                // Translations along y only and z only, as the thighs' and shanks'.
                let (ry, rz) = (
                    Vector3::new(0.0, -0.062, 0.0),
                    Vector3::new(0.0, 0.0, -0.209),
                );
                let e = rot(q) * Matrix3::from_diagonal(&diag);
                let mut got = Matrix6::zeros();
                fold_revolute_child::<TRANSLATION_Y, TREE_ROTATION_ANY>(
                    &mut got, None, &m, axis, c, s, &diag, &ry, &w, 1.7,
                );
                let want = Xform::new(e, ry).inertia_to_parent(&m) - w * w.transpose() * 1.7;
                assert!((got - want).norm() < 1e-14, "axis {axis}, y");
                let mut got = Matrix6::zeros();
                fold_revolute_child::<TRANSLATION_Z, TREE_ROTATION_ANY>(
                    &mut got, None, &m, axis, c, s, &diag, &rz, &w, 1.7,
                );
                let want = Xform::new(e, rz).inertia_to_parent(&m) - w * w.transpose() * 1.7;
                assert!((got - want).norm() < 1e-14, "axis {axis}, z");
            }
        }
    }

    #[test]
    fn revolute_and_diagonal_transforms_match_the_generic_ones() {
        let v = Vector6::new(0.3, -1.0, 2.0, 0.5, 0.25, -0.75);
        let r = Vector3::new(0.02, -0.062, -0.209);
        for diag in [Vector3::new(1.0, 1.0, 1.0), Vector3::new(-1.0, -1.0, 1.0)] {
            let t = Matrix3::from_diagonal(&diag);
            for q in [0.83, -2.4] {
                let (s, c) = f64::sin_cos(q);
                let x = Xform::new(rot_x(q) * t, r);
                assert!(
                    (rev_apply_motion::<0>(c, s, &diag, &r, &v) - x.apply_motion(&v)).norm()
                        < 1e-15
                );
                let f = rev_apply_force_transpose::<0>(c, s, &diag, &r, &v);
                assert!((f - x.apply_force_transpose(&v)).norm() < 1e-15);
                let y = Xform::new(rot_y(q) * t, r);
                assert!(
                    (rev_apply_motion::<1>(c, s, &diag, &r, &v) - y.apply_motion(&v)).norm()
                        < 1e-15
                );
                let f = rev_apply_force_transpose::<1>(c, s, &diag, &r, &v);
                assert!((f - y.apply_force_transpose(&v)).norm() < 1e-15);
            }
            let x = Xform::new(t, r);
            assert!((diag_apply_motion(&diag, &r, &v) - x.apply_motion(&v)).norm() < 1e-15);
            let f = diag_apply_force_transpose(&diag, &r, &v);
            assert!((f - x.apply_force_transpose(&v)).norm() < 1e-15);
        }
    }

    #[test]
    fn cross_products_are_adjoint() {
        // (v x m) . f == - m . (v x* f): the force cross product is minus the transpose.
        let v = Vector6::new(0.3, -1.0, 2.0, 0.5, 0.25, -0.75);
        let m = Vector6::new(-0.2, 0.4, 0.1, 1.0, -2.0, 0.3);
        let f = Vector6::new(1.5, 0.2, -0.6, 0.7, 0.1, 0.9);
        let lhs = cross_motion(&v, &m).dot(&f);
        let rhs = -m.dot(&cross_force(&v, &f));
        assert!((lhs - rhs).abs() < 1e-12);
    }
}
