//! `ddt-train rl` (value iteration on MNIST gridworlds, PPO on CartPole, the CartPole reward
//! probe) and `ddt-train reproduce`.

use std::time::Instant;

use anyhow::{Context, Result};

use ddt_train::recipes::MnistTask;

use super::args::*;
use super::data::load_mnist;
use super::inspect::load_scorer;

/// Runs an `rl` subcommand.
pub(crate) fn run(command: RlCommand) -> Result<()> {
    match command {
        RlCommand::Cartpole { .. } => cartpole(command),
        RlCommand::CartpoleProbe { model, x } => {
            let scorer = load_scorer(&model)?;
            let text = ddt_train::rl::reward_probe::probe_text(scorer.as_ref(), &x)
                .with_context(|| format!("probing {}", model.display()))?;
            print!("{text}");
            Ok(())
        }
        RlCommand::Gridworld { .. } => gridworld(command),
    }
}

/// `rl cartpole`: PPO on a learned or the true reward.
fn cartpole(command: RlCommand) -> Result<()> {
    let RlCommand::Cartpole {
        model,
        reward,
        start,
        seeds,
        first_seed,
        episodes,
        steps,
        gradient,
        out,
    } = command
    else {
        unreachable!("dispatched on the variant")
    };
    use ddt_train::env::cartpole::StartDistribution;
    use ddt_train::rl::ppo::{run_seeds, PpoConfig, ReturnStats, RewardSource};
    let scorer = match (&model, reward) {
        (_, RewardArg::True) => None,
        (Some(m), _) => Some(load_scorer(m)?),
        (None, _) => {
            anyhow::bail!("--reward soft/argmax needs --model (a tree, a model.json or a run)")
        }
    };
    let source = match &scorer {
        None => RewardSource::GroundTruth,
        Some(s) => RewardSource::Learned {
            model: s.as_ref(),
            argmax: reward == RewardArg::Argmax,
        },
    };
    let start = match start {
        StartArg::In => StartDistribution::InDistribution,
        StartArg::Out => StartDistribution::OutOfDistribution,
    };
    let config = PpoConfig {
        total_steps: steps,
        gradient: ppo_gradient(gradient)?,
        ..PpoConfig::default()
    };
    let threads = ddt_learn::parallel::threads();
    let seed_list: Vec<u64> = (first_seed..first_seed.saturating_add(seeds)).collect();
    let report = |r: &ddt_train::rl::ppo::SeedRun| {
        let s = ReturnStats::of(&r.returns);
        eprintln!(
            "seed {}: {steps} steps in {:.1} s; true return mean {:.1} (std {:.1})",
            r.seed, r.seconds, s.mean, s.std
        );
    };
    let done = run_seeds(
        &config, &seed_list, start, &source, episodes, threads, &report,
    )?;
    let all: Vec<f64> = done
        .iter()
        .flat_map(|r| r.returns.iter().copied())
        .collect();
    let runs: Vec<_> = done
    .iter()
    .map(|r| serde_json::json!({ "seed": r.seed, "returns": r.returns, "curve": r.policy.curve, "seconds": r.seconds }))
    .collect();
    let s = ReturnStats::of(&all);
    println!(
        "{seeds} seeds x {episodes} episodes: true return mean {:.1} (std {:.1}), IQM {:.1}",
        s.mean, s.std, s.iqm
    );
    if let Some(out) = out {
        ddt_core::io::write_atomic(
            &out,
            serde_json::to_string_pretty(&serde_json::json!({ "stats": s, "runs": runs }))?
                .as_bytes(),
        )?;
    }
    Ok(())
}

/// PPO's gradient for `--gradient`.
fn ppo_gradient(arg: GradientArg) -> Result<ddt_train::rl::ppo::PpoGradient> {
    use ddt_train::rl::ppo::PpoGradient;
    match arg {
        GradientArg::Auto => Ok(PpoGradient::HandDerived),
        #[cfg(feature = "burn")]
        GradientArg::Autodiff => Ok(PpoGradient::Autodiff),
        #[cfg(not(feature = "burn"))]
        GradientArg::Autodiff => anyhow::bail!(
            "--gradient autodiff: burn's autodiff is not in this build (built without the \
             `burn` feature); rebuild with `--features burn`"
        ),
    }
}

/// `rl gridworld`: value iteration on the learned per-cell reward, scored exactly.
fn gridworld(command: RlCommand) -> Result<()> {
    let RlCommand::Gridworld {
        model,
        env,
        grids,
        seed,
        data_seed,
        mnist_dir,
        cache,
    } = command
    else {
        unreachable!("dispatched on the variant")
    };
    let scorer = load_scorer(&model)?;
    let images = load_mnist(mnist_dir.as_deref(), cache)?;
    let task = match env {
        GridEnv::Mnist01 => MnistTask::ZeroOne,
        GridEnv::Mnist03 => MnistTask::ZeroThree,
        GridEnv::Mnist09 => MnistTask::ZeroNine,
    };
    let (size, digits) = (task.grid_size(), task.digits());
    let t0 = Instant::now();
    let config = ddt_train::rl::gridworld_score::GridworldRlConfig {
        size,
        digits,
        grids,
        seed,
    };
    let s = ddt_train::rl::gridworld_score::gridworld_scores(
        scorer.as_ref(),
        &images,
        &images.split(data_seed).validation,
        &config,
    )?;
    let argmax = s
        .argmax
        .map_or(String::new(), |a| format!(", argmax {:.2}%", 100.0 * a));
    println!(
    "{grids} random {size}x{size} grids: % of optimal return: soft {:.2}%{argmax}, random policy {:.2}% ({:.2} s; value iteration + exact evaluation {:.3} s)",
    100.0 * s.soft,
    100.0 * s.random,
    t0.elapsed().as_secs_f64(),
    s.seconds_solving
);
    Ok(())
}

/// `reproduce`: the paper's experiments into a report directory.
pub(crate) fn reproduce(
    preset: ReproduceArg,
    out: std::path::PathBuf,
    mnist_dir: Option<std::path::PathBuf>,
    cache: Option<std::path::PathBuf>,
    only: OnlyArg,
) -> Result<()> {
    use ddt_train::reproduce::{ensure_scale, reproduce, Experiments, Scale};
    let scale = match preset {
        ReproduceArg::Smoke => Scale::Smoke,
        ReproduceArg::Fast => Scale::Fast,
        ReproduceArg::Paper => Scale::Paper,
    };
    // Before MNIST is fetched: a directory of another scale is refused at once.
    ensure_scale(&out, scale)?;
    let images = load_mnist(mnist_dir.as_deref(), cache)?;
    let t0 = Instant::now();
    let experiments = match only {
        OnlyArg::All => Experiments::All,
        OnlyArg::Cartpole => Experiments::Cartpole,
        OnlyArg::Mnist => Experiments::Mnist,
    };
    let report = reproduce(scale, experiments, &out, &images, &mut |line| {
        eprintln!("[{:>7.1} s] {line}", t0.elapsed().as_secs_f64())
    })?;
    println!("{} ({:.1} s)", report.display(), t0.elapsed().as_secs_f64());
    Ok(())
}
