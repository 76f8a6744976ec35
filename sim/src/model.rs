//! The simulator's own multibody model of the robot, built from a `RobotDescription` the way
//! Cheetah-Software's `buildMiniCheetah` builds its floating-base model: trunk, then per leg an
//! ab/ad link (joint about x), a thigh (frame turned by pi about z, joint about its y) and a shank
//! (joint about y), each joint with a geared rotor that is a body of the parent link. This is
//! deliberately independent of the planner's kinematics in the root crate.
use crate::motor::DriveModel;
use crate::spatial::{spatial_inertia, Xform};
use cheetah_jump::robot::{
    front_sign, side_sign, LinkInertia, RobotDescription, JOINTS_PER_LEG, NUM_LEGS,
};
use nalgebra::{Matrix3, Matrix6, Vector3, Vector6};

/// Moving links (3 per leg).
pub const NUM_LINKS: usize = NUM_LEGS * JOINTS_PER_LEG;
/// Bodies: the trunk (index 0) and the links (index 1 + leg * 3 + joint).
pub const NUM_BODIES: usize = NUM_LINKS + 1;
/// Degrees of freedom: 6 for the floating trunk, 12 joints.
pub const NUM_DOF: usize = 6 + NUM_LINKS;
/// Contact points: 4 feet, 4 knees, 8 trunk corners.
pub const NUM_POINTS: usize = 16;

/// Axis of a revolute joint in its own frame.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Axis {
    X,
    Y,
}

impl Axis {
    /// The joint's motion subspace `[axis; 0]`.
    #[inline]
    pub fn motion(self) -> Vector6<f64> {
        match self {
            Axis::X => Vector6::new(1.0, 0.0, 0.0, 0.0, 0.0, 0.0),
            Axis::Y => Vector6::new(0.0, 1.0, 0.0, 0.0, 0.0, 0.0),
        }
    }

    /// Coordinate rotation of the joint at angle `q`.
    #[inline]
    pub fn rotation(self, q: f64) -> Matrix3<f64> {
        match self {
            Axis::X => crate::spatial::rot_x(q),
            Axis::Y => crate::spatial::rot_y(q),
        }
    }

    /// Coordinate rotation of the joint from `(cos q, sin q)`.
    #[inline]
    pub fn rotation_cs(self, c: f64, s: f64) -> Matrix3<f64> {
        match self {
            Axis::X => Matrix3::new(1.0, 0.0, 0.0, 0.0, c, s, 0.0, -s, c),
            Axis::Y => Matrix3::new(c, 0.0, -s, 0.0, 1.0, 0.0, s, 0.0, c),
        }
    }

    /// Index of the axis in a spatial vector.
    #[inline]
    pub fn index(self) -> usize {
        match self {
            Axis::X => 0,
            Axis::Y => 1,
        }
    }
}

/// One link of a leg with its joint and the joint's rotor.
#[derive(Clone, Debug)]
pub struct LinkModel {
    /// Parent body index (0 = trunk).
    pub parent: usize,
    /// Parent frame to the joint frame at q = 0.
    pub tree: Xform,
    /// Diagonal of `tree.e` (every tree rotation of the model is a signed diagonal).
    pub tree_diag: Vector3<f64>,
    pub axis: Axis,
    /// Spatial inertia in the link frame.
    pub inertia: Matrix6<f64>,
    pub mass_kg: f64,
    pub com_link_m: Vector3<f64>,
    /// Parent frame to the rotor frame (the rotor is a body of the parent link).
    pub rotor_tree: Xform,
    /// Diagonal of `rotor_tree.e` (a signed diagonal too).
    pub rotor_tree_diag: Vector3<f64>,
    /// Rotor spatial inertia in the rotor frame (axisymmetric about its spin axis, so constant in
    /// the parent frame whatever the rotor angle).
    pub rotor_inertia: Matrix6<f64>,
    /// Its diagonal: the rotor's centre of mass is its frame origin and its axes are principal,
    /// so the spatial inertia is diagonal and the hot loop multiplies by this.
    pub rotor_inertia_diag: Vector6<f64>,
    /// Rotor motion subspace: `gear_ratio * [spin axis; 0]`.
    pub rotor_s: Vector6<f64>,
    pub gear_ratio: f64,
    /// Precomputed `Xrot^T Irot Xrot` (rotor inertia in parent coordinates).
    pub rotor_inertia_parent: Matrix6<f64>,
    /// Precomputed `Irot Srot`.
    pub rotor_u: Vector6<f64>,
    /// Precomputed `Xrot^T Irot Srot`.
    pub rotor_u_parent: Vector6<f64>,
    /// Precomputed `Srot^T Irot Srot` (the reflected rotor inertia, gear^2 I_spin).
    pub rotor_d: f64,
}

/// What a contact point belongs to.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PointKind {
    Foot(usize),
    Knee(usize),
    /// Trunk corner 0..8 (bit 0: +x, bit 1: +y, bit 2: +z).
    Corner(usize),
}

/// A contact point fixed on a body.
#[derive(Clone, Copy, Debug)]
pub struct PointDef {
    pub body: usize,
    pub offset_m: Vector3<f64>,
    pub radius_m: f64,
    pub kind: PointKind,
}

/// The multibody model.
#[derive(Clone, Debug)]
pub struct Model {
    pub robot: RobotDescription,
    pub trunk_inertia: Matrix6<f64>,
    /// Spatial inertia of each body (0 = trunk) with the rotors it carries added, own frame:
    /// the constant start of the articulated inertias.
    pub body_inertia_with_rotors: [Matrix6<f64>; NUM_BODIES],
    pub trunk_mass_kg: f64,
    pub trunk_com_m: Vector3<f64>,
    pub links: Vec<LinkModel>,
    pub points: [PointDef; NUM_POINTS],
    /// Ab/ad pivot of each leg in the trunk frame (origin of the hip frame of the leg law).
    pub abad_pivot_body_m: [Vector3<f64>; NUM_LEGS],
    /// Foot in the shank frame of each leg.
    pub foot_shank_m: [Vector3<f64>; NUM_LEGS],
    pub total_mass_kg: f64,
    /// The drive of each joint (0 ab/ad, 1 hip, 2 knee) for the long steps' motor law.
    pub drives: [DriveModel; JOINTS_PER_LEG],
    /// Bound on the distance of any contact point's surface (radius included) from the trunk
    /// origin, whatever the joint angles, m: the broad phase of the box contacts.
    pub reach_m: f64,
}

/// A turn by pi about z, exact (no 1e-16 off-diagonal terms from sin(pi)), so that the tree
/// rotations are signed diagonals for the fast inertia transform.
fn half_turn_z() -> Matrix3<f64> {
    Matrix3::from_diagonal(&Vector3::new(-1.0, -1.0, 1.0))
}

/// Upstream's `withLegSigns`: x flips for hind legs, y for right legs.
fn with_leg_signs(v: [f64; 3], leg: usize) -> Vector3<f64> {
    Vector3::new(front_sign(leg) * v[0], side_sign(leg) * v[1], v[2])
}

/// Link inertia, mirrored through the x-z plane for right legs (upstream `flipAlongAxis(Y)`).
fn link_inertia(link: &LinkInertia, side: f64) -> (Matrix6<f64>, Vector3<f64>) {
    let c = Vector3::new(
        link.com_link_m[0],
        side * link.com_link_m[1],
        link.com_link_m[2],
    );
    let flip = Matrix3::from_diagonal(&Vector3::new(1.0, side, 1.0));
    let i = Matrix3::from_fn(|r, col| link.inertia_com_kg_m2[r][col]);
    let i = flip * i * flip;
    (spatial_inertia(link.mass_kg, &c, &i), c)
}

impl Model {
    pub fn new(robot: &RobotDescription) -> Self {
        let r = robot;
        let g = &r.legs;
        let rot = &r.rotors;
        let d = rot.inertia_diag_kg_m2;
        let rotor_i = |axis: Axis| -> Matrix6<f64> {
            // The description gives the rotor inertia with the spin axis along z.
            let diag = match axis {
                Axis::X => Vector3::new(d[2], d[1], d[0]),
                Axis::Y => Vector3::new(d[0], d[2], d[1]),
            };
            spatial_inertia(
                rot.mass_kg,
                &Vector3::zeros(),
                &Matrix3::from_diagonal(&diag),
            )
        };
        let mut links = Vec::with_capacity(NUM_LINKS);
        let mut abad_pivot = [Vector3::zeros(); NUM_LEGS];
        let mut foot = [Vector3::zeros(); NUM_LEGS];
        for leg in 0..NUM_LEGS {
            let s = side_sign(leg);
            let base = links.len();
            abad_pivot[leg] = Vector3::from(r.abad_pivot_body_m(leg));
            // Right-hand frames turned by pi about z have their y pointing inward on the left
            // side; the knee offset l4 is outward, hence the minus sign.
            foot[leg] = Vector3::new(0.0, -s * g.knee_offset_y_m, -g.knee_link_m);
            let specs: [(usize, Xform, Axis, &LinkInertia, Xform); 3] = [
                (
                    0,
                    Xform::new(Matrix3::identity(), abad_pivot[leg]),
                    Axis::X,
                    &r.abad_link,
                    Xform::new(
                        Matrix3::identity(),
                        with_leg_signs(g.abad_rotor_body_m, leg),
                    ),
                ),
                (
                    base + 1,
                    Xform::new(
                        half_turn_z(),
                        with_leg_signs([0.0, g.abad_link_m, 0.0], leg),
                    ),
                    Axis::Y,
                    &r.hip_link,
                    Xform::new(half_turn_z(), with_leg_signs(g.hip_rotor_abad_m, leg)),
                ),
                (
                    base + 2,
                    Xform::new(
                        Matrix3::identity(),
                        with_leg_signs([0.0, 0.0, -g.hip_link_m], leg),
                    ),
                    Axis::Y,
                    &r.knee_link,
                    Xform::new(
                        Matrix3::identity(),
                        with_leg_signs(g.knee_rotor_thigh_m, leg),
                    ),
                ),
            ];
            for (j, (parent, tree, axis, inertia, rotor_tree)) in specs.into_iter().enumerate() {
                let (i6, com) = link_inertia(inertia, s);
                let irot = rotor_i(axis);
                let gear = rot.gear_ratio[j];
                let srot = axis.motion() * gear;
                let xr = rotor_tree.to_matrix();
                let urot = irot * srot;
                let tree_diag = tree.e.diagonal();
                let rotor_tree_diag = rotor_tree.e.diagonal();
                assert!(
                    (tree.e - Matrix3::from_diagonal(&tree_diag)).norm() == 0.0
                        && (rotor_tree.e - Matrix3::from_diagonal(&rotor_tree_diag)).norm() == 0.0,
                    "tree rotations must be signed diagonals"
                );
                links.push(LinkModel {
                    parent,
                    tree,
                    tree_diag,
                    axis,
                    inertia: i6,
                    mass_kg: inertia.mass_kg,
                    com_link_m: com,
                    rotor_tree,
                    rotor_tree_diag,
                    rotor_inertia: irot,
                    rotor_inertia_diag: irot.diagonal(),
                    rotor_s: srot,
                    gear_ratio: gear,
                    rotor_inertia_parent: xr.transpose() * irot * xr,
                    rotor_u: urot,
                    rotor_u_parent: xr.transpose() * urot,
                    rotor_d: srot.dot(&urot),
                });
                debug_assert!((irot - Matrix6::from_diagonal(&irot.diagonal())).norm() == 0.0);
            }
        }
        // The fast paths of the dynamics rely on this layout: per leg an ab/ad joint about x on
        // the trunk, then the hip and the knee about y, each on the previous link.
        for (k, l) in links.iter().enumerate() {
            let j = k % JOINTS_PER_LEG;
            let axis = if j == 0 { Axis::X } else { Axis::Y };
            let parent = if j == 0 { 0 } else { k };
            assert!(l.axis == axis && l.parent == parent, "leg layout");
            // The thigh sits along y of the ab/ad frame and the knee along z of the thigh's.
            let r = l.tree.r;
            assert!(j != 1 || (r.x == 0.0 && r.z == 0.0), "thigh offset along y");
            assert!(j != 2 || (r.x == 0.0 && r.y == 0.0), "knee offset along z");
            let half_turn = Vector3::new(-1.0, -1.0, 1.0);
            let rot = if j == 1 {
                half_turn
            } else {
                Vector3::new(1.0, 1.0, 1.0)
            };
            assert!(
                l.tree_diag == rot,
                "tree rotations: a half turn about z at the hip only"
            );
        }
        let mut points = [PointDef {
            body: 0,
            offset_m: Vector3::zeros(),
            radius_m: 0.0,
            kind: PointKind::Corner(0),
        }; NUM_POINTS];
        for leg in 0..NUM_LEGS {
            let shank = 1 + leg * JOINTS_PER_LEG + 2;
            points[leg] = PointDef {
                body: shank,
                offset_m: foot[leg],
                radius_m: g.foot_radius_m,
                kind: PointKind::Foot(leg),
            };
            points[NUM_LEGS + leg] = PointDef {
                body: shank,
                offset_m: Vector3::zeros(),
                radius_m: 0.0,
                kind: PointKind::Knee(leg),
            };
        }
        let half = Vector3::from(r.body_size_m) * 0.5;
        for k in 0..8 {
            let sx = if k & 1 != 0 { 1.0 } else { -1.0 };
            let sy = if k & 2 != 0 { 1.0 } else { -1.0 };
            let sz = if k & 4 != 0 { 1.0 } else { -1.0 };
            points[2 * NUM_LEGS + k] = PointDef {
                body: 0,
                offset_m: Vector3::new(sx * half.x, sy * half.y, sz * half.z),
                radius_m: 0.0,
                kind: PointKind::Corner(k),
            };
        }
        let i_body = Matrix3::from_fn(|a, b| r.body.inertia_com_kg_m2[a][b]);
        let trunk_com = Vector3::from(r.body.com_link_m);
        let trunk_inertia = spatial_inertia(r.body.mass_kg, &trunk_com, &i_body);
        let mut with_rotors = [Matrix6::zeros(); NUM_BODIES];
        with_rotors[0] = trunk_inertia;
        for (k, l) in links.iter().enumerate() {
            with_rotors[k + 1] += l.inertia;
            with_rotors[l.parent] += l.rotor_inertia_parent;
        }
        let reach_m = reach(&links, &points);
        Self {
            robot: r.clone(),
            trunk_inertia,
            body_inertia_with_rotors: with_rotors,
            trunk_mass_kg: r.body.mass_kg,
            trunk_com_m: trunk_com,
            links,
            points,
            abad_pivot_body_m: abad_pivot,
            foot_shank_m: foot,
            total_mass_kg: r.multibody_mass_kg(),
            drives: [0, 1, 2].map(|j| DriveModel::new(r, j)),
            reach_m,
        }
    }
}

/// A bound on `|point - trunk origin| + radius` over all contact points and joint angles: along
/// each chain the distance grows at most by the length of each joint-to-joint offset (rotations
/// keep lengths), so the sum of the offsets bounds it.
fn reach(links: &[LinkModel], points: &[PointDef; NUM_POINTS]) -> f64 {
    points
        .iter()
        .map(|p| {
            let mut d = p.offset_m.norm() + p.radius_m;
            let mut b = p.body;
            while b > 0 {
                let link = &links[b - 1];
                d += link.tree.r.norm();
                b = link.parent;
            }
            d
        })
        .fold(0.0, f64::max)
}
