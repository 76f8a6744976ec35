//! The exit statuses of `jump-library`, in one place. 0 and 1 are Rust's (success, an error
//! returned from `main`), 2 is clap's usage error; the statuses from 3 on are the verdicts of a
//! command that ran to its end. Every subcommand lists the ones it can end with in its `--help`
//! ([`with_exit_help`]), and the top-level `--help` lists them all.
use clap::Command;

/// How `jump-library` ends.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u8)]
pub enum Exit {
    /// The command did what it was asked.
    Success = 0,
    /// An error (a file that cannot be read or written, an invalid task or spec, ...), printed.
    Error = 1,
    /// A usage error (a flag unknown, missing or out of range), refused by clap before anything
    /// runs.
    Usage = 2,
    /// No feasible trajectory: no design met every level (`plan`).
    Infeasible = 3,
    /// The independent checker refused the planner's feasible trajectory (`plan`).
    CheckerDisagrees = 4,
    /// The plan did not land in the closed loop (`plan --verify`, `verify`, `judge`).
    NotLanded = 5,
    /// No library entry for the request: none of that motion, or none clearing its obstacles
    /// (`select`).
    NoEntry = 6,
}

use Exit::*;

/// Every status, in order.
const ALL: [Exit; 7] = [
    Success,
    Error,
    Usage,
    Infeasible,
    CheckerDisagrees,
    NotLanded,
    NoEntry,
];

impl Exit {
    pub fn code(self) -> i32 {
        self as i32
    }

    /// The line of `--help` that explains the status.
    fn meaning(self) -> &'static str {
        match self {
            Success => "success",
            Error => "error (printed on stderr)",
            Usage => "usage error: a flag unknown, missing or out of range (clap)",
            Infeasible => "no feasible trajectory (plan)",
            CheckerDisagrees => "the independent checker refuses the planned trajectory (plan)",
            NotLanded => "the plan does not land in the closed loop (plan --verify, verify, judge)",
            NoEntry => "no library entry for the request (select)",
        }
    }
}

/// The statuses subcommand `name` can end with.
fn statuses_of(name: &str) -> &'static [Exit] {
    match name {
        // Every status up to the closed loop's.
        "plan" => &ALL[..=NotLanded as usize],
        "verify" | "judge" => &[Success, Error, Usage, NotLanded],
        "select" => &[Success, Error, Usage, NoEntry],
        _ => &[Success, Error, Usage],
    }
}

/// "Exit status:" and one line per status.
fn help(statuses: &[Exit]) -> String {
    let mut s = String::from("Exit status:");
    for e in statuses {
        s.push_str(&format!("\n  {}  {}", e.code(), e.meaning()));
    }
    s
}

/// `cmd` with the exit statuses in the `--help` of every subcommand (after its own after-help)
/// and all of them in the top-level `--help`.
pub fn with_exit_help(cmd: Command) -> Command {
    let names: Vec<String> = cmd
        .get_subcommands()
        .map(|c| c.get_name().to_string())
        .collect();
    let mut cmd = cmd.after_help(help(&ALL));
    for name in names {
        cmd = cmd.mut_subcommand(&name, |c| {
            let own = c.get_after_help().map(|h| format!("{h}\n\n"));
            let text = format!("{}{}", own.unwrap_or_default(), help(statuses_of(&name)));
            c.after_help(text)
        });
    }
    cmd
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn statuses_are_distinct_and_in_order() {
        for (i, e) in ALL.iter().enumerate() {
            assert_eq!(e.code(), i as i32);
        }
    }
}
