//! The report's prose: one Markdown template per passage in `prose/` (`<name>.md.j2`), with
//! named placeholders (`{{ steps }}`), so a sentence can be edited without reading Rust.
//! Numbers are formatted by the code that computes them and arrive as strings; a placeholder
//! the code does not fill is an error, not an empty string. A passage is its file without the
//! file's last newline.

use minijinja::{Environment, UndefinedBehavior, Value};

use crate::error::TrainerError;

/// Every passage, by name.
const PASSAGES: &[(&str, &str)] = &[
    (
        "appendix_classifier_intro",
        include_str!("prose/appendix_classifier_intro.md.j2"),
    ),
    (
        "appendix_classifier_verdict",
        include_str!("prose/appendix_classifier_verdict.md.j2"),
    ),
    ("appendix_intro", include_str!("prose/appendix_intro.md.j2")),
    (
        "appendix_leaves_intro",
        include_str!("prose/appendix_leaves_intro.md.j2"),
    ),
    (
        "appendix_leaves_verdict",
        include_str!("prose/appendix_leaves_verdict.md.j2"),
    ),
    (
        "appendix_nodes_intro",
        include_str!("prose/appendix_nodes_intro.md.j2"),
    ),
    (
        "appendix_nodes_verdict",
        include_str!("prose/appendix_nodes_verdict.md.j2"),
    ),
    (
        "appendix_windows_intro",
        include_str!("prose/appendix_windows_intro.md.j2"),
    ),
    (
        "appendix_windows_verdict",
        include_str!("prose/appendix_windows_verdict.md.j2"),
    ),
    (
        "cartpole_distill_intro",
        include_str!("prose/cartpole_distill_intro.md.j2"),
    ),
    (
        "cartpole_distill_leans",
        include_str!("prose/cartpole_distill_leans.md.j2"),
    ),
    (
        "cartpole_distill_regress_as_many",
        include_str!("prose/cartpole_distill_regress_as_many.md.j2"),
    ),
    (
        "cartpole_distill_regress_fewer",
        include_str!("prose/cartpole_distill_regress_fewer.md.j2"),
    ),
    (
        "cartpole_rl_intro",
        include_str!("prose/cartpole_rl_intro.md.j2"),
    ),
    (
        "cartpole_tree_note",
        include_str!("prose/cartpole_tree_note.md.j2"),
    ),
    (
        "crl_reference_intro",
        include_str!("prose/crl_reference_intro.md.j2"),
    ),
    (
        "datasets_angle_agrees",
        include_str!("prose/datasets_angle_agrees.md.j2"),
    ),
    (
        "datasets_angle_disagrees",
        include_str!("prose/datasets_angle_disagrees.md.j2"),
    ),
    ("datasets_intro", include_str!("prose/datasets_intro.md.j2")),
    (
        "datasets_seed0_inward",
        include_str!("prose/datasets_seed0_inward.md.j2"),
    ),
    (
        "datasets_verdict",
        include_str!("prose/datasets_verdict.md.j2"),
    ),
    ("edge_intro", include_str!("prose/edge_intro.md.j2")),
    ("edge_verdict", include_str!("prose/edge_verdict.md.j2")),
    (
        "mnist_accuracy_intro",
        include_str!("prose/mnist_accuracy_intro.md.j2"),
    ),
    (
        "mnist_cnn_epochs",
        include_str!("prose/mnist_cnn_epochs.md.j2"),
    ),
    (
        "mnist_distill_figures_intro",
        include_str!("prose/mnist_distill_figures_intro.md.j2"),
    ),
    (
        "mnist_distill_intro",
        include_str!("prose/mnist_distill_intro.md.j2"),
    ),
    ("mnist_rl_intro", include_str!("prose/mnist_rl_intro.md.j2")),
    ("mnist_rl_notes", include_str!("prose/mnist_rl_notes.md.j2")),
    ("report_intro", include_str!("prose/report_intro.md.j2")),
    (
        "report_total_time",
        include_str!("prose/report_total_time.md.j2"),
    ),
    ("timings_intro", include_str!("prose/timings_intro.md.j2")),
    (
        "unseen_pairs_intro",
        include_str!("prose/unseen_pairs_intro.md.j2"),
    ),
];

/// The passage `name` with `values` in its placeholders.
pub(super) fn passage(name: &str, values: Value) -> Result<String, TrainerError> {
    let template = PASSAGES
        .iter()
        .find(|(n, _)| *n == name)
        .map(|(_, t)| *t)
        .ok_or_else(|| TrainerError::input("report passage", "one of prose/*.md.j2", name))?;
    let mut env = Environment::new();
    env.set_undefined_behavior(UndefinedBehavior::Strict);
    env.render_str(template, values).map_err(|e| {
        TrainerError::input(
            format!("report passage prose/{name}.md.j2"),
            "a template its values fill",
            e,
        )
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use minijinja::context;

    fn reproduce_dir() -> std::path::PathBuf {
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("src/reproduce")
    }

    #[test]
    fn every_template_file_is_a_passage_and_every_passage_the_code_names_exists() {
        let mut files: Vec<String> = std::fs::read_dir(reproduce_dir().join("prose"))
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        files.sort();
        let registered: Vec<String> = PASSAGES.iter().map(|(n, _)| format!("{n}.md.j2")).collect();
        assert_eq!(
            files, registered,
            "prose/ and PASSAGES list the same templates"
        );
        let mut used = 0;
        for entry in std::fs::read_dir(reproduce_dir()).unwrap() {
            let path = entry.unwrap().path();
            if path.ends_with("prose.rs") {
                continue; // this file's tests name a passage that must not exist
            }
            // Without whitespace, so a call rustfmt broke over lines still reads `passage("`.
            let text: String = std::fs::read_to_string(path)
                .unwrap_or_default()
                .split_whitespace()
                .collect();
            for name in text.split("passage(\"").skip(1) {
                let name = name.split('"').next().unwrap();
                assert!(
                    PASSAGES.iter().any(|(n, _)| *n == name),
                    "the code names passage {name:?}, which prose/ lacks"
                );
                used += 1;
            }
        }
        assert!(
            used >= PASSAGES.len(),
            "{used} uses of {} passages",
            PASSAGES.len()
        );
    }

    #[test]
    fn a_passage_fills_its_placeholders_and_drops_the_files_last_newline() {
        let text = passage("report_total_time", context! { seconds => "12.5" }).unwrap();
        assert_eq!(
            text,
            "\nTotal wall time of this invocation: 12.5 s (cells done earlier are loaded, not rerun).\n"
        );
    }

    #[test]
    fn an_unfilled_placeholder_or_an_unknown_passage_is_an_error() {
        let e = passage("report_total_time", context! {})
            .unwrap_err()
            .to_string();
        assert!(e.contains("prose/report_total_time.md.j2"), "{e}");
        let e = passage("no_such_passage", context! {})
            .unwrap_err()
            .to_string();
        assert!(e.contains("no_such_passage"), "{e}");
    }
}
