//! Colour scales: a diverging blue-white-red scale for signed maps (heatmaps, p - 0.5) and a
//! sequential scale for probabilities.

/// An sRGB colour.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Rgb(pub u8, pub u8, pub u8);

impl Rgb {
    /// `#rrggbb`.
    pub fn hex(self) -> String {
        format!("#{:02x}{:02x}{:02x}", self.0, self.1, self.2)
    }
}

fn lerp(a: Rgb, b: Rgb, t: f64) -> Rgb {
    let t = t.clamp(0.0, 1.0);
    let mix = |x: u8, y: u8| (f64::from(x) + (f64::from(y) - f64::from(x)) * t).round() as u8;
    Rgb(mix(a.0, b.0), mix(a.1, b.1), mix(a.2, b.2))
}

/// Negative values blue, zero white, positive red; `v` is divided by `max_abs` (values beyond
/// it saturate; a zero or non-finite `max_abs` gives white).
pub fn diverging(v: f64, max_abs: f64) -> Rgb {
    const BLUE: Rgb = Rgb(33, 102, 172);
    const WHITE: Rgb = Rgb(247, 247, 247);
    const RED: Rgb = Rgb(178, 24, 43);
    if !(max_abs.is_finite() && max_abs > 0.0 && v.is_finite()) {
        return WHITE;
    }
    let t = v / max_abs;
    if t >= 0.0 {
        lerp(WHITE, RED, t)
    } else {
        lerp(WHITE, BLUE, -t)
    }
}

/// A probability in [0, 1]: 1 (route left) orange, 0 (route right) teal, 0.5 grey.
pub fn probability(p: f64) -> Rgb {
    const RIGHT: Rgb = Rgb(1, 133, 113);
    const MID: Rgb = Rgb(200, 200, 200);
    const LEFT: Rgb = Rgb(230, 97, 1);
    let p = if p.is_finite() {
        p.clamp(0.0, 1.0)
    } else {
        0.5
    };
    if p >= 0.5 {
        lerp(MID, LEFT, (p - 0.5) * 2.0)
    } else {
        lerp(MID, RIGHT, (0.5 - p) * 2.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn diverging_ends_and_middle() {
        assert_eq!(diverging(0.0, 1.0), Rgb(247, 247, 247));
        assert_eq!(diverging(1.0, 1.0), Rgb(178, 24, 43));
        assert_eq!(diverging(-2.0, 1.0), Rgb(33, 102, 172)); // saturates
                                                             // Halfway to red: 247 + (178 - 247) / 2 = 212.5 -> 213 (round half away from zero).
        assert_eq!(diverging(0.5, 1.0).0, 213);
        assert_eq!(diverging(1.0, 0.0), Rgb(247, 247, 247));
        assert_eq!(diverging(f64::NAN, 1.0).hex(), "#f7f7f7");
    }

    #[test]
    fn probability_scale() {
        assert_eq!(probability(1.0), Rgb(230, 97, 1));
        assert_eq!(probability(0.0), Rgb(1, 133, 113));
        assert_eq!(probability(0.5), Rgb(200, 200, 200));
        assert_eq!(probability(7.0), Rgb(230, 97, 1));
    }
}
