//! Floating-base rigid-body dynamics of the model: forward kinematics, Featherstone's
//! articulated-body algorithm (ABA) with geared rotors treated exactly (each rotor is a body on the
//! parent link whose spin is `gear_ratio * qd`, as in Cheetah-Software's `FloatingBaseModel`), and
//! for cross-checking the composite-rigid-body mass matrix (CRBA) with the recursive Newton-Euler
//! bias (RNEA). The trunk velocity is the spatial velocity in trunk coordinates `[omega; v]`; its
//! time derivative is the trunk's spatial acceleration in trunk coordinates.
use crate::model::{Model, NUM_BODIES, NUM_DOF, NUM_LINKS};
use crate::spatial::{
    ang, cross_force, diag_apply_force_transpose, diag_apply_motion, fold_revolute_child,
    inertia_to_parent_revolute, join, lin, rev_apply_force_transpose, rev_apply_motion, Xform,
    TRANSLATION_XYZ, TRANSLATION_Y, TRANSLATION_Z, TREE_ROTATION_HALF_TURN_Z,
    TREE_ROTATION_IDENTITY,
};
use cheetah_jump::robot::{JOINTS_PER_LEG, NUM_LEGS};
use nalgebra::{Matrix3, Matrix6, SMatrix, SVector, UnitQuaternion, Vector3, Vector6};

/// `v x m` for `m = [w e_ax; 0]` (a joint's velocity about a unit axis): the motion cross
/// product with the zero entries skipped.
#[inline]
fn cross_motion_axis(v: &Vector6<f64>, ax: usize, w: f64) -> Vector6<f64> {
    match ax {
        0 => Vector6::new(0.0, v[2] * w, -v[1] * w, 0.0, v[5] * w, -v[4] * w),
        1 => Vector6::new(-v[2] * w, 0.0, v[0] * w, -v[5] * w, 0.0, v[3] * w),
        _ => Vector6::new(v[1] * w, -v[0] * w, 0.0, v[4] * w, -v[3] * w, 0.0),
    }
}

pub type JointVec = SVector<f64, NUM_LINKS>;
pub type DofVec = SVector<f64, NUM_DOF>;
pub type MassMatrix = SMatrix<f64, NUM_DOF, NUM_DOF>;
/// `(cos q, sin q)` of each body's joint (index 0, the trunk, unused).
pub type JointCosSin = [(f64, f64); NUM_BODIES];

/// `(cos d, sin d)` for `|d| < 0.1` by their Taylor series to `d^10` and `d^9`: the first
/// term left out is below 3e-19 there.
#[inline(always)]
fn small_angle_cos_sin(d: f64) -> (f64, f64) {
    let d2 = d * d;
    let sin = d + d
        * d2
        * (-1.0 / 6.0 + d2 * (1.0 / 120.0 + d2 * (-1.0 / 5040.0 + d2 * (1.0 / 362_880.0))));
    let cos = 1.0
        + d2 * (-0.5
            + d2 * (1.0 / 24.0
                + d2 * (-1.0 / 720.0 + d2 * (1.0 / 40_320.0 + d2 * (-1.0 / 3_628_800.0)))));
    (cos, sin)
}

/// The mechanical state.
#[derive(Clone, Debug, PartialEq)]
pub struct State {
    /// Trunk origin in the world, m.
    pub pos_world_m: Vector3<f64>,
    pub rot_world_body: UnitQuaternion<f64>,
    /// Trunk spatial velocity in trunk coordinates: angular rad/s, then linear m/s (the velocity of
    /// the trunk origin, in trunk axes).
    pub twist_body: Vector6<f64>,
    pub q_rad: JointVec,
    pub qd_rad_s: JointVec,
}

impl State {
    pub fn at_rest(pos_world_m: Vector3<f64>, yaw_rad: f64, q_rad: JointVec) -> Self {
        Self {
            pos_world_m,
            rot_world_body: UnitQuaternion::from_euler_angles(0.0, 0.0, yaw_rad),
            twist_body: Vector6::zeros(),
            q_rad,
            qd_rad_s: JointVec::zeros(),
        }
    }

    pub fn is_finite(&self) -> bool {
        self.pos_world_m.iter().all(|v| v.is_finite())
            && self.rot_world_body.coords.iter().all(|v| v.is_finite())
            && self.twist_body.iter().all(|v| v.is_finite())
            && self.q_rad.iter().all(|v| v.is_finite())
            && self.qd_rad_s.iter().all(|v| v.is_finite())
    }

    /// Generalised velocity `[twist_body; qd]`.
    pub fn velocity(&self) -> DofVec {
        let mut u = DofVec::zeros();
        u.fixed_rows_mut::<6>(0).copy_from(&self.twist_body);
        u.fixed_rows_mut::<NUM_LINKS>(6).copy_from(&self.qd_rad_s);
        u
    }
}

/// Accelerations from the forward dynamics.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Accel {
    /// Trunk spatial acceleration in trunk coordinates (gravity included).
    pub base: Vector6<f64>,
    pub qdd: JointVec,
}

/// Preallocated buffers of the recursions; one per simulator, reused every step.
#[derive(Clone, Debug)]
pub struct Workspace {
    /// Parent to body transforms (index 0 unused).
    pub xup: [Xform; NUM_BODIES],
    /// (cos q, sin q) of each joint.
    cos_sin: JointCosSin,
    /// Body orientation and origin in the world.
    pub rot_world: [Matrix3<f64>; NUM_BODIES],
    pub pos_world: [Vector3<f64>; NUM_BODIES],
    /// Body spatial velocities, body coordinates.
    pub v: [Vector6<f64>; NUM_BODIES],
    c: [Vector6<f64>; NUM_BODIES],
    v_rot: [Vector6<f64>; NUM_BODIES],
    c_rot: [Vector6<f64>; NUM_BODIES],
    ia: [Matrix6<f64>; NUM_BODIES],
    pa: [Vector6<f64>; NUM_BODIES],
    pa_rot: [Vector6<f64>; NUM_BODIES],
    u_tot: [Vector6<f64>; NUM_BODIES],
    d: [f64; NUM_BODIES],
    /// `1 / d` (the fast paths multiply by it).
    inv_d: [f64; NUM_BODIES],
    u: [f64; NUM_BODIES],
    a: [Vector6<f64>; NUM_BODIES],
    /// External spatial forces on each body, body coordinates (contact), N and N m.
    pub f_ext: [Vector6<f64>; NUM_BODIES],
    /// The joint angles `xup` and `cos_sin` were computed for (NaN before the first time).
    transforms_q: JointVec,
}

impl Default for Workspace {
    fn default() -> Self {
        Self {
            xup: [Xform::identity(); NUM_BODIES],
            cos_sin: [(1.0, 0.0); NUM_BODIES],
            rot_world: [Matrix3::identity(); NUM_BODIES],
            pos_world: [Vector3::zeros(); NUM_BODIES],
            v: [Vector6::zeros(); NUM_BODIES],
            c: [Vector6::zeros(); NUM_BODIES],
            v_rot: [Vector6::zeros(); NUM_BODIES],
            c_rot: [Vector6::zeros(); NUM_BODIES],
            ia: [Matrix6::zeros(); NUM_BODIES],
            pa: [Vector6::zeros(); NUM_BODIES],
            pa_rot: [Vector6::zeros(); NUM_BODIES],
            u_tot: [Vector6::zeros(); NUM_BODIES],
            d: [0.0; NUM_BODIES],
            inv_d: [0.0; NUM_BODIES],
            u: [0.0; NUM_BODIES],
            a: [Vector6::zeros(); NUM_BODIES],
            f_ext: [Vector6::zeros(); NUM_BODIES],
            transforms_q: JointVec::from_element(f64::NAN),
        }
    }
}

impl Workspace {
    /// Forward kinematics: transforms, world poses, velocities and velocity-product accelerations.
    #[inline(always)]
    pub fn update_kinematics(&mut self, model: &Model, state: &State) {
        self.update_transforms(model, state);
        self.propagate_kinematics(model, state);
    }

    /// [`Self::update_kinematics`] for joint angles `q0 + dq` near angles `q0` whose cosines and
    /// sines `base` holds (from [`Self::joint_cos_sin`]): the RK4 stages of a long step, whose
    /// angles differ from the step's start by `h qd`. Each joint's cosine and sine come from the
    /// angle sum with the Taylor series of `cos dq` and `sin dq`, cut where the next term is below
    /// 1e-18 for `|dq| < 0.1` rad, instead of a call to `sin_cos`; a joint that moved farther
    /// gets `sin_cos`. The result agrees with `sin_cos(q0 + dq)` to a few units in the last place
    /// (test `stage_kinematics_match_the_direct_ones`).
    #[inline(always)]
    pub fn update_kinematics_near(
        &mut self,
        model: &Model,
        state: &State,
        base: &JointCosSin,
        dq: &JointVec,
    ) {
        if !self.transforms_are_for(&state.q_rad) {
            for (k, link) in model.links.iter().enumerate() {
                let i = k + 1;
                let d = dq[k];
                let (cos_q, sin_q) = if d.abs() < 0.1 {
                    let (c0, s0) = base[i];
                    let (cd, sd) = small_angle_cos_sin(d);
                    (c0 * cd - s0 * sd, s0 * cd + c0 * sd)
                } else {
                    let (s, c) = state.q_rad[k].sin_cos();
                    (c, s)
                };
                self.set_transform(link, i, cos_q, sin_q);
            }
            self.transforms_q = state.q_rad;
        }
        self.propagate_kinematics(model, state);
    }

    /// The cosines and sines of the joint angles of the last kinematics (index 1 + joint).
    pub fn joint_cos_sin(&self) -> &JointCosSin {
        &self.cos_sin
    }

    /// World poses, velocities and velocity-product accelerations from the transforms, for the
    /// model's fixed leg layout (ab/ad about x, hip and knee about y; checked by `Model::new`):
    /// with each joint axis known at compile time, the link transforms act through the products
    /// their joint rotation mixes. Only zero products are left out, so the results are bitwise
    /// those of the generic 3x3 products.
    #[inline(always)]
    fn propagate_kinematics(&mut self, model: &Model, state: &State) {
        self.rot_world[0] = *state.rot_world_body.to_rotation_matrix().matrix();
        self.pos_world[0] = state.pos_world_m;
        self.v[0] = state.twist_body;
        self.c[0] = Vector6::zeros();
        for leg in 0..NUM_LEGS {
            let o = leg * JOINTS_PER_LEG;
            self.propagate_link::<0>(model, state, o);
            self.propagate_link::<1>(model, state, o + 1);
            self.propagate_link::<1>(model, state, o + 2);
        }
    }

    /// One link of [`Self::propagate_kinematics`], joint axis `AX`.
    #[inline(always)]
    fn propagate_link<const AX: usize>(&mut self, model: &Model, state: &State, k: usize) {
        let i = k + 1;
        let link = &model.links[k];
        debug_assert_eq!(link.axis.index(), AX);
        let p = link.parent;
        let qd = state.qd_rad_s[k];
        let xup = &self.xup[i];
        let (c, s) = self.cos_sin[i];
        let rp = self.rot_world[p];
        // rot_world[p] * E^T: column j is the combination of rot_world[p]'s columns by row j of
        // E, whose zero entries are skipped.
        let e = &xup.e;
        let (c0, c1, c2) = (rp.column(0), rp.column(1), rp.column(2));
        self.rot_world[i] = if AX == 0 {
            Matrix3::from_columns(&[
                c0 * e[(0, 0)],
                c1 * e[(1, 1)] + c2 * e[(1, 2)],
                c1 * e[(2, 1)] + c2 * e[(2, 2)],
            ])
        } else {
            Matrix3::from_columns(&[
                c0 * e[(0, 0)] + c2 * e[(0, 2)],
                c1 * e[(1, 1)],
                c0 * e[(2, 0)] + c2 * e[(2, 2)],
            ])
        };
        self.pos_world[i] = self.pos_world[p] + rp * xup.r;
        let vp = self.v[p];
        let mut v = rev_apply_motion::<AX>(c, s, &link.tree_diag, &link.tree.r, &vp);
        v[AX] += qd;
        self.v[i] = v;
        self.c[i] = cross_motion_axis(&v, AX, qd);
        let mut vr = diag_apply_motion(&link.rotor_tree_diag, &link.rotor_tree.r, &vp);
        let wr = link.gear_ratio * qd;
        vr[AX] += wr;
        self.v_rot[i] = vr;
        self.c_rot[i] = cross_motion_axis(&vr, AX, wr);
    }

    /// True when `xup` and `cos_sin` were computed for exactly these joint angles (bit for bit):
    /// the long step's loss solve and the next step's first stage share them.
    #[inline(always)]
    fn transforms_are_for(&self, q: &JointVec) -> bool {
        q.iter()
            .zip(self.transforms_q.iter())
            .all(|(a, b)| a.to_bits() == b.to_bits())
    }

    /// `xup` and `cos_sin` of body `i` (link `link`) at joint angle `q`.
    #[inline(always)]
    fn update_transform(&mut self, link: &crate::model::LinkModel, i: usize, q: f64) {
        let (sin_q, cos_q) = q.sin_cos();
        self.set_transform(link, i, cos_q, sin_q);
    }

    /// `xup` and `cos_sin` of body `i` (link `link`) from the joint angle's cosine and sine.
    #[inline(always)]
    fn set_transform(&mut self, link: &crate::model::LinkModel, i: usize, cos_q: f64, sin_q: f64) {
        self.cos_sin[i] = (cos_q, sin_q);
        // The tree rotation is a signed diagonal: scale the columns.
        let mut e = link.axis.rotation_cs(cos_q, sin_q);
        for c in 0..3 {
            e.column_mut(c).scale_mut(link.tree_diag[c]);
        }
        self.xup[i] = Xform::new(e, link.tree.r);
    }

    /// The joint transforms only (`xup` and the joint angles' cosines and sines), for
    /// [`Self::joint_impulse_response`]; nothing when they are already for these angles.
    #[inline(always)]
    pub fn update_transforms(&mut self, model: &Model, state: &State) {
        if self.transforms_are_for(&state.q_rad) {
            return;
        }
        for (k, link) in model.links.iter().enumerate() {
            self.update_transform(link, k + 1, state.q_rad[k]);
        }
        self.transforms_q = state.q_rad;
    }

    /// Clears the external forces.
    pub fn clear_forces(&mut self) {
        self.f_ext.iter_mut().for_each(|f| f.fill(0.0));
    }

    /// Adds a force `force_world` (N) applied at `point_world` (m) to body `body`.
    #[inline]
    pub fn add_point_force(
        &mut self,
        body: usize,
        point_world: &Vector3<f64>,
        force_world: &Vector3<f64>,
    ) {
        let rt = self.rot_world[body].transpose();
        let f = rt * force_world;
        let r = rt * (point_world - self.pos_world[body]);
        self.f_ext[body] += join(&r.cross(&f), &f);
    }

    /// World position and velocity of a point fixed on a body at `offset` (body frame).
    #[inline]
    pub fn point_world(&self, body: usize, offset: &Vector3<f64>) -> (Vector3<f64>, Vector3<f64>) {
        (
            self.point_pos_world(body, offset),
            self.point_vel_world(body, offset),
        )
    }

    /// World position of a point fixed on a body at `offset` (body frame), m.
    #[inline]
    pub fn point_pos_world(&self, body: usize, offset: &Vector3<f64>) -> Vector3<f64> {
        self.pos_world[body] + self.rot_world[body] * offset
    }

    /// World velocity of a point fixed on a body at `offset` (body frame), m/s.
    #[inline]
    pub fn point_vel_world(&self, body: usize, offset: &Vector3<f64>) -> Vector3<f64> {
        let v = self.v[body];
        self.rot_world[body] * (lin(&v) + ang(&v).cross(offset))
    }

    /// Articulated-body forward dynamics. Needs `update_kinematics` and the external forces of
    /// this state. `tau` are the joint torques, `gravity_world` the gravity acceleration, m/s^2.
    #[inline(always)]
    pub fn aba(&mut self, model: &Model, tau: &JointVec, gravity_world: &Vector3<f64>) -> Accel {
        self.aba_generic(model, tau, gravity_world)
    }

    /// [`Self::aba`] for the adaptive mode's long steps: the same recursion, with the trunk's 6x6
    /// solve by [`spd_solve6`] instead of nalgebra's Cholesky and the per-link work specialised
    /// (see [`Self::articulated_pass`]). The same result to rounding, cheaper. The fixed steps
    /// keep [`Self::aba`], bitwise as before.
    #[inline(always)]
    pub fn aba_fast_root(
        &mut self,
        model: &Model,
        tau: &JointVec,
        gravity_world: &Vector3<f64>,
    ) -> Accel {
        self.bias_forces(model);
        let rel = self.articulated_pass::<false>(model, tau, &JointVec::zeros());
        let rt = self.rot_world[0].transpose();
        Accel {
            base: rel.base + join(&Vector3::zeros(), &(rt * gravity_world)),
            qdd: rel.qdd,
        }
    }

    /// The bias forces `v x* I v - f_ext` of the bodies and `v_rot x* I_rot v_rot` of the rotors,
    /// the start of the articulated-body backward pass.
    #[inline(always)]
    fn bias_forces(&mut self, model: &Model) {
        let v0 = self.v[0];
        self.pa[0] = cross_force(&v0, &(model.trunk_inertia * v0)) - self.f_ext[0];
        for (k, link) in model.links.iter().enumerate() {
            let i = k + 1;
            let v = self.v[i];
            self.pa[i] = cross_force(&v, &(link.inertia * v)) - self.f_ext[i];
            let vr = self.v_rot[i];
            self.pa_rot[i] = cross_force(&vr, &link.rotor_inertia_diag.component_mul(&vr));
        }
    }

    /// The backward and forward passes of the articulated-body algorithm for the long steps,
    /// written for the model's fixed layout (every leg an ab/ad joint about x, then hip and knee
    /// about y; checked by `Model::new`) so that each joint axis is a compile-time constant:
    /// - the link transforms act through the two products their joint rotation mixes
    ///   ([`rev_apply_motion`]) and the rotor transforms through their signed diagonal;
    /// - a shank is a leaf, so its articulated inertia is its body inertia, read in place, and
    ///   the thighs and ab/ad links (one child each) get theirs written as `I + child - U U^T/D`
    ///   without a copy of all thirteen first;
    /// - the velocity-product terms `c` are zero on the joint axis, so `Ia c` skips two
    ///   columns and the rotor's `U_rot c_rot` (zero) is left out;
    /// - the shanks' accelerations, needed by no child, are not formed.
    ///
    /// With `IMPULSE` there are no velocity terms, the bias forces start at zero and `extra_d`
    /// adds to each joint's `D`: the solve of [`Self::joint_impulse_response`]. Otherwise `tau`
    /// are the joint torques and the bias forces `pa`, `pa_rot` must be set. Returns the trunk
    /// acceleration relative to free fall (or the twist change) and the joint accelerations.
    #[inline(always)]
    fn articulated_pass<const IMPULSE: bool>(
        &mut self,
        model: &Model,
        tau: &JointVec,
        extra_d: &JointVec,
    ) -> Accel {
        self.ia[0] = model.body_inertia_with_rotors[0];
        if IMPULSE {
            self.pa[0] = Vector6::zeros();
        }
        for leg in (0..NUM_LEGS).rev() {
            let o = leg * JOINTS_PER_LEG;
            self.backward_link::<1, TRANSLATION_Z, TREE_ROTATION_IDENTITY, IMPULSE>(
                model,
                o + 2,
                tau[o + 2],
                extra_d[o + 2],
            );
            self.backward_link::<1, TRANSLATION_Y, TREE_ROTATION_HALF_TURN_Z, IMPULSE>(
                model,
                o + 1,
                tau[o + 1],
                extra_d[o + 1],
            );
            self.backward_link::<0, TRANSLATION_XYZ, TREE_ROTATION_IDENTITY, IMPULSE>(
                model, o, tau[o], extra_d[o],
            );
        }
        let a0 = -spd_solve6(&self.ia[0], &self.pa[0]);
        self.a[0] = a0;
        let mut qdd = JointVec::zeros();
        for leg in 0..NUM_LEGS {
            let o = leg * JOINTS_PER_LEG;
            qdd[o] = self.forward_link::<0, IMPULSE, true>(model, o);
            qdd[o + 1] = self.forward_link::<1, IMPULSE, true>(model, o + 1);
            qdd[o + 2] = self.forward_link::<1, IMPULSE, false>(model, o + 2);
        }
        Accel { base: a0, qdd }
    }

    /// One link of the backward pass of [`Self::articulated_pass`], joint axis `AX`, tree
    /// translation zero outside `TR` (see [`TRANSLATION_XYZ`]), tree rotation `ROT`.
    #[inline(always)]
    fn backward_link<const AX: usize, const TR: u8, const ROT: u8, const IMPULSE: bool>(
        &mut self,
        model: &Model,
        k: usize,
        tau: f64,
        extra_d: f64,
    ) {
        let i = k + 1;
        let link = &model.links[k];
        debug_assert_eq!(link.axis.index(), AX);
        let p = link.parent;
        let leaf = k % JOINTS_PER_LEG == JOINTS_PER_LEG - 1;
        // The parent's index is below the link's: split so that the child's inertia is read
        // while the parent's is written.
        let (ia_lo, ia_hi) = self.ia.split_at_mut(i);
        let ia = if leaf {
            &model.body_inertia_with_rotors[i]
        } else {
            &ia_hi[0]
        };
        let (c, s) = self.cos_sin[i];
        let (t, r) = (&link.tree_diag, &link.tree.r);
        let u_vec: Vector6<f64> = ia.column(AX).into_owned();
        let u_tot = rev_apply_force_transpose::<AX>(c, s, t, r, &u_vec) + link.rotor_u_parent;
        let d = u_vec[AX] + link.rotor_d + if IMPULSE { extra_d } else { 0.0 };
        let inv_d = 1.0 / d;
        let pa_i = if IMPULSE && leaf {
            Vector6::zeros()
        } else {
            self.pa[i]
        };
        let (u, pa_up) = if IMPULSE {
            let u = tau - pa_i[AX];
            (u, rev_apply_force_transpose::<AX>(c, s, t, r, &pa_i))
        } else {
            let ci = &self.c[i];
            let u = tau - pa_i[AX] - link.gear_ratio * self.pa_rot[i][AX] - u_vec.dot(ci);
            let pa_link = pa_i + mat_vec_off_axis::<AX>(ia, ci);
            let pa_rotor = self.pa_rot[i] + link.rotor_inertia_diag.component_mul(&self.c_rot[i]);
            let up = rev_apply_force_transpose::<AX>(c, s, t, r, &pa_link)
                + diag_apply_force_transpose(&link.rotor_tree_diag, &link.rotor_tree.r, &pa_rotor);
            (u, up)
        };
        let pa_child = pa_up + u_tot * (u * inv_d);
        self.u_tot[i] = u_tot;
        self.inv_d[i] = inv_d;
        self.u[i] = u;
        if p == 0 {
            // The trunk's articulated inertia gathers the four legs.
            fold_revolute_child::<TR, ROT>(&mut ia_lo[0], None, ia, AX, c, s, t, r, &u_tot, inv_d);
            self.pa[0] += pa_child;
        } else {
            let base = Some(&model.body_inertia_with_rotors[p]);
            fold_revolute_child::<TR, ROT>(&mut ia_lo[p], base, ia, AX, c, s, t, r, &u_tot, inv_d);
            if IMPULSE {
                self.pa[p] = pa_child;
            } else {
                self.pa[p] += pa_child;
            }
        }
    }

    /// One link of the forward pass of [`Self::articulated_pass`]: returns the joint
    /// acceleration, and stores the link's acceleration when `CHILDREN` need it.
    #[inline(always)]
    fn forward_link<const AX: usize, const IMPULSE: bool, const CHILDREN: bool>(
        &mut self,
        model: &Model,
        k: usize,
    ) -> f64 {
        let i = k + 1;
        let link = &model.links[k];
        let ap = self.a[link.parent];
        let qdd = (self.u[i] - self.u_tot[i].dot(&ap)) * self.inv_d[i];
        if CHILDREN {
            let (c, s) = self.cos_sin[i];
            let mut a = rev_apply_motion::<AX>(c, s, &link.tree_diag, &link.tree.r, &ap);
            if !IMPULSE {
                a += self.c[i];
            }
            a[AX] += qdd;
            self.a[i] = a;
        }
        qdd
    }

    /// [`Self::aba`] on the generic transforms, with nalgebra's Cholesky for the trunk: the
    /// fixed steps' path, kept bitwise as it was.
    #[inline(always)]
    fn aba_generic(
        &mut self,
        model: &Model,
        tau: &JointVec,
        gravity_world: &Vector3<f64>,
    ) -> Accel {
        // Gravity enters as a fictitious acceleration of the trunk, so the recursions below work
        // with accelerations relative to free fall.
        self.ia = model.body_inertia_with_rotors;
        self.bias_forces(model);
        for k in (0..NUM_LINKS).rev() {
            let i = k + 1;
            let link = &model.links[k];
            let p = link.parent;
            // The motion subspaces are unit axes (times the gear ratio for the rotor, whose axis
            // is the joint's): products with them pick a column or an entry.
            let ax = link.axis.index();
            let xup = &self.xup[i];
            let ia = &self.ia[i];
            let u_vec: Vector6<f64> = ia.column(ax).into_owned();
            let u_tot = xup.apply_force_transpose(&u_vec) + link.rotor_u_parent;
            self.u_tot[i] = u_tot;
            let d = u_vec[ax] + link.rotor_d;
            self.d[i] = d;
            let u = tau[k]
                - self.pa[i][ax]
                - link.gear_ratio * self.pa_rot[i][ax]
                - u_vec.dot(&self.c[i])
                - link.rotor_u[ax] * self.c_rot[i][ax];
            self.u[i] = u;
            let inv_d = 1.0 / d;
            let (cos_q, sin_q) = self.cos_sin[i];
            let child =
                inertia_to_parent_revolute(ia, ax, cos_q, sin_q, &link.tree_diag, &link.tree.r);
            let pa_link = self.pa[i] + ia * self.c[i];
            let pa_rotor = self.pa_rot[i] + link.rotor_inertia_diag.component_mul(&self.c_rot[i]);
            let pa_child = xup.apply_force_transpose(&pa_link)
                + link.rotor_tree.apply_force_transpose(&pa_rotor)
                + u_tot * (u * inv_d);
            fold_child(&mut self.ia[p], &child, &u_tot, inv_d);
            self.pa[p] += pa_child;
        }
        let rt = self.rot_world[0].transpose();
        let a_grav = join(&Vector3::zeros(), &(rt * gravity_world));
        let ia0 = self.ia[0];
        let a0_rel = -ia0.cholesky().map_or_else(
            || ia0.lu().solve(&self.pa[0]).unwrap_or_else(Vector6::zeros),
            |ch| ch.solve(&self.pa[0]),
        );
        self.a[0] = a0_rel;
        let mut qdd = JointVec::zeros();
        for (k, link) in model.links.iter().enumerate() {
            let i = k + 1;
            let ap_parent = self.a[link.parent];
            let mut a = self.xup[i].apply_motion(&ap_parent) + self.c[i];
            qdd[k] = (self.u[i] - self.u_tot[i].dot(&ap_parent)) / self.d[i];
            a[link.axis.index()] += qdd[k];
            self.a[i] = a;
        }
        Accel {
            base: a0_rel + a_grav,
            qdd,
        }
    }

    /// Velocity change `du` from the joint impulses `impulse` (N m s) with the extra joint
    /// inertia terms `extra_d`: solves `(H + diag(0, extra_d)) du = [0; impulse]` exactly, by the
    /// articulated-body recursion without velocity terms, gravity or external forces, where an
    /// extra diagonal term of joint `k` adds to that joint's `D`. With `extra_d = h c` and
    /// `impulse = h tau(qd)` this is the linearised backward-Euler step of joint torques
    /// `tau(qd)` of slope `-c`. `base` of the result is the trunk twist change, `qdd` the joint
    /// speed change. Needs `update_kinematics` (for the transforms only).
    #[inline(always)]
    pub fn joint_impulse_response(
        &mut self,
        model: &Model,
        impulse: &JointVec,
        extra_d: &JointVec,
    ) -> Accel {
        self.articulated_pass::<true>(model, impulse, extra_d)
    }

    /// Joint-space mass matrix by the composite-rigid-body algorithm, generalised velocity
    /// `[twist_body; qd]`. Needs `update_kinematics`.
    pub fn crba(&mut self, model: &Model) -> MassMatrix {
        let mut h = MassMatrix::zeros();
        self.ia[0] = model.trunk_inertia;
        for (k, link) in model.links.iter().enumerate() {
            self.ia[k + 1] = link.inertia;
        }
        for link in &model.links {
            self.ia[link.parent] += link.rotor_inertia_parent;
        }
        for k in (0..NUM_LINKS).rev() {
            let i = k + 1;
            let p = model.links[k].parent;
            let child = self.xup[i].inertia_to_parent(&self.ia[i]);
            self.ia[p] += child;
        }
        for k in 0..NUM_LINKS {
            let i = k + 1;
            let link = &model.links[k];
            let s = link.axis.motion();
            let f = self.ia[i] * s;
            h[(6 + k, 6 + k)] = s.dot(&f) + link.rotor_d;
            let mut f = self.xup[i].apply_force_transpose(&f) + link.rotor_u_parent;
            let mut j = link.parent;
            while j > 0 {
                let lj = &model.links[j - 1];
                let val = lj.axis.motion().dot(&f);
                h[(6 + j - 1, 6 + k)] = val;
                h[(6 + k, 6 + j - 1)] = val;
                f = self.xup[j].apply_force_transpose(&f);
                j = lj.parent;
            }
            for r in 0..6 {
                h[(r, 6 + k)] = f[r];
                h[(6 + k, r)] = f[r];
            }
        }
        h.fixed_view_mut::<6, 6>(0, 0).copy_from(&self.ia[0]);
        h
    }

    /// Bias forces `C` (Coriolis, centrifugal, gravity, minus the external forces) by recursive
    /// Newton-Euler with zero acceleration, so that `H * [a_base; qdd] + C = [0; tau]`.
    pub fn rnea_bias(&mut self, model: &Model, gravity_world: &Vector3<f64>) -> DofVec {
        let rt = self.rot_world[0].transpose();
        let a0 = -join(&Vector3::zeros(), &(rt * gravity_world));
        let mut f = [Vector6::zeros(); NUM_BODIES];
        let mut f_rot = [Vector6::zeros(); NUM_BODIES];
        self.a[0] = a0;
        let v0 = self.v[0];
        f[0] = model.trunk_inertia * a0 + cross_force(&v0, &(model.trunk_inertia * v0))
            - self.f_ext[0];
        for (k, link) in model.links.iter().enumerate() {
            let i = k + 1;
            let p = link.parent;
            self.a[i] = self.xup[i].apply_motion(&self.a[p]) + self.c[i];
            let v = self.v[i];
            f[i] = link.inertia * self.a[i] + cross_force(&v, &(link.inertia * v)) - self.f_ext[i];
            let ar = link.rotor_tree.apply_motion(&self.a[p]) + self.c_rot[i];
            let vr = self.v_rot[i];
            f_rot[i] = link.rotor_inertia * ar + cross_force(&vr, &(link.rotor_inertia * vr));
        }
        let mut c = DofVec::zeros();
        for k in (0..NUM_LINKS).rev() {
            let i = k + 1;
            let link = &model.links[k];
            c[6 + k] = link.axis.motion().dot(&f[i]) + link.rotor_s.dot(&f_rot[i]);
            let up = self.xup[i].apply_force_transpose(&f[i])
                + link.rotor_tree.apply_force_transpose(&f_rot[i]);
            f[link.parent] += up;
        }
        c.fixed_rows_mut::<6>(0).copy_from(&f[0]);
        c
    }

    /// Kinetic energy (links and rotors) and potential energy in `gravity_world`, J. Needs
    /// `update_kinematics`.
    pub fn energy(&self, model: &Model, gravity_world: &Vector3<f64>) -> (f64, f64) {
        let v0 = self.v[0];
        let mut ke = 0.5 * v0.dot(&(model.trunk_inertia * v0));
        let mut pe = -model.trunk_mass_kg
            * gravity_world.dot(&(self.pos_world[0] + self.rot_world[0] * model.trunk_com_m));
        for (k, link) in model.links.iter().enumerate() {
            let i = k + 1;
            let v = self.v[i];
            ke += 0.5 * v.dot(&(link.inertia * v));
            let vr = self.v_rot[i];
            ke += 0.5 * vr.dot(&(link.rotor_inertia * vr));
            let com = self.pos_world[i] + self.rot_world[i] * link.com_link_m;
            pe -= link.mass_kg * gravity_world.dot(&com);
            let p = link.parent;
            let rotor = self.pos_world[p] + self.rot_world[p] * link.rotor_tree.r;
            pe -= model.robot.rotors.mass_kg * gravity_world.dot(&rotor);
        }
        (ke, pe)
    }

    /// Centre of mass of the whole robot (links and rotors) in the world, m. Needs
    /// `update_kinematics`.
    pub fn com_world(&self, model: &Model) -> Vector3<f64> {
        let mut m_sum = model.trunk_mass_kg;
        let mut mc =
            (self.pos_world[0] + self.rot_world[0] * model.trunk_com_m) * model.trunk_mass_kg;
        for (k, link) in model.links.iter().enumerate() {
            let i = k + 1;
            mc += (self.pos_world[i] + self.rot_world[i] * link.com_link_m) * link.mass_kg;
            let p = link.parent;
            let mr = model.robot.rotors.mass_kg;
            mc += (self.pos_world[p] + self.rot_world[p] * link.rotor_tree.r) * mr;
            m_sum += link.mass_kg + mr;
        }
        mc / m_sum
    }

    /// Total spatial momentum in world coordinates about the world origin: `[angular; linear]`,
    /// N m s and N s. Needs `update_kinematics`.
    pub fn momentum_world(&self, model: &Model) -> Vector6<f64> {
        let mut h = [Vector6::zeros(); NUM_BODIES];
        h[0] = model.trunk_inertia * self.v[0];
        for (k, link) in model.links.iter().enumerate() {
            h[k + 1] = link.inertia * self.v[k + 1];
            h[link.parent] += link
                .rotor_tree
                .apply_force_transpose(&(link.rotor_inertia * self.v_rot[k + 1]));
        }
        for k in (0..NUM_LINKS).rev() {
            let up = self.xup[k + 1].apply_force_transpose(&h[k + 1]);
            h[model.links[k].parent] += up;
        }
        let r = self.rot_world[0];
        let lin_w = r * lin(&h[0]);
        let ang_w = r * ang(&h[0]) + self.pos_world[0].cross(&lin_w);
        join(&ang_w, &lin_w)
    }

    /// Foot position and velocity of `leg` in the hip frame (trunk axes, origin at the ab/ad
    /// pivot) and the 3x3 Jacobian `d p / d q_leg`, from the model's own chain.
    #[inline]
    pub fn leg_foot_hip(&self, model: &Model, leg: usize) -> FootKinematics {
        let rb = self.rot_world[0];
        let rbt = rb.transpose();
        let shank = 1 + leg * 3 + 2;
        let foot_w = self.pos_world[shank] + self.rot_world[shank] * model.foot_shank_m[leg];
        let p_body = rbt * (foot_w - self.pos_world[0]);
        let pos_hip = p_body - model.abad_pivot_body_m[leg];
        let mut jac = Matrix3::zeros();
        for j in 0..3 {
            let i = 1 + leg * 3 + j;
            let link = &model.links[i - 1];
            let axis_local = ang(&link.axis.motion());
            let axis_body = rbt * (self.rot_world[i] * axis_local);
            let origin_body = rbt * (self.pos_world[i] - self.pos_world[0]);
            jac.set_column(j, &axis_body.cross(&(p_body - origin_body)));
        }
        FootKinematics { pos_hip, jac }
    }
}

/// `a x = b` for a symmetric positive definite 6x6 `a` by an `L D L^T` factorisation written out
/// on the fixed size and inlined (nalgebra's generic Cholesky is a call and several times slower
/// here). `L D L^T` needs no square roots, and the solves multiply by the six reciprocal pivots
/// instead of dividing: the root solve is on the critical path of every evaluation, and a
/// square root or a division costs as much latency as a dozen products. A matrix that is not
/// positive definite falls back to LU, and a singular one gives zero, as the nalgebra path does.
#[inline(always)]
pub fn spd_solve6(a: &Matrix6<f64>, b: &Vector6<f64>) -> Vector6<f64> {
    // l[i][k] = L_ik (unit lower triangular), w[i][k] = L_ik d_k, inv_d[k] = 1 / d_k.
    let mut l = [[0.0f64; 6]; 6];
    let mut w = [[0.0f64; 6]; 6];
    let mut inv_d = [0.0f64; 6];
    for j in 0..6 {
        let mut d = a[(j, j)];
        for (lv, wv) in l[j][..j].iter().zip(&w[j][..j]) {
            d -= lv * wv;
        }
        if d.is_nan() || d <= 0.0 {
            return a.lu().solve(b).unwrap_or_else(Vector6::zeros);
        }
        let inv = 1.0 / d;
        inv_d[j] = inv;
        for i in j + 1..6 {
            let mut s = a[(i, j)];
            for (x, y) in l[i][..j].iter().zip(&w[j][..j]) {
                s -= x * y;
            }
            w[i][j] = s;
            l[i][j] = s * inv;
        }
    }
    let mut y = [0.0f64; 6];
    for i in 0..6 {
        let mut s = b[i];
        for k in 0..i {
            s -= l[i][k] * y[k];
        }
        y[i] = s;
    }
    let mut x = Vector6::zeros();
    for i in (0..6).rev() {
        let mut s = y[i] * inv_d[i];
        for k in i + 1..6 {
            s -= l[k][i] * x[k];
        }
        x[i] = s;
    }
    x
}

/// `parent += child - u_tot u_tot^T / d`, column by column: the articulated inertia a child
/// passes to its parent.
#[inline(always)]
fn fold_child(parent: &mut Matrix6<f64>, child: &Matrix6<f64>, u_tot: &Vector6<f64>, inv_d: f64) {
    let w = u_tot * inv_d;
    for ((pc, cc), wc) in parent
        .data
        .0
        .iter_mut()
        .zip(child.data.0.iter())
        .zip(w.iter())
    {
        for ((pv, cv), ur) in pc.iter_mut().zip(cc.iter()).zip(u_tot.iter()) {
            *pv += cv - wc * ur;
        }
    }
}

/// `m c` for a velocity-product term `c` of a joint about axis `AX`, whose entries `AX` and
/// `AX + 3` are zero (`v x [w e_AX; 0]`): those two columns are skipped.
#[inline(always)]
fn mat_vec_off_axis<const AX: usize>(m: &Matrix6<f64>, c: &Vector6<f64>) -> Vector6<f64> {
    let mut out = Vector6::zeros();
    for (j, col) in m.data.0.iter().enumerate() {
        if j == AX || j == AX + 3 {
            continue;
        }
        for (o, v) in out.iter_mut().zip(col) {
            *o += v * c[j];
        }
    }
    out
}

/// Foot position in the hip frame and its Jacobian.
#[derive(Clone, Copy, Debug)]
pub struct FootKinematics {
    pub pos_hip: Vector3<f64>,
    pub jac: Matrix3<f64>,
}
