//! Line charts (training curves in `reproduce` reports) drawn with plotters: a captioned
//! cartesian chart with a light grid, one polyline per series, and the legend in a column to the
//! right of the plot so it never covers a curve. The SVG is 640 x 360; the PNG is the same chart
//! at twice the size (every length doubled), for reports read on high-density screens.

use std::ops::Range;

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::font::{ensure_fonts, FAMILY};
use super::png::png_bytes_rgb;
use crate::error::TrainerError;
use crate::escape::printable;

/// One series: a name and (x, y) points (non-finite points are skipped).
pub struct Series<'a> {
    /// Legend text.
    pub name: &'a str,
    /// Points.
    pub points: Vec<(f64, f64)>,
}

/// A chart's texts.
struct Titles<'a> {
    title: &'a str,
    x_label: &'a str,
    y_label: &'a str,
}

/// Series colours (ColorBrewer Dark2), in order.
pub(crate) const COLOURS: [RGBColor; 8] = [
    RGBColor(0x1b, 0x9e, 0x77),
    RGBColor(0xd9, 0x5f, 0x02),
    RGBColor(0x75, 0x70, 0xb3),
    RGBColor(0xe7, 0x29, 0x8a),
    RGBColor(0x66, 0xa6, 0x1e),
    RGBColor(0xe6, 0xab, 0x02),
    RGBColor(0xa6, 0x76, 0x1d),
    RGBColor(0x66, 0x66, 0x66),
];

/// The SVG's size; the legend column's width.
const SIZE: (u32, u32) = (640, 360);
const LEGEND_WIDTH: u32 = 160;

fn finite_points(s: &Series<'_>) -> Vec<(f64, f64)> {
    s.points
        .iter()
        .copied()
        .filter(|(x, y)| x.is_finite() && y.is_finite())
        .collect()
}

/// The axes' ranges: the finite points' extent, y padded by 5% (empty or flat data gets a unit
/// range so the axes still draw).
fn bounds(series: &[Series<'_>]) -> (Range<f64>, Range<f64>) {
    let (mut x0, mut x1, mut y0, mut y1) = (
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
    );
    for (x, y) in series.iter().flat_map(finite_points) {
        (x0, x1, y0, y1) = (x0.min(x), x1.max(x), y0.min(y), y1.max(y));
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
    (x0..x1, y0 - pad..y1 + pad)
}

/// A tick label: integers without decimals, thousands as "2k", otherwise two decimals.
fn label(v: f64) -> String {
    // A tick at -0.0 would print as "-0".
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

type DrawResult<DB> = Result<(), DrawingAreaErrorKind<<DB as DrawingBackend>::ErrorType>>;

/// Draws the chart on `root` with every length multiplied by `scale`.
fn draw<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    titles: &Titles<'_>,
    series: &[Series<'_>],
    scale: u32,
) -> DrawResult<DB> {
    root.fill(&WHITE)?;
    let (plot, legend) = root.split_horizontally((SIZE.0 - LEGEND_WIDTH) * scale);
    let (xs, ys) = bounds(series);
    let px = |v: u32| (v * scale) as i32;
    let mut chart = ChartBuilder::on(&plot)
        .caption(
            printable(titles.title),
            (FAMILY, px(14)).into_font().style(FontStyle::Bold),
        )
        .margin(px(8))
        .x_label_area_size(px(36))
        .y_label_area_size(px(56))
        .build_cartesian_2d(xs, ys)?;
    let tick = (FAMILY, px(12)).into_font();
    chart
        .configure_mesh()
        .x_desc(printable(titles.x_label))
        .y_desc(printable(titles.y_label))
        .x_labels(7)
        .y_labels(6)
        .x_label_formatter(&|v| label(*v))
        .y_label_formatter(&|v| label(*v))
        .label_style(tick.clone())
        .axis_desc_style(tick.clone())
        .bold_line_style(RGBColor(0xe5, 0xe5, 0xe5).stroke_width(scale))
        .light_line_style(TRANSPARENT)
        .axis_style(RGBColor(0x99, 0x99, 0x99).stroke_width(scale))
        .draw()?;
    for (k, s) in series.iter().enumerate() {
        let colour = COLOURS[k % COLOURS.len()];
        let points = finite_points(s);
        if let [single] = points[..] {
            chart.draw_series(std::iter::once(Circle::new(single, px(3), colour.filled())))?;
        }
        chart.draw_series(LineSeries::new(points, colour.stroke_width(2 * scale)))?;
        let y = px(44 + 16 * k as u32);
        legend.draw(&PathElement::new(
            vec![(px(10), y), (px(28), y)],
            colour.stroke_width(3 * scale),
        ))?;
        let style = TextStyle::from(tick.clone()).pos(Pos::new(HPos::Left, VPos::Center));
        legend.draw(&Text::new(
            printable(s.name).into_owned(),
            (px(34), y),
            style,
        ))?;
    }
    root.present()
}

/// An SVG line chart, 640 x 360: texts as one printable line ([`printable`]), XML-escaped by
/// plotters' SVG backend.
pub fn line_chart(
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[Series<'_>],
) -> Result<String, TrainerError> {
    ensure_fonts()?;
    let titles = Titles {
        title,
        x_label,
        y_label,
    };
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, SIZE).into_drawing_area();
        draw(&root, &titles, series, 1).map_err(|e| TrainerError::Draw {
            figure: format!("chart {title:?} (SVG)"),
            detail: e.to_string(),
        })?;
    }
    Ok(svg)
}

/// The same chart as a PNG, 1280 x 720.
pub fn line_chart_png(
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[Series<'_>],
) -> Result<Vec<u8>, TrainerError> {
    let (w, h, rgb) = chart_pixels(title, x_label, y_label, series)?;
    png_bytes_rgb(w, h, &rgb)
}

/// The PNG chart's RGB pixels: (width, height, pixels).
fn chart_pixels(
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[Series<'_>],
) -> Result<(usize, usize, Vec<u8>), TrainerError> {
    ensure_fonts()?;
    let titles = Titles {
        title,
        x_label,
        y_label,
    };
    let (w, h) = (SIZE.0 * 2, SIZE.1 * 2);
    let mut rgb = vec![255u8; w as usize * h as usize * 3];
    {
        let root = BitMapBackend::with_buffer(&mut rgb, (w, h)).into_drawing_area();
        draw(&root, &titles, series, 2).map_err(|e| TrainerError::Draw {
            figure: format!("chart {title:?} (PNG)"),
            detail: e.to_string(),
        })?;
    }
    Ok((w as usize, h as usize, rgb))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tick_labels_are_short_and_never_negative_zero() {
        let labels: Vec<String> = [2000.0, 3500.0, 500_000.0, 0.25, 7.0, -0.0, -5.0]
            .map(label)
            .to_vec();
        assert_eq!(labels, ["2k", "3.5k", "500k", "0.25", "7", "0", "-5"]);
    }

    #[test]
    fn bounds_cover_the_finite_points_with_padding() {
        let (x, y) = bounds(&two_series());
        assert_eq!(x, 1.0..2.0);
        // y from 0.4 to 0.75, padded by 5% of 0.35 on each side.
        assert!((y.start - (0.4 - 0.0175)).abs() < 1e-12);
        assert!((y.end - (0.75 + 0.0175)).abs() < 1e-12);
        // Nothing finite: unit ranges.
        let empty = [Series {
            name: "e",
            points: vec![(f64::NAN, 1.0)],
        }];
        let (x, y) = bounds(&empty);
        assert_eq!(x, 0.0..1.0);
        assert!((y.start + 0.05).abs() < 1e-12 && (y.end - 1.05).abs() < 1e-12);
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
        let svg = line_chart("a < b & \"c\"", "epoch", "accuracy", &two_series()).unwrap();
        let colour = |c: RGBColor| format!("#{:02X}{:02X}{:02X}", c.0, c.1, c.2);
        for (k, c) in COLOURS[..2].iter().enumerate() {
            let lines: Vec<&str> = svg
                .lines()
                .filter(|l| l.contains("<polyline") && l.contains(&colour(*c)))
                .collect();
            // The curve and its legend swatch.
            assert_eq!(lines.len(), 2, "series {k}: {lines:?}");
            // The NaN point is skipped: two points on the curve.
            let points = lines[0].split("points=\"").nth(1).unwrap();
            let points = points.split('"').next().unwrap();
            assert_eq!(points.split_whitespace().count(), 2, "series {k}");
        }
        assert!(svg.contains("a &lt; b &amp; &quot;c&quot;") && svg.starts_with("<svg"));
        // Plotters writes each text on its own line.
        let texts: Vec<&str> = svg.lines().map(str::trim).collect();
        assert!(texts.contains(&"soft") && texts.contains(&"argmax"));
    }

    #[test]
    fn the_png_draws_each_series_in_its_colour_and_the_legend_beside_the_plot() {
        let (w, h, rgb) = chart_pixels("title", "x", "y", &two_series()).unwrap();
        assert_eq!((w, h), (1280, 720));
        let at = |x: usize, y: usize| {
            let i = (y * w + x) * 3;
            RGBColor(rgb[i], rgb[i + 1], rgb[i + 2])
        };
        let legend_x = ((SIZE.0 - LEGEND_WIDTH) * 2) as usize;
        for (k, c) in COLOURS[..2].iter().enumerate() {
            let (mut plot, mut legend) = (0, 0);
            for y in 0..h {
                for x in 0..w {
                    if at(x, y) == *c {
                        if x < legend_x {
                            plot += 1;
                        } else {
                            legend += 1;
                        }
                    }
                }
            }
            // A 4-pixel curve across most of the 1000-pixel plot; a 36 x 6 swatch.
            assert!(plot > 2000, "series {k}: {plot} curve pixels");
            assert!(
                (150..=400).contains(&legend),
                "series {k}: {legend} swatch pixels"
            );
        }
        assert_eq!(at(2, 2), WHITE, "white background");
        let ink = (0..60).any(|y| (0..w).any(|x| at(x, y).0 < 0x60));
        assert!(ink, "the title is drawn at the top");
        let png = line_chart_png("t", "x", "y", &two_series()).unwrap();
        assert_eq!(&png[1..4], b"PNG");
    }
}
