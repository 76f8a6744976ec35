//! Lock-step benchmark over LCM: starts `cheetah-sim --lockstep` as a separate process and drives
//! it with a standing command, one command per control period, waiting for each reply; prints
//! simulated seconds per wall second. Run inside a network namespace with a multicast route:
//!
//!     scripts/lcm-sandbox cargo run --release -p cheetah-sim --example lockstep_bench -- \
//!         target/release/cheetah-sim 1000 20
//!
//! Arguments: path of the cheetah-sim binary, control rate (Hz), simulated seconds.
use anyhow::{bail, Context, Result};
use cheetah_jump::controller::wire::leg_command_to_lcm;
use cheetah_lcm::{Lcm, LegControlDataLcmt};
use cheetah_sim::messages::{CH_COMMAND, CH_DATA};
use cheetah_sim::LegCommand;
use std::cell::Cell;
use std::process::Command;
use std::rc::Rc;
use std::time::{Duration, Instant};

fn main() -> Result<()> {
    let args: Vec<String> = std::env::args().collect();
    if args.len() != 4 {
        bail!("usage: lockstep_bench CHEETAH_SIM_BINARY RATE_HZ SIM_SECONDS");
    }
    let rate: f64 = args[2].parse().context("RATE_HZ")?;
    let seconds: f64 = args[3].parse().context("SIM_SECONDS")?;
    let periods = (seconds * rate).round() as u64;
    let url = "udpm://239.255.76.67:7667?ttl=0";
    let lcm = Lcm::new(Some(url))?;
    let replies = Rc::new(Cell::new(0u64));
    let r = Rc::clone(&replies);
    lcm.subscribe(CH_DATA, move |_, _m: LegControlDataLcmt, _| {
        r.set(r.get() + 1)
    })?;
    let mut child = Command::new(&args[1])
        .args(["--lockstep", "--json", "--lcm-url", url, "--rate", &args[2]])
        .args(["--duration", &format!("{seconds}")])
        .spawn()
        .with_context(|| args[1].clone())?;
    let robot = cheetah_jump::robot::RobotDescription::resolve("mini-cheetah")?;
    let mut q = [0.0; 12];
    for (i, v) in q.iter_mut().enumerate() {
        *v = robot.stand_q_rad[i % 3];
    }
    let cmd = leg_command_to_lcm(&LegCommand::joint_pd(q, 80.0, 2.0));
    let wait = |n: u64| -> Result<()> {
        let t0 = Instant::now();
        while replies.get() < n {
            if t0.elapsed() > Duration::from_secs(10) {
                bail!("no reply {n} from cheetah-sim");
            }
            lcm.handle_timeout(Duration::from_millis(100))?;
        }
        Ok(())
    };
    wait(1)?;
    let start = Instant::now();
    for k in 0..periods {
        lcm.publish(CH_COMMAND, &cmd)?;
        wait(k + 2)?;
    }
    let wall = start.elapsed().as_secs_f64();
    child.wait()?;
    println!(
        "{{\"event\":\"lockstep_bench\",\"periods\":{periods},\"rate_hz\":{rate},\"simulated_s\":{seconds},\"wall_s\":{wall:.4},\"real_time_factor\":{:.2},\"round_trip_us\":{:.1}}}",
        seconds / wall,
        wall / periods as f64 * 1e6
    );
    Ok(())
}
