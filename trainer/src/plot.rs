//! Rasterising, in one place: PNG encoding ([`png_bytes`]), labels on raster figures in a 5x7
//! bitmap font ([`draw_label`]), and line charts (training curves in `reproduce` reports) as SVG
//! and as PNG: axes with ticks, one polyline per series, a legend. One layout ([`Scene`]) feeds
//! both writers; the PNG is drawn at twice the SVG's size. (Written when `plotters` was believed
//! missing; moving the charts onto plotters 0.3.7 is still open, and the trace strips' labels
//! are tested pixel by pixel against this font.)

use std::fmt::Write;

use crate::error::DataError;

/// One series: a name and (x, y) points (non-finite points are skipped).
pub struct Series<'a> {
    /// Legend text.
    pub name: &'a str,
    /// Points.
    pub points: Vec<(f64, f64)>,
}

const COLOURS: [[u8; 3]; 8] = [
    [0x1b, 0x9e, 0x77],
    [0xd9, 0x5f, 0x02],
    [0x75, 0x70, 0xb3],
    [0xe7, 0x29, 0x8a],
    [0x66, 0xa6, 0x1e],
    [0xe6, 0xab, 0x02],
    [0xa6, 0x76, 0x1d],
    [0x66, 0x66, 0x66],
];

fn nice_ticks(lo: f64, hi: f64, n: usize) -> Vec<f64> {
    let span = (hi - lo).max(1e-12);
    let raw = span / n as f64;
    let mag = 10f64.powf(raw.log10().floor());
    let step = [1.0, 2.0, 2.5, 5.0, 10.0]
        .iter()
        .map(|m| m * mag)
        .find(|s| *s >= raw)
        .unwrap_or(10.0 * mag);
    let mut t = (lo / step).ceil() * step;
    let mut out = Vec::new();
    while t <= hi + 1e-9 * span {
        out.push(t);
        t += step;
    }
    out
}

fn label(v: f64) -> String {
    // A tick at ceil(-0.3) * step is -0.0, which would print as "-0".
    let v = if v == 0.0 { 0.0 } else { v };
    if v.abs() >= 1000.0 {
        let k = v / 1000.0;
        if (k - k.round()).abs() < 1e-9 {
            format!("{k:.0}k")
        } else {
            format!("{k:.1}k")
        }
    } else if v.fract().abs() < 1e-9 {
        format!("{v:.0}")
    } else {
        format!("{v:.2}")
    }
}

/// Where a text's x coordinate is.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Anchor {
    Start,
    Middle,
    End,
}

/// What a chart is made of, in SVG user units.
#[derive(Debug, Clone, PartialEq)]
enum Mark {
    Line {
        from: (f64, f64),
        to: (f64, f64),
        rgb: [u8; 3],
        width: f64,
    },
    Polyline {
        points: Vec<(f64, f64)>,
        rgb: [u8; 3],
        width: f64,
    },
    Dot {
        at: (f64, f64),
        rgb: [u8; 3],
        radius: f64,
    },
    Frame {
        x: f64,
        y: f64,
        w: f64,
        h: f64,
    },
    Text {
        at: (f64, f64),
        text: String,
        size: f64,
        anchor: Anchor,
        /// Rotated 90 degrees anticlockwise about `at` (the y-axis label).
        vertical: bool,
        bold: bool,
    },
}

/// A laid-out chart.
#[derive(Debug, Clone, PartialEq)]
struct Scene {
    width: f64,
    height: f64,
    marks: Vec<Mark>,
}

fn hex(rgb: [u8; 3]) -> String {
    format!("#{:02x}{:02x}{:02x}", rgb[0], rgb[1], rgb[2])
}

fn layout(title: &str, x_label: &str, y_label: &str, series: &[Series<'_>]) -> Scene {
    let (w, h, left, right, top, bottom) = (640.0, 360.0, 64.0, 160.0, 36.0, 48.0);
    let finite = |&&(x, y): &&(f64, f64)| x.is_finite() && y.is_finite();
    let (mut x0, mut x1, mut y0, mut y1) = (
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
    );
    for &(x, y) in series.iter().flat_map(|s| s.points.iter()).filter(finite) {
        x0 = x0.min(x);
        x1 = x1.max(x);
        y0 = y0.min(y);
        y1 = y1.max(y);
    }
    if !x0.is_finite() {
        (x0, x1, y0, y1) = (0.0, 1.0, 0.0, 1.0);
    }
    if x1 <= x0 {
        x1 = x0 + 1.0;
    }
    if y1 <= y0 {
        (y0, y1) = (y0 - 0.5, y1 + 0.5);
    }
    let pad = (y1 - y0) * 0.05;
    let (y0, y1) = (y0 - pad, y1 + pad);
    let px = |x: f64| left + (x - x0) / (x1 - x0) * (w - left - right);
    let py = |y: f64| top + (1.0 - (y - y0) / (y1 - y0)) * (h - top - bottom);
    let text = |at, text: &str, size, anchor| Mark::Text {
        at,
        text: text.to_string(),
        size,
        anchor,
        vertical: false,
        bold: false,
    };
    let grey = |v: u8| [v, v, v];
    let mut marks = vec![Mark::Text {
        at: (left, 22.0),
        text: title.to_string(),
        size: 14.0,
        anchor: Anchor::Start,
        vertical: false,
        bold: true,
    }];
    for t in nice_ticks(y0, y1, 5) {
        let y = py(t);
        marks.push(Mark::Line {
            from: (left, y),
            to: (w - right, y),
            rgb: grey(0xe5),
            width: 1.0,
        });
        marks.push(text((left - 6.0, y + 4.0), &label(t), 12.0, Anchor::End));
    }
    for t in nice_ticks(x0, x1, 6) {
        let x = px(t);
        marks.push(Mark::Line {
            from: (x, top),
            to: (x, h - bottom),
            rgb: grey(0xf0),
            width: 1.0,
        });
        marks.push(text(
            (x, h - bottom + 16.0),
            &label(t),
            12.0,
            Anchor::Middle,
        ));
    }
    marks.push(Mark::Frame {
        x: left,
        y: top,
        w: w - left - right,
        h: h - top - bottom,
    });
    marks.push(text(
        ((left + w - right) / 2.0, h - 10.0),
        x_label,
        12.0,
        Anchor::Middle,
    ));
    marks.push(Mark::Text {
        at: (16.0, (top + h - bottom) / 2.0),
        text: y_label.to_string(),
        size: 12.0,
        anchor: Anchor::Middle,
        vertical: true,
        bold: false,
    });
    for (k, s) in series.iter().enumerate() {
        let rgb = COLOURS[k % COLOURS.len()];
        let points: Vec<(f64, f64)> = s
            .points
            .iter()
            .filter(finite)
            .map(|&(x, y)| (px(x), py(y)))
            .collect();
        if points.len() == 1 {
            marks.push(Mark::Dot {
                at: points[0],
                rgb,
                radius: 3.0,
            });
        }
        marks.push(Mark::Polyline {
            points,
            rgb,
            width: 2.0,
        });
        let ly = top + 16.0 * k as f64 + 8.0;
        marks.push(Mark::Line {
            from: (w - right + 10.0, ly),
            to: (w - right + 28.0, ly),
            rgb,
            width: 3.0,
        });
        marks.push(text(
            (w - right + 34.0, ly + 4.0),
            s.name,
            12.0,
            Anchor::Start,
        ));
    }
    Scene {
        width: w,
        height: h,
        marks,
    }
}

fn svg(scene: &Scene) -> String {
    let (w, h) = (scene.width, scene.height);
    let mut svg = format!(
        r##"<svg xmlns="http://www.w3.org/2000/svg" width="{w}" height="{h}" viewBox="0 0 {w} {h}" font-family="sans-serif" font-size="12"><rect width="{w}" height="{h}" fill="#fff"/>"##
    );
    for m in &scene.marks {
        let _ = match m {
            Mark::Line {
                from,
                to,
                rgb,
                width,
            } => write!(
                svg,
                r##"<line x1="{:.1}" x2="{:.1}" y1="{:.1}" y2="{:.1}" stroke="{}" stroke-width="{width}"/>"##,
                from.0,
                to.0,
                from.1,
                to.1,
                hex(*rgb)
            ),
            Mark::Polyline { points, rgb, width } => write!(
                svg,
                r##"<polyline fill="none" stroke="{}" stroke-width="{width}" points="{}"/>"##,
                hex(*rgb),
                points
                    .iter()
                    .map(|(x, y)| format!("{x:.1},{y:.1}"))
                    .collect::<Vec<_>>()
                    .join(" ")
            ),
            Mark::Dot { at, rgb, radius } => write!(
                svg,
                r##"<circle r="{radius}" fill="{}" cx="{:.1}" cy="{:.1}"/>"##,
                hex(*rgb),
                at.0,
                at.1
            ),
            Mark::Frame { x, y, w, h } => write!(
                svg,
                r##"<rect x="{x}" y="{y}" width="{w}" height="{h}" fill="none" stroke="#999"/>"##
            ),
            Mark::Text {
                at,
                text,
                size,
                anchor,
                vertical,
                bold,
            } => {
                let anchor = match anchor {
                    Anchor::Start => "start",
                    Anchor::Middle => "middle",
                    Anchor::End => "end",
                };
                let place = if *vertical {
                    format!(r#"transform="translate({} {}) rotate(-90)""#, at.0, at.1)
                } else {
                    format!(r#"x="{:.1}" y="{:.1}""#, at.0, at.1)
                };
                let weight = if *bold { r#" font-weight="600""# } else { "" };
                write!(
                    svg,
                    r#"<text {place} font-size="{size}"{weight} text-anchor="{anchor}">{}</text>"#,
                    escape(text)
                )
            }
        };
    }
    svg.push_str("</svg>\n");
    svg
}

/// An SVG line chart, 640 x 360.
pub fn line_chart(title: &str, x_label: &str, y_label: &str, series: &[Series<'_>]) -> String {
    svg(&layout(title, x_label, y_label, series))
}

/// The same chart as a PNG, 1280 x 720.
pub fn line_chart_png(
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[Series<'_>],
) -> Result<Vec<u8>, DataError> {
    let (w, h, rgba) = raster(&layout(title, x_label, y_label, series), 2.0);
    png_bytes(w, h, &rgba)
}

/// The 5x7 glyphs of ASCII 32..=126, one row per byte (bit 4 is the leftmost pixel).
const FONT: [[u8; 7]; 95] = [
    [0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00], // ' '
    [0x04, 0x04, 0x04, 0x04, 0x04, 0x00, 0x04], // '!'
    [0x0a, 0x0a, 0x00, 0x00, 0x00, 0x00, 0x00], // '"'
    [0x0a, 0x1f, 0x0a, 0x0a, 0x1f, 0x0a, 0x00], // '#'
    [0x04, 0x0f, 0x14, 0x0e, 0x05, 0x1e, 0x04], // '$'
    [0x19, 0x1a, 0x02, 0x04, 0x08, 0x0b, 0x13], // '%'
    [0x0c, 0x12, 0x14, 0x08, 0x15, 0x12, 0x0d], // '&'
    [0x04, 0x04, 0x00, 0x00, 0x00, 0x00, 0x00], // "'"
    [0x02, 0x04, 0x08, 0x08, 0x08, 0x04, 0x02], // '('
    [0x08, 0x04, 0x02, 0x02, 0x02, 0x04, 0x08], // ')'
    [0x00, 0x04, 0x15, 0x0e, 0x15, 0x04, 0x00], // '*'
    [0x00, 0x04, 0x04, 0x1f, 0x04, 0x04, 0x00], // '+'
    [0x00, 0x00, 0x00, 0x00, 0x0c, 0x04, 0x08], // ','
    [0x00, 0x00, 0x00, 0x1f, 0x00, 0x00, 0x00], // '-'
    [0x00, 0x00, 0x00, 0x00, 0x00, 0x0c, 0x0c], // '.'
    [0x01, 0x02, 0x02, 0x04, 0x08, 0x08, 0x10], // '/'
    [0x0e, 0x11, 0x13, 0x15, 0x19, 0x11, 0x0e], // '0'
    [0x04, 0x0c, 0x04, 0x04, 0x04, 0x04, 0x0e], // '1'
    [0x0e, 0x11, 0x01, 0x02, 0x04, 0x08, 0x1f], // '2'
    [0x1f, 0x02, 0x04, 0x02, 0x01, 0x11, 0x0e], // '3'
    [0x02, 0x06, 0x0a, 0x12, 0x1f, 0x02, 0x02], // '4'
    [0x1f, 0x10, 0x1e, 0x01, 0x01, 0x11, 0x0e], // '5'
    [0x06, 0x08, 0x10, 0x1e, 0x11, 0x11, 0x0e], // '6'
    [0x1f, 0x01, 0x02, 0x04, 0x08, 0x08, 0x08], // '7'
    [0x0e, 0x11, 0x11, 0x0e, 0x11, 0x11, 0x0e], // '8'
    [0x0e, 0x11, 0x11, 0x0f, 0x01, 0x02, 0x0c], // '9'
    [0x00, 0x0c, 0x0c, 0x00, 0x0c, 0x0c, 0x00], // ':'
    [0x00, 0x0c, 0x0c, 0x00, 0x0c, 0x04, 0x08], // ';'
    [0x02, 0x04, 0x08, 0x10, 0x08, 0x04, 0x02], // '<'
    [0x00, 0x00, 0x1f, 0x00, 0x1f, 0x00, 0x00], // '='
    [0x08, 0x04, 0x02, 0x01, 0x02, 0x04, 0x08], // '>'
    [0x0e, 0x11, 0x01, 0x02, 0x04, 0x00, 0x04], // '?'
    [0x0e, 0x11, 0x01, 0x0d, 0x15, 0x15, 0x0e], // '@'
    [0x0e, 0x11, 0x11, 0x1f, 0x11, 0x11, 0x11], // 'A'
    [0x1e, 0x11, 0x11, 0x1e, 0x11, 0x11, 0x1e], // 'B'
    [0x0e, 0x11, 0x10, 0x10, 0x10, 0x11, 0x0e], // 'C'
    [0x1c, 0x12, 0x11, 0x11, 0x11, 0x12, 0x1c], // 'D'
    [0x1f, 0x10, 0x10, 0x1e, 0x10, 0x10, 0x1f], // 'E'
    [0x1f, 0x10, 0x10, 0x1e, 0x10, 0x10, 0x10], // 'F'
    [0x0e, 0x11, 0x10, 0x17, 0x11, 0x11, 0x0f], // 'G'
    [0x11, 0x11, 0x11, 0x1f, 0x11, 0x11, 0x11], // 'H'
    [0x0e, 0x04, 0x04, 0x04, 0x04, 0x04, 0x0e], // 'I'
    [0x07, 0x02, 0x02, 0x02, 0x02, 0x12, 0x0c], // 'J'
    [0x11, 0x12, 0x14, 0x18, 0x14, 0x12, 0x11], // 'K'
    [0x10, 0x10, 0x10, 0x10, 0x10, 0x10, 0x1f], // 'L'
    [0x11, 0x1b, 0x15, 0x15, 0x11, 0x11, 0x11], // 'M'
    [0x11, 0x11, 0x19, 0x15, 0x13, 0x11, 0x11], // 'N'
    [0x0e, 0x11, 0x11, 0x11, 0x11, 0x11, 0x0e], // 'O'
    [0x1e, 0x11, 0x11, 0x1e, 0x10, 0x10, 0x10], // 'P'
    [0x0e, 0x11, 0x11, 0x11, 0x15, 0x12, 0x0d], // 'Q'
    [0x1e, 0x11, 0x11, 0x1e, 0x14, 0x12, 0x11], // 'R'
    [0x0f, 0x10, 0x10, 0x0e, 0x01, 0x01, 0x1e], // 'S'
    [0x1f, 0x04, 0x04, 0x04, 0x04, 0x04, 0x04], // 'T'
    [0x11, 0x11, 0x11, 0x11, 0x11, 0x11, 0x0e], // 'U'
    [0x11, 0x11, 0x11, 0x11, 0x11, 0x0a, 0x04], // 'V'
    [0x11, 0x11, 0x11, 0x15, 0x15, 0x15, 0x0a], // 'W'
    [0x11, 0x11, 0x0a, 0x04, 0x0a, 0x11, 0x11], // 'X'
    [0x11, 0x11, 0x0a, 0x04, 0x04, 0x04, 0x04], // 'Y'
    [0x1f, 0x01, 0x02, 0x04, 0x08, 0x10, 0x1f], // 'Z'
    [0x0e, 0x08, 0x08, 0x08, 0x08, 0x08, 0x0e], // '['
    [0x10, 0x08, 0x08, 0x04, 0x02, 0x02, 0x01], // '\\'
    [0x0e, 0x02, 0x02, 0x02, 0x02, 0x02, 0x0e], // ']'
    [0x04, 0x0a, 0x11, 0x00, 0x00, 0x00, 0x00], // '^'
    [0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x1f], // '_'
    [0x08, 0x04, 0x00, 0x00, 0x00, 0x00, 0x00], // '`'
    [0x00, 0x00, 0x0e, 0x01, 0x0f, 0x11, 0x0f], // 'a'
    [0x10, 0x10, 0x16, 0x19, 0x11, 0x11, 0x1e], // 'b'
    [0x00, 0x00, 0x0e, 0x10, 0x10, 0x11, 0x0e], // 'c'
    [0x01, 0x01, 0x0d, 0x13, 0x11, 0x11, 0x0f], // 'd'
    [0x00, 0x00, 0x0e, 0x11, 0x1f, 0x10, 0x0e], // 'e'
    [0x06, 0x09, 0x08, 0x1c, 0x08, 0x08, 0x08], // 'f'
    [0x00, 0x0f, 0x11, 0x11, 0x0f, 0x01, 0x0e], // 'g'
    [0x10, 0x10, 0x16, 0x19, 0x11, 0x11, 0x11], // 'h'
    [0x04, 0x00, 0x0c, 0x04, 0x04, 0x04, 0x0e], // 'i'
    [0x02, 0x00, 0x06, 0x02, 0x02, 0x12, 0x0c], // 'j'
    [0x10, 0x10, 0x12, 0x14, 0x18, 0x14, 0x12], // 'k'
    [0x0c, 0x04, 0x04, 0x04, 0x04, 0x04, 0x0e], // 'l'
    [0x00, 0x00, 0x1a, 0x15, 0x15, 0x11, 0x11], // 'm'
    [0x00, 0x00, 0x16, 0x19, 0x11, 0x11, 0x11], // 'n'
    [0x00, 0x00, 0x0e, 0x11, 0x11, 0x11, 0x0e], // 'o'
    [0x00, 0x00, 0x1e, 0x11, 0x1e, 0x10, 0x10], // 'p'
    [0x00, 0x00, 0x0d, 0x13, 0x0f, 0x01, 0x01], // 'q'
    [0x00, 0x00, 0x16, 0x19, 0x10, 0x10, 0x10], // 'r'
    [0x00, 0x00, 0x0e, 0x10, 0x0e, 0x01, 0x1e], // 's'
    [0x08, 0x08, 0x1c, 0x08, 0x08, 0x09, 0x06], // 't'
    [0x00, 0x00, 0x11, 0x11, 0x11, 0x13, 0x0d], // 'u'
    [0x00, 0x00, 0x11, 0x11, 0x11, 0x0a, 0x04], // 'v'
    [0x00, 0x00, 0x11, 0x11, 0x15, 0x15, 0x0a], // 'w'
    [0x00, 0x00, 0x11, 0x0a, 0x04, 0x0a, 0x11], // 'x'
    [0x00, 0x00, 0x11, 0x11, 0x0f, 0x01, 0x0e], // 'y'
    [0x00, 0x00, 0x1f, 0x02, 0x04, 0x08, 0x1f], // 'z'
    [0x02, 0x04, 0x04, 0x08, 0x04, 0x04, 0x02], // '{'
    [0x04, 0x04, 0x04, 0x04, 0x04, 0x04, 0x04], // '|'
    [0x08, 0x04, 0x04, 0x02, 0x04, 0x04, 0x08], // '}'
    [0x00, 0x00, 0x08, 0x15, 0x02, 0x00, 0x00], // '~'
];

struct Canvas {
    w: usize,
    h: usize,
    rgba: Vec<u8>,
}

impl Canvas {
    fn put(&mut self, x: i64, y: i64, rgb: [u8; 3]) {
        if x >= 0 && y >= 0 && (x as usize) < self.w && (y as usize) < self.h {
            let at = (y as usize * self.w + x as usize) * 4;
            self.rgba[at..at + 3].copy_from_slice(&rgb);
        }
    }

    fn disc(&mut self, (cx, cy): (f64, f64), r: f64, rgb: [u8; 3]) {
        let r = r.max(0.5);
        let (x0, x1) = ((cx - r).floor() as i64, (cx + r).ceil() as i64);
        let (y0, y1) = ((cy - r).floor() as i64, (cy + r).ceil() as i64);
        for y in y0..=y1 {
            for x in x0..=x1 {
                let (dx, dy) = (x as f64 + 0.5 - cx, y as f64 + 0.5 - cy);
                if dx * dx + dy * dy <= r * r {
                    self.put(x, y, rgb);
                }
            }
        }
    }

    /// A segment of `width` pixels: discs every half pixel along it.
    fn segment(&mut self, a: (f64, f64), b: (f64, f64), width: f64, rgb: [u8; 3]) {
        let len = ((b.0 - a.0).powi(2) + (b.1 - a.1).powi(2)).sqrt();
        let steps = (len * 2.0).ceil().max(1.0) as usize;
        for k in 0..=steps {
            let t = k as f64 / steps as f64;
            self.disc(
                (a.0 + t * (b.0 - a.0), a.1 + t * (b.1 - a.1)),
                width / 2.0,
                rgb,
            );
        }
    }

    /// Text with its baseline at y (glyphs 7 px tall above it, scaled by `px` per font pixel).
    fn text(&mut self, m: &Mark, scale: f64) {
        let Mark::Text {
            at,
            text,
            size,
            anchor,
            vertical,
            bold,
        } = m
        else {
            return;
        };
        // The 12-unit SVG font is ~7 units high: one font pixel per unit of size/12.
        let px = (size * scale / 12.0).round().max(1.0) as i64;
        let advance = 6 * px;
        let len = text.chars().count() as i64 * advance;
        let start = match anchor {
            Anchor::Start => 0,
            Anchor::Middle => -len / 2,
            Anchor::End => -len,
        };
        let (ax, ay) = ((at.0 * scale) as i64, (at.1 * scale) as i64);
        for (k, ch) in text.chars().enumerate() {
            let glyph = FONT
                .get((ch as usize).wrapping_sub(32))
                .copied()
                .unwrap_or([0x1f, 0x11, 0x11, 0x11, 0x11, 0x11, 0x1f]);
            for (row, bits) in glyph.iter().enumerate() {
                for col in 0..5 {
                    if bits & (0x10 >> col) == 0 {
                        continue;
                    }
                    for dy in 0..px {
                        for dx in 0..px + i64::from(*bold) {
                            // Along the text u, across it v (v = 0 at the glyph's top).
                            let u = start + k as i64 * advance + col * px + dx;
                            let v = row as i64 * px + dy - 7 * px;
                            let (x, y) = if *vertical {
                                (ax + v, ay - u)
                            } else {
                                (ax + u, ay + v)
                            };
                            self.put(x, y, [0x22, 0x22, 0x22]);
                        }
                    }
                }
            }
        }
    }
}

/// Writes `text` into an RGBA image of `width` x `height` (dark grey 5x7 glyphs, `px` pixels
/// per font pixel, baseline at `(x, y)`, starting at x): labels on raster figures.
pub(crate) fn draw_label(
    rgba: &mut Vec<u8>,
    (width, height): (usize, usize),
    (x, y): (usize, usize),
    text: &str,
    px: usize,
) {
    let mut canvas = Canvas {
        w: width,
        h: height,
        rgba: std::mem::take(rgba),
    };
    canvas.text(
        &Mark::Text {
            at: (x as f64, y as f64),
            text: text.to_string(),
            size: 12.0 * px as f64,
            anchor: Anchor::Start,
            vertical: false,
            bold: false,
        },
        1.0,
    );
    *rgba = canvas.rgba;
}

/// Encodes RGBA pixels as PNG bytes.
pub fn png_bytes(width: usize, height: usize, rgba: &[u8]) -> Result<Vec<u8>, DataError> {
    let mut out = Vec::new();
    {
        let mut enc = png::Encoder::new(&mut out, width as u32, height as u32);
        enc.set_color(png::ColorType::Rgba);
        enc.set_depth(png::BitDepth::Eight);
        let err = |e: png::EncodingError| DataError::parameter("png", "an encodable image", e);
        let mut w = enc.write_header().map_err(err)?;
        w.write_image_data(rgba).map_err(err)?;
    }
    Ok(out)
}

/// Draws `scene` at `scale` pixels per unit; returns (width, height, RGBA).
fn raster(scene: &Scene, scale: f64) -> (usize, usize, Vec<u8>) {
    let (w, h) = (
        (scene.width * scale) as usize,
        (scene.height * scale) as usize,
    );
    let mut c = Canvas {
        w,
        h,
        rgba: vec![255; w * h * 4],
    };
    let s = |(x, y): (f64, f64)| (x * scale, y * scale);
    for m in &scene.marks {
        match m {
            Mark::Line {
                from,
                to,
                rgb,
                width,
            } => c.segment(s(*from), s(*to), width * scale, *rgb),
            Mark::Polyline { points, rgb, width } => {
                for pair in points.windows(2) {
                    c.segment(s(pair[0]), s(pair[1]), width * scale, *rgb);
                }
            }
            Mark::Dot { at, rgb, radius } => c.disc(s(*at), radius * scale, *rgb),
            Mark::Frame { x, y, w, h } => {
                let grey = [0x99; 3];
                let (a, b) = (s((*x, *y)), s((x + w, y + h)));
                for (p, q) in [
                    ((a.0, a.1), (b.0, a.1)),
                    ((b.0, a.1), (b.0, b.1)),
                    ((b.0, b.1), (a.0, b.1)),
                    ((a.0, b.1), (a.0, a.1)),
                ] {
                    c.segment(p, q, scale, grey);
                }
            }
            Mark::Text { .. } => c.text(m, scale),
        }
    }
    (w, h, c.rgba)
}

fn escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ticks_are_round_numbers_inside_the_range() {
        assert_eq!(
            nice_ticks(0.0, 1.0, 5),
            vec![0.0, 0.2, 0.4, 0.6000000000000001, 0.8, 1.0]
        );
        assert_eq!(nice_ticks(3.0, 27.0, 6), vec![5.0, 10.0, 15.0, 20.0, 25.0]);
        let labels: Vec<String> = [2000.0, 3500.0, 500_000.0, 0.25, 7.0, -0.0, -5.0]
            .map(label)
            .to_vec();
        assert_eq!(labels, ["2k", "3.5k", "500k", "0.25", "7", "0", "-5"]);
        // A range starting just below 0 ticks at 0, not -0.
        assert_eq!(label(nice_ticks(-9.0, 200.0, 4)[0]), "0");
    }

    fn two_series() -> Vec<Series<'static>> {
        vec![
            Series {
                name: "soft",
                points: vec![(1.0, 0.5), (2.0, 0.75), (3.0, f64::NAN)],
            },
            Series {
                name: "argmax",
                points: vec![(1.0, 0.4), (2.0, 0.6)],
            },
        ]
    }

    #[test]
    fn a_chart_has_one_polyline_per_series_and_escapes_text() {
        let svg = line_chart("a < b", "epoch", "accuracy", &two_series());
        assert_eq!(svg.matches("<polyline").count(), 2);
        assert!(svg.contains("a &lt; b") && svg.starts_with("<svg"));
        // The NaN point is skipped: two points in the first polyline.
        let first = svg.split("<polyline").nth(1).unwrap();
        let points = first
            .split("points=\"")
            .nth(1)
            .unwrap()
            .split('"')
            .next()
            .unwrap();
        assert_eq!(points.split(' ').count(), 2);
    }

    #[test]
    fn the_png_draws_each_series_in_its_colour_where_the_svg_does() {
        let scene = layout("t", "x", "y", &two_series());
        let (w, h, rgba) = raster(&scene, 2.0);
        assert_eq!((w, h), (1280, 720));
        let at = |x: f64, y: f64| {
            let i = ((y * 2.0) as usize * w + (x * 2.0) as usize) * 4;
            [rgba[i], rgba[i + 1], rgba[i + 2]]
        };
        // The midpoint of each series' first segment carries the series' colour.
        for (k, m) in scene
            .marks
            .iter()
            .filter(|m| matches!(m, Mark::Polyline { .. }))
            .enumerate()
        {
            let Mark::Polyline { points, .. } = m else {
                unreachable!()
            };
            let (a, b) = (points[0], points[1]);
            assert_eq!(
                at((a.0 + b.0) / 2.0, (a.1 + b.1) / 2.0),
                COLOURS[k],
                "series {k}"
            );
        }
        // Background white; the title's first glyph ('t': its stem at font column 1) is ink.
        assert_eq!(at(5.0, 5.0), [255, 255, 255]);
        let ink = (0..14).any(|dy| {
            let (x, y) = (64 * 2 + 2 * 2 + 1, 22 * 2 - 14 + dy);
            rgba[(y * w + x) * 4] == 0x22
        });
        assert!(ink, "the title is drawn");
        let png = line_chart_png("t", "x", "y", &two_series()).unwrap();
        assert_eq!(&png[1..4], b"PNG");
    }

    #[test]
    fn the_font_covers_printable_ascii_with_distinct_glyphs() {
        let mut seen = std::collections::HashSet::new();
        for (k, g) in FONT.iter().enumerate().skip(1) {
            assert!(
                g.iter().any(|&r| r != 0),
                "glyph {:?} is blank",
                (k + 32) as u8 as char
            );
            assert!(g.iter().all(|&r| r < 32), "5 columns");
            assert!(
                seen.insert(*g),
                "glyph {:?} repeats another",
                (k + 32) as u8 as char
            );
        }
    }
}
