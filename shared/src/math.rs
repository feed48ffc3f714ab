//! Scalar kernels shared by inference and explanations.
//!
//! One implementation of each, used by every path (single state, batch, heatmaps), so the
//! single-state and batched calls give bit-identical numbers.

/// Lanes of the dot product's accumulator. A fixed, wide accumulator lets LLVM vectorise the
/// loop without reassociating floats (which it may not do on its own), fixes the summation
/// order, and keeps enough independent sums in flight to hide the add/FMA latency.
const LANES: usize = 64;

/// sum_k a[k] * b[k] over the shorter of the two slices, in a fixed order.
///
/// On x86-64 CPUs with AVX and FMA (detected at run time) the lanes use fused multiply-adds;
/// elsewhere (and in wasm32) separate multiplies and adds. Every caller on one machine gets the
/// same kernel, so single-state and batched inference stay bit-identical; across machines the
/// results differ in the last bits only.
#[inline]
pub fn dot(a: &[f32], b: &[f32]) -> f32 {
    #[cfg(target_arch = "x86_64")]
    {
        if std::is_x86_feature_detected!("avx") && std::is_x86_feature_detected!("fma") {
            // SAFETY: the CPU supports the features `dot_avx_fma` is compiled for (checked
            // just above); its loads stay inside both slices.
            #[allow(unsafe_code)]
            return unsafe { dot_avx_fma(a, b) };
        }
    }
    dot_lanes::<false>(a, b)
}

/// The same lanes and summation order as `dot_lanes::<true>`, with explicit 256-bit FMAs (LLVM
/// vectorises the portable loop to 128-bit registers only).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx,fma")]
#[allow(unsafe_code)]
unsafe fn dot_avx_fma(a: &[f32], b: &[f32]) -> f32 {
    use std::arch::x86_64::{
        _mm256_fmadd_ps, _mm256_loadu_ps, _mm256_setzero_ps, _mm256_storeu_ps,
    };
    let n = a.len().min(b.len());
    let chunks = n / LANES;
    let mut acc = [_mm256_setzero_ps(); LANES / 8];
    for c in 0..chunks {
        for (j, v) in acc.iter_mut().enumerate() {
            let i = c * LANES + 8 * j;
            // SAFETY: i + 8 <= chunks * LANES <= n, the length of both slices.
            let (x, y) = unsafe {
                (
                    _mm256_loadu_ps(a.as_ptr().add(i)),
                    _mm256_loadu_ps(b.as_ptr().add(i)),
                )
            };
            *v = _mm256_fmadd_ps(x, y, *v);
        }
    }
    let mut lanes = [0.0f32; LANES];
    for (j, v) in acc.iter().enumerate() {
        // SAFETY: lanes has LANES = 8 * acc.len() floats.
        unsafe { _mm256_storeu_ps(lanes.as_mut_ptr().add(8 * j), *v) };
    }
    for (k, (x, y)) in a[chunks * LANES..n]
        .iter()
        .zip(&b[chunks * LANES..n])
        .enumerate()
    {
        lanes[k] = x.mul_add(*y, lanes[k]);
    }
    reduce(lanes)
}

#[inline(always)]
fn dot_lanes<const FMA: bool>(a: &[f32], b: &[f32]) -> f32 {
    let n = a.len().min(b.len());
    let (a, b) = (&a[..n], &b[..n]);
    let mut acc = [0.0f32; LANES];
    let mut ca = a.chunks_exact(LANES);
    let mut cb = b.chunks_exact(LANES);
    for (xa, xb) in (&mut ca).zip(&mut cb) {
        for k in 0..LANES {
            acc[k] = if FMA {
                xa[k].mul_add(xb[k], acc[k])
            } else {
                acc[k] + xa[k] * xb[k]
            };
        }
    }
    for (k, (x, y)) in ca.remainder().iter().zip(cb.remainder()).enumerate() {
        acc[k] = if FMA {
            x.mul_add(*y, acc[k])
        } else {
            acc[k] + x * y
        };
    }
    reduce(acc)
}

/// Pairwise reduction of N lanes (a power of two): N -> N/2 -> ... -> 1, one fixed order.
#[inline(always)]
fn reduce<const N: usize>(mut acc: [f32; N]) -> f32 {
    let mut width = N / 2;
    while width > 0 {
        for k in 0..width {
            acc[k] += acc[k + width];
        }
        width /= 2;
    }
    acc[0]
}

/// Lanes of [`dots`]' accumulators: one 256-bit register per (state, node) pair.
const BLOCK_LANES: usize = 8;

/// Every dot product of `s` state rows of `x` ([s, f] row-major) with `n` node rows of `w`
/// ([n, f]): `out[state * n + node]`, for simple-node inference.
///
/// Register-blocked (4 states x 3 nodes at a time, each state's values loaded once for three
/// nodes and each node's weights once for four states), with no packing of either operand. Each
/// pair's sum runs in one fixed order whatever the block: lane j accumulates the elements
/// k = j (mod 8) below 8 * floor(f / 8), the tail is added lane by lane, then the lanes pairwise;
/// so one state alone and the same state in a batch give the same bits. FMAs on x86-64 CPUs with
/// AVX and FMA (detected at run time), separate multiplies and adds elsewhere (and in wasm32).
///
/// # Shapes
/// - `x`: [s, f]; `w`: [n, f]; `out`: [s, n]
pub fn dots(x: &[f32], s: usize, w: &[f32], n: usize, f: usize, out: &mut [f32]) {
    assert!(
        x.len() >= s * f && w.len() >= n * f && out.len() >= s * n,
        "dots: operand lengths"
    );
    #[cfg(target_arch = "x86_64")]
    {
        if std::is_x86_feature_detected!("avx") && std::is_x86_feature_detected!("fma") {
            // SAFETY: the CPU supports the features `dots_avx_fma` is compiled for (checked
            // just above); the lengths are checked above, and its loads stay inside them.
            #[allow(unsafe_code)]
            return unsafe { dots_avx_fma(x, s, w, n, f, out) };
        }
    }
    dots_portable(x, s, w, n, f, out);
}

/// The same pairs in the same order of sums as the AVX kernel, with separate multiplies and
/// adds, one pair at a time.
fn dots_portable(x: &[f32], s: usize, w: &[f32], n: usize, f: usize, out: &mut [f32]) {
    let chunks = f / BLOCK_LANES;
    for a in 0..s {
        let xa = &x[a * f..(a + 1) * f];
        for b in 0..n {
            let wb = &w[b * f..(b + 1) * f];
            let mut lanes = [0.0f32; BLOCK_LANES];
            for (xc, wc) in xa
                .chunks_exact(BLOCK_LANES)
                .zip(wb.chunks_exact(BLOCK_LANES))
            {
                for j in 0..BLOCK_LANES {
                    lanes[j] += xc[j] * wc[j];
                }
            }
            for (j, k) in (chunks * BLOCK_LANES..f).enumerate() {
                lanes[j] += xa[k] * wb[k];
            }
            out[a * n + b] = reduce(lanes);
        }
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx,fma")]
#[allow(unsafe_code)]
unsafe fn dots_avx_fma(x: &[f32], s: usize, w: &[f32], n: usize, f: usize, out: &mut [f32]) {
    #[inline(always)]
    unsafe fn pair_block<const S: usize, const N: usize>(
        x: &[f32],
        w: &[f32],
        f: usize,
        n: usize,
        out: &mut [f32],
        si: usize,
        ni: usize,
    ) {
        use std::arch::x86_64::{
            _mm256_fmadd_ps, _mm256_loadu_ps, _mm256_setzero_ps, _mm256_storeu_ps,
        };
        let chunks = f / BLOCK_LANES;
        // acc[b][a]: node ni + b against state si + a.
        let mut acc = [[_mm256_setzero_ps(); S]; N];
        for c in 0..chunks {
            let k = c * BLOCK_LANES;
            // SAFETY (all loads): rows si..si+S of x and ni..ni+N of w exist (checked by
            // `dots`), and k + 8 <= chunks * 8 <= f.
            // N weight vectors stay in registers while each state's vector is loaded once and
            // used N times: 12 accumulators + 3 weights + 1 state = the 16 AVX registers, so
            // nothing spills (holding the 4 states instead would need 17).
            let ws: [_; N] = std::array::from_fn(|b| unsafe {
                _mm256_loadu_ps(w.as_ptr().add((ni + b) * f + k))
            });
            for a in 0..S {
                let xv = unsafe { _mm256_loadu_ps(x.as_ptr().add((si + a) * f + k)) };
                for (row, &wv) in acc.iter_mut().zip(&ws) {
                    row[a] = _mm256_fmadd_ps(xv, wv, row[a]);
                }
            }
        }
        for (b, row) in acc.iter().enumerate() {
            for (a, v) in row.iter().enumerate() {
                let mut lanes = [0.0f32; BLOCK_LANES];
                // SAFETY: lanes holds 8 floats.
                unsafe { _mm256_storeu_ps(lanes.as_mut_ptr(), *v) };
                let (xa, wb) = (&x[(si + a) * f..][..f], &w[(ni + b) * f..][..f]);
                for (l, (xv, wv)) in lanes.iter_mut().zip(
                    xa[chunks * BLOCK_LANES..]
                        .iter()
                        .zip(&wb[chunks * BLOCK_LANES..]),
                ) {
                    *l = xv.mul_add(*wv, *l);
                }
                out[(si + a) * n + ni + b] = reduce(lanes);
            }
        }
    }
    macro_rules! call {
        ($S:literal, $N:literal, $si:expr, $ni:expr) => {
            // SAFETY: this function runs only where AVX and FMA are present (see `dots`).
            unsafe { pair_block::<$S, $N>(x, w, f, n, out, $si, $ni) }
        };
    }
    let (full_s, full_n) = (s - s % 4, n - n % 3);
    for si in (0..full_s).step_by(4) {
        for ni in (0..full_n).step_by(3) {
            call!(4, 3, si, ni);
        }
        for ni in full_n..n {
            call!(4, 1, si, ni);
        }
    }
    for si in full_s..s {
        for ni in (0..full_n).step_by(3) {
            call!(1, 3, si, ni);
        }
        for ni in full_n..n {
            call!(1, 1, si, ni);
        }
    }
}

/// e^x for x <= 0 in plain f32 arithmetic (no libm), so every target (native, wasm32, SIMD
/// lanes or one value at a time) gets the same bits: Cephes' expf (round x / ln 2 to n by
/// adding 1.5 * 2^23, a two-part ln 2, a degree-7 polynomial on [-ln 2 / 2, ln 2 / 2], within
/// 2 ulp of e^x), scaled by 2^n through the exponent bits. Below ln(2^-126) (e^x under the
/// smallest normal f32, 1.2e-38) it returns 0; NaN stays NaN.
#[inline(always)]
pub fn exp_nonpositive(x: f32) -> f32 {
    const SHIFT: f32 = 12_582_912.0; // 1.5 * 2^23: adding it rounds to an integer
    const LN2_HI: f32 = 0.693_359_4;
    const LN2_LO: f32 = -2.121_944_4e-4;
    let clamped = x.max(-87.336_55);
    let shifted = clamped * std::f32::consts::LOG2_E + SHIFT;
    let n = shifted - SHIFT;
    let r = (clamped - n * LN2_HI) - n * LN2_LO;
    let poly = (((((1.987_569_1e-4 * r + 1.398_2e-3) * r + 8.333_452e-3) * r + 4.166_579_6e-2)
        * r
        + 0.166_666_65)
        * r
        + 0.5)
        * (r * r)
        + r
        + 1.0;
    // n is an integer in [-126, 0], held in the low bits of `shifted` (1.5 * 2^23 + n): read it
    // there rather than through a float-to-int conversion, which would not vectorise. 2^n has
    // exponent bits n + 127 in 1..=127.
    let n_int = shifted.to_bits().wrapping_sub(SHIFT.to_bits());
    let scale = f32::from_bits(n_int.wrapping_add(127) << 23);
    let e = poly * scale;
    if x >= -87.336_55 {
        e
    } else if x.is_nan() {
        x
    } else {
        0.0
    }
}

/// ln(1 + e) for e in [0, 1] (the softplus term of [`sigmoid_and_logs`]) in plain f32
/// arithmetic, the same bits on every target: 2 atanh(s) with s = e / (2 + e) in [0, 1/3], the
/// odd series to s^13 (the first term left out is under 2e-8 of the sum), accurate relative to
/// the result also for tiny e.
#[inline(always)]
pub fn ln_1p_unit(e: f32) -> f32 {
    let s = e / (2.0 + e);
    let s2 = s * s;
    let tail = (((((1.0 / 13.0) * s2 + 1.0 / 11.0) * s2 + 1.0 / 9.0) * s2 + 1.0 / 7.0) * s2
        + 1.0 / 5.0)
        * s2
        + 1.0 / 3.0;
    2.0 * s + 2.0 * s * s2 * tail
}

/// The logistic function 1 / (1 + e^-z), without overflow for large |z|; the same bits as the
/// p of [`sigmoid_and_logs`].
#[inline]
pub fn sigmoid(z: f32) -> f32 {
    sigmoid_and_logs(z).0
}

/// log(sigmoid(z)) = -softplus(-z), finite for large |z| (no log of 0); the same bits as the
/// log-left of [`sigmoid_and_logs`].
#[inline]
pub fn log_sigmoid(z: f32) -> f32 {
    sigmoid_and_logs(z).1
}

/// (sigmoid(z), log sigmoid(z), log sigmoid(-z)) from one [`exp_nonpositive`] and one
/// [`ln_1p_unit`]: -softplus(-z) = -(max(-z, 0) + ln(1 + e^-|z|)). Branch-free apart from
/// selects, so a loop over states vectorises it; every target computes the same bits.
#[inline(always)]
pub fn sigmoid_and_logs(z: f32) -> (f32, f32, f32) {
    let e = exp_nonpositive(-z.abs());
    let softplus = ln_1p_unit(e);
    let p = if z >= 0.0 {
        1.0 / (1.0 + e)
    } else {
        e / (1.0 + e)
    };
    (p, -((-z).max(0.0) + softplus), -(z.max(0.0) + softplus))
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
    fn the_vector_kernel_matches_the_portable_lanes_bit_for_bit() {
        #[cfg(target_arch = "x86_64")]
        if std::is_x86_feature_detected!("avx") && std::is_x86_feature_detected!("fma") {
            for n in [0, 1, 31, 32, 33, 784, 1000] {
                let a: Vec<f32> = (0..n)
                    .map(|i| ((i * 7919) % 1000) as f32 / 997.0 - 0.5)
                    .collect();
                let b: Vec<f32> = (0..n)
                    .map(|i| ((i * 104_729) % 1000) as f32 / 991.0 - 0.5)
                    .collect();
                #[allow(unsafe_code)]
                // SAFETY: the features were detected above.
                let fast = unsafe { dot_avx_fma(&a, &b) };
                assert_eq!(
                    fast.to_bits(),
                    dot_lanes::<true>(&a, &b).to_bits(),
                    "n = {n}"
                );
                let naive: f64 = a
                    .iter()
                    .zip(&b)
                    .map(|(x, y)| f64::from(*x) * f64::from(*y))
                    .sum();
                assert!((f64::from(fast) - naive).abs() < 1e-4, "n = {n}");
            }
        }
    }

    /// |got - want| in units of f32's spacing at `want`.
    fn ulps(got: f32, want: f64) -> f64 {
        let spacing = f64::from(f32::EPSILON) * want.abs().max(f64::from(f32::MIN_POSITIVE));
        (f64::from(got) - want).abs() / spacing
    }

    #[test]
    fn exp_nonpositive_is_within_2_ulp_of_e_to_the_x() {
        let mut worst = 0.0f64;
        for k in 0..=200_000 {
            let x = -87.3 * k as f32 / 200_000.0;
            worst = worst.max(ulps(exp_nonpositive(x), f64::from(x).exp()));
        }
        assert!(worst <= 2.0, "worst {worst} ulp");
        assert_eq!(exp_nonpositive(0.0), 1.0);
        assert_eq!(exp_nonpositive(-0.0), 1.0);
        assert_eq!(exp_nonpositive(-88.0), 0.0, "below the normal range: 0");
        assert_eq!(exp_nonpositive(f32::NEG_INFINITY), 0.0);
        assert!(exp_nonpositive(f32::NAN).is_nan());
    }

    #[test]
    fn ln_1p_unit_is_within_2_ulp_of_ln_1p_also_for_tiny_values() {
        let mut worst = 0.0f64;
        for k in 0..=100_000 {
            let e = k as f32 / 100_000.0;
            worst = worst.max(ulps(ln_1p_unit(e), f64::from(e).ln_1p()));
        }
        for e in [1e-30f32, 1e-12, 3e-8, 1e-4] {
            worst = worst.max(ulps(ln_1p_unit(e), f64::from(e).ln_1p()));
        }
        assert!(worst <= 2.0, "worst {worst} ulp");
        assert_eq!(ln_1p_unit(0.0), 0.0);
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
        for z in [-90.0f32, -3.3, -0.0, 0.0, 0.7, 5.0, 88.0] {
            let (p, l, r) = sigmoid_and_logs(z);
            assert_eq!(
                (p.to_bits(), l.to_bits(), r.to_bits()),
                (
                    sigmoid(z).to_bits(),
                    log_sigmoid(z).to_bits(),
                    log_sigmoid(-z).to_bits()
                ),
                "{z}"
            );
        }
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
