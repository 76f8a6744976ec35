//! The world a task is for (`World::for_task`): its friction, its platform and its obstacles as
//! boxes where the planner puts them; a landing below the start ground refused.
use cheetah_jump::planner::task::{MotionKind, Obstacle, Task};
use cheetah_sim::World;

fn resolved(t: &Task) -> cheetah_jump::planner::task::ResolvedTask {
    t.resolve(0.4).unwrap()
}

#[test]
fn a_desk_is_a_platform_from_its_edge_as_high_as_dz() {
    let mut t = Task::new(MotionKind::FrontJump);
    t.dx_m = Some(0.5);
    t.dz_m = Some(0.27);
    t.platform_edge_m = Some(0.3);
    t.ground_friction = Some(0.7);
    let w = World::for_task(&resolved(&t)).unwrap();
    assert_eq!(w.ground_friction, 0.7);
    assert_eq!(w.boxes.len(), 1);
    let b = &w.boxes[0];
    assert_eq!(b.min_m[0], 0.3);
    assert!(
        b.max_m[0] >= 0.5 + 0.3,
        "the landing feet stand on it: {b:?}"
    );
    assert_eq!((b.min_m[2], b.max_m[2]), (0.0, 0.27));
    assert!(b.min_m[1] < -0.2 && b.max_m[1] > 0.2);
}

#[test]
fn obstacles_are_boxes_along_the_travel_axis() {
    let o = |start_m, end_m, height_m| Obstacle {
        start_m,
        end_m,
        height_m,
        margin_m: 0.02,
    };
    let mut window = Task::new(MotionKind::FrontJump);
    window.dx_m = Some(0.9);
    window.ground_obstacles.push(o(0.4, 0.42, 0.3));
    window.aerial_obstacles.push(o(0.4, 0.42, 0.8));
    let w = World::for_task(&resolved(&window)).unwrap();
    assert_eq!(w.boxes.len(), 2);
    assert_eq!((w.boxes[0].min_m[0], w.boxes[0].max_m[0]), (0.4, 0.42));
    assert_eq!((w.boxes[0].min_m[2], w.boxes[0].max_m[2]), (0.0, 0.3));
    assert_eq!(w.boxes[1].min_m[2], 0.8);
    // A lateral motion puts its band along y.
    let mut flip = Task::new(MotionKind::LeftFlip);
    flip.dy_m = Some(0.7);
    flip.ground_obstacles.push(o(0.3, 0.4, 0.27));
    let w = World::for_task(&resolved(&flip)).unwrap();
    assert_eq!((w.boxes[0].min_m[1], w.boxes[0].max_m[1]), (0.3, 0.4));
    assert!(w.boxes[0].min_m[0] < 0.0 && w.boxes[0].max_m[0] > 0.0);
}

#[test]
fn a_spin_is_flat_and_a_lower_landing_is_refused() {
    let spin = World::for_task(&resolved(&Task::new(MotionKind::YawSpin))).unwrap();
    assert!(spin.boxes.is_empty());
    let mut down = Task::new(MotionKind::FrontJump);
    down.dx_m = Some(0.5);
    down.dz_m = Some(-0.1);
    let e = World::for_task(&resolved(&down)).unwrap_err();
    assert!(e.contains("dz"), "{e}");
}
