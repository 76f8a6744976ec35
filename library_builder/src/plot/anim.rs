//! The animation of the robot: a side view (x-z) and a top view (x-y) of the trunk (its box's
//! mid-planes) and of each leg's links (ab/ad pivot, hip, knee, foot from the joint angles through
//! `cheetah_jump::robot`'s kinematics), the world's boxes and the ground, the trunk's path so far;
//! the plan drawn in grey behind the simulation when both are given. One frame function serves the
//! GIF and the still frame (PNG).
use super::charts::{padded_range, DrawResult, LEG_COLORS};
use super::data::{plan_pose, Pose, SimRun};
use super::PlotError;
use cheetah_jump::robot::{hip_to_world, LegKinematics, RobotDescription};
use cheetah_jump::trajectory::Trajectory;
use cheetah_sim::World;
use nalgebra::Vector3;
use plotters::coord::Shift;
use plotters::prelude::*;

/// Size of the animation and of its still frame, px.
pub const ANIMATION_SIZE_PX: (u32, u32) = (1200, 480);

/// What one frame shows.
pub struct Frame {
    pub label: String,
    /// The simulated robot (or the plan when there is no log), drawn in colour.
    pub robot: Pose,
    /// The plan, drawn in grey behind, when both are shown.
    pub ghost: Option<Pose>,
    /// Trunk positions so far (world).
    pub trail: Vec<Vector3<f64>>,
}

/// The world points of one pose: the trunk's side and top outlines and each leg's chain.
struct Skeleton {
    side: Vec<Vector3<f64>>,
    top: Vec<Vector3<f64>>,
    legs: [[Vector3<f64>; 4]; 4],
}

fn skeleton(robot: &RobotDescription, kin: &LegKinematics, pose: &Pose) -> Skeleton {
    let [l, w, h] = robot.body_size_m.map(|v| 0.5 * v);
    let to_world =
        |x: f64, y: f64, z: f64| pose.pos_world_m + pose.rot_world_body * Vector3::new(x, y, z);
    let side = [(l, h), (l, -h), (-l, -h), (-l, h), (l, h)]
        .map(|(x, z)| to_world(x, 0.0, z))
        .to_vec();
    let top = [(l, w), (l, -w), (-l, -w), (-l, w), (l, w)]
        .map(|(x, y)| to_world(x, y, 0.0))
        .to_vec();
    let legs = std::array::from_fn(|leg| {
        let q = Vector3::new(
            pose.q_rad[leg * 3],
            pose.q_rad[leg * 3 + 1],
            pose.q_rad[leg * 3 + 2],
        );
        let hip = [
            Vector3::zeros(),
            kin.hip_pos_hip(leg, &q),
            kin.knee_pos_hip(leg, &q),
            kin.foot_pos_hip(leg, &q),
        ];
        hip.map(|p| hip_to_world(robot, leg, &pose.pos_world_m, &pose.rot_world_body, &p))
    });
    Skeleton { side, top, legs }
}

/// The frames at `fps` over the run: the log's samples when there is a log (with the plan as a
/// ghost, moved to where the simulated jump starts), the plan's frames otherwise.
pub fn frames(
    plan: Option<&Trajectory>,
    sim: Option<&SimRun>,
    window_s: (f64, f64),
    fps: f64,
    phase_at: &dyn Fn(f64, Option<i8>) -> String,
) -> Result<Vec<Frame>, PlotError> {
    let step = 1.0 / fps;
    let mut out = Vec::new();
    let plan_at = |t: f64, offset: Vector3<f64>| -> Result<Option<Pose>, PlotError> {
        let Some(p) = plan else { return Ok(None) };
        let k = ((t / p.dt_s).round().max(0.0) as usize).min(p.frames.len() - 1);
        let mut pose = plan_pose(p, k)?;
        pose.pos_world_m += offset;
        Ok(Some(pose))
    };
    match sim {
        Some(s) => {
            let offset = match plan {
                Some(p) => {
                    let d = s.start_pos_world_m() - Vector3::from(p.frames[0].com_pos_world_m);
                    Vector3::new(d[0], d[1], 0.0)
                }
                None => Vector3::zeros(),
            };
            let mut next_t = window_s.0;
            let mut trail = Vec::new();
            for m in &s.samples {
                if m.t_s < window_s.0 || m.t_s > window_s.1 {
                    continue;
                }
                trail.push(m.pose.pos_world_m);
                if m.t_s + 1e-9 >= next_t {
                    next_t += step;
                    out.push(Frame {
                        label: phase_at(m.t_s, m.wire_state),
                        robot: m.pose,
                        ghost: plan_at(m.t_s, offset)?,
                        trail: trail.clone(),
                    });
                }
            }
        }
        None => {
            let p = plan.ok_or(PlotError::NothingToDraw)?;
            let end = p.frames.last().map_or(0.0, |f| f.t_s);
            let mut trail = Vec::new();
            let mut t = 0.0;
            while t <= end + 1e-9 {
                let Some(pose) = plan_at(t, Vector3::zeros())? else {
                    break;
                };
                trail.push(pose.pos_world_m);
                out.push(Frame {
                    label: phase_at(t, None),
                    robot: pose,
                    ghost: None,
                    trail: trail.clone(),
                });
                t += step;
            }
        }
    }
    if out.is_empty() {
        return Err(PlotError::NothingToDraw);
    }
    Ok(out)
}

/// Fixed view bounds over all frames, world, m: (x, y, z) ranges.
pub struct View {
    x: (f64, f64),
    y: (f64, f64),
    z: (f64, f64),
}

impl View {
    /// Bounds that hold every frame's robot and the world's boxes near it.
    pub fn new(robot: &RobotDescription, frames: &[Frame], world: &World) -> Self {
        let kin = LegKinematics::new(robot);
        let mut pts: Vec<Vector3<f64>> = Vec::new();
        for f in frames {
            for pose in std::iter::once(&f.robot).chain(f.ghost.as_ref()) {
                let s = skeleton(robot, &kin, pose);
                pts.extend(
                    s.side
                        .iter()
                        .chain(&s.top)
                        .chain(s.legs.iter().flatten())
                        .copied(),
                );
            }
        }
        let x = padded_range(pts.iter().map(|p| p[0]));
        let y = padded_range(pts.iter().map(|p| p[1]));
        let z = padded_range(pts.iter().map(|p| p[2]).chain([0.0]));
        // Boxes inside the robot's x range widen the view to show them whole.
        let near = |b: &&cheetah_sim::world::BoxObstacle| b.max_m[0] >= x.0 && b.min_m[0] <= x.1;
        let boxes: Vec<_> = world.boxes.iter().filter(near).collect();
        let z = (
            z.0.min(-0.02),
            boxes.iter().map(|b| b.max_m[2] + 0.02).fold(z.1, f64::max),
        );
        let y = (
            boxes
                .iter()
                .map(|b| b.min_m[1].max(y.0 - 0.3))
                .fold(y.0, f64::min),
            boxes
                .iter()
                .map(|b| b.max_m[1].min(y.1 + 0.3))
                .fold(y.1, f64::max),
        );
        View { x, y, z }
    }
}

/// Stretches (a, b) or (c, d) so that both have the same metres per pixel on (pw, ph) pixels.
fn equal_scale(x: (f64, f64), y: (f64, f64), pw: f64, ph: f64) -> ((f64, f64), (f64, f64)) {
    let (sx, sy) = ((x.1 - x.0) / pw, (y.1 - y.0) / ph);
    let s = sx.max(sy);
    let cx = 0.5 * (x.0 + x.1);
    let cy = 0.5 * (y.0 + y.1);
    (
        (cx - 0.5 * s * pw, cx + 0.5 * s * pw),
        (cy - 0.5 * s * ph, cy + 0.5 * s * ph),
    )
}

/// Draws one frame: side view on the left, top view on the right.
pub fn draw_frame<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    robot: &RobotDescription,
    world: &World,
    view: &View,
    frame: &Frame,
) -> DrawResult<DB> {
    let kin = LegKinematics::new(robot);
    root.fill(&WHITE)?;
    let root = root.titled(&frame.label, ("sans-serif", 20))?;
    let (w, _) = root.dim_in_pixel();
    let (side_area, top_area) = root.split_horizontally(w * 3 / 5);
    let grey = RGBColor(150, 150, 150);
    // (area, world axis drawn upwards, title, its range)
    let views = [
        (&side_area, 2, "side view (x-z)", view.z),
        (&top_area, 1, "top view (x-y)", view.y),
    ];
    for (area, axis, title, range) in views {
        let (aw, ah) = area.dim_in_pixel();
        let (margin, lx, ly, cap) = (10u32, 35u32, 50u32, 20u32);
        let pw = aw.saturating_sub(2 * margin + ly).max(1) as f64;
        let ph = ah.saturating_sub(2 * margin + lx + cap).max(1) as f64;
        let (xr, yr) = equal_scale(view.x, range, pw, ph);
        let mut chart = ChartBuilder::on(area)
            .caption(title, ("sans-serif", 15))
            .margin(margin)
            .x_label_area_size(lx)
            .y_label_area_size(ly)
            .build_cartesian_2d(xr.0..xr.1, yr.0..yr.1)?;
        chart
            .configure_mesh()
            .x_desc("x, m")
            .y_desc(if axis == 2 { "z, m" } else { "y, m" })
            .label_style(("sans-serif", 12))
            .light_line_style(BLACK.mix(0.04))
            .draw()?;
        let pr = |p: &Vector3<f64>| (p[0], p[axis]);
        for b in &world.boxes {
            let (lo, hi) = ((b.min_m[0], b.min_m[axis]), (b.max_m[0], b.max_m[axis]));
            chart.draw_series(std::iter::once(Rectangle::new(
                [lo, hi],
                RGBColor(190, 150, 100).mix(0.5).filled(),
            )))?;
            chart.draw_series(std::iter::once(Rectangle::new(
                [lo, hi],
                RGBColor(120, 80, 40).stroke_width(1),
            )))?;
        }
        if axis == 2 {
            chart.draw_series(std::iter::once(PathElement::new(
                [(xr.0, 0.0), (xr.1, 0.0)],
                BLACK.stroke_width(2),
            )))?;
        }
        chart.draw_series(std::iter::once(PathElement::new(
            frame.trail.iter().map(pr).collect::<Vec<_>>(),
            BLACK.mix(0.4).stroke_width(1),
        )))?;
        let poses = frame
            .ghost
            .iter()
            .map(|p| (p, true))
            .chain(std::iter::once((&frame.robot, false)));
        for (pose, is_ghost) in poses {
            let s = skeleton(robot, &kin, pose);
            let outline: Vec<(f64, f64)> = if axis == 2 { &s.side } else { &s.top }
                .iter()
                .map(pr)
                .collect();
            let trunk_fill = if is_ghost {
                grey.mix(0.15)
            } else {
                RGBColor(60, 60, 60).mix(0.35)
            };
            chart.draw_series(std::iter::once(Polygon::new(
                outline.clone(),
                trunk_fill.filled(),
            )))?;
            chart.draw_series(std::iter::once(PathElement::new(
                outline,
                if is_ghost { grey } else { BLACK }.stroke_width(2),
            )))?;
            // Far-side legs first, so that the near side (right, -y) is drawn over them.
            for leg in [1, 3, 0, 2] {
                let color = if is_ghost { grey } else { LEG_COLORS[leg] };
                let chain: Vec<(f64, f64)> = s.legs[leg].iter().map(pr).collect();
                // Link by link: plotters joins a thick polyline with mitres, and a leg folded back
                // on itself in a view (thigh and shank along x in the top view) would spike.
                chart.draw_series(chain.windows(2).map(|seg| {
                    PathElement::new(
                        seg.to_vec(),
                        color.stroke_width(if is_ghost { 2 } else { 3 }),
                    )
                }))?;
                chart.draw_series(chain.iter().map(|p| Circle::new(*p, 3, color.filled())))?;
            }
        }
    }
    root.present()
}
