//! The report over `loop cartpole` runs: per run directory (a teacher and query rule, its
//! seeds), the labels after which the agent's true return from the edge passes the solved
//! line, the return at each budget, and theta*, as IQMs with 95% bootstrap intervals over seeds
//! ([`super::stats`]); a figure of return and theta* against labels.

use std::path::{Path, PathBuf};

use serde::Serialize;

use super::config::LoopRunConfig;
use super::record::{LoopDir, RoundRecord};
use super::stats::{iqm_interval, Interval, RESAMPLES};
use crate::error::TrainerError;
use crate::plot::chart::{line_chart_png, Series};

/// One run directory's seeds.
#[derive(Debug, Clone, Serialize)]
pub struct Group {
    /// Its name (the directory's).
    pub name: String,
    /// Teacher, query rule.
    pub teacher: String,
    /// See above.
    pub query: String,
    /// Seeds read.
    pub seeds: usize,
    /// Seeds whose return from the edge reached the solved line, and the labels it took (IQM
    /// over seeds, a seed that never reached it counted as infinitely many).
    pub reached: usize,
    /// See above.
    pub labels_to_solve: Interval,
    /// Per budget: (labels, return from the edge, return from the usual start, theta*).
    pub budgets: Vec<(usize, Interval, Interval, Interval)>,
    /// Per round (IQM over seeds): (labels, return from the edge, theta*).
    pub curve: Vec<(f64, f64, f64)>,
}

fn read_records(seed_dir: &Path) -> Result<(LoopRunConfig, Vec<RoundRecord>), TrainerError> {
    let dir = LoopDir::new(seed_dir);
    let read = |name: &str| -> Result<Vec<u8>, TrainerError> {
        Ok(ddt_learn::snapshot::read_bounded(
            &dir.file(name),
            "loop run",
        )?)
    };
    let config: LoopRunConfig = serde_json::from_slice(&read(LoopDir::CONFIG)?).map_err(|e| {
        TrainerError::invalid(dir.file(LoopDir::CONFIG), "JSON", "a loop run's config", e)
    })?;
    let records: Vec<RoundRecord> =
        serde_json::from_slice(&read(LoopDir::SUMMARY)?).map_err(|e| {
            TrainerError::invalid(dir.file(LoopDir::SUMMARY), "JSON", "a loop run's rounds", e)
        })?;
    Ok((config, records))
}

/// The record an agent trained on `labels` labels is judged by: the first round whose reward
/// had at least that many; for the no-loop baseline, the round a teacher answering every query
/// would have reached them in (the same agent steps).
fn at_labels<'a>(
    config: &LoopRunConfig,
    records: &'a [RoundRecord],
    labels: usize,
) -> Option<&'a RoundRecord> {
    if config.teacher == super::config::TeacherChoice::None {
        return records.get(labels.div_ceil(config.per_round) + 1);
    }
    records
        .iter()
        .find(|r| r.round > 0 && r.labels_before >= labels)
}

/// The group of one `loop cartpole --out` directory.
pub fn group(dir: &Path, solved: f64) -> Result<Group, TrainerError> {
    let mut seeds: Vec<PathBuf> = std::fs::read_dir(dir)
        .map_err(TrainerError::io(dir))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.join(LoopDir::SUMMARY).exists())
        .collect();
    seeds.sort();
    if seeds.is_empty() {
        return Err(TrainerError::input(
            format!("{}", dir.display()),
            "seed-N/ directories of `loop cartpole` runs",
            "none",
        ));
    }
    let runs = seeds
        .iter()
        .map(|s| read_records(s))
        .collect::<Result<Vec<_>, _>>()?;
    let config = &runs[0].0;
    let to_solve: Vec<f64> = runs
        .iter()
        .map(|(_, r)| {
            r.iter()
                .find(|x| x.round > 0 && x.return_out >= solved)
                .map_or(f64::INFINITY, |x| x.labels_before as f64)
        })
        .collect();
    let budgets = config
        .budgets
        .iter()
        .map(|&b| {
            let pick = |f: &dyn Fn(&RoundRecord) -> f64| -> Vec<f64> {
                runs.iter()
                    .filter_map(|(c, r)| at_labels(c, r, b).map(f))
                    .collect()
            };
            (
                b,
                iqm_interval(&pick(&|r| r.return_out), RESAMPLES, 1),
                iqm_interval(&pick(&|r| r.return_in), RESAMPLES, 2),
                iqm_interval(&pick(&|r| r.theta_star_degrees), RESAMPLES, 3),
            )
        })
        .collect();
    let rounds = runs.iter().map(|(_, r)| r.len()).min().unwrap_or(0);
    let curve = (1..rounds)
        .map(|k| {
            let col = |f: &dyn Fn(&RoundRecord) -> f64| -> Vec<f64> {
                runs.iter().map(|(_, r)| f(&r[k])).collect()
            };
            (
                if config.teacher == super::config::TeacherChoice::None {
                    // The labels a teacher answering every query would have given by then.
                    ((k - 1) * config.per_round).min(config.last_budget()) as f64
                } else {
                    super::stats::iqm(&col(&|r| r.labels_before as f64))
                },
                super::stats::iqm(&col(&|r| r.return_out)),
                super::stats::iqm(&col(&|r| r.theta_star_degrees)),
            )
        })
        .collect();
    Ok(Group {
        name: dir.file_name().map_or_else(
            || dir.display().to_string(),
            |n| n.to_string_lossy().into_owned(),
        ),
        teacher: config.teacher.name(),
        query: config.query.name().into(),
        seeds: runs.len(),
        reached: to_solve.iter().filter(|v| v.is_finite()).count(),
        labels_to_solve: iqm_interval(&to_solve, RESAMPLES, 4),
        budgets,
        curve,
    })
}

fn cell(i: &Interval) -> String {
    if i.runs == 0 {
        return "-".into();
    }
    let f = |v: f64| {
        if v.is_finite() {
            format!("{v:.1}")
        } else {
            "never".into()
        }
    };
    format!("{} [{}, {}]", f(i.iqm), f(i.low), f(i.high))
}

/// Writes `out/README.md` (the tables), `out/summary.json` and `out/loop.png` for the run
/// directories `runs`; returns the tables' text.
pub fn write_report(runs: &[PathBuf], out: &Path, solved: f64) -> Result<String, TrainerError> {
    let groups = runs
        .iter()
        .map(|d| group(d, solved))
        .collect::<Result<Vec<_>, _>>()?;
    std::fs::create_dir_all(out).map_err(TrainerError::io(out))?;
    // Every group's budgets, one column pair each ("-" where a group has not that budget).
    let budgets: Vec<usize> = groups
        .iter()
        .flat_map(|g| g.budgets.iter().map(|b| b.0))
        .collect::<std::collections::BTreeSet<_>>()
        .into_iter()
        .collect();
    let mut text = format!(
        "| run | teacher | query | seeds | reached {solved} from the edge | labels to reach it |{}\n|---|---|---|---|---|---|{}\n",
        budgets.iter().map(|b| format!(" edge return at {b} labels | theta* at {b} (deg) |")).collect::<String>(),
        "---|---|".repeat(budgets.len())
    );
    for g in &groups {
        text.push_str(&format!(
            "| {} | {} | {} | {} | {} of {} | {} |",
            g.name,
            g.teacher,
            g.query,
            g.seeds,
            g.reached,
            g.seeds,
            cell(&g.labels_to_solve)
        ));
        for &b in &budgets {
            match g.budgets.iter().find(|x| x.0 == b) {
                Some((_, edge, _, theta)) => {
                    text.push_str(&format!(" {} | {} |", cell(edge), cell(theta)))
                }
                None => text.push_str(" - | - |"),
            }
        }
        text.push('\n');
    }
    text.push_str("\nIQM over seeds [95% percentile bootstrap interval, 50,000 resamples]; a seed that never reached the line counts as infinitely many labels.\n");
    let series = |f: &dyn Fn(&(f64, f64, f64)) -> f64| -> Vec<(String, Vec<(f64, f64)>)> {
        groups
            .iter()
            .map(|g| {
                (
                    g.name.clone(),
                    g.curve.iter().map(|c| (c.0, f(c))).collect(),
                )
            })
            .collect()
    };
    for (name, title, y, s) in [
        (
            "loop-return.png",
            "True return from the track's edge (IQM over seeds)",
            "return (of 200)",
            series(&|c| c.1),
        ),
        (
            "loop-theta.png",
            "The tree's preferred pole angle at x = 2.4 (IQM over seeds)",
            "theta* (degrees)",
            series(&|c| c.2),
        ),
    ] {
        let plotted: Vec<Series<'_>> = s
            .iter()
            .map(|(n, p)| Series {
                name: n,
                points: p.clone(),
            })
            .collect();
        let png = line_chart_png(
            title,
            "labels the agent's reward was trained on",
            y,
            &plotted,
        )?;
        let path = out.join(name);
        ddt_core::io::write_atomic(&path, &png).map_err(TrainerError::io(&path))?;
    }
    let path = out.join("summary.json");
    let json = serde_json::to_string_pretty(&groups)
        .map_err(|e| TrainerError::input("summary", "JSON", e))?;
    ddt_core::io::write_atomic(&path, json.as_bytes()).map_err(TrainerError::io(&path))?;
    let path = out.join("tables.md");
    ddt_core::io::write_atomic(&path, text.as_bytes()).map_err(TrainerError::io(&path))?;
    Ok(text)
}
