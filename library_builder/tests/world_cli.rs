//! `jump-library world` as a user runs it: the world a task is for, written so that `cheetah-sim
//! --world` reads back the world the planner proves the plan in; and its refusals.
use cheetah_jump::planner::task::{MotionKind, Obstacle, Task};
use cheetah_jump::robot::{LegKinematics, RobotDescription};
use std::process::Command;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_jump-library"))
}

/// The desk of the paper's figure with a box before it: the file `world` writes loads as the
/// simulator's world and is the one `World::for_task` builds for the task (the platform from its
/// edge, the box, the task's friction).
#[test]
fn the_written_world_is_the_tasks_world() {
    let dir = std::env::temp_dir().join(format!("jump-world-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let out = dir.join("desk.yaml");
    let o = bin()
        .args([
            "world",
            "--motion",
            "front-jump",
            "--dx",
            "0.5",
            "--dz",
            "0.27",
            "--platform-edge",
            "0.3",
            "--ground-obstacle",
            "start=0.1,end=0.15,height=0.05",
            "--friction",
            "0.6",
            "--out",
        ])
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let written = cheetah_sim::World::load(&out).unwrap();
    let box_before = Obstacle {
        start_m: 0.1,
        end_m: 0.15,
        height_m: 0.05,
        margin_m: 0.02,
    };
    let mut task = Task::with_targets(
        MotionKind::FrontJump,
        [Some(0.5), None, Some(0.27), None],
        &[box_before],
        &[],
    );
    task.platform_edge_m = Some(0.3);
    task.ground_friction = Some(0.6);
    let robot = RobotDescription::builtin("mini-cheetah-paper").unwrap();
    let kin = LegKinematics::new(&robot);
    let mut expected =
        cheetah_sim::World::for_task(&task.resolve(kin.l2_m + kin.l3_m).unwrap()).unwrap();
    // A file's boxes are where it puts them (from the origin the robot is placed at): without a
    // trajectory, the task's boxes from there.
    assert!(expected.boxes_from_standing_robot);
    expected.boxes_from_standing_robot = false;
    assert_eq!(written, expected);
    assert_eq!(written.boxes.len(), 2, "{written:?}");
    assert_eq!(written.ground_friction, 0.6);
    let _ = std::fs::remove_dir_all(&dir);
}

/// A landing below the start ground has no world (the robot would start on a box): refused with
/// the reason, nothing written.
#[test]
fn a_landing_below_the_start_is_refused() {
    let out =
        std::env::temp_dir().join(format!("jump-world-cli-below-{}.yaml", std::process::id()));
    let o = bin()
        .args([
            "world",
            "--motion",
            "front-jump",
            "--dx",
            "0.4",
            "--dz",
            "-0.1",
            "--out",
        ])
        .arg(&out)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("below the start ground"), "{err}");
    assert!(!out.exists());
}
