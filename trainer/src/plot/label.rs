//! Text on raster figures (the labels under synthetic-trace strips), in the embedded font.

use plotters::prelude::*;

use super::font::{ensure_fonts, FAMILY};
use crate::error::TrainerError;

/// The ink of labels.
const INK: RGBColor = RGBColor(0x22, 0x22, 0x22);

/// Writes `text` into an RGBA image of `width` x `height`: dark grey, a `size`-pixel font, its
/// layout box's top-left corner at `(x, y)` (the tallest glyphs reach a few pixels above `y`;
/// descenders end about `size` pixels below it). Only the colour channels change; alpha is kept.
pub fn draw_label(
    rgba: &mut [u8],
    (width, height): (usize, usize),
    (x, y): (usize, usize),
    text: &str,
    size: u32,
) -> Result<(), TrainerError> {
    ensure_fonts()?;
    let failed = |detail: String| TrainerError::Draw {
        figure: format!("label {text:?} on a {width} x {height} image"),
        detail,
    };
    if rgba.len() != width * height * 4 {
        return Err(failed(format!("{} bytes, not RGBA", rgba.len())));
    }
    let to_u32 = |v: usize| u32::try_from(v).map_err(|e| failed(e.to_string()));
    let to_i32 = |v: usize| i32::try_from(v).map_err(|e| failed(e.to_string()));
    let mut rgb: Vec<u8> = rgba
        .chunks_exact(4)
        .flat_map(|p| [p[0], p[1], p[2]])
        .collect();
    {
        let root = BitMapBackend::with_buffer(&mut rgb, (to_u32(width)?, to_u32(height)?))
            .into_drawing_area();
        let font = (FAMILY, size).into_font().color(&INK);
        root.draw(&Text::new(text.to_string(), (to_i32(x)?, to_i32(y)?), font))
            .and_then(|()| root.present())
            .map_err(|e| failed(e.to_string()))?;
    }
    for (p, q) in rgba.chunks_exact_mut(4).zip(rgb.chunks_exact(3)) {
        p[..3].copy_from_slice(q);
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The columns and rows holding ink (any channel below 0x80).
    fn inked(rgba: &[u8], w: usize) -> Vec<(usize, usize)> {
        rgba.chunks_exact(4)
            .enumerate()
            .filter(|(_, p)| p[0] < 0x80)
            .map(|(i, _)| (i % w, i / w))
            .collect()
    }

    #[test]
    fn a_label_inks_only_its_box_and_keeps_alpha() {
        let (w, h) = (120, 40);
        let mut rgba = vec![255u8; w * h * 4];
        draw_label(&mut rgba, (w, h), (10, 12), "p=0.75", 14).unwrap();
        let ink = inked(&rgba, w);
        assert!(ink.len() > 30, "{} inked pixels", ink.len());
        let (x0, x1) = (ink.iter().map(|p| p.0).min(), ink.iter().map(|p| p.0).max());
        let (y0, y1) = (ink.iter().map(|p| p.1).min(), ink.iter().map(|p| p.1).max());
        // Starts at x = 10, a 14-pixel font: six glyphs fit in 30-60 pixels, within 14 rows
        // from a few pixels above y = 12.
        assert!(x0 >= Some(10) && x0 <= Some(13), "{x0:?}");
        assert!(x1 >= Some(40) && x1 <= Some(75), "{x1:?}");
        assert!(y0 >= Some(12 - 4) && y1 <= Some(12 + 12), "{y0:?}..{y1:?}");
        assert!(
            y1.zip(y0).is_some_and(|(b, a)| b - a >= 8),
            "{y0:?}..{y1:?}"
        );
        assert!(rgba.chunks_exact(4).all(|p| p[3] == 255));
        // A longer text reaches further right.
        let mut longer = vec![255u8; w * h * 4];
        draw_label(&mut longer, (w, h), (10, 12), "p=0.75 (x)", 14).unwrap();
        let x1_longer = inked(&longer, w).iter().map(|p| p.0).max();
        assert!(x1_longer > x1);
    }

    #[test]
    fn a_buffer_of_the_wrong_size_is_an_error() {
        let mut rgba = vec![255u8; 10];
        let err = draw_label(&mut rgba, (4, 4), (0, 0), "x", 12).unwrap_err();
        assert!(err.to_string().contains("10 bytes"), "{err}");
    }
}
