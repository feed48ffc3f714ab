//! Pictures: explanation thumbnails as PNG data URLs (the pixels come from
//! `ddt_core::explain::picture`), and frame stacks drawn side by side.

use ddt_core::explain::picture::Thumbnail;
use wasm_bindgen::{Clamped, JsCast};

/// Encodes a thumbnail as a PNG data URL through a detached canvas (browser only).
pub fn data_url(t: &Thumbnail) -> Option<String> {
    let document = web_sys::window()?.document()?;
    let canvas: web_sys::HtmlCanvasElement =
        document.create_element("canvas").ok()?.dyn_into().ok()?;
    canvas.set_width(u32::try_from(t.width).ok()?);
    canvas.set_height(u32::try_from(t.height).ok()?);
    let ctx: web_sys::CanvasRenderingContext2d = canvas.get_context("2d").ok()??.dyn_into().ok()?;
    let image = web_sys::ImageData::new_with_u8_clamped_array_and_sh(
        Clamped(&t.rgba),
        t.width as u32,
        t.height as u32,
    )
    .ok()?;
    ctx.put_image_data(&image, 0.0, 0.0).ok()?;
    canvas.to_data_url().ok()
}

/// Sample `i` of a sample set as a grayscale PNG data URL: a digit, or a stack's frames side by
/// side.
pub fn sample_url(samples: &ddt_core::samples::SampleSet, i: usize) -> Option<String> {
    let values = samples.state(i, 0.0, 1.0)?;
    let shape = (samples.channels, samples.height, samples.width);
    data_url(&frames_picture(&values, shape, [0.0, 1.0], 4))
}

/// The frames of a (C, H, W) state side by side, `gap` white pixels apart, values in
/// `[lo, hi]` shown black to white (as the emulator's grayscale).
pub fn frames_picture(
    values: &[f32],
    (c, h, w): (usize, usize, usize),
    [lo, hi]: [f32; 2],
    gap: usize,
) -> Thumbnail {
    let width = c * w + c.saturating_sub(1) * gap;
    let mut rgba = vec![255u8; width * h * 4];
    let span = if hi > lo { hi - lo } else { 1.0 };
    for f in 0..c {
        for y in 0..h {
            for x in 0..w {
                let v = values.get((f * h + y) * w + x).copied().unwrap_or(lo);
                let g = (255.0 * ((v - lo) / span)).round().clamp(0.0, 255.0) as u8;
                let at = (y * width + f * (w + gap) + x) * 4;
                rgba[at..at + 3].copy_from_slice(&[g, g, g]);
            }
        }
    }
    Thumbnail {
        width,
        height: h,
        rgba,
        legend: String::new(),
    }
}
