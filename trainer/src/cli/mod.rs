//! The `ddt-train` binary's own modules (not part of the library): argument parsing and one
//! module per group of commands. Errors are `anyhow` here, `DataError` in the library.

pub(crate) mod args;
pub(crate) mod bench;
pub(crate) mod data;
pub(crate) mod inspect;
pub(crate) mod rl;
pub(crate) mod train;

use anyhow::Result;

use args::Command;

/// Runs one parsed command.
pub(crate) fn run(command: Command) -> Result<()> {
    match command {
        Command::Train(a) => train::run_train(a),
        Command::Data(c) => data::run(c),
        Command::Rl(c) => rl::run(c),
        Command::Reproduce {
            preset,
            out,
            mnist_dir,
            cache,
            only,
        } => rl::reproduce(preset, out, mnist_dir, cache, only),
        Command::Eval { tree, data, split } => inspect::eval(tree, data, split),
        Command::Explain { tree, data, out } => inspect::explain(tree, data, out),
        Command::Export { from, out } => inspect::export(from, out),
        Command::Inspect { tree, state } => inspect::inspect(tree, state),
        Command::Bench { seconds, case } => bench::run(seconds, case),
    }
}
