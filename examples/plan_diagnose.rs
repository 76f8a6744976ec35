//! Prints, for one design vector of one task, every 2 ms sample of the planner's model as CSV:
//! phase, CoM, angle, and per computed leg the joint angles, rates, torques and the joint heights
//! above the local floor. A tool for finding where and why a design breaks a constraint level
//! (the planner's JSON output carries the best design, not the sample where it fails). On stderr,
//! the design's phase times and takeoff state, then every level's violation and worst excess:
//!
//!     cargo run --release --example plan_diagnose -- --task task.yaml --design 0.3,0.2,...
use std::path::PathBuf;

use anyhow::{bail, Context, Result};
use clap::Parser;

use cheetah_jump::planner::model::{JumpProblem, Level, Plan, Sample, Walker, N_LEVELS};
use cheetah_jump::planner::task::Task;
use cheetah_jump::robot::description::RobotDescription;

/// Sample-by-sample dump of a design (CSV on stdout).
#[derive(Parser, Debug)]
struct Args {
    /// Task file (YAML, or JSON when it ends in .json; docs/task-format.md).
    #[arg(long)]
    task: PathBuf,
    /// The design vector, comma separated, in the order of the planner's `design_names`.
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    design: Vec<f64>,
    /// Robot description: a built-in name or a YAML file.
    #[arg(long, default_value = "mini-cheetah-paper")]
    robot: String,
}

fn main() -> Result<()> {
    let a = Args::parse();
    let task: Task = if a.task.extension().is_some_and(|e| e == "json") {
        let text = std::fs::read_to_string(&a.task)
            .with_context(|| format!("{}: cannot read", a.task.display()))?;
        serde_json::from_str(&text)
            .with_context(|| format!("{}: invalid task", a.task.display()))?
    } else {
        cheetah_jump::yaml::load(&a.task)?
    };
    let robot =
        RobotDescription::resolve(&a.robot).with_context(|| format!("--robot {}", a.robot))?;
    let problem = JumpProblem::new(&robot, &task).map_err(|e| anyhow::anyhow!("{e}"))?;
    if a.design.len() != problem.lower.len() {
        bail!(
            "--design: {} values given, the task needs {}",
            a.design.len(),
            problem.lower.len()
        );
    }
    let mut plan = Plan::default();
    if !problem.decode(&a.design, &mut plan) {
        bail!("--design does not decode (no flight time or singular phase)");
    }
    eprintln!(
        "t1 {:.4} t2 {:.4} t3 {:.4} takeoff s {:.4} z {:.4} vs {:.4} vz {:.4} theta {:.4} omega {:.4}",
        plan.t1, plan.t2, plan.t3, plan.s_to, plan.z_to, plan.vs_to, plan.vz_to, plan.th_to, plan.om_to
    );
    let mut scratch = cheetah_jump::planner::de::Objective::new_scratch(&problem);
    let mut eval = cheetah_jump::planner::de::Evaluation::default();
    let mut worst = [0.0; N_LEVELS];
    problem.evaluate_detailed(&a.design, &mut scratch, false, &mut eval, &mut worst);
    for level in Level::ALL {
        let i = level.index();
        eprintln!(
            "level {i} {}: violation {:.4} worst {:.4} {}",
            level.name(),
            eval.violation[i],
            worst[i],
            level.unit()
        );
    }
    eprintln!("energy {:.3} J", eval.energy_j);
    let mut walker = Walker {
        q_prev: problem.q_start,
        swing: Default::default(),
    };
    let mut s = Sample::default();
    let mut head = String::from("t,phase,com_x,com_y,com_z,theta,omega");
    for leg in 0..4 {
        for n in [
            "q0", "q1", "q2", "qd0", "qd1", "qd2", "tau0", "tau1", "tau2", "hip_z", "knee_z",
            "foot_z", "reach",
        ] {
            head.push_str(&format!(",l{leg}_{n}"));
        }
    }
    println!("{head}");
    for k in 0..problem.n_samples(&plan) {
        let t = k as f64 * problem.dt_s;
        problem.sample(&plan, t, &mut walker, &mut s);
        let c = s.body.com_pos_world;
        let mut row = format!(
            "{t:.3},{:?},{:.4},{:.4},{:.4},{:.4},{:.4}",
            s.body.phase, c[0], c[1], c[2], s.body.theta_rad, s.body.omega_rad_s
        );
        for leg in 0..4 {
            let g =
                |p: &nalgebra::Vector3<f64>| p[2] - problem.ground_height(problem.travel_coord(p));
            let reach = if s.body.contact[leg] {
                let (p, _) = problem.stance_foot_hip(&plan, &s.body, leg);
                problem.reach_excess(leg, &p)
            } else {
                f64::NAN
            };
            let (q, qd, tau) = (s.q[leg], s.qd[leg], s.tau[leg]);
            row.push_str(&format!(
                ",{:.4},{:.4},{:.4},{:.3},{:.3},{:.3},{:.3},{:.3},{:.3},{:.4},{:.4},{:.4},{:.4}",
                q[0],
                q[1],
                q[2],
                qd[0],
                qd[1],
                qd[2],
                tau[0],
                tau[1],
                tau[2],
                g(&s.hip_world[leg]),
                g(&s.knee_world[leg]),
                g(&s.foot_world[leg]),
                reach
            ));
        }
        println!("{row}");
    }
    Ok(())
}
