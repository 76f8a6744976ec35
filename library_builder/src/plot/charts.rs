//! The plots of plan against simulation, drawn with plotters on any backend (PNG and SVG use the
//! same code): a figure is a grid of panels, a panel a set of lines (plan dashed, simulation
//! solid) with optional horizontal limit lines and the jump's phases shaded behind them.
use super::data::{HistoryRow, SimRun};
use cheetah_jump::robot::{rpy_from_rot_world_body, RobotDescription};
use cheetah_jump::trajectory::Trajectory;
use plotters::coord::Shift;
use plotters::prelude::*;

/// Result of drawing on backend `DB`.
pub type DrawResult<DB> = Result<(), DrawingAreaErrorKind<<DB as DrawingBackend>::ErrorType>>;

/// Colours of the three joints of a leg (ab/ad, hip, knee) and of the four feet (FR, FL, HR, HL).
pub const JOINT_COLORS: [RGBColor; 3] = [
    RGBColor(200, 40, 40),
    RGBColor(30, 90, 200),
    RGBColor(20, 150, 60),
];
pub const LEG_COLORS: [RGBColor; 4] = [
    RGBColor(200, 40, 40),
    RGBColor(240, 140, 20),
    RGBColor(30, 90, 200),
    RGBColor(130, 60, 180),
];
pub const LEG_NAMES: [&str; 4] = ["FR", "FL", "HR", "HL"];
pub const JOINT_NAMES: [&str; 3] = ["ab/ad", "hip", "knee"];
const AXIS_NAMES: [&str; 3] = ["roll", "pitch", "yaw"];

/// A shaded time interval: start, end (s), colour, name.
#[derive(Clone, Debug)]
pub struct Phase {
    pub start_s: f64,
    pub end_s: f64,
    pub color: RGBColor,
    pub name: &'static str,
}

/// One curve.
#[derive(Clone, Debug)]
pub struct Line {
    pub points: Vec<(f64, f64)>,
    pub color: RGBColor,
    /// Plan: dashed; simulation: solid.
    pub dashed: bool,
    pub label: String,
}

/// One chart of a figure.
#[derive(Clone, Debug, Default)]
pub struct Panel {
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    pub lines: Vec<Line>,
    /// Horizontal lines (limits): value, colour.
    pub limits: Vec<(f64, RGBColor)>,
    /// Shade the phases (time panels).
    pub shade: bool,
    /// Same scale on both axes (paths in space).
    pub equal_axes: bool,
}

/// A figure: a title and its panels, laid out in `columns` columns.
#[derive(Clone, Debug)]
pub struct Figure {
    /// File stem (`com` gives com.png and com.svg).
    pub name: &'static str,
    pub title: String,
    pub columns: usize,
    pub size_px: (u32, u32),
    pub panels: Vec<Panel>,
}

/// What the plots are made from.
pub struct Sources<'a> {
    pub robot: &'a RobotDescription,
    pub plan: Option<&'a Trajectory>,
    pub sim: Option<&'a SimRun>,
    /// Time window of the time panels, s (plan clock).
    pub window_s: (f64, f64),
    pub phases: Vec<Phase>,
}

impl Sources<'_> {
    fn plan_line(&self, label: String, color: RGBColor, f: impl Fn(usize) -> (f64, f64)) -> Line {
        let n = self.plan.map_or(0, |p| p.frames.len());
        Line {
            points: (0..n).map(f).collect(),
            color,
            dashed: true,
            label,
        }
    }

    /// The simulation's samples inside the time window, with their indices.
    fn sim_line(&self, label: String, color: RGBColor, f: impl Fn(usize) -> (f64, f64)) -> Line {
        let (a, b) = self.window_s;
        let points = self.sim.map_or(Vec::new(), |s| {
            (0..s.samples.len())
                .filter(|&k| (a..=b).contains(&s.samples[k].t_s))
                .map(f)
                .collect()
        });
        Line {
            points,
            color,
            dashed: false,
            label,
        }
    }

    /// Simulated trunk position moved so that it starts where the plan starts (the plots compare
    /// displacements; the animation draws the world as it is).
    fn sim_pos(&self, k: usize) -> [f64; 3] {
        let s = self.sim.expect("sim_pos without a log");
        let offset = match self.plan {
            Some(p) => nalgebra::Vector3::from(p.frames[0].com_pos_world_m) - s.start_pos_world_m(),
            None => nalgebra::Vector3::zeros(),
        };
        (s.samples[k].pose.pos_world_m + offset).into()
    }

    fn both(&self) -> &'static str {
        match (self.plan.is_some(), self.sim.is_some()) {
            (true, true) => " (dashed: plan, solid: simulation)",
            (true, false) => " (plan)",
            _ => " (simulation)",
        }
    }
}

/// The CoM path in x-z and x-y.
pub fn com_figure(s: &Sources) -> Figure {
    let mut panels = Vec::new();
    for (axis, name) in [(2, "z"), (1, "y")] {
        let mut lines = Vec::new();
        if let Some(p) = s.plan {
            lines.push(s.plan_line("plan".into(), JOINT_COLORS[1], |k| {
                let c = p.frames[k].com_pos_world_m;
                (c[0], c[axis])
            }));
        }
        if s.sim.is_some() {
            lines.push(s.sim_line("simulation".into(), JOINT_COLORS[0], |k| {
                let c = s.sim_pos(k);
                (c[0], c[axis])
            }));
        }
        panels.push(Panel {
            title: format!("trunk path, x-{name}{}", s.both()),
            x_label: "x, m".into(),
            y_label: format!("{name}, m"),
            lines,
            equal_axes: true,
            ..Default::default()
        });
    }
    Figure {
        name: "com",
        title: "Trunk (CoM) path".into(),
        columns: 1,
        size_px: (1000, 900),
        panels,
    }
}

/// Roll, pitch, yaw and the rotation about the motion's axis against time.
pub fn attitude_figure(s: &Sources) -> Figure {
    let mut rpy = Panel {
        title: format!("attitude, ZYX Euler angles{}", s.both()),
        x_label: "t, s".into(),
        y_label: "angle, rad".into(),
        shade: true,
        ..Default::default()
    };
    for (i, name) in AXIS_NAMES.iter().enumerate() {
        if let Some(p) = s.plan {
            let rpy_plan: Vec<[f64; 3]> = p
                .frames
                .iter()
                .map(|f| {
                    cheetah_jump::robot::rot_world_body_from_quat_wxyz(&f.quat_wxyz)
                        .map(|r| rpy_from_rot_world_body(&r).into())
                        .unwrap_or([f64::NAN; 3])
                })
                .collect();
            rpy.lines
                .push(s.plan_line(format!("{name} plan"), JOINT_COLORS[i], |k| {
                    (p.frames[k].t_s, rpy_plan[k][i])
                }));
        }
        if let Some(sim) = s.sim {
            rpy.lines
                .push(s.sim_line(name.to_string(), JOINT_COLORS[i], |k| {
                    (sim.samples[k].t_s, sim.samples[k].rpy_rad[i])
                }));
        }
    }
    let mut panels = vec![rpy];
    if let Some(p) = s.plan {
        let mut rot = Panel {
            title: format!(
                "rotation about the motion's axis (world {:?}), unwrapped{}",
                p.rotation_axis_world.map(|v| (v * 1000.0).round() / 1000.0),
                s.both()
            ),
            x_label: "t, s".into(),
            y_label: "rotation, rad".into(),
            shade: true,
            ..Default::default()
        };
        rot.lines
            .push(s.plan_line("plan".into(), JOINT_COLORS[1], |k| {
                (p.frames[k].t_s, p.frames[k].rotation_rad)
            }));
        if let Some(sim) = s.sim {
            let r = sim.rotation_about(&p.rotation_axis_world);
            rot.lines
                .push(s.sim_line("simulation".into(), JOINT_COLORS[0], |k| {
                    (sim.samples[k].t_s, r[k])
                }));
        }
        panels.push(rot);
    }
    Figure {
        name: "attitude",
        title: "Attitude".into(),
        columns: 1,
        size_px: (1000, 800),
        panels,
    }
}

/// Joint angles (`torque == false`) or joint torques with their limits, one panel per leg.
pub fn joint_figure(s: &Sources, torque: bool) -> Figure {
    let mut panels = Vec::new();
    for (leg, leg_name) in LEG_NAMES.iter().enumerate() {
        let mut panel = Panel {
            title: format!(
                "{leg_name} leg: joint {}{}",
                if torque {
                    "torques, limits dotted"
                } else {
                    "angles"
                },
                s.both()
            ),
            x_label: "t, s".into(),
            y_label: if torque { "torque, N m" } else { "angle, rad" }.into(),
            shade: true,
            ..Default::default()
        };
        for j in 0..3 {
            let i = leg * 3 + j;
            if let Some(p) = s.plan {
                panel.lines.push(s.plan_line(
                    format!("{} plan", JOINT_NAMES[j]),
                    JOINT_COLORS[j],
                    |k| {
                        let f = &p.frames[k];
                        (f.t_s, if torque { f.tau_n_m[i] } else { f.q_rad[i] })
                    },
                ));
            }
            if let Some(sim) = s.sim {
                panel
                    .lines
                    .push(s.sim_line(JOINT_NAMES[j].into(), JOINT_COLORS[j], |k| {
                        let m = &sim.samples[k];
                        (
                            m.t_s,
                            if torque {
                                m.tau_n_m[i]
                            } else {
                                m.pose.q_rad[i]
                            },
                        )
                    }));
            }
            if torque {
                let limit = s.robot.joints.tau_max_n_m[j];
                panel.limits.push((limit, JOINT_COLORS[j]));
                panel.limits.push((-limit, JOINT_COLORS[j]));
            }
        }
        panels.push(panel);
    }
    Figure {
        name: if torque { "torques" } else { "joints" },
        title: if torque {
            "Joint torques (plan: feed-forward; simulation: applied)"
        } else {
            "Joint angles"
        }
        .into(),
        columns: 2,
        size_px: (1400, 1000),
        panels,
    }
}

/// Ground force per foot: vertical and horizontal magnitude.
pub fn force_figure(s: &Sources) -> Figure {
    let mut panels = Vec::new();
    for (vertical, name) in [(true, "vertical"), (false, "horizontal (magnitude)")] {
        let mut panel = Panel {
            title: format!("ground force per foot, {name}{}", s.both()),
            x_label: "t, s".into(),
            y_label: "force, N".into(),
            shade: true,
            ..Default::default()
        };
        let value = |f: &[f64; 3]| {
            if vertical {
                f[2]
            } else {
                f[0].hypot(f[1])
            }
        };
        for (leg, color) in LEG_COLORS.iter().enumerate() {
            if let Some(p) = s.plan {
                panel.lines.push(
                    s.plan_line(format!("{} plan", LEG_NAMES[leg]), *color, |k| {
                        (p.frames[k].t_s, value(&p.frames[k].grf_world_n[leg]))
                    }),
                );
            }
            if let Some(sim) = s.sim {
                panel
                    .lines
                    .push(s.sim_line(LEG_NAMES[leg].into(), *color, |k| {
                        let m = &sim.samples[k];
                        (m.t_s, value(&m.f_foot_world_n[leg]))
                    }));
            }
        }
        panels.push(panel);
    }
    Figure {
        name: "forces",
        title: "Ground reaction forces (world frame)".into(),
        columns: 1,
        size_px: (1000, 800),
        panels,
    }
}

/// The convergence history of DE: best fitness, best energy, feasible count per generation.
pub fn history_figure(rows: &[HistoryRow], path: &str) -> Figure {
    let line = |label: &str, color, f: fn(&HistoryRow) -> f64| Line {
        points: rows
            .iter()
            .map(|r| (r.generation, f(r)))
            .filter(|p| p.1.is_finite())
            .collect(),
        color,
        dashed: false,
        label: label.into(),
    };
    let panel = |title: &str, y: &str, l: Line| Panel {
        title: title.into(),
        x_label: "generation".into(),
        y_label: y.into(),
        lines: vec![l],
        ..Default::default()
    };
    // Fitness spans orders of magnitude (penalised levels down to the energy): log scale when
    // every value is positive.
    let log_fitness = rows.iter().all(|r| r.best_fitness > 0.0);
    let mut fitness = line("best fitness", JOINT_COLORS[1], |r| r.best_fitness);
    if log_fitness {
        fitness.points.iter_mut().for_each(|p| p.1 = p.1.log10());
    }
    Figure {
        name: "history",
        title: format!("Convergence of differential evolution ({path})"),
        columns: 1,
        size_px: (1000, 1000),
        panels: vec![
            panel(
                "best fitness (lower is better)",
                if log_fitness {
                    "log10 fitness"
                } else {
                    "fitness"
                },
                fitness,
            ),
            panel(
                "energy of the best design",
                "energy, J",
                line("best energy", JOINT_COLORS[0], |r| r.best_energy_j),
            ),
            panel(
                "feasible designs in the population",
                "count",
                line("feasible", JOINT_COLORS[2], |r| r.feasible_count),
            ),
        ],
    }
}

/// Finite bounds of values, padded by 5 % (and to a non-zero span).
pub fn padded_range(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in values.filter(|v| v.is_finite()) {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if !lo.is_finite() {
        return (-1.0, 1.0);
    }
    let pad = ((hi - lo) * 0.05).max(1e-3);
    (lo - pad, hi + pad)
}

/// Draws `fig` on `root` (already sized): title, then the panels in a grid.
pub fn draw_figure<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    fig: &Figure,
    phases: &[Phase],
) -> DrawResult<DB> {
    root.fill(&WHITE)?;
    let root = root.titled(&fig.title, ("sans-serif", 26))?;
    let rows = fig.panels.len().div_ceil(fig.columns);
    let areas = root.split_evenly((rows, fig.columns));
    for (panel, area) in fig.panels.iter().zip(areas.iter()) {
        draw_panel(area, panel, phases)?;
    }
    root.present()
}

fn draw_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    panel: &Panel,
    phases: &[Phase],
) -> DrawResult<DB> {
    let xs = || {
        panel
            .lines
            .iter()
            .flat_map(|l| l.points.iter().map(|p| p.0))
    };
    let ys = || {
        panel
            .lines
            .iter()
            .flat_map(|l| l.points.iter().map(|p| p.1))
            .chain(panel.limits.iter().map(|l| l.0))
    };
    let (mut x0, mut x1) = padded_range(xs());
    let (mut y0, mut y1) = padded_range(ys());
    let (margin, label_x, label_y, caption) = (12u32, 40u32, 60u32, 22u32);
    if panel.equal_axes {
        // Widen the shorter span so that one metre is as long on both axes.
        let (w, h) = area.dim_in_pixel();
        let pw = w.saturating_sub(2 * margin + label_y).max(1) as f64;
        let ph = h.saturating_sub(2 * margin + label_x + caption).max(1) as f64;
        let (sx, sy) = ((x1 - x0) / pw, (y1 - y0) / ph);
        if sx > sy {
            let c = 0.5 * (y0 + y1);
            (y0, y1) = (c - 0.5 * sx * ph, c + 0.5 * sx * ph);
        } else {
            let c = 0.5 * (x0 + x1);
            (x0, x1) = (c - 0.5 * sy * pw, c + 0.5 * sy * pw);
        }
    }
    let mut chart = ChartBuilder::on(area)
        .caption(&panel.title, ("sans-serif", 16))
        .margin(margin)
        .x_label_area_size(label_x)
        .y_label_area_size(label_y)
        .build_cartesian_2d(x0..x1, y0..y1)?;
    if panel.shade {
        for p in phases {
            let (a, b) = (p.start_s.max(x0), p.end_s.min(x1));
            if a < b {
                chart.draw_series(std::iter::once(Rectangle::new(
                    [(a, y0), (b, y1)],
                    p.color.mix(0.18).filled(),
                )))?;
                chart.draw_series(std::iter::once(Text::new(
                    p.name,
                    (a, y1),
                    ("sans-serif", 12).into_font().color(&BLACK.mix(0.6)),
                )))?;
            }
        }
    }
    chart
        .configure_mesh()
        .x_desc(&panel.x_label)
        .y_desc(&panel.y_label)
        .label_style(("sans-serif", 13))
        .light_line_style(BLACK.mix(0.05))
        .draw()?;
    for (v, color) in &panel.limits {
        chart.draw_series(DashedLineSeries::new(
            [(x0, *v), (x1, *v)],
            2,
            4,
            color.mix(0.7).stroke_width(1),
        ))?;
    }
    // Solid lines one pixel wide: plotters joins a thick polyline with mitres, which spike where
    // a curve turns back on itself (a path reversing, a one-sample force peak). Dashes are
    // separate segments, without joins.
    for l in &panel.lines {
        let series = if l.dashed {
            chart.draw_series(DashedLineSeries::new(
                l.points.iter().copied(),
                6,
                4,
                l.color.stroke_width(2),
            ))?
        } else {
            chart.draw_series(LineSeries::new(
                l.points.iter().copied(),
                l.color.stroke_width(1),
            ))?
        };
        let c = l.color;
        let dashed = l.dashed;
        series.label(&l.label).legend(move |(x, y)| {
            if dashed {
                PathElement::new([(x, y), (x + 8, y)], c.stroke_width(2))
            } else {
                PathElement::new([(x, y), (x + 20, y)], c.stroke_width(2))
            }
        });
    }
    if !panel.lines.is_empty() {
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK.mix(0.3))
            .label_font(("sans-serif", 12))
            .position(SeriesLabelPosition::UpperRight)
            .draw()?;
    }
    Ok(())
}
