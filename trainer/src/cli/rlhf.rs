//! `ddt-train loop`: the RLHF loop's runs (one per seed, in parallel) and their report.

use anyhow::{bail, Context, Result};

use ddt_learn::rlhf::select::QueryRule;
use ddt_learn::rlhf::teacher::TeacherKind;
use ddt_train::env::cartpole::StartDistribution;
use ddt_train::rl::ppo::PpoConfig;
use ddt_train::rlhf::cartpole::run_loop;
use ddt_train::rlhf::config::{LoopRunConfig, PoolChoice, ServiceTeacher, TeacherChoice};
use ddt_train::rlhf::record::RoundRecord;

use super::loop_args::*;

/// Runs a `loop` subcommand.
pub(crate) fn run(command: LoopCommand) -> Result<()> {
    match command {
        LoopCommand::Cartpole(a) => cartpole(*a),
        LoopCommand::Report { runs, out, solved } => {
            let text = ddt_train::rlhf::report::write_report(&runs, &out, solved)?;
            print!("{text}");
            Ok(())
        }
        LoopCommand::Bundle { run, out } => {
            let value = ddt_train::rlhf::bundle::bundle(&run)?;
            let text = serde_json::to_string(&value)?;
            ddt_core::io::write_atomic(&out, text.as_bytes())
                .with_context(|| format!("writing {}", out.display()))?;
            let rounds = value["rounds"].as_array().map_or(0, Vec::len);
            println!(
                "wrote {} ({rounds} rounds, {:.1} kB): open the explorer with ?loop=<its URL>",
                out.display(),
                text.len() as f64 / 1e3
            );
            Ok(())
        }
    }
}

/// The run's settings from the flags (the seed is set per run).
fn settings(a: &LoopCartpoleArgs) -> Result<LoopRunConfig> {
    let teacher = match a.teacher {
        TeacherArg::File => TeacherChoice::File {
            dir: a
                .answers
                .clone()
                .context("--teacher file needs --answers DIR (where answers files arrive)")?,
            timeout_seconds: a.answers_timeout,
        },
        TeacherArg::Service => TeacherChoice::Service(service_teacher(a)?),
        TeacherArg::None => TeacherChoice::None,
        t => TeacherChoice::Simulated(match t {
            TeacherArg::Oracle => TeacherKind::Oracle,
            TeacherArg::Stochastic => TeacherKind::Stochastic,
            TeacherArg::Mistake => TeacherKind::Mistake,
            TeacherArg::Myopic => TeacherKind::Myopic,
            TeacherArg::Skip => TeacherKind::Skip,
            _ => TeacherKind::Equal,
        }),
    };
    if a.answers.is_some() && a.teacher != TeacherArg::File {
        bail!("--answers is for --teacher file");
    }
    if a.teacher != TeacherArg::Service
        && (a.service.is_some() || a.admin_token_file.is_some() || !a.invite.is_empty())
    {
        bail!("--service, --admin-token-file and --invite are for --teacher service");
    }
    let fast = a.preset == LoopPreset::Fast;
    let pool = match a.pool.as_str() {
        "paper" if fast => PoolChoice::Fast { seed: a.pool_seed },
        "paper" => PoolChoice::Paper { seed: a.pool_seed },
        "none" => PoolChoice::None,
        file => PoolChoice::File(file.into()),
    };
    let ppo = if fast {
        PpoConfig {
            n_envs: 2,
            n_steps: 256,
            batch_size: 128,
            epochs: 2,
            ..PpoConfig::default()
        }
    } else {
        PpoConfig::default()
    };
    Ok(LoopRunConfig {
        start: match a.start {
            LoopStartArg::In => StartDistribution::InDistribution,
            LoopStartArg::Out => StartDistribution::OutOfDistribution,
            LoopStartArg::Both => StartDistribution::Both,
        },
        teacher,
        query: match a.query {
            QueryArg::Random => QueryRule::Random,
            QueryArg::Uncertain => QueryRule::Uncertain,
            QueryArg::Disagreement => QueryRule::Disagreement,
        },
        budgets: a.labels.clone(),
        per_round: a.per_round,
        steps_per_round: a.steps_per_round,
        clip_len: a.clip_len,
        candidates_per_query: a.candidates,
        ensemble: a.ensemble,
        warm_start: !a.from_scratch,
        retrain_pairs: a.retrain_pairs,
        eval_episodes: a.eval_episodes,
        max_rounds: a.max_rounds,
        pool,
        ppo: PpoConfig {
            total_steps: 0,
            ..ppo
        },
    })
}

/// The label service as the teacher, from the flags (the pool's name gets seed-N per run).
fn service_teacher(a: &LoopCartpoleArgs) -> Result<ServiceTeacher> {
    let url = a
        .service
        .clone()
        .context("--teacher service needs --service URL (where `ddt-train serve` listens)")?;
    let admin_token_file = a.admin_token_file.clone().context(
        "--teacher service needs --admin-token-file FILE (the one `serve --admin-token-file` wrote)",
    )?;
    let token = std::fs::read_to_string(&admin_token_file)
        .with_context(|| format!("--admin-token-file {}", admin_token_file.display()))?;
    if !token.trim().starts_with("ddt_admin_") {
        bail!(
            "--admin-token-file {}: expected the service's admin token (ddt_admin_...), found {} other characters",
            admin_token_file.display(),
            token.trim().len()
        );
    }
    let pool = match &a.service_pool {
        Some(p) => p.clone(),
        None => a
            .out
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_else(|| "loop".into()),
    };
    // The names the service takes: seed-N is appended, so at most 55 characters here.
    ddt_service::service::check_name("--service-pool", &format!("{pool}-seed-0"))?;
    if pool.len() > 55 {
        bail!(
            "--service-pool: expected at most 55 characters, found {}",
            pool.len()
        );
    }
    for name in &a.invite {
        ddt_service::service::check_name("--invite", name)?;
    }
    if !(1..=64).contains(&a.overlap) {
        bail!(
            "--overlap: expected 1 to 64 people per query, found {}",
            a.overlap
        );
    }
    if a.min_answers == 0 || a.min_answers > a.per_round {
        bail!(
            "--min-answers: expected 1 to --per-round ({}), found {}",
            a.per_round,
            a.min_answers
        );
    }
    Ok(ServiceTeacher {
        url,
        admin_token_file,
        pool,
        overlap: a.overlap,
        invites: a.invite.clone(),
        timeout_seconds: a.answers_timeout,
        min_answers: a.min_answers,
    })
}

/// A round as one progress line.
fn round_line(seed: u64, r: &RoundRecord) -> String {
    let s = &r.seconds;
    format!(
        "seed {seed} round {:>3}: {:>4} labels ({} asked, {} skipped), {:>7} steps; true return in {:>5.1} out {:>5.1}; theta* at the edge {:+.2} deg; PPO {:.2} s, loop {:.3} s (queries {:.3}, teacher {:.3}, training {:.3}; {} epochs)",
        r.round, r.labels_after, r.asked, r.skipped, r.agent_steps, r.return_in, r.return_out, r.theta_star_degrees, s.ppo, s.loop_work(), s.queries, s.teacher, s.training, r.retrained.epochs
    )
}

/// `loop cartpole`: one run per seed, `--threads` at a time.
fn cartpole(a: LoopCartpoleArgs) -> Result<()> {
    let base = settings(&a)?;
    base.check()?;
    if a.seeds == 0 {
        bail!("--seeds: expected at least 1, found 0");
    }
    let seeds: Vec<u64> = (a.first_seed..a.first_seed.saturating_add(a.seeds)).collect();
    let progress = a.progress;
    let t0 = std::time::Instant::now();
    let runs =
        ddt_learn::parallel::map_on_threads(&seeds, ddt_learn::parallel::threads(), |&seed| {
            let mut config = LoopRunConfig {
                ppo: PpoConfig {
                    seed,
                    ..base.ppo.clone()
                },
                ..base.clone()
            };
            if let TeacherChoice::Service(s) = &mut config.teacher {
                s.pool = format!("{}-seed-{seed}", s.pool);
            }
            let dir = a.out.join(format!("seed-{seed}"));
            let on_round = |r: &RoundRecord| match progress {
                LoopProgress::Lines => eprintln!("{}", round_line(seed, r)),
                LoopProgress::Json => {
                    eprintln!("{}", serde_json::json!({ "seed": seed, "round": r }))
                }
                LoopProgress::Silent => {}
            };
            let note = |text: &str| {
                if progress != LoopProgress::Silent {
                    eprintln!("seed {seed}: {text}");
                }
            };
            run_loop(&dir, &config, a.resume, &on_round, &note)
                .map_err(|e| anyhow::anyhow!("seed {seed} ({}): {e}", dir.display()))
        })?;
    for (seed, records) in seeds.iter().zip(&runs) {
        let last = records
            .last()
            .context("a run has at least its first round")?;
        // Round 0 trains the pool's tree, which a run without the loop pays too.
        let ppo: f64 = records.iter().map(|r| r.seconds.ppo).sum();
        let work: f64 = records.iter().skip(1).map(|r| r.seconds.loop_work()).sum();
        println!(
            "seed {seed}: {} rounds, {} labels; last round's true return in {:.1}, out {:.1}, theta* {:+.2} deg; PPO {ppo:.1} s, the loop's own work after round 0 {work:.2} s ({:.1}% of PPO)",
            records.len(), last.labels_after, last.return_in, last.return_out, last.theta_star_degrees, 100.0 * work / ppo.max(1e-9)
        );
    }
    println!(
        "{} run(s) in {:.1} s; rounds under {}",
        runs.len(),
        t0.elapsed().as_secs_f64(),
        a.out.display()
    );
    Ok(())
}
