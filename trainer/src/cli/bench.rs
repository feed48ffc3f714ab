//! `ddt-train bench`: training throughput, hand-derived gradients against burn's autodiff.

use anyhow::Result;

use super::args::*;

/// Runs the benchmark cases, `seconds` per engine.
pub(crate) fn run(seconds: f64, case: BenchCase) -> Result<()> {
    anyhow::ensure!(
        seconds.is_finite() && seconds > 0.0,
        "--seconds: expected a positive number, found {seconds}"
    );
    let time = std::time::Duration::from_secs_f64(seconds);
    if matches!(case, BenchCase::Atari | BenchCase::All) {
        println!("training throughput (full steps: forward, loss, backward, Adam), at least {seconds} s per engine:");
        let r = ddt_train::bench::bench_atari(2, time);
        println!(
            "  {}:\n    hand-derived gradient, 1 thread: {:.1} stacks/s\n    hand-derived gradient, {} threads: {:.1} stacks/s\n    burn 0.22.1 autodiff (ndarray): {:.1} stacks/s  -> {:.1}x (1 thread), {:.1}x ({} threads)\n    ddt-core inference of the same stacks, 1 thread: {:.1} stacks/s (per-node convolutions, the path before: {:.1} stacks/s -> {:.2}x)",
            r.name,
            r.native_stacks_per_second,
            r.threads,
            r.native_threaded_stacks_per_second,
            r.burn_stacks_per_second,
            r.native_stacks_per_second / r.burn_stacks_per_second,
            r.native_threaded_stacks_per_second / r.burn_stacks_per_second,
            r.threads,
            r.inference_stacks_per_second,
            r.inference_per_node_stacks_per_second,
            r.inference_stacks_per_second / r.inference_per_node_stacks_per_second,
        );
        if case == BenchCase::Atari {
            return Ok(());
        }
    }
    if matches!(case, BenchCase::Cnn | BenchCase::All) {
        println!("CNN baselines, states per second (full training steps; then the forward alone, as validation scores), at least {seconds} s per engine:");
        for r in ddt_train::bench::run_cnn(time) {
            println!(
                "  {}:\n    burn 0.22.1 autodiff (ndarray): {:.0} states/s\n    hand-derived gradient, 1 thread: {:.0} states/s  -> {:.1}x\n    hand-derived gradient, {} threads: {:.0} states/s  -> {:.1}x\n    forward only: burn {:.0} states/s, hand-written ({} threads) {:.0} states/s  -> {:.1}x",
                r.name,
                r.burn_states_per_second,
                r.native_states_per_second,
                r.native_states_per_second / r.burn_states_per_second,
                r.threads,
                r.native_threaded_states_per_second,
                r.native_threaded_states_per_second / r.burn_states_per_second,
                r.burn_forward_states_per_second,
                r.threads,
                r.native_forward_states_per_second,
                r.native_forward_states_per_second / r.burn_forward_states_per_second,
            );
        }
        if case == BenchCase::Cnn {
            return Ok(());
        }
    }
    println!("training throughput, one thread (full steps: forward, loss, backward, Adam), {seconds} s per engine:");
    for r in ddt_train::bench::run(time) {
        println!(
            "  {}:\n    hand-derived gradient: {:.0} pairs/s over {} steps\n    burn 0.22.1 autodiff (ndarray): {:.0} pairs/s over {} steps  -> {:.2}x\n    ddt-core inference of the same states: {:.0} states/s",
            r.name,
            r.native_pairs_per_second,
            r.native_steps,
            r.train_pairs_per_second,
            r.steps,
            r.native_pairs_per_second / r.train_pairs_per_second,
            r.inference_states_per_second
        );
    }
    Ok(())
}
