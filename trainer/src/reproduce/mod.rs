//! `ddt-train reproduce`: the paper's experiments at a chosen scale, written to a report
//! directory: `report.md` with each of the paper's tables (the paper's number beside ours), the
//! explain figures of every tree, and training curves (PNG and SVG).
//!
//! Every cell (a dataset, a trained model, an RL evaluation) stores its result under `cells/`
//! when it finishes; a rerun loads finished cells instead of recomputing them, and training
//! resumes from its per-epoch checkpoint, so an interrupted reproduction continues where it
//! stopped. `scale.json` records the directory's scale, and a run at another one is refused
//! (`scale_marker.rs`).
//!
//! Beyond the paper's tables: CartPole out of distribution across datasets
//! (`datasets_study.rs`), the preferred pole angle at the track's edge across initialisation
//! seeds and a mirrored tree (`edge_study.rs`), the MNIST CRL trees with the reference code's
//! settings (`crl_reference.rs`), the neural baselines distilled into trees
//! (`distill_study.rs`), and the paper's appendix comparisons on MNIST 0-3 (`appendix_study.rs`).

mod appendix_study;
mod cells;
mod charts;
mod compute;
mod crl_reference;
mod datasets_study;
mod distill_study;
mod edge_study;
mod paper;
mod prose;
mod scale;
mod scale_marker;
mod tables;
mod tree_look;
mod unseen_pairs;

use std::path::{Path, PathBuf};
use std::time::Instant;

use minijinja::context;

use crate::error::TrainerError;
use crate::sources::mnist::DigitImages;

use appendix_study::appendix_study;
use cells::Run;
use charts::{figures_section, write_text};
use crl_reference::crl_reference_study;
use datasets_study::datasets_study;
use distill_study::{cartpole_distill_study, mnist_distill_study};
use edge_study::edge_study;
use prose::passage;
use scale::sizes;
pub use scale::{Experiments, Scale};
pub use scale_marker::ensure_scale;
use tables::{cartpole_table, mnist_accuracy_table, mnist_rl_table, timings_section};
use unseen_pairs::unseen_pairs_table;

/// Runs every cell of the reproduction at `scale` into `out` and writes `out/report.md`;
/// `log` gets one line per cell. Returns the report's path.
pub fn reproduce(
    scale: Scale,
    experiments: Experiments,
    out: &Path,
    images: &DigitImages,
    log: &mut dyn FnMut(&str),
) -> Result<PathBuf, TrainerError> {
    ensure_scale(out, scale)?;
    let t0 = Instant::now();
    let mut run = Run {
        out: out.to_path_buf(),
        seen: Default::default(),
        images,
        sizes: sizes(scale),
        log,
        timings: Vec::new(),
    };
    let mut md = passage("report_intro", context! { scale => format!("{scale:?}") })?;

    let mut ppo_curves = Vec::new();
    if experiments.cartpole() {
        ppo_curves = cartpole_table(&mut run, &mut md)?;
        datasets_study(&mut run, &mut md)?;
        edge_study(&mut run, &mut md)?;
        cartpole_distill_study(&mut run, &mut md)?;
    }
    let mut curve_files = Vec::new();
    if experiments.mnist() {
        let (acc_rows, files) = mnist_rl_table(&mut run, &mut md, out)?;
        curve_files = files;
        crl_reference_study(&mut run, &mut md)?;
        mnist_accuracy_table(&acc_rows, &mut md)?;
        unseen_pairs_table(&mut run, &mut md)?;
        mnist_distill_study(&mut run, &mut md)?;
        appendix_study(&mut run, &mut md)?;
    }
    figures_section(
        &mut run,
        &mut md,
        out,
        experiments,
        &ppo_curves,
        &curve_files,
    )?;
    timings_section(&run, &mut md)?;
    md.push_str(&passage(
        "report_total_time",
        context! { seconds => format!("{:.1}", t0.elapsed().as_secs_f64()) },
    )?);
    let report = out.join("report.md");
    write_text(&report, &md)?;
    Ok(report)
}
