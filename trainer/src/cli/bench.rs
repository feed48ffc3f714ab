//! `ddt-train bench`: training throughput, hand-derived gradients against burn's autodiff.

use anyhow::Result;

use super::args::*;

/// Runs the benchmark cases, `seconds` per engine (PPO: `ppo_steps` per engine).
pub(crate) fn run(seconds: f64, ppo_steps: usize, case: BenchCase) -> Result<()> {
    anyhow::ensure!(
        seconds.is_finite() && seconds > 0.0,
        "--seconds: expected a positive number, found {seconds}"
    );
    anyhow::ensure!(ppo_steps > 0, "--ppo-steps: expected at least 1, found 0");
    let time = std::time::Duration::from_secs_f64(seconds);
    if matches!(case, BenchCase::Ppo | BenchCase::All) {
        ppo(ppo_steps)?;
        if case == BenchCase::Ppo {
            return Ok(());
        }
    }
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

/// The PPO case: both engines on this thread, and the arithmetic bound.
fn ppo(steps: usize) -> Result<()> {
    use ddt_train::rl::ppo::PpoConfig;
    let config = PpoConfig {
        total_steps: steps,
        ..PpoConfig::default()
    };
    println!(
        "PPO on CartPole (the paper's settings: {} envs x {} steps, minibatches of {}, {} epochs; \
         ground truth from the edge, seed 0), one thread, end to end:",
        config.n_envs, config.n_steps, config.batch_size, config.epochs
    );
    let r = ddt_train::bench::ppo::bench_ppo(&config, &|engine| {
        eprintln!("  training {steps} steps with the {engine} ...")
    })?;
    let line = |name: &str, run: &ddt_train::bench::ppo::PpoRun| {
        println!(
            "    {name}: {:.1} s, {:.0} steps/s (true return of the policy {:.1})",
            run.seconds, run.steps_per_second, run.mean_return
        )
    };
    println!("  {} steps:", r.steps);
    line("hand-derived gradient", &r.hand_derived);
    line("burn 0.22.1 autodiff (ndarray)", &r.autodiff);
    println!(
        "    -> {:.2}x\n  arithmetic: {:.3e} FLOP of network passes; at this machine's f32 matrix product \
         ({:.1} GFLOP/s on [{}, {h}] x [{h}, {h}]) that is {:.1} s, the hand-derived run takes {:.1}x that",
        r.autodiff.seconds / r.hand_derived.seconds,
        r.flops,
        r.matmul_flops_per_second / 1e9,
        config.batch_size,
        r.bound_seconds(),
        r.hand_derived.seconds / r.bound_seconds(),
        h = config.hidden,
    );
    Ok(())
}
