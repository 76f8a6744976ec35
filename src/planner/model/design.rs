//! The design vectors DE searches: each is one table of named components (unit in the name), from
//! which `design_vector!` makes the struct the model decodes into, the names the trajectory file
//! carries and the bounds, so that a new design variable is one new line and one new bound, both
//! checked by the compiler. The bounds themselves, from the robot and the motion, are here too.
use super::{JumpProblem, F_Z_MIN_N};
use crate::planner::task::{MotionPlane, Takeoff};
use crate::robot::GRAVITY_M_S2;

/// Makes a design-vector struct generic over its component type: `Name<f64>` (the default) is a
/// decoded vector, `Name<(f64, f64)>` its bounds (lower, upper). The names are the field names; a
/// component written `field / flips: other` is named `other` in [`DesignKind::Flip`] vectors
/// (the same slot holding another quantity there).
macro_rules! design_vector {
    (
        $(#[$meta:meta])*
        pub struct $name:ident {
            $( $(#[$fmeta:meta])* $field:ident $(/ flips: $flip:ident)?, )+
        }
    ) => {
        $(#[$meta])*
        #[derive(Clone, Copy, Debug, Default, PartialEq)]
        pub struct $name<T = f64> {
            $( $(#[$fmeta])* pub $field: T, )+
        }

        impl<T: Copy> $name<T> {
            /// The components of `x` by name, or `None` when `x` has not exactly as many as
            /// the table.
            #[inline]
            pub fn from_slice(x: &[T]) -> Option<Self> {
                let &[$($field),+] = x else {
                    return None;
                };
                Some(Self { $($field),+ })
            }

            /// The components in the order of the vector.
            pub fn to_vec(&self) -> Vec<T> {
                vec![$(self.$field),+]
            }
        }

        impl $name<f64> {
            /// The names of the components, in the order of the vector.
            pub const NAMES: &'static [&'static str] = &[$(stringify!($field)),+];
            /// Number of components.
            pub const LEN: usize = Self::NAMES.len();
            /// The names in a flip's vector.
            pub const FLIP_NAMES: &'static [&'static str] =
                &[$(design_vector!(@flip_name $($flip)?, $field)),+];
        }

        impl $name<(f64, f64)> {
            /// The lower bounds, in the order of the vector.
            pub fn lower(&self) -> Vec<f64> {
                vec![$(self.$field.0),+]
            }
            /// The upper bounds, in the order of the vector.
            pub fn upper(&self) -> Vec<f64> {
                vec![$(self.$field.1),+]
            }
        }
    };
    (@flip_name $flip:ident, $field:ident) => {
        stringify!($flip)
    };
    (@flip_name , $field:ident) => {
        stringify!($field)
    };
}

design_vector! {
    /// The design of the planar motions (sagittal and lateral, [`Takeoff::LastPair`]): the state
    /// at the end of the four-feet phase (t1) and at takeoff, the takeoff force of the pair that
    /// pushes last, and the posture. `s` is the coordinate along the travel axis, `theta` the
    /// planar angle.
    pub struct PlanarDesign {
        four_feet_duration_s,
        two_feet_duration_s,
        s_t1_m,
        z_t1_m,
        /// Jumps: the planar angle at t1, rad. Flips: the fraction theta_t1 / (omega_t1 t1), in
        /// [0, 2/3]: [1/3, 2/3] where the linear moment from rest keeps its sense, below 1/3 where
        /// it begins against the turn and the body swings back to level by t1 at 0
        /// (docs/formulation.md).
        theta_t1_rad / flips: theta_t1_over_omega_t1_t1,
        vs_t1_m_s,
        vz_t1_m_s,
        omega_t1_rad_s,
        s_takeoff_m,
        z_takeoff_m,
        vz_takeoff_m_s,
        fz_takeoff_pair_n,
        /// Horizontal over vertical pair force at takeoff.
        friction_ratio_takeoff,
        /// How far the swing legs fold toward the tucked posture, 0 to 1.
        tuck,
        start_height_m,
        foot_offset_last_pair_m,
        foot_offset_first_pair_m,
    }
}

design_vector! {
    /// The design of the jumps that take off from all four feet ([`Takeoff::AllFeet`]): 12
    /// components, as many as the paper's vector.
    pub struct AllFeetDesign {
        four_feet_duration_s,
        s_takeoff_m,
        z_takeoff_m,
        theta_takeoff_rad,
        vz_takeoff_m_s,
        /// The whole body's vertical force at takeoff, N.
        fz_takeoff_n,
        friction_ratio_takeoff,
        /// The last pair's share of the vertical force at takeoff, 0 to 1.
        last_pair_share_takeoff,
        tuck,
        start_height_m,
        foot_offset_last_pair_m,
        foot_offset_first_pair_m,
    }
}

design_vector! {
    /// The design of the yaw spin (one four-feet push, no travel).
    pub struct YawDesign {
        four_feet_duration_s,
        z_takeoff_m,
        vz_takeoff_m_s,
        yaw_takeoff_rad,
        tuck,
        start_height_m,
    }
}

/// Which design vector a problem searches.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DesignKind {
    /// [`PlanarDesign`], a jump.
    Planar,
    /// [`PlanarDesign`] with the angle at t1 as a fraction ([`PlanarDesign::FLIP_NAMES`]).
    Flip,
    /// [`AllFeetDesign`].
    AllFeet,
    /// [`YawDesign`].
    Yaw,
}

impl DesignKind {
    /// The design of a motion in `plane`, a flip or not, taking off as `takeoff`.
    pub fn of(plane: MotionPlane, flip: bool, takeoff: Takeoff) -> Self {
        if plane == MotionPlane::Yaw {
            DesignKind::Yaw
        } else if takeoff == Takeoff::AllFeet {
            DesignKind::AllFeet
        } else if flip {
            DesignKind::Flip
        } else {
            DesignKind::Planar
        }
    }

    /// The names of the components, in the order of the vector.
    pub fn names(self) -> &'static [&'static str] {
        match self {
            DesignKind::Planar => PlanarDesign::NAMES,
            DesignKind::Flip => PlanarDesign::FLIP_NAMES,
            DesignKind::AllFeet => AllFeetDesign::NAMES,
            DesignKind::Yaw => YawDesign::NAMES,
        }
    }
}

impl JumpProblem {
    /// Bounds of every design variable from the robot and the motion (see docs/formulation.md).
    pub(super) fn set_bounds(&mut self, dir: f64) {
        let l = self.kin.l2_m + self.kin.l3_m;
        let (h_lo, h_hi) = self.start_height_range_m;
        let h0 = h_lo;
        let vmax = self.v_max_m_s;
        let mg = self.mass_kg * GRAVITY_M_S2;
        let flip = self.task.motion.is_flip();
        let rdir = self.theta_target_rad.signum();
        let dur = (0.05, 0.4);
        self.names = self.design.names();
        if self.design == DesignKind::Yaw {
            let yaw_lim = 0.5;
            let yaw = if rdir >= 0.0 {
                (0.0, yaw_lim)
            } else {
                (-yaw_lim, 0.0)
            };
            let b = YawDesign {
                four_feet_duration_s: dur,
                z_takeoff_m: (h_hi, 0.95 * l),
                vz_takeoff_m_s: (0.3, vmax),
                yaw_takeoff_rad: yaw,
                tuck: (0.0, 1.0),
                start_height_m: (h_lo, h_hi),
            };
            (self.lower, self.upper) = (b.lower(), b.upper());
            return;
        }
        let signed = |d: f64, lo: f64, hi: f64| if d >= 0.0 { (lo, hi) } else { (-hi, -lo) };
        let s1 = if dir == 0.0 {
            (-0.4 * l, 0.4 * l)
        } else {
            signed(dir, -0.1 * l, 0.4 * l)
        };
        // Flips: the angle at t1 as the fraction theta1 / (omega1 t1) (see `PlanarDesign`); jumps
        // keep the angle itself. A fraction under 1/3 is a counter-swing: the four feet first turn
        // the body against the flip, then with it, back to level or beyond by t1, as upstream's
        // `mc_flip.dat` dips its nose 0.12 rad before its back flip rises. The counter-swing lets
        // the four-feet phase end turning faster at a small angle: with it the back flip is
        // feasible on 7 of 20 seeds and lands 5 (1 and 0 with the fraction at 1/3 or more), and
        // the flips land 58 of 67 (51 of 61; docs/controller.md, "Which plans land").
        let th1 = if flip { (0.0, 2.0 / 3.0) } else { (-0.5, 0.5) };
        let vs1 = if dir == 0.0 {
            (-0.5 * vmax, 0.5 * vmax)
        } else {
            signed(dir, -0.5, 0.5 * vmax)
        };
        let om1 = if flip {
            signed(rdir, 0.0, 10.0)
        } else {
            (-4.0, 4.0)
        };
        let s_last = self.stance_s(self.last_pair[0]);
        // Lever of a foot from the CoM across the motion plane's long side.
        let lever = match self.plane {
            MotionPlane::Sagittal => self.robot.legs.abad_pivot_body_m[0],
            _ => self.foot_stance_world[1][1],
        };
        // The start feet stay where the stand leaves them (offsets bounded to zero): the crouch
        // lowers the body over its feet and cannot move one, so a design that places them
        // elsewhere starts its push from a posture the robot is not in. With the offsets free
        // (behind the hips, or outward sideways), the paper robot's seed-1 right flip put its
        // first pair 0.14 m outward and its crouch ended rolled 0.12 rad; the survey landed 130
        // of 159 feasible plans of the nine motions with them free, 151 of 161 with them here
        // (docs/controller.md, "Which plans land"). The offsets stay in the design for a start
        // that can step its feet into place, which the controller does not have.
        let foot_offset = (0.0, 0.0);
        if self.design == DesignKind::AllFeet {
            // The two phases' variables collapse into one push: its duration spans both phases'
            // ranges; the takeoff state is bounded like the four-feet state at t1 (all feet down:
            // legs not straight, the pitch the stroke allows), the CoM along the travel axis like
            // the last pair's takeoff; the takeoff force is the whole body's, shared between the
            // pairs by `last_pair_share_takeoff`.
            let (lo, hi) = signed(dir, -0.15, 0.8 * l + lever);
            let b = AllFeetDesign {
                four_feet_duration_s: (dur.0, dur.1 + dur.1),
                s_takeoff_m: (s_last + lo, s_last + hi),
                z_takeoff_m: (0.5 * l, 0.95 * l),
                theta_takeoff_rad: th1,
                vz_takeoff_m_s: (0.3, vmax),
                fz_takeoff_n: (4.0 * 2.0 * F_Z_MIN_N, mg),
                friction_ratio_takeoff: (-self.mu, self.mu),
                last_pair_share_takeoff: (0.0, 1.0),
                tuck: (0.0, 1.0),
                start_height_m: (h_lo, h_hi),
                foot_offset_last_pair_m: foot_offset,
                foot_offset_first_pair_m: foot_offset,
            };
            (self.lower, self.upper) = (b.lower(), b.upper());
            return;
        }
        let s2 = if flip {
            (s_last - 0.5 * l, s_last + 0.5 * l)
        } else {
            let (a, b) = signed(dir, -0.15, 0.8 * l + lever);
            (s_last + a, s_last + b)
        };
        let b = PlanarDesign {
            four_feet_duration_s: dur,
            two_feet_duration_s: dur,
            s_t1_m: s1,
            z_t1_m: (h0 - 0.1 * l, 0.95 * l),
            theta_t1_rad: th1,
            vs_t1_m_s: vs1,
            vz_t1_m_s: (-0.5, 0.6 * vmax),
            omega_t1_rad_s: om1,
            s_takeoff_m: s2,
            z_takeoff_m: (0.5 * l, l + lever),
            vz_takeoff_m_s: (0.3, vmax),
            fz_takeoff_pair_n: (2.0 * F_Z_MIN_N, mg),
            friction_ratio_takeoff: (-self.mu, self.mu),
            tuck: (0.0, 1.0),
            start_height_m: (h_lo, h_hi),
            foot_offset_last_pair_m: foot_offset,
            foot_offset_first_pair_m: foot_offset,
        };
        (self.lower, self.upper) = (b.lower(), b.upper());
    }

    /// The longest the feet can push (the stance phases at their upper bounds), s.
    pub fn max_stance_duration_s(&self) -> f64 {
        match self.design {
            DesignKind::Planar | DesignKind::Flip => PlanarDesign::from_slice(&self.upper)
                .map_or(0.0, |u| u.four_feet_duration_s + u.two_feet_duration_s),
            DesignKind::AllFeet => {
                AllFeetDesign::from_slice(&self.upper).map_or(0.0, |u| u.four_feet_duration_s)
            }
            DesignKind::Yaw => {
                YawDesign::from_slice(&self.upper).map_or(0.0, |u| u.four_feet_duration_s)
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The names come from the table: a flip's vector differs from a jump's in the one slot
    /// marked for it, and every vector decodes back into itself.
    #[test]
    fn the_tables_give_names_and_decoding() {
        assert_eq!(PlanarDesign::LEN, 17);
        assert_eq!(AllFeetDesign::LEN, 12);
        assert_eq!(YawDesign::LEN, 6);
        let differ: Vec<_> = PlanarDesign::NAMES
            .iter()
            .zip(PlanarDesign::FLIP_NAMES)
            .filter(|(a, b)| a != b)
            .collect();
        assert_eq!(
            differ,
            [(&"theta_t1_rad", &"theta_t1_over_omega_t1_t1")],
            "one slot differs"
        );
        let x: Vec<f64> = (0..PlanarDesign::LEN).map(|i| i as f64).collect();
        let d = PlanarDesign::from_slice(&x).unwrap();
        assert_eq!(d.s_takeoff_m, 8.0);
        assert_eq!(d.foot_offset_first_pair_m, 16.0);
        assert_eq!(d.to_vec(), x);
        assert!(PlanarDesign::from_slice(&x[1..]).is_none());
        assert!(YawDesign::from_slice(&x).is_none());
    }
}
