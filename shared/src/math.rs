//! Scalar kernels shared by inference and explanations.
//!
//! One implementation of each, used by every path (single state, batch, heatmaps), so the
//! single-state and batched calls give bit-identical numbers.

/// Lanes of the dot product's accumulator. A fixed, wide accumulator lets LLVM vectorise the
/// loop without reassociating floats (which it may not do on its own), and fixes the summation
/// order so every caller gets the same bits.
const LANES: usize = 16;

/// sum_k a[k] * b[k] over the shorter of the two slices, in a fixed order.
#[inline]
pub fn dot(a: &[f32], b: &[f32]) -> f32 {
    let n = a.len().min(b.len());
    let (a, b) = (&a[..n], &b[..n]);
    let mut acc = [0.0f32; LANES];
    let mut ca = a.chunks_exact(LANES);
    let mut cb = b.chunks_exact(LANES);
    for (xa, xb) in (&mut ca).zip(&mut cb) {
        for k in 0..LANES {
            acc[k] += xa[k] * xb[k];
        }
    }
    for (k, (x, y)) in ca.remainder().iter().zip(cb.remainder()).enumerate() {
        acc[k] += x * y;
    }
    // Pairwise reduction: 16 -> 8 -> 4 -> 2 -> 1.
    let mut width = LANES / 2;
    while width > 0 {
        for k in 0..width {
            acc[k] += acc[k + width];
        }
        width /= 2;
    }
    acc[0]
}

/// The logistic function 1 / (1 + e^-z), without overflow for large |z|.
#[inline]
pub fn sigmoid(z: f32) -> f32 {
    if z >= 0.0 {
        1.0 / (1.0 + (-z).exp())
    } else {
        let e = z.exp();
        e / (1.0 + e)
    }
}

/// log(sigmoid(z)) = -softplus(-z), accurate for large |z| (no log of 0).
#[inline]
pub fn log_sigmoid(z: f32) -> f32 {
    // -softplus(-z) = -(max(-z, 0) + ln(1 + e^-|z|))
    -((-z).max(0.0) + (-z.abs()).exp().ln_1p())
}

/// LeakyReLU with the given negative slope.
#[inline]
pub fn leaky_relu(x: f32, slope: f32) -> f32 {
    if x >= 0.0 {
        x
    } else {
        slope * x
    }
}

/// Softmax of a logit vector (max subtracted first).
pub fn softmax(logits: &[f32]) -> Vec<f32> {
    let max = logits.iter().copied().fold(f32::NEG_INFINITY, f32::max);
    let exps: Vec<f32> = logits.iter().map(|&x| (x - max).exp()).collect();
    let sum: f32 = exps.iter().sum();
    exps.into_iter().map(|e| e / sum).collect()
}

/// Index of the largest value; ties go to the lowest index. `0` for an empty slice.
pub fn argmax(values: &[f32]) -> usize {
    let mut best = 0;
    for (i, &v) in values.iter().enumerate() {
        if v > values[best] {
            best = i;
        }
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dot_matches_naive_sum_on_integers() {
        // Integer-valued floats make every order exact: 1*1 + 2*2 + ... + 37*37 = 37*38*75/6.
        let a: Vec<f32> = (1..=37).map(|i| i as f32).collect();
        assert_eq!(dot(&a, &a), (37 * 38 * 75 / 6) as f32);
        assert_eq!(dot(&[], &[]), 0.0);
        assert_eq!(dot(&[2.0, 3.0], &[4.0]), 8.0);
    }

    #[test]
    fn sigmoid_and_log_sigmoid_known_values() {
        assert_eq!(sigmoid(0.0), 0.5);
        // sigmoid(ln 3) = 3 / (3 + 1) = 0.75
        assert!((sigmoid(3f32.ln()) - 0.75).abs() < 1e-7);
        assert!((sigmoid(-(3f32.ln())) - 0.25).abs() < 1e-7);
        assert_eq!(sigmoid(1000.0), 1.0);
        assert_eq!(sigmoid(-1000.0), 0.0);
        // log sigmoid(0) = -ln 2
        assert!((log_sigmoid(0.0) + std::f32::consts::LN_2).abs() < 1e-7);
        // For very negative z, log sigmoid(z) ~ z (finite, unlike ln(sigmoid(z)) = ln 0).
        assert!((log_sigmoid(-200.0) + 200.0).abs() < 1e-3);
        assert_eq!(log_sigmoid(200.0), 0.0);
    }

    #[test]
    fn softmax_and_argmax() {
        // softmax(0, ln 3) = (1/4, 3/4)
        let q = softmax(&[0.0, 3f32.ln()]);
        assert!((q[0] - 0.25).abs() < 1e-7 && (q[1] - 0.75).abs() < 1e-7);
        assert_eq!(argmax(&[1.0, 3.0, 3.0, 2.0]), 1);
        assert_eq!(leaky_relu(-2.0, 0.01), -0.02);
        assert_eq!(leaky_relu(2.0, 0.01), 2.0);
    }
}
