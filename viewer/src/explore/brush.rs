//! Rasterising brush strokes into a 28x28 (or any size) grayscale image, MNIST-style: a soft
//! round brush whose intensity falls off linearly over its last pixel, combined with `max` so a
//! stroke never darkens what is already drawn (the eraser sets to 0 instead). Values are u8
//! levels k / 255.

/// A brush: radius in pixels of the target image, and whether it erases.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Brush {
    /// Radius in image pixels (the MNIST default 1.4 gives strokes about 3 pixels wide).
    pub radius: f32,
    /// Erase instead of paint.
    pub erase: bool,
}

impl Default for Brush {
    fn default() -> Self {
        Self {
            radius: 1.4,
            erase: false,
        }
    }
}

/// Paints one dab centred at (`cx`, `cy`) (pixel units, (0, 0) = top-left corner of the image)
/// into `image` ([height * width] row-major, values in [0, 1]). Returns whether anything changed.
pub fn dab(image: &mut [f32], width: usize, height: usize, cx: f32, cy: f32, brush: Brush) -> bool {
    let mut changed = false;
    let r = brush.radius.max(0.1);
    let y0 = (cy - r - 1.0).floor().max(0.0) as usize;
    let x0 = (cx - r - 1.0).floor().max(0.0) as usize;
    let y1 = ((cy + r + 1.0).ceil().max(0.0) as usize).min(height);
    let x1 = ((cx + r + 1.0).ceil().max(0.0) as usize).min(width);
    for y in y0..y1 {
        for x in x0..x1 {
            // Distance from the pixel's centre to the brush centre.
            let d = ((x as f32 + 0.5 - cx).powi(2) + (y as f32 + 0.5 - cy).powi(2)).sqrt();
            // In u8 levels (k / 255), as MNIST's pixels: the image is then exactly what the URL
            // hash and a u8 file hold.
            let level = ((r + 0.5 - d).clamp(0.0, 1.0) * 255.0).round();
            if level <= 0.0 {
                continue;
            }
            let px = &mut image[y * width + x];
            let new = if brush.erase {
                (*px).min((255.0 - level) / 255.0)
            } else {
                (*px).max(level / 255.0)
            };
            if new != *px {
                *px = new;
                changed = true;
            }
        }
    }
    changed
}

/// Paints a straight stroke from `a` to `b` with dabs at most half a pixel apart.
pub fn stroke(
    image: &mut [f32],
    width: usize,
    height: usize,
    a: (f32, f32),
    b: (f32, f32),
    brush: Brush,
) -> bool {
    let len = ((b.0 - a.0).powi(2) + (b.1 - a.1).powi(2)).sqrt();
    let steps = (len / 0.5).ceil().max(1.0) as usize;
    let mut changed = false;
    for i in 0..=steps {
        let t = i as f32 / steps as f32;
        changed |= dab(
            image,
            width,
            height,
            a.0 + (b.0 - a.0) * t,
            a.1 + (b.1 - a.1) * t,
            brush,
        );
    }
    changed
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dab_at_a_pixel_centre_by_hand() {
        // Radius 1 at the centre of pixel (2, 2) of a 5x5 image: that pixel is at distance 0
        // (intensity min(1, 1.5) = 1), its 4 neighbours at 1 (intensity 0.5), the diagonals at
        // sqrt(2) = 1.414 (intensity 0.086), the rest at >= 2 (0).
        let mut img = vec![0.0; 25];
        assert!(dab(
            &mut img,
            5,
            5,
            2.5,
            2.5,
            Brush {
                radius: 1.0,
                erase: false
            }
        ));
        assert_eq!(img[12], 1.0);
        // Edge neighbours: intensity 0.5 -> level round(127.5) = 128; diagonals 1.5 - sqrt 2 =
        // 0.0858 -> level round(21.88) = 22.
        for n in [7, 11, 13, 17] {
            assert_eq!(img[n], 128.0 / 255.0);
        }
        for d in [6, 8, 16, 18] {
            assert_eq!(img[d], 22.0 / 255.0);
        }
        assert_eq!(img.iter().filter(|&&v| v > 0.0).count(), 9);
    }

    #[test]
    fn paint_never_darkens_and_erase_clears() {
        let mut img = vec![0.0; 25];
        dab(
            &mut img,
            5,
            5,
            2.5,
            2.5,
            Brush {
                radius: 1.0,
                erase: false,
            },
        );
        let before = img.clone();
        dab(
            &mut img,
            5,
            5,
            0.5,
            0.5,
            Brush {
                radius: 1.0,
                erase: false,
            },
        );
        assert!(img.iter().zip(&before).all(|(a, b)| a >= b));
        dab(
            &mut img,
            5,
            5,
            2.5,
            2.5,
            Brush {
                radius: 1.0,
                erase: true,
            },
        );
        assert_eq!(img[12], 0.0);
    }

    #[test]
    fn strokes_off_the_image_are_clipped() {
        let mut img = vec![0.0; 28 * 28];
        assert!(!stroke(
            &mut img,
            28,
            28,
            (-10.0, -10.0),
            (-5.0, -9.0),
            Brush::default()
        ));
        assert!(stroke(
            &mut img,
            28,
            28,
            (-2.0, 14.0),
            (40.0, 14.0),
            Brush::default()
        ));
        // The horizontal stroke through row 14 reaches both edges of the image.
        assert_eq!(img[14 * 28], 1.0);
        assert_eq!(img[14 * 28 + 27], 1.0);
    }
}
