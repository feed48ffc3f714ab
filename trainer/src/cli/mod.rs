//! The `ddt-train` binary's own modules (not part of the library): argument parsing and one
//! module per group of commands. Errors are `anyhow` here, `TrainerError` in the library.

pub(crate) mod args;
#[cfg(feature = "burn")]
pub(crate) mod bench;
pub(crate) mod data;
pub(crate) mod distill;
pub(crate) mod inspect;
pub(crate) mod label;
pub(crate) mod loop_args;
pub(crate) mod rl;
pub(crate) mod rlhf;
pub(crate) mod serve;
pub(crate) mod serve_args;
pub(crate) mod train;

use anyhow::Result;

use args::Command;

/// Runs one parsed command.
pub(crate) fn run(command: Command) -> Result<()> {
    match command {
        Command::Train(a) => train::run_train(a, None).map(|_| ()),
        Command::Distill(a) => distill::run_distill(a),
        Command::Label(args::LabelCommand::Simulate(a)) => label::simulate(a),
        Command::Data(c) => data::run(c),
        Command::Rl(c) => rl::run(c),
        Command::Loop(c) => rlhf::run(c),
        Command::Serve(a) => serve::run(a),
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
        #[cfg(feature = "burn")]
        Command::Bench {
            seconds,
            ppo_steps,
            case,
        } => bench::run(seconds, ppo_steps, case),
        #[cfg(not(feature = "burn"))]
        Command::Bench { .. } => anyhow::bail!(
            "`bench` times the hand-derived gradients against burn's autodiff: this ddt-train \
             was built without the `burn` feature; rebuild with `cargo build --release -p \
             ddt-train --features burn`"
        ),
    }
}
