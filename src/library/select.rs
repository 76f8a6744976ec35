//! The selector: given a request (motion, target displacement and rotation, obstacles), pick the
//! library entry to play. The paper's selector takes the nearest entry by Euclidean distance; here
//! the distance is normalised per coordinate and only entries that are known to clear the requested
//! obstacles are candidates. `select` reads the loaded index only and allocates nothing.
use super::index::{Entry, Library};
use crate::planner::task::{MotionKind, MotionPlane, Obstacle, DEFAULT_FLIP_TRAVEL_M};

/// Distance scales: a difference of one scale in one coordinate counts 1. 0.1 m of travel, 5 cm of
/// landing height and 30 deg of rotation are taken as equally far (landing height errors are the
/// costliest for the landing controller, rotation errors the cheapest to absorb for a spin).
pub const TRAVEL_SCALE_M: f64 = 0.1;
pub const DZ_SCALE_M: f64 = 0.05;
pub const ROTATION_SCALE_DEG: f64 = 30.0;
/// Slack of the obstacle comparisons, m (values read back from YAML may differ in the last bit).
pub const OBSTACLE_TOL_M: f64 = 1e-9;
/// Distances closer than this are a tie (0.2 and 0.4 m are equally far from 0.3 m, although the
/// floating-point distances differ in the last bits).
pub const DISTANCE_TIE: f64 = 1e-9;

/// A selection request. Defaults (from [`Query::new`]) are those of a task: the flips' 0.2 m
/// travel, a full turn for flips, half a turn for the spin, nothing else.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Query<'a> {
    pub motion: MotionKind,
    pub dx_m: f64,
    pub dy_m: f64,
    pub dz_m: f64,
    pub rotation_deg: f64,
    pub ground_obstacles: &'a [Obstacle],
    pub aerial_obstacles: &'a [Obstacle],
}

impl Query<'static> {
    /// A request for `motion` with every target at the task default.
    pub fn new(motion: MotionKind) -> Self {
        let travel = if motion.is_flip() {
            motion.travel_sign() * DEFAULT_FLIP_TRAVEL_M
        } else {
            0.0
        };
        let (dx_m, dy_m) = match motion.plane() {
            MotionPlane::Sagittal => (travel, 0.0),
            MotionPlane::Lateral => (0.0, travel),
            MotionPlane::Yaw => (0.0, 0.0),
        };
        Query {
            motion,
            dx_m,
            dy_m,
            dz_m: 0.0,
            rotation_deg: motion.default_rotation_deg(),
            ground_obstacles: &[],
            aerial_obstacles: &[],
        }
    }
}

/// Normalised distance between a request and an entry (same motion assumed):
/// `sqrt((ddx/0.1)^2 + (ddy/0.1)^2 + (ddz/0.05)^2 + (drot/30)^2)`, lengths in m, rotation in deg.
pub fn distance(q: &Query<'_>, e: &Entry) -> f64 {
    let a = (q.dx_m - e.dx_m) / TRAVEL_SCALE_M;
    let b = (q.dy_m - e.dy_m) / TRAVEL_SCALE_M;
    let c = (q.dz_m - e.dz_m) / DZ_SCALE_M;
    let d = (q.rotation_deg - e.rotation_deg) / ROTATION_SCALE_DEG;
    (a * a + b * b + c * c + d * d).sqrt()
}

/// Does the entry's ground obstacle `e` stand for the requested `q`? Its band with margins
/// contains `q`'s and its top with margin is at least as high: a trajectory that clears `e`
/// clears `q`.
fn ground_covers(e: &Obstacle, q: &Obstacle) -> bool {
    e.start_m - e.margin_m <= q.start_m - q.margin_m + OBSTACLE_TOL_M
        && e.end_m + e.margin_m >= q.end_m + q.margin_m - OBSTACLE_TOL_M
        && e.height_m + e.margin_m >= q.height_m + q.margin_m - OBSTACLE_TOL_M
}

/// Same for a bar: the band contains `q`'s and the bar's lower edge with margin is at most as high.
fn aerial_covers(e: &Obstacle, q: &Obstacle) -> bool {
    e.start_m - e.margin_m <= q.start_m - q.margin_m + OBSTACLE_TOL_M
        && e.end_m + e.margin_m >= q.end_m + q.margin_m - OBSTACLE_TOL_M
        && e.height_m - e.margin_m <= q.height_m - q.margin_m + OBSTACLE_TOL_M
}

/// An entry may serve a request when each requested obstacle is covered by one of the entry's
/// obstacles of the same kind. Extra obstacles in the entry are allowed (it clears more than asked).
/// Conservative: a requested box covered only by the union of two entry boxes is not accepted.
pub fn obstacles_compatible(q: &Query<'_>, e: &Entry) -> bool {
    q.ground_obstacles
        .iter()
        .all(|qo| e.ground_obstacles.iter().any(|eo| ground_covers(eo, qo)))
        && q.aerial_obstacles
            .iter()
            .all(|qo| e.aerial_obstacles.iter().any(|eo| aerial_covers(eo, qo)))
}

impl Library {
    /// The entry to play for `q`: among the entries of the same motion whose obstacles cover the
    /// requested ones, the nearest by [`distance`]; distances within [`DISTANCE_TIE`] go to the
    /// lower energy, then to the earlier entry. `None` when no entry qualifies or a target is not finite. Allocates
    /// nothing.
    pub fn select(&self, q: &Query<'_>) -> Option<&Entry> {
        self.select_with_distance(q).map(|(e, _)| e)
    }

    /// [`Library::select`] with the distance of the chosen entry.
    pub fn select_with_distance(&self, q: &Query<'_>) -> Option<(&Entry, f64)> {
        if ![q.dx_m, q.dy_m, q.dz_m, q.rotation_deg]
            .iter()
            .all(|v| v.is_finite())
        {
            return None;
        }
        let mut best: Option<(&Entry, f64)> = None;
        for e in &self.index.entries {
            if e.motion != q.motion || !obstacles_compatible(q, e) {
                continue;
            }
            let d = distance(q, e);
            let better = match best {
                None => true,
                Some((b, bd)) => {
                    d < bd - DISTANCE_TIE || (d <= bd + DISTANCE_TIE && e.energy_j < b.energy_j)
                }
            };
            if better {
                best = Some((e, d));
            }
        }
        best
    }
}
