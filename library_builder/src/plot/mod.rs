//! `jump-library plot`: pictures of a jump. From a trajectory file (the plan) and/or an LCM log of a
//! run (`scripts/demo`'s `run.lcmlog`, `jump-library verify --log`), it writes the plots of plan
//! against simulation (trunk path in x-z and x-y, attitude, joint angles, joint torques with their
//! limits, ground force per foot, the phases shaded) as PNG and SVG, an animation of the robot as a
//! GIF with one still frame as PNG, and on request the planner's convergence history. Every file is
//! written atomically. `data` reads the inputs, `charts` draws the plots, `anim` the robot.
pub mod anim;
pub mod charts;
pub mod data;

use anim::ANIMATION_SIZE_PX;
use charts::{Figure, Phase, Sources};
use cheetah_jump::robot::RobotDescription;
use cheetah_jump::trajectory::{Trajectory, TrajectoryError};
use cheetah_lcm::JumpStatusLcmt;
use cheetah_sim::World;
use data::SimRun;
use plotters::prelude::*;
use serde::Serialize;
use std::path::Path;

/// Animation frames per second unless asked otherwise.
pub const DEFAULT_FPS: f64 = 25.0;
/// Simulation shown before the jump starts and after the plan ends, s.
pub const BEFORE_JUMP_S: f64 = 0.3;
pub const AFTER_PLAN_S: f64 = 0.7;

/// Plotting failed; every variant names the file it is about.
#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    #[error("{path}: {source}")]
    Io {
        path: String,
        source: std::io::Error,
    },
    #[error(transparent)]
    Log(#[from] cheetah_lcm::log::LogError),
    #[error("{path}: the LCM log holds no messages: nothing to plot")]
    EmptyLog { path: String },
    #[error("{path}: the LCM log has no `{channel}` messages (the simulator's ground truth); channels found: {found}")]
    MissingChannel {
        path: String,
        channel: &'static str,
        found: String,
    },
    #[error("{path}: channel `{channel}`, event {event}: {source}")]
    Decode {
        path: String,
        channel: String,
        event: i64,
        source: cheetah_lcm::DecodeError,
    },
    #[error("{path}: {what}: {reason}")]
    Field {
        path: String,
        what: String,
        reason: String,
    },
    #[error(transparent)]
    Trajectory(#[from] TrajectoryError),
    #[error("{path}: line {line}: {reason}")]
    History {
        path: String,
        line: usize,
        reason: String,
    },
    #[error("the trajectory was planned for `{planned}`, the log's robot is drawn as `{robot}`")]
    RobotMismatch { planned: String, robot: String },
    #[error("nothing to draw: give --trajectory, --log or --history")]
    NothingToDraw,
    #[error("{path}: drawing failed: {reason}")]
    Draw { path: String, reason: String },
}

/// What to plot and where.
pub struct PlotOptions<'a> {
    pub trajectory: Option<&'a Path>,
    pub log: Option<&'a Path>,
    pub history: Option<&'a Path>,
    pub robot: &'a RobotDescription,
    pub world: &'a World,
    pub out_dir: &'a Path,
    pub fps: f64,
    pub animation: bool,
}

/// One file written.
#[derive(Clone, Debug, Serialize)]
pub struct Written {
    pub path: String,
    /// png, svg or gif.
    pub format: &'static str,
    pub width_px: u32,
    pub height_px: u32,
    /// Frames (1 for a still picture).
    pub frames: usize,
}

/// What `plot` did.
#[derive(Clone, Debug, Serialize)]
pub struct PlotReport {
    pub files: Vec<Written>,
    /// simulator_state samples read from the log, and the jump's start after the log's first one, s.
    pub log_samples: Option<usize>,
    pub log_jump_start_after_first_sample_s: Option<f64>,
    /// Events per channel in the log.
    pub log_channels: Option<std::collections::BTreeMap<String, usize>>,
    pub warnings: Vec<String>,
}

/// Makes the embedded DejaVu Sans the font of every picture (no system font lookup).
pub(crate) fn register_font() {
    use std::sync::Once;
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        // The font is compiled in and known good; a failure would only lose the text.
        let _ = plotters::style::register_font(
            "sans-serif",
            FontStyle::Normal,
            dejavu::sans::regular(),
        );
    });
}

fn draw_err(path: &Path, e: impl std::fmt::Display) -> PlotError {
    PlotError::Draw {
        path: path.display().to_string(),
        reason: e.to_string(),
    }
}

fn io_err(path: &Path) -> impl FnOnce(std::io::Error) -> PlotError + '_ {
    move |source| PlotError::Io {
        path: path.display().to_string(),
        source,
    }
}

/// Renders with `draw` into an RGB buffer of `size` and writes it as PNG, atomically.
pub(crate) fn write_png<F>(path: &Path, size: (u32, u32), draw: F) -> Result<Written, PlotError>
where
    F: for<'a> FnOnce(
        &DrawingArea<BitMapBackend<'a>, plotters::coord::Shift>,
    ) -> charts::DrawResult<BitMapBackend<'a>>,
{
    use image::ImageEncoder;
    let mut buf = vec![0u8; size.0 as usize * size.1 as usize * 3];
    {
        let root = BitMapBackend::with_buffer(&mut buf, size).into_drawing_area();
        draw(&root).map_err(|e| draw_err(path, e))?;
    }
    let mut bytes = Vec::new();
    use image::codecs::png::{CompressionType, FilterType, PngEncoder};
    // Best compression: the README shows these files; they are drawn once, so time is cheap.
    PngEncoder::new_with_quality(&mut bytes, CompressionType::Best, FilterType::Adaptive)
        .write_image(&buf, size.0, size.1, image::ColorType::Rgb8)
        .map_err(|e| draw_err(path, e))?;
    cheetah_jump::yaml::write_atomic(path, &bytes).map_err(io_err(path))?;
    Ok(Written {
        path: path.display().to_string(),
        format: "png",
        width_px: size.0,
        height_px: size.1,
        frames: 1,
    })
}

/// Renders with `draw` as SVG of `size` and writes it atomically.
pub(crate) fn write_svg<F>(path: &Path, size: (u32, u32), draw: F) -> Result<Written, PlotError>
where
    F: for<'a> FnOnce(
        &DrawingArea<SVGBackend<'a>, plotters::coord::Shift>,
    ) -> charts::DrawResult<SVGBackend<'a>>,
{
    let mut text = String::new();
    {
        let root = SVGBackend::with_string(&mut text, size).into_drawing_area();
        draw(&root).map_err(|e| draw_err(path, e))?;
    }
    cheetah_jump::yaml::write_atomic(path, text.as_bytes()).map_err(io_err(path))?;
    Ok(Written {
        path: path.display().to_string(),
        format: "svg",
        width_px: size.0,
        height_px: size.1,
        frames: 1,
    })
}

fn write_figure(dir: &Path, fig: &Figure, phases: &[Phase]) -> Result<Vec<Written>, PlotError> {
    let png = dir.join(format!("{}.png", fig.name));
    let svg = dir.join(format!("{}.svg", fig.name));
    Ok(vec![
        write_png(&png, fig.size_px, |root| {
            charts::draw_figure(root, fig, phases)
        })?,
        write_svg(&svg, fig.size_px, |root| {
            charts::draw_figure(root, fig, phases)
        })?,
    ])
}

/// The phases to shade: the plan's (four feet, two feet, flight, after touchdown), or without a
/// plan the controller's wire states from the log.
fn phases(plan: Option<&Trajectory>, sim: Option<&SimRun>) -> Vec<Phase> {
    let ph = |start_s, end_s, color, name| Phase {
        start_s,
        end_s,
        color,
        name,
    };
    if let Some(p) = plan {
        let t = &p.phase_times;
        return vec![
            ph(0.0, t.four_feet_end_s, RGBColor(40, 160, 40), "four feet"),
            ph(
                t.four_feet_end_s,
                t.takeoff_s,
                RGBColor(220, 180, 0),
                "two feet",
            ),
            ph(t.takeoff_s, t.touchdown_s, RGBColor(40, 110, 230), "flight"),
            ph(t.touchdown_s, t.end_s, RGBColor(120, 120, 120), "landing"),
        ];
    }
    let Some(s) = sim else { return Vec::new() };
    let mut out: Vec<Phase> = Vec::new();
    for w in s.samples.windows(2) {
        let Some((color, name)) = w[0].wire_state.and_then(wire_phase) else {
            continue;
        };
        match out.last_mut() {
            Some(last) if last.name == name && (last.end_s - w[0].t_s).abs() < 1e-9 => {
                last.end_s = w[1].t_s
            }
            _ => out.push(ph(w[0].t_s, w[1].t_s, color, name)),
        }
    }
    out
}

/// The shaded phases of the controller's wire states.
fn wire_phase(state: i8) -> Option<(RGBColor, &'static str)> {
    match state {
        JumpStatusLcmt::STATE_PREPARE => Some((RGBColor(200, 120, 200), "crouch")),
        JumpStatusLcmt::STATE_TAKEOFF => Some((RGBColor(40, 160, 40), "takeoff")),
        JumpStatusLcmt::STATE_FLIGHT => Some((RGBColor(40, 110, 230), "flight")),
        JumpStatusLcmt::STATE_LANDING => Some((RGBColor(120, 120, 120), "landing")),
        JumpStatusLcmt::STATE_FAULT => Some((RGBColor(230, 30, 30), "fault")),
        _ => None,
    }
}

fn wire_name(state: i8) -> &'static str {
    match state {
        JumpStatusLcmt::STATE_IDLE => "idle",
        JumpStatusLcmt::STATE_PREPARE => "prepare",
        JumpStatusLcmt::STATE_TAKEOFF => "takeoff",
        JumpStatusLcmt::STATE_FLIGHT => "flight",
        JumpStatusLcmt::STATE_LANDING => "landing",
        JumpStatusLcmt::STATE_DONE => "done",
        JumpStatusLcmt::STATE_FAULT => "fault",
        _ => "unknown state",
    }
}

/// Reads the inputs, writes every picture into `opts.out_dir` (created if missing).
pub fn plot(opts: &PlotOptions) -> Result<PlotReport, PlotError> {
    register_font();
    if opts.trajectory.is_none() && opts.log.is_none() && opts.history.is_none() {
        return Err(PlotError::NothingToDraw);
    }
    let plan = opts.trajectory.map(Trajectory::load).transpose()?;
    if let Some(p) = &plan {
        if p.robot != opts.robot.name {
            return Err(PlotError::RobotMismatch {
                planned: p.robot.clone(),
                robot: opts.robot.name.clone(),
            });
        }
    }
    let sim = opts.log.map(SimRun::load).transpose()?;
    let history = opts.history.map(data::load_history).transpose()?;
    std::fs::create_dir_all(opts.out_dir).map_err(io_err(opts.out_dir))?;
    let mut warnings = Vec::new();
    if let Some(s) = &sim {
        if let Some(t) = &s.truncated {
            warnings.push(t.clone());
        }
        if s.jump_start.is_none() {
            warnings.push(format!(
                "{}: no jump_status TAKEOFF ({} statuses): times are from the log's first sample",
                s.path.display(),
                s.statuses
            ));
        }
    }
    let sim_span = sim
        .as_ref()
        .map(|s| (s.samples[0].t_s, s.samples[s.samples.len() - 1].t_s));
    let window_s = match (&plan, sim_span) {
        (Some(p), Some((a, b))) => (
            a.max(-BEFORE_JUMP_S),
            b.min(p.phase_times.end_s + AFTER_PLAN_S),
        ),
        (Some(p), None) => (0.0, p.phase_times.end_s),
        (None, Some(span)) => span,
        (None, None) => (0.0, 0.0),
    };
    let mut files = Vec::new();
    if plan.is_some() || sim.is_some() {
        let sources = Sources {
            robot: opts.robot,
            plan: plan.as_ref(),
            sim: sim.as_ref(),
            window_s,
            phases: phases(plan.as_ref(), sim.as_ref()),
        };
        for fig in [
            charts::com_figure(&sources),
            charts::attitude_figure(&sources),
            charts::joint_figure(&sources, false),
            charts::joint_figure(&sources, true),
            charts::force_figure(&sources),
        ] {
            files.extend(write_figure(opts.out_dir, &fig, &sources.phases)?);
        }
        if opts.animation {
            files.extend(write_animation(opts, &sources)?);
        }
    }
    if let (Some(rows), Some(path)) = (&history, opts.history) {
        let name = path.file_name().map_or(path.display().to_string(), |n| {
            n.to_string_lossy().into_owned()
        });
        let fig = charts::history_figure(rows, &name);
        files.extend(write_figure(opts.out_dir, &fig, &[])?);
    }
    Ok(PlotReport {
        files,
        log_samples: sim.as_ref().map(|s| s.samples.len()),
        log_jump_start_after_first_sample_s: sim
            .as_ref()
            .and_then(|s| s.jump_start.map(|k| s.samples[k].t_s - s.samples[0].t_s)),
        log_channels: sim.as_ref().map(|s| s.channels.clone()),
        warnings,
    })
}

/// `robot.gif` (every frame) and `robot-frame.png` (the frame at the highest trunk position, the
/// flight's apex for a jump).
fn write_animation(opts: &PlotOptions, s: &Sources) -> Result<Vec<Written>, PlotError> {
    let plan_phase = |t: f64| -> Option<&'static str> {
        s.phases
            .iter()
            .find(|p| (p.start_s..p.end_s).contains(&t))
            .map(|p| p.name)
    };
    let label = |t: f64, wire: Option<i8>| {
        let mut l = format!("t = {t:+.3} s");
        if s.plan.is_some() {
            l.push_str(&format!(
                ", plan: {}",
                plan_phase(t).unwrap_or(if t < 0.0 {
                    "before the jump"
                } else {
                    "after the plan"
                })
            ));
        }
        if let Some(w) = wire {
            l.push_str(&format!(", controller: {}", wire_name(w)));
        }
        if s.plan.is_some() && s.sim.is_some() {
            l.push_str("   (grey: plan)");
        }
        l
    };
    let frames = anim::frames(s.plan, s.sim, s.window_s, opts.fps, &label)?;
    let view = anim::View::new(opts.robot, &frames, opts.world);
    let gif = opts.out_dir.join("robot.gif");
    let tmp = opts
        .out_dir
        .join(format!(".robot.gif.tmp{}", std::process::id()));
    let delay_ms = (1000.0 / opts.fps).round() as u32;
    let result = (|| {
        let root = BitMapBackend::gif(&tmp, ANIMATION_SIZE_PX, delay_ms)
            .map_err(|e| draw_err(&gif, e))?
            .into_drawing_area();
        for f in &frames {
            anim::draw_frame(&root, opts.robot, opts.world, &view, f)
                .map_err(|e| draw_err(&gif, e))?;
        }
        drop(root);
        std::fs::rename(&tmp, &gif).map_err(io_err(&gif))
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result?;
    let apex = frames
        .iter()
        .enumerate()
        .max_by(|a, b| a.1.robot.pos_world_m[2].total_cmp(&b.1.robot.pos_world_m[2]))
        .map_or(0, |(k, _)| k);
    let still = opts.out_dir.join("robot-frame.png");
    let png = write_png(&still, ANIMATION_SIZE_PX, |root| {
        anim::draw_frame(root, opts.robot, opts.world, &view, &frames[apex])
    })?;
    Ok(vec![
        Written {
            path: gif.display().to_string(),
            format: "gif",
            width_px: ANIMATION_SIZE_PX.0,
            height_px: ANIMATION_SIZE_PX.1,
            frames: frames.len(),
        },
        png,
    ])
}
