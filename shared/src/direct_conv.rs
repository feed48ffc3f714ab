//! Direct convolution of many kernels of one geometry (every node of a sophisticated-node tree
//! that shares one, `SharedConv`), without patches.
//!
//! A strided convolution reads input column `S ox + kx` for output column `ox`. Splitting each
//! (zero-padded) input row by column phase q = column mod S, into rows holding columns
//! S j + q, makes the inputs of one kernel tap (c, ky, kx) over a whole output row one
//! contiguous run: phase kx mod S from index kx / S. An output row of a kernel is then a sum of
//! C K K scaled runs, computed eight output columns per vector (AVX2 and FMA where the CPU has
//! them: two kernels x up to five vectors of accumulators in registers per pass; elsewhere 16
//! columns of one kernel per pass), with no patch matrix built and every input value loaded
//! once per tap instead of copied per output.
//!
//! Each output sums its taps in one fixed order, (c, ky, kx) as the kernel is stored, from
//! zero, then adds the bias: one state alone and the same state in a batch give the same bits.
//! FMAs on x86-64 CPUs with AVX2 and FMA, separate multiplies and adds elsewhere (wasm32), so
//! the two differ within float rounding.

use crate::tree::ConvGeometry;

/// Output columns per vector (of the AVX2 kernel).
#[cfg(target_arch = "x86_64")]
const LANES: usize = TAIL_LANES;

/// Output columns per accumulator of the portable kernel: four 128-bit vectors in wasm32, so
/// each tap's bookkeeping (its offset, weight and bounds check) is paid once per 16 columns.
const PORTABLE_LANES: usize = 16;

/// Columns of the portable kernel's last accumulator where a row's remainder fits in it (the
/// Atari geometry's 39 columns are 16 + 16 + 8: 40 computed where whole 16s computed 48).
const TAIL_LANES: usize = 8;

/// Where each phase row lies in the phase buffer.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct Phases {
    /// Padded input rows H + 2P.
    rows: usize,
    /// Stride S (phases per row).
    stride: usize,
    /// Output columns rounded up to a multiple of 8 (the AVX2 kernel's vectors, the portable
    /// kernel's last accumulator).
    width: usize,
    /// Values per phase row: `width` plus the largest tap offset (K - 1) / S.
    len: usize,
}

impl Phases {
    /// The layout for `g`.
    pub(crate) fn of(g: &ConvGeometry) -> Self {
        // Whole vectors of the AVX2 kernel (LANES = TAIL_LANES); the portable kernel's
        // accumulators end at or before this (`conv_all_portable`).
        let width = g.out_width.div_ceil(TAIL_LANES) * TAIL_LANES;
        Self {
            rows: g.in_height + 2 * g.padding,
            stride: g.stride,
            width,
            len: width + (g.kernel - 1) / g.stride,
        }
    }

    /// Length of the phase buffer for `channels` input channels.
    pub(crate) fn buffer_len(&self, channels: usize) -> usize {
        channels * self.rows * self.stride * self.len
    }

    /// Start of phase row (channel c, padded row yp, phase q).
    fn row(&self, c: usize, yp: usize, q: usize) -> usize {
        ((c * self.rows + yp) * self.stride + q) * self.len
    }
}

/// Splits `x` by column phase into `phases` (zeros where the padded image has none).
///
/// # Shapes
/// - `x`: [C, H, W]; `phases`: [C, H + 2P, S, len]
pub(crate) fn split_phases(g: &ConvGeometry, layout: &Phases, x: &[f32], phases: &mut [f32]) {
    let (h, w, p, s) = (g.in_height, g.in_width, g.padding, g.stride);
    phases.fill(0.0);
    for c in 0..g.in_channels {
        for y in 0..h {
            let src = &x[(c * h + y) * w..][..w];
            for q in 0..s {
                let dst = &mut phases[layout.row(c, y + p, q)..][..layout.len];
                // Padded column S j + q is input column S j + q - P: inside the image for j in
                // lo..hi (the rest stays zero).
                let lo = p.saturating_sub(q).div_ceil(s);
                let hi = (w + p).saturating_sub(q).div_ceil(s).min(layout.len);
                for (j, d) in dst.iter_mut().enumerate().take(hi).skip(lo) {
                    *d = src[s * j + q - p];
                }
            }
        }
    }
}

/// Every kernel's convolution of the phase-split input, plus its bias, no activation.
///
/// # Shapes
/// - `kernels`: [R, C * K * K]; `bias`: [R]; `phases`: [C, H + 2P, S, len];
///   `out`: [R, H', W']
pub(crate) fn conv_all(
    g: &ConvGeometry,
    layout: &Phases,
    kernels: &[f32],
    bias: &[f32],
    phases: &[f32],
    out: &mut [f32],
) {
    let rows = bias.len();
    assert!(
        kernels.len() >= rows * g.patch_len()
            && phases.len() >= layout.buffer_len(g.in_channels)
            && out.len() >= rows * g.out_height * g.out_width,
        "conv_all: operand lengths"
    );
    #[cfg(target_arch = "x86_64")]
    {
        if std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma") {
            // SAFETY: the CPU supports the features `conv_all_avx2_fma` is compiled for
            // (checked just above); the lengths are checked above, and its loads stay inside
            // them.
            #[allow(unsafe_code)]
            return unsafe { conv_all_avx2_fma(g, layout, kernels, bias, phases, out) };
        }
    }
    conv_all_portable(g, layout, kernels, bias, phases, out);
}

/// The offset of each tap's run in the phase buffer relative to the output row's first input
/// row (c, S oy, 0), in the kernel's (c, ky, kx) order.
fn tap_offsets(g: &ConvGeometry, layout: &Phases) -> Vec<usize> {
    let (k, s) = (g.kernel, g.stride);
    let mut taps = Vec::with_capacity(g.patch_len());
    for c in 0..g.in_channels {
        for ky in 0..k {
            for kx in 0..k {
                taps.push(layout.row(c, ky, kx % s) + kx / s);
            }
        }
    }
    taps
}

/// The same sums in the same order as the AVX2 kernel, with separate multiplies and adds: 16
/// output columns at a time in a local accumulator (registers; SIMD where the target has it, as
/// wasm32 with simd128), every tap's 16 inputs loaded once, and a remainder of at most 8 columns
/// in an 8-column accumulator. (Two kernels per pass, as the AVX2 kernel does, ran slower in
/// wasm; 8 columns per pass throughout took about 20% longer.)
fn conv_all_portable(
    g: &ConvGeometry,
    layout: &Phases,
    kernels: &[f32],
    bias: &[f32],
    phases: &[f32],
    out: &mut [f32],
) {
    let (plane, wo) = (g.out_height * g.out_width, g.out_width);
    let taps = tap_offsets(g, layout);
    for oy in 0..g.out_height {
        let base = layout.row(0, oy * g.stride, 0);
        for (r, &b) in bias.iter().enumerate() {
            let kernel = &kernels[r * taps.len()..][..taps.len()];
            let row = &mut out[r * plane + oy * wo..][..wo];
            let mut col = 0;
            // Every accumulator reads columns below `layout.width` (wo rounded up to 8).
            while col < wo {
                let chunk = &mut row[col..];
                if wo - col > TAIL_LANES {
                    portable_run::<PORTABLE_LANES>(&taps, kernel, phases, base + col, b, chunk);
                    col += PORTABLE_LANES;
                } else {
                    portable_run::<TAIL_LANES>(&taps, kernel, phases, base + col, b, chunk);
                    col += TAIL_LANES;
                }
            }
        }
    }
}

/// Up to `N` output columns of one kernel from the runs starting at `start + tap`, plus `bias`,
/// into the front of `chunk`.
#[inline(always)]
fn portable_run<const N: usize>(
    taps: &[usize],
    kernel: &[f32],
    phases: &[f32],
    start: usize,
    bias: f32,
    chunk: &mut [f32],
) {
    let mut acc = [0.0f32; N];
    for (&t, &wt) in taps.iter().zip(kernel) {
        let run: &[f32; N] = phases[start + t..][..N]
            .try_into()
            .unwrap_or_else(|_| unreachable!("a run of N values"));
        for (a, x) in acc.iter_mut().zip(run) {
            *a += wt * x;
        }
    }
    for (o, a) in chunk.iter_mut().zip(acc) {
        *o = a + bias;
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
#[allow(unsafe_code)]
unsafe fn conv_all_avx2_fma(
    g: &ConvGeometry,
    layout: &Phases,
    kernels: &[f32],
    bias: &[f32],
    phases: &[f32],
    out: &mut [f32],
) {
    /// Kernels ri..ri+NK, output vectors vi..vi+NV of output row oy.
    #[inline(always)]
    unsafe fn block<const NK: usize, const NV: usize>(
        taps: &[usize],
        kernels: &[f32],
        phases: &[f32],
        base: usize,
        (ri, vi): (usize, usize),
        acc_out: &mut [[f32; LANES]],
    ) {
        use std::arch::x86_64::{
            _mm256_fmadd_ps, _mm256_loadu_ps, _mm256_set1_ps, _mm256_setzero_ps, _mm256_storeu_ps,
        };
        let n = taps.len();
        let mut acc = [[_mm256_setzero_ps(); NV]; NK];
        for (i, &t) in taps.iter().enumerate() {
            let start = base + t + vi * LANES;
            // SAFETY (loads): a run of `layout.width` values starts at every tap offset of every
            // output row inside the phase buffer (`Phases::len` includes the largest tap
            // offset), and (vi + NV) * LANES <= W' rounded up to LANES <= width; kernels
            // ri + NK - 1 exist (`conv_all`).
            let xs: [_; NV] = std::array::from_fn(|v| unsafe {
                _mm256_loadu_ps(phases.as_ptr().add(start + v * LANES))
            });
            for (a, row) in acc.iter_mut().enumerate() {
                let wv = _mm256_set1_ps(unsafe { *kernels.get_unchecked((ri + a) * n + i) });
                for (v, x) in row.iter_mut().zip(&xs) {
                    *v = _mm256_fmadd_ps(*x, wv, *v);
                }
            }
        }
        for (a, row) in acc.iter().enumerate() {
            for (v, x) in row.iter().enumerate() {
                // SAFETY: each element of acc_out holds LANES floats.
                unsafe { _mm256_storeu_ps(acc_out[a * NV + v].as_mut_ptr(), *x) };
            }
        }
    }
    let (plane, wo) = (g.out_height * g.out_width, g.out_width);
    let taps = tap_offsets(g, layout);
    let vectors = g.out_width.div_ceil(LANES);
    let rows = bias.len();
    let mut acc = vec![[0.0f32; LANES]; 2 * 5];
    for oy in 0..g.out_height {
        let base = layout.row(0, oy * g.stride, 0);
        for ri in (0..rows).step_by(2) {
            let nk = (rows - ri).min(2);
            for vi in (0..vectors).step_by(5) {
                let nv = (vectors - vi).min(5);
                macro_rules! call {
                    ($NK:literal, $NV:literal) => {
                        // SAFETY: this function runs only where AVX2 and FMA are present (see
                        // `conv_all`).
                        unsafe {
                            block::<$NK, $NV>(&taps, kernels, phases, base, (ri, vi), &mut acc)
                        }
                    };
                }
                match (nk, nv) {
                    (2, 5) => call!(2, 5),
                    (2, 4) => call!(2, 4),
                    (2, 3) => call!(2, 3),
                    (2, 2) => call!(2, 2),
                    (2, _) => call!(2, 1),
                    (_, 5) => call!(1, 5),
                    (_, 4) => call!(1, 4),
                    (_, 3) => call!(1, 3),
                    (_, 2) => call!(1, 2),
                    _ => call!(1, 1),
                }
                for a in 0..nk {
                    let row = &mut out[(ri + a) * plane + oy * wo..][..wo];
                    let lanes = acc[a * nv..(a + 1) * nv].iter().flatten();
                    for (o, v) in row.iter_mut().skip(vi * LANES).zip(lanes) {
                        *o = v + bias[ri + a];
                    }
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn geometry(c: usize, h: usize, w: usize, k: usize, s: usize, p: usize) -> ConvGeometry {
        ConvGeometry {
            in_channels: c,
            in_height: h,
            in_width: w,
            out_channels: 1,
            kernel: k,
            stride: s,
            padding: p,
            out_height: (h + 2 * p - k) / s + 1,
            out_width: (w + 2 * p - k) / s + 1,
        }
    }

    /// The definition, one output at a time in f64.
    fn naive(g: &ConvGeometry, kernels: &[f32], bias: &[f32], x: &[f32]) -> Vec<f64> {
        let (k, s, p) = (g.kernel, g.stride, g.padding as isize);
        let mut out = Vec::new();
        for (r, &b) in bias.iter().enumerate() {
            for oy in 0..g.out_height {
                for ox in 0..g.out_width {
                    let mut sum = f64::from(b);
                    for c in 0..g.in_channels {
                        for ky in 0..k {
                            for kx in 0..k {
                                let iy = (oy * s + ky) as isize - p;
                                let ix = (ox * s + kx) as isize - p;
                                if iy < 0 || ix < 0 {
                                    continue;
                                }
                                let (iy, ix) = (iy as usize, ix as usize);
                                if iy >= g.in_height || ix >= g.in_width {
                                    continue;
                                }
                                let wv = kernels[r * g.patch_len() + (c * k + ky) * k + kx];
                                let xv = x[(c * g.in_height + iy) * g.in_width + ix];
                                sum += f64::from(wv) * f64::from(xv);
                            }
                        }
                    }
                    out.push(sum);
                }
            }
        }
        out
    }

    fn values(n: usize, seed: u32) -> Vec<f32> {
        (0..n)
            .map(|i| {
                let v = (i as u32).wrapping_mul(2_654_435_761).wrapping_add(seed) >> 8;
                v as f32 / (1u32 << 24) as f32 - 0.5
            })
            .collect()
    }

    #[test]
    fn equals_the_definition_for_strides_paddings_and_widths() {
        // (C, H, W, K, S, P, kernels): the paper's Atari geometry, stride 1 and 3, padding,
        // an odd kernel count and widths that leave partial vectors (39 = 16 + 16 + 8 of the
        // portable kernel, 25 = 16 + a 16 cut to 9, 49 = 3 x 16 + an 8 cut to 1).
        for &(c, h, w, k, s, p, rows) in &[
            (4, 84, 84, 7, 2, 0, 12),
            (1, 9, 13, 3, 1, 1, 3),
            (2, 20, 17, 5, 3, 2, 5),
            (3, 12, 100, 4, 2, 0, 1),
            (1, 5, 51, 3, 2, 0, 2),
        ] {
            let g = geometry(c, h, w, k, s, p);
            let layout = Phases::of(&g);
            let x = values(c * h * w, 1);
            let kernels = values(rows * g.patch_len(), 2);
            let bias = values(rows, 3);
            let mut phases = vec![f32::NAN; layout.buffer_len(c)];
            split_phases(&g, &layout, &x, &mut phases);
            let mut out = vec![0.0; rows * g.out_height * g.out_width];
            conv_all(&g, &layout, &kernels, &bias, &phases, &mut out);
            let mut portable = vec![0.0; out.len()];
            conv_all_portable(&g, &layout, &kernels, &bias, &phases, &mut portable);
            for ((a, b), e) in out
                .iter()
                .zip(&portable)
                .zip(naive(&g, &kernels, &bias, &x))
            {
                assert!(
                    (f64::from(*a) - e).abs() < 1e-5,
                    "{a} vs {e} ({c} {h} {w} {k} {s} {p})"
                );
                assert!((f64::from(*b) - e).abs() < 1e-5, "{b} vs {e}");
            }
        }
    }
}
