//! `ddt-train`: build preference datasets, train reward trees, evaluate, explain and export them.
//! Thin: parses arguments into library configs and calls the library.
//! The commands live in [`cli`], one module per group.

mod cli;

use anyhow::Result;
use clap::Parser;

fn main() -> Result<()> {
    let args = cli::args::Cli::parse();
    // The thread count is chosen once, before any work: the flag, else DDT_THREADS (checked).
    match args.threads {
        Some(n) => ddt_learn::parallel::set_threads(n)?,
        None => {
            ddt_learn::parallel::threads_from_env()?;
        }
    }
    cli::run(args.command)
}
