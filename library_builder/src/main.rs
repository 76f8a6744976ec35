//! `jump-library`: the offline builder CLI (plan, build, select, report, export).
use clap::Parser;

/// Offline builder of the cheetah-jump pre-motion library.
#[derive(Parser)]
#[command(version, about)]
struct Cli {}

fn main() -> anyhow::Result<()> {
    let _cli = Cli::parse();
    Ok(())
}
