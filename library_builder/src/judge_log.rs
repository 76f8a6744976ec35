//! `jump-library judge`: the verdict on a run recorded as an LCM log (`simulator_state` and
//! `jump_status`, e.g. from lcm-logger beside `cheetah-sim` and `cheetah-jump`) and the node's
//! `--json` events, by the one judge of "landed" (`cheetah_jump::judge`). `scripts/demo` takes its
//! verdict from here.
use anyhow::{bail, Context};
use cheetah_jump::judge::{judge, RunFacts, TruthSample, Verdict};
use cheetah_jump::trajectory::Trajectory;
use cheetah_lcm::log::LogReader;
use cheetah_lcm::{JumpStatusLcmt, SimulatorLcmt};
use std::path::Path;

/// Reads the run and judges it against `traj`. `events`: the node's `--json` lines (its `end`
/// line gives the final state and the fault count, its first `fault` state line the reason).
pub fn judge_log(traj: &Trajectory, log: &Path, events: &Path) -> anyhow::Result<Verdict> {
    let (samples, jump_start) = read_log(log, traj.duration_s())?;
    let text = std::fs::read_to_string(events)
        .with_context(|| format!("--events {}", events.display()))?;
    let mut facts = RunFacts {
        jump_start,
        ..RunFacts::default()
    };
    let mut saw_end = false;
    for (i, line) in text
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty())
    {
        let e: serde_json::Value = serde_json::from_str(line)
            .with_context(|| format!("--events {}: line {}", events.display(), i + 1))?;
        match e["event"].as_str() {
            Some("state") if e["state"] == "fault" && facts.first_fault.is_none() => {
                facts.first_fault = e["reason"].as_str().map(str::to_string);
            }
            Some("end") => {
                saw_end = true;
                facts.final_state = e["state"].as_str().unwrap_or("?").to_string();
                facts.faults = e["faults"].as_u64().map_or(u32::MAX, |f| f as u32);
            }
            _ => {}
        }
    }
    if !saw_end {
        bail!(
            "--events {}: no `end` line (did cheetah-jump --json finish?)",
            events.display()
        );
    }
    Ok(judge(traj, &samples, &facts))
}

/// The log's simulator samples and the index of the one the controller saw when it entered the
/// jump of a trajectory `duration_s` long (None: no jump status in the log).
fn read_log(log: &Path, duration_s: f64) -> anyhow::Result<(Vec<TruthSample>, Option<usize>)> {
    let mut reader = LogReader::open(log).with_context(|| format!("--log {}", log.display()))?;
    let mut samples = Vec::new();
    let mut jump_start_s: Option<f64> = None;
    while let Some(ev) = reader
        .next_event()
        .with_context(|| format!("--log {}", log.display()))?
    {
        match ev.channel.as_str() {
            "simulator_state" => {
                let m: SimulatorLcmt = ev
                    .decode()
                    .with_context(|| format!("--log {}: simulator_state", log.display()))?;
                samples.push(TruthSample::from_simulator_state(&m).map_err(|e| {
                    anyhow::anyhow!("--log {}: simulator_state.quat: {e}", log.display())
                })?);
            }
            "jump_status" if jump_start_s.is_none() => {
                let m: JumpStatusLcmt = ev
                    .decode()
                    .with_context(|| format!("--log {}: jump_status", log.display()))?;
                // The first status of the jump (takeoff or flight) in the log dates its start: its
                // `progress` is the played fraction of the trajectory, so the start was that much
                // of the duration before the last sample. The very first takeoff status (progress
                // 0) may be missing from a log made under load (udpm drops packets; the status
                // repeats at 10 Hz), and any later one gives the same start.
                if matches!(
                    m.state,
                    JumpStatusLcmt::STATE_TAKEOFF | JumpStatusLcmt::STATE_FLIGHT
                ) {
                    if let Some(last) = samples.last() {
                        jump_start_s = Some(last.t_s - f64::from(m.progress) * duration_s);
                    }
                }
            }
            _ => {}
        }
    }
    if samples.is_empty() {
        bail!("--log {}: no simulator_state message", log.display());
    }
    // The last sample at or before the start (half a millisecond of slack for the f32 progress).
    let jump_start = jump_start_s.and_then(|t0| samples.iter().rposition(|s| s.t_s <= t0 + 5e-4));
    Ok((samples, jump_start))
}

#[cfg(test)]
mod tests {
    use super::*;
    use cheetah_lcm::log::EventWriter;

    /// A jump status in the log: the sample index after which it is logged, state, progress.
    type Status = (usize, i8, f32);

    /// A log of 0.6 s of simulator samples at 1 kHz with the jump (0.8 s long) entered at the
    /// sample of 0.2 s, and the jump's statuses `statuses`.
    fn log_with(name: &str, statuses: &[Status]) -> std::path::PathBuf {
        let path =
            std::env::temp_dir().join(format!("judge-log-{}-{name}.lcmlog", std::process::id()));
        let mut w = EventWriter::new(Vec::new(), name.into());
        for k in 0..600 {
            let m = SimulatorLcmt {
                time: k as f64 * 1e-3,
                quat: [1.0, 0.0, 0.0, 0.0],
                ..SimulatorLcmt::default()
            };
            w.write_message(k, "simulator_state", &m).unwrap();
            for &(_, state, progress) in statuses.iter().filter(|s| s.0 == k as usize) {
                let st = JumpStatusLcmt {
                    state,
                    progress,
                    ..JumpStatusLcmt::default()
                };
                w.write_message(k, "jump_status", &st).unwrap();
            }
        }
        std::fs::write(&path, w.into_inner().unwrap()).unwrap();
        path
    }

    #[test]
    fn the_jump_start_is_dated_by_any_of_its_statuses() {
        const TAKEOFF: i8 = JumpStatusLcmt::STATE_TAKEOFF;
        const FLIGHT: i8 = JumpStatusLcmt::STATE_FLIGHT;
        let cases: [(&str, &[Status]); 4] = [
            (
                "all",
                &[
                    (200, TAKEOFF, 0.0),
                    (300, TAKEOFF, 0.125),
                    (400, FLIGHT, 0.25),
                ],
            ),
            ("first-lost", &[(300, TAKEOFF, 0.125), (400, FLIGHT, 0.25)]),
            ("only-flight", &[(400, FLIGHT, 0.25)]),
            ("prepare-only", &[(150, JumpStatusLcmt::STATE_PREPARE, 0.0)]),
        ];
        for (name, statuses) in cases {
            let path = log_with(name, statuses);
            let (samples, start) = read_log(&path, 0.8).unwrap();
            std::fs::remove_file(&path).unwrap();
            assert_eq!(samples.len(), 600, "{name}");
            let want = (name != "prepare-only").then_some(200);
            assert_eq!(start, want, "{name}");
        }
    }
}
