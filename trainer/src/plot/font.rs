//! The one font of every figure: DejaVu Sans (the `dejavu` crate embeds it), registered with
//! plotters' ab_glyph text renderer as "sans-serif", so figures look the same on every machine
//! and need no system fonts.

use std::sync::OnceLock;

use plotters::style::{register_font, FontStyle};

use crate::error::TrainerError;

/// The family name figures ask for.
pub const FAMILY: &str = "sans-serif";

/// Registers the embedded font (once per process; later calls return the first outcome).
pub fn ensure_fonts() -> Result<(), TrainerError> {
    static REGISTERED: OnceLock<bool> = OnceLock::new();
    let ok = *REGISTERED.get_or_init(|| {
        register_font(FAMILY, FontStyle::Normal, dejavu::sans::regular()).is_ok()
            && register_font(FAMILY, FontStyle::Bold, dejavu::sans::bold()).is_ok()
    });
    if ok {
        Ok(())
    } else {
        Err(TrainerError::Draw {
            figure: "any figure".into(),
            detail: "the embedded DejaVu Sans font did not parse".into(),
        })
    }
}
