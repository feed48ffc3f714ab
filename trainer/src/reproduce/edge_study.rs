//! The CartPole section on why a learned reward does or does not drive the cart off the track
//! out of distribution.

use std::time::Instant;

use ddt_learn::pairs::StateRewards;
use ddt_learn::parallel::{map_on_threads, threads};
use minijinja::context;
use serde::{Deserialize, Serialize};

use crate::env::cartpole::{StartDistribution, X_THRESHOLD};
use crate::error::TrainerError;
use crate::rl::ppo::{evaluate_policy, train_ppo, PpoConfig, ReturnStats, RewardSource};
use crate::rl::reward_probe::preferred_pole_angle;

use super::cells::{Kind, PpoReward, Run, Task, TrainedCell};
use super::prose::passage;
use super::tables::pct;

/// Out-of-distribution PPO (seed 0) on the soft reward of each CartPole tree seed.
#[derive(Debug, Clone, Serialize, Deserialize)]
struct EdgeCell {
    /// Per tree seed, in order.
    stats: Vec<ReturnStats>,
    seconds: f64,
}

/// PPO from the edge of the track on each tree's soft reward (one PPO seed each): one cell for
/// all trees, so their PPO runs share the cores.
fn edge_cell(run: &mut Run<'_>, trees: &[TrainedCell]) -> Result<EdgeCell, TrainerError> {
    let n = trees.len();
    let out = StartDistribution::OutOfDistribution;
    run.cell(&format!("edge__crl__soft__out__{n}trees"), |run| {
        let t0 = Instant::now();
        let scorers: Vec<Box<dyn StateRewards>> = trees
            .iter()
            .map(|t| run.scorer(t))
            .collect::<Result<_, _>>()?;
        let config = PpoConfig {
            seed: 0,
            ..run.ppo_config()
        };
        let episodes = run.sizes.episodes;
        let stats = map_on_threads(&scorers, threads(), |model| {
            let source = RewardSource::Learned {
                model: model.as_ref(),
                argmax: false,
            };
            let policy = train_ppo(&config, out, &source)?;
            Ok::<_, TrainerError>(ReturnStats::of(&evaluate_policy(
                &policy, out, episodes, 1_000,
            )))
        })?;
        Ok(EdgeCell {
            stats,
            seconds: t0.elapsed().as_secs_f64(),
        })
    })
}

/// The CartPole section on why a learned reward does or does not drive the cart off the track:
/// the pole angle each model's reward prefers at the centre and at the edge (read off the model,
/// before RL), the out-of-distribution return PPO reaches on it, and the data's angle by cart
/// position.
pub(super) fn edge_study(run: &mut Run<'_>, md: &mut String) -> Result<(), TrainerError> {
    let deg = |rad: f64| rad.to_degrees();
    let n = run.sizes.tree_seeds;
    md.push_str(&passage("edge_intro", run.seed_study_values(n))?);
    let trees: Vec<TrainedCell> = (0..n)
        .map(|seed| run.trained_with_seed(Task::CartPole, Kind::Crl, seed))
        .collect::<Result<_, _>>()?;
    let edge = edge_cell(run, &trees)?;
    let (mut leaning_left, mut returns_left) = (0usize, Vec::new());
    for ((seed, trained), stats) in (0..n).zip(&trees).zip(&edge.stats) {
        let scorer = run.scorer(trained)?;
        let (centre, _) = preferred_pole_angle(scorer.as_ref(), 0.0)?;
        let (edge_angle, _) = preferred_pole_angle(scorer.as_ref(), X_THRESHOLD)?;
        if edge_angle < 0.0 {
            leaning_left += 1;
            returns_left.push(stats.mean);
        }
        md.push_str(&format!(
            "| CRL tree, seed {seed} | {} / {} | {:+.2} deg | {:+.2} deg | {:.1} ({:.1}) |\n",
            pct(Some(trained.accuracy_soft)),
            pct(trained.accuracy_argmax),
            deg(centre),
            deg(edge_angle),
            stats.mean,
            stats.std
        ));
    }
    let mlp = run.trained(Task::CartPole, Kind::Mlp)?;
    let scorer = run.scorer(&mlp)?;
    let (centre, _) = preferred_pole_angle(scorer.as_ref(), 0.0)?;
    let (edge, _) = preferred_pole_angle(scorer.as_ref(), X_THRESHOLD)?;
    let mlp_out = run.ppo(
        PpoReward::Learned {
            kind: Kind::Mlp,
            argmax: false,
        },
        StartDistribution::OutOfDistribution,
    )?;
    md.push_str(&format!(
        "| MLP 2-16-16-1, seed 0 | {} / — | {:+.2} deg | {:+.2} deg | {:.1} ({:.1}); PPO seeds: {} (table above) |\n",
        pct(Some(mlp.accuracy_soft)),
        deg(centre),
        deg(edge),
        mlp_out.stats.mean,
        mlp_out.stats.std,
        run.sizes.ppo_seeds
    ));
    // The causal check: the seed-0 tree mirrored in x asks for the opposite tilt.
    let mirrored = run.mirrored_tree()?;
    let scorer = run.scorer(&mirrored)?;
    let (centre, _) = preferred_pole_angle(scorer.as_ref(), 0.0)?;
    let (edge, _) = preferred_pole_angle(scorer.as_ref(), X_THRESHOLD)?;
    let mirrored_out = run.ppo(PpoReward::Mirrored, StartDistribution::OutOfDistribution)?;
    md.push_str(&format!(
        "| CRL tree seed 0, cart-position weights negated | {} / {} | {:+.2} deg | {:+.2} deg | {:.1} ({:.1}), IQM {:.1}; PPO seeds: {} |\n\n",
        pct(Some(mirrored.accuracy_soft)),
        pct(mirrored.accuracy_argmax),
        deg(centre),
        deg(edge),
        mirrored_out.stats.mean,
        mirrored_out.stats.std,
        mirrored_out.stats.iqm,
        run.sizes.ppo_seeds
    ));
    let mean_left = returns_left.iter().sum::<f64>() / returns_left.len().max(1) as f64;
    let left_mean = if returns_left.is_empty() {
        "—".to_string()
    } else {
        format!("{mean_left:.1}")
    };
    md.push_str(&passage(
        "edge_verdict",
        context! { leaning_left => leaning_left.to_string(), n => n.to_string(), left_mean },
    )?);
    md.push('\n');
    Ok(())
}
