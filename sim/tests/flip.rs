//! Upstream's `mc_flip.dat` played open loop with the stock timeline and gains on the
//! `mini-cheetah` model: does the robot land after a full backward rotation?
use cheetah_jump::robot::RobotDescription;
use cheetah_sim::model::PointKind;
use cheetah_sim::playback::{FlipPhase, Plan, StockBackflip, STOCK_CONTROL_DT_S};
use cheetah_sim::{Simulator, World};
use nalgebra::Vector3;
use std::path::PathBuf;

/// Upstream's `.dat` plans, kept in the repository (`data/cheetah-software/`).
fn upstream_data() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../data/cheetah-software")
}

/// What a flip run did.
#[derive(Debug)]
pub struct FlipOutcome {
    /// Rotation about the world y axis from the start of the playback, rad (a backflip is
    /// negative).
    pitch_total_rad: f64,
    /// Largest trunk height, m.
    apex_m: f64,
    /// Trunk z axis dotted with world z at the end.
    upright: f64,
    final_height_m: f64,
    /// Trunk corners and knees touching anything after the playback started.
    trunk_hits: usize,
    knee_hits: usize,
    /// Feet on the ground at the end.
    feet_down_at_end: usize,
    /// Time from playback start to the first foot contact after the flight, s.
    landing_s: Option<f64>,
}

fn run_flip(robot: &RobotDescription, tau_mult: f64) -> FlipOutcome {
    let plan = Plan::load(&upstream_data().join("mc_flip.dat")).unwrap();
    assert_eq!(plan.frames.len(), 760);
    let world = World::flat();
    let mut sim = Simulator::new(robot, &world).unwrap();
    let mut q_entry = [0.0; 12];
    for (i, q) in q_entry.iter_mut().enumerate() {
        *q = robot.stand_q_rad[i % 3];
    }
    // Settle standing first, as the robot would be in balance stand or recovery stand.
    sim.set_command(&cheetah_sim::LegCommand::joint_pd(q_entry, 20.0, 2.0))
        .unwrap();
    sim.advance(0.5, |_| {});
    let mut flip = StockBackflip::new(plan, q_entry);
    flip.tau_mult = tau_mult;
    let start = flip.playback_start_tick();
    let end = start + (1.5 / STOCK_CONTROL_DT_S) as usize;
    let mut out = FlipOutcome {
        pitch_total_rad: 0.0,
        apex_m: 0.0,
        upright: 0.0,
        final_height_m: 0.0,
        trunk_hits: 0,
        knee_hits: 0,
        feet_down_at_end: 0,
        landing_s: None,
    };
    let mut airborne = false;
    let dt = sim.world.physics_dt_s;
    let steps_per_tick = (STOCK_CONTROL_DT_S / dt).round() as usize;
    for tick in 0..end {
        sim.set_command(&flip.command(tick)).unwrap();
        for _ in 0..steps_per_tick {
            sim.step();
            if tick < start {
                continue;
            }
            let w = sim.state.twist_body.fixed_rows::<3>(0).into_owned();
            let w_world = sim.state.rot_world_body * w;
            out.pitch_total_rad += w_world.y * dt;
            out.apex_m = out.apex_m.max(sim.state.pos_world_m.z);
            for e in sim.events() {
                match e.point {
                    PointKind::Corner(_) => out.trunk_hits += 1,
                    PointKind::Knee(leg) => {
                        out.knee_hits += 1;
                        eprintln!(
                            "knee {leg} touched at {:.3} s after playback start, trunk z {:.3}, pitch {:.2}",
                            (tick - start) as f64 * STOCK_CONTROL_DT_S,
                            sim.state.pos_world_m.z,
                            out.pitch_total_rad
                        );
                    }
                    PointKind::Foot(_) => {}
                }
            }
            let feet_down = sim.contacts[..4].iter().any(|c| c.in_contact);
            if !feet_down {
                airborne = true;
            } else if airborne && out.landing_s.is_none() {
                out.landing_s = Some((tick - start) as f64 * STOCK_CONTROL_DT_S);
            }
        }
        if tick == start + 100 || tick == start + 200 || tick == start + 300 {
            eprintln!(
                "tick {tick} ({:?}): z {:.3} pitch {:.2} feet {:?}",
                flip.phase(tick),
                sim.state.pos_world_m.z,
                out.pitch_total_rad,
                sim.contacts[..4]
                    .iter()
                    .map(|c| c.in_contact)
                    .collect::<Vec<_>>()
            );
        }
    }
    assert_eq!(flip.phase(end - 1), FlipPhase::Landing);
    let z_axis = sim.state.rot_world_body * Vector3::z();
    out.upright = z_axis.z;
    out.final_height_m = sim.state.pos_world_m.z;
    out.feet_down_at_end = sim.contacts[..4].iter().filter(|c| c.in_contact).count();
    out
}

#[test]
fn stock_backflip_lands_after_a_full_backward_rotation() {
    let r = RobotDescription::resolve("mini-cheetah").unwrap();
    let o = run_flip(&r, 1.2);
    println!("mini-cheetah, stock backflip: {o:?}");
    let full = -2.0 * std::f64::consts::PI;
    assert!(
        (o.pitch_total_rad - full).abs() < 0.35,
        "rotated {:.2} rad, a backflip is {full:.2}",
        o.pitch_total_rad
    );
    assert!(o.apex_m > 0.4, "{o:?}");
    assert!(o.upright > 0.95, "not upright after landing: {o:?}");
    assert_eq!(o.feet_down_at_end, 4, "{o:?}");
    assert_eq!(o.trunk_hits, 0, "trunk hit the ground: {o:?}");
    assert!(o.landing_s.is_some(), "{o:?}");
}

#[test]
fn without_the_feed_forward_torques_it_does_not_land_on_its_feet() {
    // The same timeline with tau_mult = 0: tracking the plan's angles with Kp 10 alone throws the
    // robot only about half way over and it comes down on its back, so the landing above is the
    // plan's torques at work, not an artefact of the contact model.
    let r = RobotDescription::resolve("mini-cheetah").unwrap();
    let o = run_flip(&r, 0.0);
    println!("mini-cheetah, no feed-forward: {o:?}");
    assert!(o.pitch_total_rad.abs() < 5.0, "{o:?}");
    assert!(o.upright < 0.5 || o.trunk_hits > 0, "{o:?}");
}
