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
    let mut reader = LogReader::open(log).with_context(|| format!("--log {}", log.display()))?;
    let mut samples = Vec::new();
    let mut jump_start = None;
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
            "jump_status" if jump_start.is_none() => {
                let m: JumpStatusLcmt = ev
                    .decode()
                    .with_context(|| format!("--log {}: jump_status", log.display()))?;
                // The sample the controller saw when it entered the jump is the last one before
                // its first takeoff status.
                if m.state == JumpStatusLcmt::STATE_TAKEOFF && !samples.is_empty() {
                    jump_start = Some(samples.len() - 1);
                }
            }
            _ => {}
        }
    }
    if samples.is_empty() {
        bail!("--log {}: no simulator_state message", log.display());
    }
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
