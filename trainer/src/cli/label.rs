//! `ddt-train label simulate`: the label-efficiency table and curve.

use std::collections::BTreeMap;

use anyhow::{Context, Result};

use ddt_learn::dataset::file::read_dataset;
use ddt_learn::dataset::Split;
use ddt_learn::presets::{self, ModelKind};
use ddt_learn::query::QueryStrategy;
use ddt_train::label_simulation::{simulate as run_session, BudgetPoint};
use ddt_train::plot::{line_chart, line_chart_png, Series};

use super::args::{Preset, SimulateArgs, StrategyArg};

/// Mean and range over sessions, per (strategy, labels), in percent.
type Summary = BTreeMap<(&'static str, usize), (f64, f64, f64)>;

fn summarise(points: &[BudgetPoint]) -> Summary {
    let mut by: BTreeMap<(&'static str, usize), Vec<f64>> = BTreeMap::new();
    for p in points {
        by.entry((p.strategy.name(), p.labels))
            .or_default()
            .push(100.0 * p.accuracy_soft);
    }
    by.into_iter()
        .map(|(k, v)| {
            let mean = v.iter().sum::<f64>() / v.len() as f64;
            let (lo, hi) = v
                .iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), &x| {
                    (l.min(x), h.max(x))
                });
            (k, (mean, lo, hi))
        })
        .collect()
}

/// The first budget at which `strategy`'s mean accuracy reaches `target` (percent).
fn first_reaching(
    summary: &Summary,
    strategy: &str,
    budgets: &[usize],
    target: f64,
) -> Option<usize> {
    budgets.iter().copied().find(|&b| {
        summary
            .get(&(strategy, b))
            .is_some_and(|(m, _, _)| *m >= target)
    })
}

/// The sentence comparing uncertain with random sampling: with how many labels each first
/// reaches random's accuracy at the largest budget (`None` without both strategies). It says
/// "fewer labels" only when uncertain got there at a smaller budget than random itself did.
fn efficiency_sentence(summary: &Summary, budgets: &[usize]) -> Option<String> {
    let last = budgets.iter().copied().max()?;
    let (target, _, _) = *summary.get(&("random", last))?;
    summary.get(&("uncertain", last))?;
    // Random reaches its own last accuracy at the last budget at the latest.
    let random_at = first_reaching(summary, "random", budgets, target).unwrap_or(last);
    let head = format!("random's {last}-label test accuracy ({target:.2}%)");
    Some(match first_reaching(summary, "uncertain", budgets, target) {
        None => format!("Uncertain sampling does not reach {head} within {last} labels."),
        Some(u) if u < random_at => format!(
            "Uncertain sampling reaches {head} with {u} labels, where random first reaches it with {random_at}: {} labels fewer ({:.0}% of random's).",
            random_at - u,
            100.0 * u as f64 / random_at as f64
        ),
        Some(u) if u == random_at => format!(
            "Uncertain and random sampling both first reach {head} with {u} labels: no saving at these budgets."
        ),
        Some(u) => format!(
            "Uncertain sampling needs {u} labels to reach {head}; random first reaches it with {random_at}."
        ),
    })
}

/// At which budgets uncertain sampling's mean is above random's, and at how many below.
fn budget_comparison(summary: &Summary, budgets: &[usize]) -> Option<String> {
    let (mut above, mut below) = (Vec::new(), Vec::new());
    for &b in budgets {
        let (r, _, _) = summary.get(&("random", b))?;
        let (u, _, _) = summary.get(&("uncertain", b))?;
        if u > r {
            above.push(b.to_string());
        } else if u < r {
            below.push(b.to_string());
        }
    }
    let list = |v: &[String]| {
        if v.is_empty() {
            "none".to_string()
        } else {
            v.join(", ")
        }
    };
    Some(format!(
        "Uncertain's mean is above random's at {} of the {} budgets ({}) and below it at {} ({}).",
        above.len(),
        budgets.len(),
        list(&above),
        below.len(),
        list(&below)
    ))
}

/// The table of test accuracy by strategy and budget, the comparison sentence, and how much
/// higher the held-out labels that picked each epoch rated the trees than the test pairs did
/// (`optimism`: points per strategy).
fn report(
    summary: &Summary,
    budgets: &[usize],
    strategies: &[QueryStrategy],
    sessions: u64,
    optimism: &[(&str, f64)],
) -> String {
    let mut md = format!("Test accuracy (soft reward, %) of the tree trained on the labels so far, on the dataset's validation pairs (never trained on, never used to pick an epoch): mean (min-max) over {sessions} sessions\n\n| labels |");
    for s in strategies {
        md.push_str(&format!(" {} |", s.name()));
    }
    md.push_str(&format!("\n|---|{}\n", "---|".repeat(strategies.len())));
    for &b in budgets {
        md.push_str(&format!("| {b} |"));
        for s in strategies {
            let cell = summary
                .get(&(s.name(), b))
                .map_or("—".into(), |(m, l, h)| format!(" {m:.2} ({l:.2}-{h:.2})"));
            md.push_str(&format!("{cell} |"));
        }
        md.push('\n');
    }
    if let Some(sentence) = efficiency_sentence(summary, budgets) {
        md.push_str(&format!("\n{sentence}"));
        if let Some(more) = budget_comparison(summary, budgets) {
            md.push_str(&format!(" {more}"));
        }
        md.push('\n');
    }
    if !optimism.is_empty() {
        // Every HOLD_OUT_EVERYth label is held out: that many of the smallest and largest budget.
        let every = ddt_train::label_simulation::HOLD_OUT_EVERY;
        let held = (
            budgets.iter().copied().min().unwrap_or(0) / every,
            budgets.iter().copied().max().unwrap_or(0) / every,
        );
        md.push_str(&format!("\n{}\n", optimism_sentence(optimism, held)));
    }
    md
}

/// What the held-out labels said of their trees beside the test pairs, per strategy (points,
/// selection minus test), in the direction the numbers go; `held` is the (fewest, most)
/// held-out labels of a session's trees.
fn optimism_sentence(gaps: &[(&str, f64)], held: (usize, usize)) -> String {
    let list: Vec<String> = gaps
        .iter()
        .map(|(name, g)| format!("{name} {g:+.2}"))
        .collect();
    let mut text = format!("The held-out labels that picked each tree's epoch rate it, beside the test pairs, on average over sessions and budgets (points): {}.", list.join(", "));
    if gaps.iter().any(|(_, g)| *g > 0.0) {
        text.push_str(
            " Above the test pairs is the optimism of scoring a tree on the pairs that chose it.",
        );
    }
    if gaps.iter().any(|(_, g)| *g < 0.0) {
        text.push_str(&format!(" Below them: the held-out labels are few ({} to {}), and under uncertain sampling they are the pairs the last tree found hardest, so they understate the tree.", held.0, held.1));
    }
    text.push_str(" The test pairs are the measure.");
    text
}

/// Per strategy, the mean of (selection accuracy - test accuracy) over its points, in points.
fn selection_optimism(
    points: &[BudgetPoint],
    strategies: &[QueryStrategy],
) -> Vec<(&'static str, f64)> {
    strategies
        .iter()
        .filter_map(|s| {
            let gaps: Vec<f64> = points
                .iter()
                .filter(|p| p.strategy == *s)
                .filter_map(|p| Some(100.0 * (p.selection_accuracy_soft? - p.accuracy_soft)))
                .collect();
            (!gaps.is_empty()).then(|| (s.name(), gaps.iter().sum::<f64>() / gaps.len() as f64))
        })
        .collect()
}

/// Runs every session and writes the table, the JSON and the curve into `a.out`.
pub(crate) fn simulate(a: SimulateArgs) -> Result<()> {
    let dataset = read_dataset(&a.data)?;
    let preset = match a.preset {
        Preset::Fast => presets::Preset::Fast,
        Preset::Paper => presets::Preset::Paper,
    };
    let p = presets::preset_values(&dataset.meta.environment, preset, ModelKind::Ddt);
    let model = presets::default_model(&dataset, ModelKind::Ddt, &p)
        .with_context(|| format!("{}: the model", a.data.display()))?;
    let config = presets::default_train(&p);
    let mut budgets = a.budget.clone();
    budgets.sort_unstable();
    budgets.dedup();
    let strategies: Vec<QueryStrategy> = a
        .strategy
        .iter()
        .map(|s| match s {
            StrategyArg::Random => QueryStrategy::Random,
            StrategyArg::Uncertain => QueryStrategy::Uncertain,
        })
        .collect();
    let t0 = std::time::Instant::now();
    let mut points = Vec::new();
    for &strategy in &strategies {
        for seed in a.first_seed..a.first_seed.saturating_add(a.seeds) {
            points.extend(run_session(
                &dataset, &model, &config, strategy, &budgets, seed,
            )?);
            eprintln!(
                "{} seed {seed}: done ({:.1} s so far)",
                strategy.name(),
                t0.elapsed().as_secs_f64()
            );
        }
    }
    let summary = summarise(&points);
    let md = format!(
        "# Label efficiency on {} ({})\n\n`ddt-train label simulate --data {}`: {} first labels at random, then {} more per tree; the trees: {}, the `{}` preset's training settings; {:.1} s.\n\nProtocol: a session's trees see only its labels. Every {}th label (two of the first ten) is held out to pick the best epoch and stop training, the rest train; the dataset's {} validation pairs are the test set, scored once per budget on the tree the labels picked.\n\n{}",
        dataset.meta.environment,
        a.data.display(),
        a.data.display(),
        ddt_train::label_simulation::FIRST_RANDOM,
        ddt_train::label_simulation::QUERY_BATCH,
        model.short_name(),
        if preset == presets::Preset::Paper { "paper" } else { "fast" },
        t0.elapsed().as_secs_f64(),
        ddt_train::label_simulation::HOLD_OUT_EVERY,
        dataset.pair_indices(Split::Validation).len(),
        report(
            &summary,
            &budgets,
            &strategies,
            a.seeds,
            &selection_optimism(&points, &strategies),
        )
    );
    print!("{md}");
    write_outputs(
        &a.out,
        &md,
        &points,
        &summary,
        &strategies,
        &dataset.meta.environment,
    )
}

fn write_outputs(
    out: &std::path::Path,
    md: &str,
    points: &[BudgetPoint],
    summary: &Summary,
    strategies: &[QueryStrategy],
    environment: &str,
) -> Result<()> {
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let put = |name: &str, bytes: &[u8]| -> Result<()> {
        let path = out.join(name);
        ddt_core::io::write_atomic(&path, bytes)
            .with_context(|| format!("writing {}", path.display()))
    };
    put("label-efficiency.md", md.as_bytes())?;
    put(
        "label-efficiency.json",
        serde_json::to_string_pretty(points)?.as_bytes(),
    )?;
    let series: Vec<Series<'_>> = strategies
        .iter()
        .map(|s| Series {
            name: s.name(),
            points: summary
                .iter()
                .filter(|((name, _), _)| *name == s.name())
                .map(|((_, b), (m, _, _))| (*b as f64, *m))
                .collect(),
        })
        .collect();
    let title = format!("{environment}: test accuracy against labels (mean over sessions)");
    put(
        "label-efficiency.svg",
        line_chart(&title, "labels", "test accuracy (%)", &series)?.as_bytes(),
    )?;
    put(
        "label-efficiency.png",
        &line_chart_png(&title, "labels", "test accuracy (%)", &series)?,
    )?;
    eprintln!(
        "wrote {}/label-efficiency.{{md,json,png,svg}}",
        out.display()
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A summary of two strategies' mean accuracies at budgets 10, 50, 100, 200.
    fn summary(random: [f64; 4], uncertain: [f64; 4]) -> Summary {
        let mut s = Summary::new();
        for (i, b) in [10, 50, 100, 200].into_iter().enumerate() {
            s.insert(("random", b), (random[i], random[i], random[i]));
            s.insert(("uncertain", b), (uncertain[i], uncertain[i], uncertain[i]));
        }
        s
    }

    const BUDGETS: [usize; 4] = [10, 50, 100, 200];

    #[test]
    fn no_saving_is_claimed_when_random_got_there_as_early() {
        // The committed CartPole run's case: random is at its 200-label 99.50% at 100 labels.
        let s = summary([93.3, 98.1, 99.5, 99.5], [93.3, 99.1, 99.5, 99.8]);
        let text = efficiency_sentence(&s, &BUDGETS).unwrap();
        assert_eq!(
            text,
            "Uncertain and random sampling both first reach random's 200-label test accuracy (99.50%) with 100 labels: no saving at these budgets."
        );
    }

    #[test]
    fn a_saving_is_stated_with_random_s_own_budget() {
        let s = summary([80.0, 85.0, 88.0, 90.0], [80.0, 86.0, 90.5, 91.0]);
        assert_eq!(
            efficiency_sentence(&s, &BUDGETS).unwrap(),
            "Uncertain sampling reaches random's 200-label test accuracy (90.00%) with 100 labels, where random first reaches it with 200: 100 labels fewer (50% of random's)."
        );
    }

    #[test]
    fn the_budgets_where_uncertain_leads_are_counted() {
        let s = summary([80.0, 85.0, 88.0, 90.0], [80.0, 86.0, 87.0, 91.0]);
        assert_eq!(
            budget_comparison(&s, &BUDGETS).unwrap(),
            "Uncertain's mean is above random's at 2 of the 4 budgets (50, 200) and below it at 1 (100)."
        );
        let level = summary([80.0; 4], [80.0; 4]);
        assert_eq!(
            budget_comparison(&level, &BUDGETS).unwrap(),
            "Uncertain's mean is above random's at 0 of the 4 budgets (none) and below it at 0 (none)."
        );
    }

    #[test]
    fn the_selection_gap_is_said_in_its_direction() {
        let above = optimism_sentence(&[("random", 1.5)], (2, 40));
        assert!(
            above.contains("(points): random +1.50.")
                && above.contains("Above the test pairs is the optimism"),
            "{above}"
        );
        assert!(!above.contains("Below them"), "{above}");
        let both = optimism_sentence(&[("random", 0.5), ("uncertain", -6.94)], (2, 40));
        assert!(
            both.contains("random +0.50, uncertain -6.94.")
                && both.contains("Above")
                && both.contains("few (2 to 40)"),
            "{both}"
        );
        let level = optimism_sentence(&[("random", 0.0)], (2, 40));
        assert!(
            !level.contains("Above") && !level.contains("Below"),
            "{level}"
        );
    }

    #[test]
    fn later_or_never_is_said_as_such() {
        let later = summary([80.0, 90.0, 90.0, 90.0], [80.0, 85.0, 90.0, 91.0]);
        assert_eq!(
            efficiency_sentence(&later, &BUDGETS).unwrap(),
            "Uncertain sampling needs 100 labels to reach random's 200-label test accuracy (90.00%); random first reaches it with 50."
        );
        let never = summary([80.0, 85.0, 88.0, 90.0], [80.0, 84.0, 87.0, 89.0]);
        assert_eq!(
            efficiency_sentence(&never, &BUDGETS).unwrap(),
            "Uncertain sampling does not reach random's 200-label test accuracy (90.00%) within 200 labels."
        );
        let mut only_random = Summary::new();
        only_random.insert(("random", 200), (90.0, 90.0, 90.0));
        assert_eq!(efficiency_sentence(&only_random, &BUDGETS), None);
    }
}
