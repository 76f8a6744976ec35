//! The physics step allocates nothing: a counting global allocator watches `Simulator::step` and
//! a control period with contact, a box in the world and the leg law active.
use cheetah_jump::robot::RobotDescription;
use cheetah_sim::world::BoxObstacle;
use cheetah_sim::{LegCommand, Simulator, World};
use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

struct Counting;

static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn physics_steps_do_not_allocate() {
    let r = RobotDescription::resolve("mini-cheetah").unwrap();
    let mut w = World::flat();
    w.boxes.push(BoxObstacle {
        name: "step".into(),
        min_m: [0.1, -0.5, 0.0],
        max_m: [0.5, 0.5, 0.02],
        friction: Some(0.8),
    });
    let mut sim = Simulator::new(&r, &w).unwrap();
    let mut cmd = LegCommand::joint_pd([0.0, -0.8, 1.6].repeat(4).try_into().unwrap(), 80.0, 2.0);
    cmd.kp_cartesian = [100.0; 12];
    cmd.kd_cartesian = [5.0; 12];
    cmd.p_des = [0.0, 0.0, -0.28].repeat(4).try_into().unwrap();
    sim.set_command(&cmd).unwrap();
    sim.advance(0.05, |_| {});
    let before = ALLOCATIONS.load(Ordering::Relaxed);
    let mut events = 0;
    for _ in 0..500 {
        sim.step();
        sim.advance(1e-3, |_| events += 1);
    }
    let after = ALLOCATIONS.load(Ordering::Relaxed);
    assert!(sim.contacts.iter().any(|c| c.in_contact));
    assert_eq!(
        after - before,
        0,
        "{} allocations in 500 steps",
        after - before
    );
}
