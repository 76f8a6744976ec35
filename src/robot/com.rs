//! The whole-body centre of mass (trunk, links and rotors) relative to the trunk origin, from the
//! joint angles. The planner's single rigid body puts all the mass at one point that it also takes
//! as the trunk origin; the legs are most of the Mini Cheetah's mass, so as they move the two part
//! by centimetres. The controller uses this to place the trunk where the planned CoM path puts it.
//!
//! Frames and offsets follow upstream's `buildMiniCheetah` (the description's conventions): the
//! ab/ad link turns about x at its pivot; the thigh frame sits l1 outward, turned by pi about z,
//! and turns about its y; the shank sits l2 below the knee pivot and turns about y. Link CoMs are
//! given for left legs (right legs mirror y, hind legs mirror x for the rotor offsets). A rotor is a
//! point mass of its parent link.
use nalgebra::{Matrix3, Vector3};

use super::description::{front_sign, side_sign, LinkInertia, RobotDescription, NUM_LEGS};

/// Upstream's `withLegSigns`: x flips for hind legs, y for right legs.
fn with_leg_signs(v: [f64; 3], leg: usize) -> Vector3<f64> {
    Vector3::new(front_sign(leg) * v[0], side_sign(leg) * v[1], v[2])
}

/// A link's CoM in its own frame, mirrored for right legs.
fn link_com(link: &LinkInertia, leg: usize) -> Vector3<f64> {
    let c = link.com_link_m;
    Vector3::new(c[0], side_sign(leg) * c[1], c[2])
}

/// Transpose of the coordinate rotation about x by `q` (child to parent coordinates).
fn rot_x_t(q: f64) -> Matrix3<f64> {
    let (s, c) = q.sin_cos();
    Matrix3::new(1.0, 0.0, 0.0, 0.0, c, -s, 0.0, s, c)
}

/// Transpose of the coordinate rotation about y by `q` (child to parent coordinates).
fn rot_y_t(q: f64) -> Matrix3<f64> {
    let (s, c) = q.sin_cos();
    Matrix3::new(c, 0.0, s, 0.0, 1.0, 0.0, -s, 0.0, c)
}

/// One rigid body of a leg in the trunk frame: mass, kg; CoM position, m; orientation (trunk from
/// body); inertia about its CoM in its own axes, kg m^2.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LegBody {
    pub mass_kg: f64,
    pub com_body_m: Vector3<f64>,
    pub rot_body_link: Matrix3<f64>,
    pub inertia_com_kg_m2: Matrix3<f64>,
}

/// A link's inertia about its CoM in its own axes, mirrored in y for right legs.
fn link_inertia(link: &LinkInertia, leg: usize) -> Matrix3<f64> {
    let flip = Matrix3::from_diagonal(&Vector3::new(1.0, side_sign(leg), 1.0));
    flip * Matrix3::from_fn(|r, c| link.inertia_com_kg_m2[r][c]) * flip
}

/// The rigid bodies of one leg: its three links and its three rotors (the ab/ad rotor rides on the
/// trunk, so it does not move with the joints; a rotor's inertia is the description's with the
/// spin axis along z turned onto its joint's axis).
pub fn leg_bodies_body(robot: &RobotDescription, leg: usize, q: &Vector3<f64>) -> [LegBody; 6] {
    leg_bodies_and_joints_body(robot, leg, q).0
}

/// The joints of one leg in the trunk frame: each joint's origin, m, and unit axis.
type LegJoints = [(Vector3<f64>, Vector3<f64>); 3];

/// [`leg_bodies_body`] with the leg's joints (ab/ad about x at its pivot; hip and knee about the
/// thigh's y at the thigh and shank origins).
fn leg_bodies_and_joints_body(
    robot: &RobotDescription,
    leg: usize,
    q: &Vector3<f64>,
) -> ([LegBody; 6], LegJoints) {
    let g = &robot.legs;
    let m_rot = robot.rotors.mass_kg;
    let d = robot.rotors.inertia_diag_kg_m2;
    let rotor_x = Matrix3::from_diagonal(&Vector3::new(d[2], d[1], d[0]));
    let rotor_y = Matrix3::from_diagonal(&Vector3::new(d[0], d[2], d[1]));
    let pivot = Vector3::from(robot.abad_pivot_body_m(leg));
    // Ab/ad link coordinates to trunk coordinates.
    let r_abad = rot_x_t(q[0]);
    // Thigh coordinates to ab/ad coordinates: the half turn about z, then the hip joint.
    let half_turn = Matrix3::from_diagonal(&Vector3::new(-1.0, -1.0, 1.0));
    let r_hip_rotor = r_abad * half_turn;
    let r_thigh = r_hip_rotor * rot_y_t(q[1]);
    let thigh_origin = pivot + r_abad * with_leg_signs([0.0, g.abad_link_m, 0.0], leg);
    // Shank coordinates to thigh coordinates.
    let r_shank = r_thigh * rot_y_t(q[2]);
    let shank_origin = thigh_origin + r_thigh * with_leg_signs([0.0, 0.0, -g.hip_link_m], leg);
    let link = |l: &LinkInertia, origin: Vector3<f64>, rot: Matrix3<f64>| LegBody {
        mass_kg: l.mass_kg,
        com_body_m: origin + rot * link_com(l, leg),
        rot_body_link: rot,
        inertia_com_kg_m2: link_inertia(l, leg),
    };
    let rotor = |pos: Vector3<f64>, rot: Matrix3<f64>, inertia: Matrix3<f64>| LegBody {
        mass_kg: m_rot,
        com_body_m: pos,
        rot_body_link: rot,
        inertia_com_kg_m2: inertia,
    };
    // The hip and knee turn about the y axis of the hip rotor's frame (the thigh's before its
    // joint turns, which leaves y alone).
    let y_thigh = r_hip_rotor * Vector3::y();
    (
        [
            link(&robot.abad_link, pivot, r_abad),
            link(&robot.hip_link, thigh_origin, r_thigh),
            link(&robot.knee_link, shank_origin, r_shank),
            rotor(
                with_leg_signs(g.abad_rotor_body_m, leg),
                Matrix3::identity(),
                rotor_x,
            ),
            rotor(
                pivot + r_abad * with_leg_signs(g.hip_rotor_abad_m, leg),
                r_hip_rotor,
                rotor_y,
            ),
            rotor(
                thigh_origin + r_thigh * with_leg_signs(g.knee_rotor_thigh_m, leg),
                r_thigh,
                rotor_y,
            ),
        ],
        [
            (pivot, Vector3::x()),
            (thigh_origin, y_thigh),
            (shank_origin, y_thigh),
        ],
    )
}

/// The point masses of one leg, (kg, trunk-frame position m): its three links at their CoMs and
/// its three rotors.
pub fn leg_mass_points_body(
    robot: &RobotDescription,
    leg: usize,
    q: &Vector3<f64>,
) -> [(f64, Vector3<f64>); 6] {
    leg_bodies_body(robot, leg, q).map(|b| (b.mass_kg, b.com_body_m))
}

/// Mass (kg) and first mass moment (kg m, trunk frame about the trunk origin) of one leg.
pub fn leg_mass_moment_body(
    robot: &RobotDescription,
    leg: usize,
    q: &Vector3<f64>,
) -> (f64, Vector3<f64>) {
    leg_mass_points_body(robot, leg, q)
        .iter()
        .fold((0.0, Vector3::zeros()), |(m, mm), (mi, pi)| {
            (m + mi, mm + pi * *mi)
        })
}

/// The whole-body CoM in the trunk frame, relative to the trunk origin, m, for joint angles `q`
/// (index leg * 3 + joint).
pub fn com_body_m(robot: &RobotDescription, q: &[f64; 12]) -> Vector3<f64> {
    let mut mass = robot.body.mass_kg;
    let c = robot.body.com_link_m;
    let mut moment = Vector3::new(c[0], c[1], c[2]) * mass;
    for leg in 0..NUM_LEGS {
        let ql = Vector3::new(q[leg * 3], q[leg * 3 + 1], q[leg * 3 + 2]);
        let (m, mm) = leg_mass_moment_body(robot, leg, &ql);
        mass += m;
        moment += mm;
    }
    moment / mass
}

/// The whole robot as one rigid body with its joints locked at `q` (index leg * 3 + joint): mass,
/// kg; CoM relative to the trunk origin, trunk frame, m; inertia about that CoM in trunk axes,
/// kg m^2. This is the inertia the single-rigid-body model has at that posture.
pub fn composite_inertia_body(
    robot: &RobotDescription,
    q: &[f64; 12],
) -> (f64, Vector3<f64>, Matrix3<f64>) {
    let b = &robot.body;
    let trunk = LegBody {
        mass_kg: b.mass_kg,
        com_body_m: Vector3::from(b.com_link_m),
        rot_body_link: Matrix3::identity(),
        inertia_com_kg_m2: Matrix3::from_fn(|r, c| b.inertia_com_kg_m2[r][c]),
    };
    let mut bodies = vec![trunk];
    for leg in 0..NUM_LEGS {
        let ql = Vector3::new(q[leg * 3], q[leg * 3 + 1], q[leg * 3 + 2]);
        bodies.extend(leg_bodies_body(robot, leg, &ql));
    }
    let mass: f64 = bodies.iter().map(|b| b.mass_kg).sum();
    let com = bodies
        .iter()
        .fold(Vector3::zeros(), |acc, b| acc + b.com_body_m * b.mass_kg)
        / mass;
    let mut inertia = Matrix3::zeros();
    for b in &bodies {
        let r = b.com_body_m - com;
        inertia += b.rot_body_link * b.inertia_com_kg_m2 * b.rot_body_link.transpose()
            + b.mass_kg * (Matrix3::identity() * r.dot(&r) - r * r.transpose());
    }
    (mass, com, inertia)
}

/// Mass sums of a set of rigid bodies moving relative to the trunk, trunk frame, about the trunk
/// origin, with the trunk itself at rest: mass, kg; first moment `sum m p`, kg m; linear momentum
/// `sum m v`, kg m/s; angular momentum `sum m p x v + I w` (rotor spin included), N m s; and the
/// second moment `sum R I R^T + m (|p|^2 1 - p p^T)`, kg m^2. Sums of several sets add; the
/// whole robot's centroidal quantities follow from [`MassSums::about_com`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MassSums {
    pub mass_kg: f64,
    pub moment_kg_m: Vector3<f64>,
    pub momentum_kg_m_s: Vector3<f64>,
    pub ang_momentum_n_m_s: Vector3<f64>,
    pub second_moment_kg_m2: Matrix3<f64>,
}

/// The robot's centroidal state relative to its trunk, trunk frame: the CoM from the trunk
/// origin, m; the CoM's velocity from the joints' motion alone (trunk at rest), m/s; the inertia
/// about the CoM with the joints locked, kg m^2; the angular momentum about the CoM from the
/// joints' motion alone, N m s. With the trunk turning at `w` (trunk frame), the whole robot's
/// angular momentum about its CoM is `inertia * w + ang_momentum` and the CoM moves at the trunk
/// origin's velocity plus `w x com + com_vel`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Centroidal {
    pub com_body_m: Vector3<f64>,
    pub com_vel_body_m_s: Vector3<f64>,
    pub inertia_com_kg_m2: Matrix3<f64>,
    pub ang_momentum_n_m_s: Vector3<f64>,
}

impl MassSums {
    pub const ZERO: MassSums = MassSums {
        mass_kg: 0.0,
        moment_kg_m: Vector3::new(0.0, 0.0, 0.0),
        momentum_kg_m_s: Vector3::new(0.0, 0.0, 0.0),
        ang_momentum_n_m_s: Vector3::new(0.0, 0.0, 0.0),
        second_moment_kg_m2: Matrix3::new(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
    };

    /// The trunk's own sums (it carries the ab/ad rotors as bodies of the legs).
    pub fn trunk(robot: &RobotDescription) -> Self {
        let b = &robot.body;
        let mut s = Self::ZERO;
        s.add_body(
            b.mass_kg,
            &Vector3::from(b.com_link_m),
            &Vector3::zeros(),
            &Matrix3::from_fn(|r, c| b.inertia_com_kg_m2[r][c]),
            &Vector3::zeros(),
        );
        s
    }

    /// Adds one body: mass, CoM position and velocity, inertia about its CoM in trunk axes, and
    /// its angular momentum about its CoM.
    #[inline]
    fn add_body(
        &mut self,
        mass_kg: f64,
        p: &Vector3<f64>,
        v: &Vector3<f64>,
        inertia_trunk: &Matrix3<f64>,
        own_ang_momentum: &Vector3<f64>,
    ) {
        self.mass_kg += mass_kg;
        self.moment_kg_m += p * mass_kg;
        self.momentum_kg_m_s += v * mass_kg;
        self.ang_momentum_n_m_s += p.cross(v) * mass_kg + own_ang_momentum;
        self.second_moment_kg_m2 +=
            inertia_trunk + (Matrix3::identity() * p.dot(p) - p * p.transpose()) * mass_kg;
    }

    pub fn add(&mut self, o: &MassSums) {
        self.mass_kg += o.mass_kg;
        self.moment_kg_m += o.moment_kg_m;
        self.momentum_kg_m_s += o.momentum_kg_m_s;
        self.ang_momentum_n_m_s += o.ang_momentum_n_m_s;
        self.second_moment_kg_m2 += o.second_moment_kg_m2;
    }

    /// The sums about the CoM (the parallel-axis and the transport of momentum).
    pub fn about_com(&self) -> Centroidal {
        let m = self.mass_kg;
        let c = self.moment_kg_m / m;
        let cd = self.momentum_kg_m_s / m;
        Centroidal {
            com_body_m: c,
            com_vel_body_m_s: cd,
            inertia_com_kg_m2: self.second_moment_kg_m2
                - (Matrix3::identity() * c.dot(&c) - c * c.transpose()) * m,
            ang_momentum_n_m_s: self.ang_momentum_n_m_s - c.cross(&cd) * m,
        }
    }
}

/// The robot's centroidal state relative to its trunk ([`Centroidal`]) at joint angles `q` moving
/// at `qd` (index leg * 3 + joint): the trunk's sums and every leg's.
pub fn centroidal_body(robot: &RobotDescription, q: &[f64; 12], qd: &[f64; 12]) -> Centroidal {
    let mut sums = MassSums::trunk(robot);
    for leg in 0..NUM_LEGS {
        let at = |v: &[f64; 12]| Vector3::new(v[leg * 3], v[leg * 3 + 1], v[leg * 3 + 2]);
        sums.add(&leg_mass_sums(robot, leg, &at(q), &at(qd)));
    }
    sums.about_com()
}

impl Centroidal {
    /// The whole robot's angular momentum about its CoM, world, N m s, with the trunk at attitude
    /// `rot_world_body` turning at `omega_body_rad_s` (trunk frame): what the ground's forces
    /// change in stance and what is conserved in flight.
    pub fn ang_momentum_world(
        &self,
        rot_world_body: &Matrix3<f64>,
        omega_body_rad_s: &Vector3<f64>,
    ) -> Vector3<f64> {
        rot_world_body * (self.inertia_com_kg_m2 * omega_body_rad_s + self.ang_momentum_n_m_s)
    }
}

/// Which of a leg's bodies ([`leg_bodies_body`]'s order: ab/ad, thigh, shank links, then the
/// ab/ad, hip and knee rotors) each joint (ab/ad, hip, knee) carries.
const CARRIED: [[bool; 6]; 3] = [
    [true, true, true, false, true, true],
    [false, true, true, false, false, true],
    [false, false, true, false, false, false],
];

/// The velocity of body `i`'s CoM and its angular velocity relative to the trunk (trunk frame)
/// from the joints that carry it (`axis x (p - origin) qd`, `axis qd`); a rotor's spin is apart.
fn relative_twist(
    joints: &LegJoints,
    i: usize,
    b: &LegBody,
    qd: &Vector3<f64>,
) -> (Vector3<f64>, Vector3<f64>) {
    let (mut v, mut w) = (Vector3::zeros(), Vector3::zeros());
    for (j, (origin, axis)) in joints.iter().enumerate() {
        if CARRIED[j][i] {
            v += axis.cross(&(b.com_body_m - origin)) * qd[j];
            w += axis * qd[j];
        }
    }
    (v, w)
}

/// The mass sums of one leg's links and rotors at joint angles `q` moving at `qd` (trunk at rest):
/// each body moves by the joints that carry it (`axis x (p - origin) qd`) and turns with them,
/// and each rotor spins at `gear * qd` about its joint's axis on top of its parent link's rate.
pub fn leg_mass_sums(
    robot: &RobotDescription,
    leg: usize,
    q: &Vector3<f64>,
    qd: &Vector3<f64>,
) -> MassSums {
    let (bodies, joints) = leg_bodies_and_joints_body(robot, leg, q);
    let gear = robot.rotors.gear_ratio;
    let spin_inertia = robot.rotors.inertia_diag_kg_m2[2];
    let mut s = MassSums::ZERO;
    for (i, b) in bodies.iter().enumerate() {
        let (v, w) = relative_twist(&joints, i, b, qd);
        // Bodies 3, 4, 5 are the rotors of joints 0, 1, 2.
        let spin = if i >= 3 {
            joints[i - 3].1 * (gear[i - 3] * qd[i - 3] * spin_inertia)
        } else {
            Vector3::zeros()
        };
        let inertia = b.rot_body_link * b.inertia_com_kg_m2 * b.rot_body_link.transpose();
        s.add_body(
            b.mass_kg,
            &b.com_body_m,
            &v,
            &inertia,
            &(inertia * w + spin),
        );
    }
    s
}

/// The motion of the trunk and one leg at an instant: the trunk's attitude (world from trunk),
/// its rate and angular acceleration (trunk frame), its origin's acceleration (world), and the
/// leg's joint angles, rates and accelerations.
#[derive(Clone, Copy, Debug)]
pub struct LegMotion {
    pub rot_world_body: Matrix3<f64>,
    pub omega_body_rad_s: Vector3<f64>,
    pub omega_dot_body_rad_s2: Vector3<f64>,
    pub origin_accel_world_m_s2: Vector3<f64>,
    pub q_rad: Vector3<f64>,
    pub qd_rad_s: Vector3<f64>,
    pub qdd_rad_s2: Vector3<f64>,
}

/// Time step of the central differences of the bodies' momenta in [`leg_inverse_dynamics`], s.
const MOMENTUM_DIFF_STEP_S: f64 = 1e-5;

/// The joint torques (ab/ad, hip, knee), N m, that move one leg's links and rotors as `m` says
/// with no force on the foot, against gravity `GRAVITY_M_S2`: the leg's own rigid-body dynamics,
/// which a stance torque `J^T f` leaves out (it treats the leg as massless). By virtual work,
/// `tau_j = sum_i (dp_i/dq_j) . (dP_i/dt - m_i g) + (dtheta_i/dq_j) . dh_i/dt` over the leg's
/// bodies, with `P_i` and `h_i` each body's linear momentum and angular momentum about its CoM in
/// the world (a rotor spins at `gear qd` about its joint's axis: its own joint turns it by `gear`).
/// The momenta's rates are central differences in time of the exact kinematics along the motion
/// (the trunk turning on at its rate and acceleration, the joints at theirs).
pub fn leg_inverse_dynamics(robot: &RobotDescription, leg: usize, m: &LegMotion) -> Vector3<f64> {
    let gear = robot.rotors.gear_ratio;
    let spin_inertia = robot.rotors.inertia_diag_kg_m2[2];
    // Every body's world momenta (relative to the trunk origin's own motion, whose acceleration is
    // added below) at time offset h along the motion.
    let momenta = |h: f64| {
        let q = m.q_rad + m.qd_rad_s * h + m.qdd_rad_s2 * (0.5 * h * h);
        let qd = m.qd_rad_s + m.qdd_rad_s2 * h;
        let w = m.omega_body_rad_s + m.omega_dot_body_rad_s2 * h;
        let turn = m.omega_body_rad_s * h + m.omega_dot_body_rad_s2 * (0.5 * h * h);
        let rot = m.rot_world_body * *nalgebra::Rotation3::new(turn).matrix();
        let (bodies, joints) = leg_bodies_and_joints_body(robot, leg, &q);
        let mut out = [(Vector3::zeros(), Vector3::zeros()); 6];
        for (i, b) in bodies.iter().enumerate() {
            let (v_rel, w_rel) = relative_twist(&joints, i, b, &qd);
            // The body's velocity from the trunk's turning and the joints, less the origin's.
            let v = rot * (w.cross(&b.com_body_m) + v_rel);
            let inertia = rot
                * b.rot_body_link
                * b.inertia_com_kg_m2
                * b.rot_body_link.transpose()
                * rot.transpose();
            let mut h_i = inertia * (rot * (w + w_rel));
            if i >= 3 {
                h_i += rot * joints[i - 3].1 * (gear[i - 3] * qd[i - 3] * spin_inertia);
            }
            out[i] = (v * b.mass_kg, h_i);
        }
        out
    };
    let (plus, minus) = (
        momenta(MOMENTUM_DIFF_STEP_S),
        momenta(-MOMENTUM_DIFF_STEP_S),
    );
    let (bodies, joints) = leg_bodies_and_joints_body(robot, leg, &m.q_rad);
    let rot = m.rot_world_body;
    let field = m.origin_accel_world_m_s2 + Vector3::new(0.0, 0.0, super::GRAVITY_M_S2);
    let mut tau = Vector3::zeros();
    for (i, b) in bodies.iter().enumerate() {
        let dp = (plus[i].0 - minus[i].0) / (2.0 * MOMENTUM_DIFF_STEP_S) + field * b.mass_kg;
        let dh = (plus[i].1 - minus[i].1) / (2.0 * MOMENTUM_DIFF_STEP_S);
        for (j, (origin, axis)) in joints.iter().enumerate() {
            let axis_world = rot * axis;
            if CARRIED[j][i] {
                let lever = rot * axis.cross(&(b.com_body_m - origin));
                tau[j] += lever.dot(&dp) + axis_world.dot(&dh);
            }
            if i == 3 + j {
                tau[j] += gear[j] * axis_world.dot(&dh);
            }
        }
    }
    tau
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::robot::LegKinematics;

    fn robot() -> RobotDescription {
        RobotDescription::builtin("mini-cheetah").unwrap()
    }

    #[test]
    fn the_total_mass_is_the_multibody_mass() {
        let r = robot();
        let mut m = r.body.mass_kg;
        for leg in 0..NUM_LEGS {
            m += leg_mass_moment_body(&r, leg, &Vector3::new(0.1, -0.7, 1.5)).0;
        }
        assert!((m - r.multibody_mass_kg()).abs() < 1e-12, "{m}");
    }

    /// A shank whose mass sits at the foot (a point mass on the shank's axis at l3) must have its
    /// moment at the foot position of the planner's kinematics, which is derived independently
    /// (closed form in the hip frame with the l4 offset at the knee).
    #[test]
    fn a_point_mass_at_the_foot_lies_on_the_kinematic_foot() {
        let mut r = robot();
        let kin = LegKinematics::new(&r);
        for leg in 0..NUM_LEGS {
            for q in [
                Vector3::new(0.0, -0.8, 1.6),
                Vector3::new(0.3, -1.2, 2.1),
                Vector3::new(-0.4, 0.5, 0.9),
            ] {
                // All mass in the shank, at the foot: (0, -l4, -l3) for a left leg in the shank
                // frame (whose y points inward after the half turn).
                r.abad_link.mass_kg = 0.0;
                r.hip_link.mass_kg = 0.0;
                r.rotors.mass_kg = 0.0;
                r.knee_link.mass_kg = 1.0;
                r.knee_link.com_link_m = [0.0, -r.legs.knee_offset_y_m, -r.legs.knee_link_m];
                let (_, moment) = leg_mass_moment_body(&r, leg, &q);
                let foot = Vector3::from(r.abad_pivot_body_m(leg)) + kin.foot_pos_hip(leg, &q);
                assert!(
                    (moment - foot).norm() < 1e-12,
                    "leg {leg} q {q:?}: {moment:?} vs {foot:?}"
                );
            }
        }
    }

    /// The whole robot's momentum about its CoM turns with the trunk (it is `R` times the trunk
    /// frame's), and with the joints still it is the composite inertia times the trunk's rate.
    #[test]
    fn the_centroidal_momentum_turns_with_the_trunk_and_is_i_w_for_still_joints() {
        let r = robot();
        let q: [f64; 12] = std::array::from_fn(|i| [0.1, -0.9, 1.7][i % 3] + 0.01 * i as f64);
        let qd: [f64; 12] = std::array::from_fn(|i| (i as f64 - 5.5) * 0.3);
        let w = Vector3::new(0.4, -1.1, 2.3);
        let rot = nalgebra::Rotation3::from_euler_angles(0.3, -0.5, 1.1);
        let moving = centroidal_body(&r, &q, &qd);
        let body = moving.ang_momentum_world(&Matrix3::identity(), &w);
        let world = moving.ang_momentum_world(rot.matrix(), &w);
        assert!((world - rot * body).norm() < 1e-12, "{world:?} vs {body:?}");
        let (_, com, inertia) = composite_inertia_body(&r, &q);
        let still = centroidal_body(&r, &q, &[0.0; 12]);
        assert!((still.com_body_m - com).norm() < 1e-12);
        let l_still = still.ang_momentum_world(rot.matrix(), &w);
        assert!(
            (l_still - rot * (inertia * w)).norm() < 1e-12,
            "{l_still:?}"
        );
        // The joints' motion matters: the legs' own momentum is not zero at these rates.
        assert!((world - l_still).norm() > 1e-3);
    }

    #[test]
    fn mirrored_legs_give_a_mirrored_com() {
        let r = robot();
        let qs = [0.2, -0.9, 1.7];
        let mut q = [0.0; 12];
        for leg in 0..NUM_LEGS {
            // Left legs mirror the right legs' ab/ad angle.
            q[leg * 3] = side_sign(leg) * qs[0];
            q[leg * 3 + 1] = qs[1];
            q[leg * 3 + 2] = qs[2];
        }
        let c = com_body_m(&r, &q);
        let trunk_y = r.body.com_link_m[1] * r.body.mass_kg / r.multibody_mass_kg();
        assert!((c.y - trunk_y).abs() < 1e-12, "{c:?}");
    }
}
