//! Which scale a report directory holds: `scale.json`, written by the first reproduction into
//! it. Cells are loaded by name, so a `--preset paper` run into a `--preset fast` directory
//! would otherwise fill the paper's tables with the fast cells' numbers, silently.

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::error::TrainerError;

use super::cells::io;
use super::scale::Scale;

const FILE: &str = "scale.json";
/// The first line `report.md` has had since before `scale.json` existed.
const REPORT_HEADER: &str = "# Reproduction of Kalra & Brown (RLC 2024), scale `";

#[derive(Serialize, Deserialize)]
struct Marker {
    scale: Scale,
}

/// Fails when `out` holds a reproduction at another scale than `scale`; otherwise records
/// `scale` there (a directory without `scale.json` takes it from its `report.md`, if any).
pub fn ensure_scale(out: &Path, scale: Scale) -> Result<(), TrainerError> {
    let path = out.join(FILE);
    let found = match std::fs::read_to_string(&path) {
        Ok(text) => {
            let marker: Marker = serde_json::from_str(&text).map_err(|e| {
                TrainerError::invalid(
                    &path,
                    "scale",
                    "{\"scale\": \"smoke\" | \"fast\" | \"paper\"}",
                    e,
                )
            })?;
            Some((marker.scale, path.clone()))
        }
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => scale_of_report(out),
        Err(e) => return Err(io(&path)(e)),
    };
    if let Some((found, file)) = found {
        if found != scale {
            return Err(TrainerError::invalid(
                file,
                "scale",
                format!(
                    "{} (this run's --preset; its cells would be mixed with these)",
                    name(scale)
                ),
                format!(
                    "{}: give another --out, or delete that directory",
                    name(found)
                ),
            ));
        }
    }
    std::fs::create_dir_all(out).map_err(io(out))?;
    let text = serde_json::to_vec(&Marker { scale }).expect("a scale serialises");
    ddt_core::io::write_atomic(&path, &text).map_err(io(&path))
}

fn scale_of_report(out: &Path) -> Option<(Scale, std::path::PathBuf)> {
    let report = out.join("report.md");
    let text = std::fs::read_to_string(&report).ok()?;
    let rest = text.lines().next()?.strip_prefix(REPORT_HEADER)?;
    let scale = match rest.strip_suffix('`')? {
        "Smoke" => Scale::Smoke,
        "Fast" => Scale::Fast,
        "Paper" => Scale::Paper,
        _ => return None,
    };
    Some((scale, report))
}

fn name(scale: Scale) -> &'static str {
    match scale {
        Scale::Smoke => "smoke",
        Scale::Fast => "fast",
        Scale::Paper => "paper",
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn dir(name: &str) -> std::path::PathBuf {
        let d = std::env::temp_dir().join(format!("ddt-scale-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        d
    }

    #[test]
    fn a_new_directory_takes_the_scale_and_refuses_another() {
        let d = dir("new");
        ensure_scale(&d, Scale::Fast).unwrap();
        assert_eq!(
            std::fs::read_to_string(d.join(FILE)).unwrap(),
            r#"{"scale":"fast"}"#
        );
        ensure_scale(&d, Scale::Fast).unwrap();
        let err = ensure_scale(&d, Scale::Paper).unwrap_err().to_string();
        assert!(err.contains("scale.json"), "{err}");
        assert!(err.contains("paper (this run's --preset"), "{err}");
        assert!(err.contains("found fast"), "{err}");
        // The refused run leaves the marker as it was.
        assert_eq!(
            std::fs::read_to_string(d.join(FILE)).unwrap(),
            r#"{"scale":"fast"}"#
        );
    }

    #[test]
    fn an_older_report_without_a_marker_is_read_from_its_header() {
        let d = dir("legacy");
        std::fs::create_dir_all(&d).unwrap();
        std::fs::write(
            d.join("report.md"),
            format!("{REPORT_HEADER}Paper`\n\nWritten by ...\n"),
        )
        .unwrap();
        let err = ensure_scale(&d, Scale::Smoke).unwrap_err().to_string();
        assert!(
            err.contains("report.md") && err.contains("found paper"),
            "{err}"
        );
        assert!(!d.join(FILE).exists());
        ensure_scale(&d, Scale::Paper).unwrap();
        assert_eq!(
            std::fs::read_to_string(d.join(FILE)).unwrap(),
            r#"{"scale":"paper"}"#
        );
    }

    #[test]
    fn a_damaged_marker_is_an_error_naming_it() {
        let d = dir("damaged");
        std::fs::create_dir_all(&d).unwrap();
        std::fs::write(d.join(FILE), r#"{"scale":"huge"}"#).unwrap();
        let err = ensure_scale(&d, Scale::Fast).unwrap_err().to_string();
        assert!(err.contains("scale.json") && err.contains("huge"), "{err}");
    }
}
