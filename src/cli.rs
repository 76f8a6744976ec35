//! What every binary of the workspace does the same way at its command line: the one check of a
//! number flag (finite and inside the flag's range, the flag named in the error, as clap's own
//! errors do), the stop on SIGINT or SIGTERM (a flag that the run loop polls, so that a
//! signalled run ends as one that reached its `--duration`: files closed, summary printed), and a
//! node's events (one line each, text or JSON) and exit status.
use std::ffi::OsStr;
use std::fmt;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::Arc;

/// The values a float flag accepts: from `min` (inclusive, or exclusive with `min_open`) to `max`
/// (inclusive), in `unit`. Use it as a clap `value_parser`: NaN, infinities and values outside are
/// refused at parse time with the flag and the range in the message.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FloatRange {
    pub min: f64,
    pub min_open: bool,
    pub max: f64,
    pub unit: &'static str,
}

/// A number flag's value was refused.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("`{text}` is not {range}")]
pub struct RangeError {
    pub text: String,
    pub range: String,
}

impl FloatRange {
    /// `[min, max]`.
    pub const fn closed(min: f64, max: f64, unit: &'static str) -> Self {
        Self {
            min,
            min_open: false,
            max,
            unit,
        }
    }

    /// `(min, max]`.
    pub const fn above(min: f64, max: f64, unit: &'static str) -> Self {
        Self {
            min,
            min_open: true,
            max,
            unit,
        }
    }

    /// Any finite number (the range check belongs to what reads it, e.g. a task's validation).
    pub const fn finite(unit: &'static str) -> Self {
        Self::closed(f64::MIN, f64::MAX, unit)
    }

    pub fn contains(&self, v: f64) -> bool {
        let above_min = if self.min_open {
            v > self.min
        } else {
            v >= self.min
        };
        v.is_finite() && above_min && v <= self.max
    }

    /// Parses `text` and checks it.
    pub fn parse(&self, text: &str) -> Result<f64, RangeError> {
        match text.trim().parse::<f64>() {
            Ok(v) if self.contains(v) => Ok(v),
            _ => Err(RangeError {
                text: text.to_string(),
                range: self.to_string(),
            }),
        }
    }
}

impl fmt::Display for FloatRange {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.min == f64::MIN && self.max == f64::MAX {
            return write!(f, "a finite number ({})", self.unit);
        }
        let open = if self.min_open { '(' } else { '[' };
        write!(
            f,
            "a number in {open}{}, {}] {}",
            self.min, self.max, self.unit
        )
    }
}

impl clap::builder::TypedValueParser for FloatRange {
    type Value = f64;

    fn parse_ref(
        &self,
        cmd: &clap::Command,
        arg: Option<&clap::Arg>,
        value: &OsStr,
    ) -> Result<f64, clap::Error> {
        self.parse(&value.to_string_lossy()).map_err(|e| {
            let flag = arg.map_or_else(|| "a value".to_string(), |a| a.to_string());
            let mut cmd = cmd.clone();
            cmd.error(
                clap::error::ErrorKind::ValueValidation,
                format!("invalid value for {flag}: {e}"),
            )
        })
    }
}

/// SIGINT (Ctrl-C) or SIGTERM: the first one asks the run loop to stop ([`Stop::signal`]); a
/// second one ends the process at once with status 128 + the signal, for a loop that is stuck.
pub struct Stop {
    signal: Arc<AtomicUsize>,
}

/// The signals that stop a node.
pub const STOP_SIGNALS: [i32; 2] = [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM];

impl Stop {
    /// Installs the handlers (once per process).
    pub fn install() -> std::io::Result<Self> {
        let signal = Arc::new(AtomicUsize::new(0));
        let seen = Arc::new(AtomicBool::new(false));
        for sig in STOP_SIGNALS {
            // Registered first, so that it sees the flag as the previous signal left it.
            signal_hook::flag::register_conditional_shutdown(sig, 128 + sig, Arc::clone(&seen))?;
            signal_hook::flag::register(sig, Arc::clone(&seen))?;
            signal_hook::flag::register_usize(sig, Arc::clone(&signal), sig as usize)?;
        }
        Ok(Self { signal })
    }

    /// `lcm.handle_timeout`, except that a wait interrupted by the signal (liblcm's select fails
    /// with EINTR then) counts as "nothing handled", so that the loop sees the stop and ends
    /// cleanly instead of failing.
    pub fn handle(
        &self,
        lcm: &cheetah_lcm::Lcm,
        timeout: std::time::Duration,
    ) -> Result<bool, cheetah_lcm::LcmError> {
        match lcm.handle_timeout(timeout) {
            Err(cheetah_lcm::LcmError::HandleFailed { .. }) if self.signal().is_some() => Ok(false),
            r => r,
        }
    }

    /// The signal received, if any.
    pub fn signal(&self) -> Option<i32> {
        match self.signal.load(Ordering::Relaxed) {
            0 => None,
            s => Some(s as i32),
        }
    }
}

/// `SIGINT`, `SIGTERM` or `signal N`.
pub fn signal_name(sig: i32) -> String {
    match sig {
        signal_hook::consts::SIGINT => "SIGINT".into(),
        signal_hook::consts::SIGTERM => "SIGTERM".into(),
        s => format!("signal {s}"),
    }
}

/// "; stopped by SIGTERM, exit status 143" for a summary line, or nothing.
pub fn stop_note(signal: Option<i32>) -> String {
    signal.map_or(String::new(), |s| {
        format!(
            "; stopped by {}, exit status {}",
            signal_name(s),
            signal_exit_status(s)
        )
    })
}

/// The events of a node (`cheetah-jump`, `cheetah-sim`): one line each, `[KIND] text`, or with
/// `--json` one JSON object `{"event": KIND, ...fields}`.
///
/// Both forms go to stdout: an event is the node's output, the record of its run, whoever reads
/// it (a person, `scripts/demo`, the tests), and stderr is left to what went wrong (the
/// `BINARY: error: ...` of [`node_exit`], warnings); `>run.jsonl` keeps the whole run and `2>`
/// only its failures, in either form.
#[derive(Clone, Copy, Debug)]
pub struct Events {
    pub json: bool,
}

impl Events {
    /// Prints event `kind`: `text` for a person, or `fields` (an object, or null for none) with
    /// `"event": kind` as JSON. A closed stdout (the reader went away) must not stop or panic the
    /// node, so a failed write is ignored.
    pub fn event(&self, kind: &str, text: &str, fields: serde_json::Value) {
        use std::io::Write as _;
        let mut out = std::io::stdout().lock();
        let _ = if self.json {
            let mut v = match fields {
                serde_json::Value::Object(o) => o,
                _ => serde_json::Map::new(),
            };
            v.insert("event".into(), kind.into());
            writeln!(out, "{}", serde_json::Value::Object(v))
        } else {
            writeln!(out, "[{kind}] {text}")
        };
    }
}

/// A node's exit: 0 when it ended by itself, 128 + the signal that stopped it cleanly, 1 with
/// the error printed (as `BINARY: error: ...`, every cause) when it failed.
pub fn node_exit(binary: &str, result: anyhow::Result<Option<i32>>) -> std::process::ExitCode {
    match result {
        Ok(None) => std::process::ExitCode::SUCCESS,
        Ok(Some(sig)) => std::process::ExitCode::from(signal_exit_status(sig)),
        Err(e) => {
            eprintln!("{binary}: error: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}

/// The exit status of a run stopped by `sig`: 128 + the signal, the shell's convention, so that a
/// caller can tell it from a run that ended by itself (status 0) or failed (status 1).
pub fn signal_exit_status(sig: i32) -> u8 {
    (128 + sig).clamp(0, 255) as u8
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ranges_refuse_nan_infinity_and_the_outside() {
        let r = FloatRange::above(0.0, 10.0, "s");
        assert_eq!(r.parse("2.5"), Ok(2.5));
        assert_eq!(r.parse("10"), Ok(10.0));
        for bad in [
            "nan",
            "NaN",
            "inf",
            "-inf",
            "0",
            "-1",
            "1e30",
            "10.000001",
            "x",
            "",
        ] {
            let e = r.parse(bad).unwrap_err();
            assert_eq!(
                e.to_string(),
                format!("`{bad}` is not a number in (0, 10] s")
            );
        }
        let c = FloatRange::closed(0.0, 1.0, "m");
        assert_eq!(c.parse("0"), Ok(0.0));
        assert!(c.parse("-0.1").is_err());
        let f = FloatRange::finite("m");
        assert_eq!(f.parse("-1e300"), Ok(-1e300));
        assert!(f.parse("1e309").is_err(), "overflows to infinity");
        assert!(f.parse("nan").is_err());
    }

    #[test]
    fn clap_names_the_flag() {
        use clap::{Arg, Command};
        let cmd = Command::new("t").arg(
            Arg::new("duration")
                .long("duration")
                .value_name("S")
                .value_parser(FloatRange::above(0.0, 1e6, "s")),
        );
        let e = cmd
            .clone()
            .try_get_matches_from(["t", "--duration", "nan"])
            .unwrap_err();
        let text = e.to_string();
        assert!(
            text.contains("--duration <S>") && text.contains("(0, 1000000] s"),
            "{text}"
        );
        let m = cmd.try_get_matches_from(["t", "--duration", "3"]).unwrap();
        assert_eq!(m.get_one::<f64>("duration"), Some(&3.0));
    }
}
