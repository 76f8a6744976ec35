//! `jump-library report DIR`: what a built library holds, per motion: its tasks, how many had a
//! feasible plan (landed or not), how many landed (proved in the closed loop at build time), the
//! energy range of its entries and the median touchdown error; and two pictures (PNG and SVG):
//! `reach` the targets of every task per motion (landed, feasible but not landed, no feasible
//! plan), `energy` the energy of each entry over its targets.
use crate::plot::{self, Written};
use anyhow::Context;
use cheetah_jump::library::Library;
use cheetah_jump::planner::task::{MotionKind, MotionPlane, ResolvedTask, Task};
use cheetah_jump::robot::RobotDescription;
use plotters::prelude::*;
use serde::Serialize;
use std::path::Path;

/// The figures of one motion.
#[derive(Clone, Debug, Default, Serialize)]
pub struct MotionCounts {
    pub tasks: usize,
    /// A plan that met every level and the checker (landed or not).
    pub feasible: usize,
    pub landed: usize,
    /// Entries without a closed-loop proof (an index written before the build proved entries).
    pub unproved: usize,
    pub not_landed: usize,
    pub failed: usize,
    pub energy_j_min: Option<f64>,
    pub energy_j_max: Option<f64>,
    pub median_touchdown_error_m: Option<f64>,
}

/// What `report` found and wrote.
#[derive(Serialize)]
pub struct Report {
    pub library: String,
    pub robot: String,
    pub tasks: usize,
    pub landed: usize,
    pub per_motion: std::collections::BTreeMap<String, MotionCounts>,
    pub files: Vec<Written>,
}

/// Where a task sits in its motion's grid: the travel (m; rotation in deg for the spin) and the
/// height it reaches (the landing height, or the highest box it clears), m.
fn grid_point(t: &ResolvedTask) -> (f64, f64) {
    let x = match t.motion.plane() {
        MotionPlane::Sagittal => t.dx_m,
        MotionPlane::Lateral => t.dy_m,
        MotionPlane::Yaw => t.rotation_deg,
    };
    let boxes = t
        .ground_obstacles
        .iter()
        .map(|o| o.height_m)
        .fold(0.0, f64::max);
    (x, t.dz_m.max(boxes))
}

fn x_label(m: MotionKind) -> &'static str {
    match m.plane() {
        MotionPlane::Sagittal => "dx (m)",
        MotionPlane::Lateral => "dy (m)",
        MotionPlane::Yaw => "rotation (deg)",
    }
}

/// One point of a picture: the motion, where it sits, and how it ended (0 landed, 1 feasible but
/// not landed, 2 no feasible plan).
struct Point {
    motion: MotionKind,
    x: f64,
    y: f64,
    energy_j: Option<f64>,
    kind: usize,
}

/// The colour of each kind of point: landed, feasible but not landed, no feasible plan.
const KINDS: [RGBColor; 3] = [
    RGBColor(30, 140, 60),
    RGBColor(230, 140, 20),
    RGBColor(200, 30, 30),
];

/// The bounds of `values` widened to at least `min_span` (about their middle) and padded by a
/// tenth each side, so that a lone point sits inside a readable axis.
fn axis_range(values: impl Iterator<Item = f64>, min_span: f64) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in values.filter(|v| v.is_finite()) {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if !lo.is_finite() {
        return (0.0, min_span);
    }
    let span = (hi - lo).max(min_span);
    let mid = 0.5 * (lo + hi);
    (mid - 0.6 * span, mid + 0.6 * span)
}

fn draw<DB: DrawingBackend>(
    root: &DrawingArea<DB, plotters::coord::Shift>,
    title: &str,
    motions: &[MotionKind],
    points: &[Point],
    energy: bool,
) -> plot::charts::DrawResult<DB> {
    root.fill(&WHITE)?;
    let root = root.titled(title, ("sans-serif", 24))?;
    let cols = motions.len().clamp(1, 3);
    let areas = root.split_evenly((motions.len().div_ceil(cols).max(1), cols));
    for (m, area) in motions.iter().zip(areas.iter()) {
        let mine: Vec<&Point> = points
            .iter()
            .filter(|p| p.motion == *m && (!energy || p.energy_j.is_some()))
            .collect();
        let y = |p: &Point| {
            if energy {
                p.energy_j.unwrap_or(0.0)
            } else {
                p.y
            }
        };
        let x_span = if m.plane() == MotionPlane::Yaw {
            30.0
        } else {
            0.1
        };
        let (x0, x1) = axis_range(mine.iter().map(|p| p.x), x_span);
        let (y0, y1) = axis_range(
            mine.iter().map(|p| y(p)).chain([0.0]),
            if energy { 10.0 } else { 0.1 },
        );
        let mut chart = ChartBuilder::on(area)
            .caption(m.name(), ("sans-serif", 16))
            .margin(10)
            .x_label_area_size(36)
            .y_label_area_size(56)
            .build_cartesian_2d(x0..x1, y0..y1)?;
        chart
            .configure_mesh()
            .x_desc(x_label(*m))
            .y_desc(if energy {
                "energy (J)"
            } else {
                "landing or box height (m)"
            })
            .label_style(("sans-serif", 12))
            .light_line_style(BLACK.mix(0.05))
            .draw()?;
        for (k, color) in KINDS.iter().enumerate() {
            let these: Vec<(f64, f64)> = mine
                .iter()
                .filter(|p| p.kind == k)
                .map(|p| (p.x, y(p)))
                .collect();
            if these.is_empty() {
                continue;
            }
            let c = *color;
            if k == 2 {
                chart.draw_series(these.iter().map(|&p| Cross::new(p, 5, c.stroke_width(2))))?;
            } else {
                let style = if k == 0 {
                    c.filled()
                } else {
                    c.stroke_width(2)
                };
                chart.draw_series(these.iter().map(|&p| Circle::new(p, 5, style)))?;
            }
        }
    }
    root.present()
}

/// Reports on the library in `dir`; pictures go to `out` (created).
pub fn report(dir: &Path, out: &Path) -> anyhow::Result<Report> {
    let lib = Library::load(dir).with_context(|| format!("library {}", dir.display()))?;
    let i = &lib.index;
    let robot = RobotDescription::resolve(&i.robot)
        .with_context(|| format!("{}: robot `{}`", dir.display(), i.robot))?;
    let kin = cheetah_jump::robot::LegKinematics::new(&robot);
    let resolve = |name: &str, t: &Task| {
        t.resolve(kin.l2_m + kin.l3_m)
            .map_err(|e| anyhow::anyhow!("{}: task `{name}`: {e}", dir.display()))
    };
    let mut per_motion: std::collections::BTreeMap<String, MotionCounts> = Default::default();
    let mut points = Vec::new();
    let mut errors: std::collections::BTreeMap<&str, Vec<f64>> = Default::default();
    for e in &i.entries {
        let c = per_motion.entry(e.motion.name().to_string()).or_default();
        c.tasks += 1;
        c.feasible += 1;
        if e.proved() {
            c.landed += 1;
        } else {
            c.unproved += 1;
        }
        c.energy_j_min = Some(c.energy_j_min.map_or(e.energy_j, |v| v.min(e.energy_j)));
        c.energy_j_max = Some(c.energy_j_max.map_or(e.energy_j, |v| v.max(e.energy_j)));
        errors
            .entry(e.motion.name())
            .or_default()
            .extend(e.touchdown_error_m);
        let traj = lib.trajectory(e)?;
        let (x, y) = grid_point(&traj.task);
        points.push(Point {
            motion: e.motion,
            x,
            y,
            energy_j: Some(e.energy_j),
            kind: if e.proved() { 0 } else { 1 },
        });
    }
    for n in &i.not_landed {
        let c = per_motion
            .entry(n.task.motion.name().to_string())
            .or_default();
        c.tasks += 1;
        c.feasible += 1;
        c.not_landed += 1;
        let (x, y) = grid_point(&resolve(&n.name, &n.task)?);
        points.push(Point {
            motion: n.task.motion,
            x,
            y,
            energy_j: n.energy_j,
            kind: 1,
        });
    }
    for f in &i.failed {
        let c = per_motion
            .entry(f.task.motion.name().to_string())
            .or_default();
        c.tasks += 1;
        c.failed += 1;
        let (x, y) = grid_point(&resolve(&f.name, &f.task)?);
        points.push(Point {
            motion: f.task.motion,
            x,
            y,
            energy_j: None,
            kind: 2,
        });
    }
    for (m, v) in errors {
        if let Some(c) = per_motion.get_mut(m) {
            c.median_touchdown_error_m = crate::survey::median(v);
        }
    }
    let motions: Vec<MotionKind> = MotionKind::ALL
        .iter()
        .copied()
        .filter(|m| per_motion.contains_key(m.name()))
        .collect();
    std::fs::create_dir_all(out).with_context(|| format!("--out {}", out.display()))?;
    plot::register_font();
    let rows = motions.len().div_ceil(3).max(1) as u32;
    let size = (1200, 40 + 330 * rows);
    let mut files = Vec::new();
    for (name, energy, title) in [
        (
            "reach",
            false,
            "Targets: filled green landed, hollow orange feasible but did not land, red x no feasible plan",
        ),
        (
            "energy",
            true,
            "Energy of each plan: filled green landed, hollow orange did not land",
        ),
    ] {
        let title = format!("{title} ({})", dir.display());
        files.push(plot::write_png(&out.join(format!("{name}.png")), size, |r| {
            draw(r, &title, &motions, &points, energy)
        })?);
        files.push(plot::write_svg(&out.join(format!("{name}.svg")), size, |r| {
            draw(r, &title, &motions, &points, energy)
        })?);
    }
    Ok(Report {
        library: dir.display().to_string(),
        robot: i.robot.clone(),
        tasks: per_motion.values().map(|c| c.tasks).sum(),
        landed: per_motion.values().map(|c| c.landed).sum(),
        per_motion,
        files,
    })
}
