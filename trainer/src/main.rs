//! `ddt-train`: build preference datasets, train reward trees, evaluate, explain and export them.
//! Thin: parses arguments into library configs and calls the library.
//! The commands live in [`cli`], one module per group.

mod cli;

use anyhow::Result;
use clap::Parser;

fn main() -> Result<()> {
    cli::run(cli::args::Cli::parse().command)
}
