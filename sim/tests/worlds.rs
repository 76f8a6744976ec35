//! The shipped world files load, and boxes carry the robot like the ground does.
use cheetah_jump::robot::RobotDescription;
use cheetah_sim::world::Posture;
use cheetah_sim::{LegCommand, Simulator, World};
use std::path::{Path, PathBuf};

fn worlds_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("worlds")
}

#[test]
fn shipped_worlds_load() {
    for name in ["flat.yaml", "desk-27cm.yaml", "bar-30cm.yaml"] {
        let w = World::load(&worlds_dir().join(name)).unwrap();
        assert!(
            w.sensor_noise.is_off(),
            "{name}: noise must be off by default"
        );
    }
    let flat = World::load(&worlds_dir().join("flat.yaml")).unwrap();
    assert_eq!(flat, World::flat());
}

#[test]
fn bad_world_names_the_field() {
    let text = std::fs::read_to_string(worlds_dir().join("desk-27cm.yaml"))
        .unwrap()
        .replace("max_m: [1.20, 0.6, 0.27]", "max_m: [0.20, 0.6, 0.27]");
    let e = World::from_yaml_str(&text, Path::new("edited.yaml"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("edited.yaml") && e.contains("boxes[0]"), "{e}");
    let text = "ground_friction: 0.5\ninitial: {posture: sitting}\n";
    let e = World::from_yaml_str(text, Path::new("w.yaml"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("w.yaml"), "{e}");
}

#[test]
fn robot_stands_on_the_desk() {
    let r = RobotDescription::resolve("mini-cheetah").unwrap();
    let mut w = World::load(&worlds_dir().join("desk-27cm.yaml")).unwrap();
    w.initial.x_m = 0.8;
    w.initial.posture = Posture::Standing;
    // Feet just above the desk top.
    let probe = Simulator::new(&r, &w).unwrap();
    let stand_h = probe.state.pos_world_m.z;
    w.initial.height_m = Some(0.27 + stand_h + 0.002);
    let mut sim = Simulator::new(&r, &w).unwrap();
    let mut q = [0.0; 12];
    for (i, v) in q.iter_mut().enumerate() {
        *v = r.stand_q_rad[i % 3];
    }
    sim.set_command(&LegCommand::joint_pd(q, 80.0, 2.0))
        .unwrap();
    sim.advance(1.5, |_| {});
    let z = sim.state.pos_world_m.z;
    assert!((z - (0.27 + stand_h)).abs() < 0.01, "trunk at {z} m");
    assert!(sim.contacts[..4].iter().all(|c| c.in_contact));
}

#[test]
fn lying_posture_rests_on_the_ground_without_motors() {
    // Folded legs, motors off: the robot settles on its trunk and knees and stays put; a collision
    // is reported for every trunk corner or knee that comes to rest on the ground.
    let r = RobotDescription::resolve("mini-cheetah").unwrap();
    let mut w = World::flat();
    w.initial.posture = Posture::Lying;
    let mut sim = Simulator::new(&r, &w).unwrap();
    let z0 = sim.state.pos_world_m.z;
    let mut hits = 0;
    sim.advance(2.0, |_| hits += 1);
    assert!(sim.state.is_finite());
    let z = sim.state.pos_world_m.z;
    assert!(z > 0.0 && z <= z0 + 1e-3, "trunk from {z0} to {z} m");
    let speed = sim.state.twist_body.norm() + sim.state.qd_rad_s.norm();
    assert!(speed < 1e-2, "still moving after 2 s: {speed}");
    assert!(hits > 0 && sim.collision_count as usize == hits);
}
