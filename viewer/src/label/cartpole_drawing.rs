//! Where a CartPole state is drawn: the track with its limits (+-2.4 m, where gymnasium ends
//! an episode), the cart at x, the pole at angle theta (0 upright, positive leaning right, as
//! gymnasium's state) and the +-12 degree lines (gymnasium's angle limit). Pure geometry in
//! canvas pixels (y down), so it is tested natively; `label::view` paints it.

/// gymnasium's track limit, metres.
pub const TRACK_LIMIT: f64 = 2.4;
/// gymnasium's angle limit, radians (12 degrees).
pub const ANGLE_LIMIT: f64 = 12.0 * std::f64::consts::PI / 180.0;
/// Metres from the centre to either side of the picture.
pub const HALF_SPAN: f64 = 3.6;
/// gymnasium's pole: 1 m long (twice its `length` of 0.5).
pub const POLE_LENGTH: f64 = 1.0;
/// Cart size, metres (gymnasium's renderer: 50 x 30 px at 600 px for 4.8 m).
pub const CART_SIZE: (f64, f64) = (0.4, 0.24);

/// A point in canvas pixels.
pub type Point = (f64, f64);

/// The shapes of one state.
#[derive(Debug, Clone, PartialEq)]
pub struct CartPoleShapes {
    /// Track line: left end, right end (same y).
    pub track: (Point, Point),
    /// The +-2.4 m marks' x.
    pub limits: [f64; 2],
    /// Cart rectangle: top-left corner, width, height.
    pub cart: (Point, f64, f64),
    /// Where the pole is hinged (top of the cart).
    pub pivot: Point,
    /// The pole's free end.
    pub pole_end: Point,
    /// Ends of the -12 and +12 degree lines from the pivot.
    pub angle_lines: [Point; 2],
    /// The cart is past the picture's edge (drawn at the edge).
    pub off_picture: bool,
    /// The state is past gymnasium's limits (|x| > 2.4 or |theta| > 12 degrees).
    pub past_limits: bool,
}

/// The shapes of state (x, theta) on a `width` x `height` canvas.
pub fn cartpole_shapes(x: f64, theta: f64, width: f64, height: f64) -> CartPoleShapes {
    let scale = width / (2.0 * HALF_SPAN);
    let to_px = |metres: f64| width / 2.0 + metres * scale;
    let track_y = height * 0.8;
    let shown_x = x.clamp(-HALF_SPAN, HALF_SPAN);
    let (cw, ch) = (CART_SIZE.0 * scale, CART_SIZE.1 * scale);
    let cx = to_px(shown_x);
    let pivot = (cx, track_y - ch);
    let at_angle = |a: f64, len: f64| (pivot.0 + len * a.sin(), pivot.1 - len * a.cos());
    let pole = POLE_LENGTH * scale;
    CartPoleShapes {
        track: ((0.0, track_y), (width, track_y)),
        limits: [to_px(-TRACK_LIMIT), to_px(TRACK_LIMIT)],
        cart: ((cx - cw / 2.0, track_y - ch), cw, ch),
        pivot,
        pole_end: at_angle(theta, pole),
        angle_lines: [
            at_angle(-ANGLE_LIMIT, pole * 1.1),
            at_angle(ANGLE_LIMIT, pole * 1.1),
        ],
        off_picture: x.abs() > HALF_SPAN,
        past_limits: x.abs() > TRACK_LIMIT || theta.abs() > ANGLE_LIMIT,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: Point, b: Point) -> bool {
        (a.0 - b.0).abs() < 1e-9 && (a.1 - b.1).abs() < 1e-9
    }

    #[test]
    fn an_upright_centred_pole_points_straight_up_from_the_middle() {
        // 720 px for 7.2 m: 100 px per metre; track at y = 160 of 200.
        let s = cartpole_shapes(0.0, 0.0, 720.0, 200.0);
        assert_eq!(s.limits, [120.0, 600.0]);
        assert_eq!(s.cart, ((340.0, 136.0), 40.0, 24.0));
        assert!(close(s.pivot, (360.0, 136.0)));
        assert!(close(s.pole_end, (360.0, 36.0)));
        assert!(!s.past_limits && !s.off_picture);
    }

    #[test]
    fn positive_angles_lean_right_and_the_limits_are_flagged() {
        // 30 degrees right at x = 1: end at pivot + 100 (sin 30, -cos 30).
        let s = cartpole_shapes(1.0, std::f64::consts::PI / 6.0, 720.0, 200.0);
        assert!(close(
            s.pole_end,
            (460.0 + 50.0, 136.0 - 100.0 * 0.75f64.sqrt())
        ));
        assert!(s.past_limits);
        // The 12-degree lines are symmetric about the pivot.
        let [l, r] = s.angle_lines;
        assert!((l.0 + r.0 - 2.0 * s.pivot.0).abs() < 1e-9 && (l.1 - r.1).abs() < 1e-9);
        let off = cartpole_shapes(-5.0, 0.0, 720.0, 200.0);
        assert!(off.off_picture && off.past_limits);
        assert!(close(off.pivot, (0.0, 136.0)));
        assert!(!cartpole_shapes(2.3, 0.2, 720.0, 200.0).past_limits);
    }
}
