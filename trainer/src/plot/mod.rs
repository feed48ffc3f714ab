//! Drawing, in one place, on plotters 0.3.7: line charts (the training curves of `reproduce`
//! reports, SVG and PNG, [`chart`]), text on raster figures ([`label`]), the embedded font both
//! use ([`font`]) and PNG encoding ([`png`]).

pub mod chart;
pub mod font;
pub mod label;
pub mod png;

pub use chart::{line_chart, line_chart_png, Series};
pub use label::draw_label;
pub use png::png_bytes;
