//! tanh for PPO's networks, in plain f32 arithmetic that vectorises. A paper-length PPO run
//! evaluates some 2.6e9 tanh (256 per transition per epoch); libm's `tanhf` costs about 20 ns
//! a call here, which alone would take longer than all the run's matrix products.
//!
//! tanh |x| = -expm1(-2|x|) / (2 + expm1(-2|x|)), with expm1 by range reduction, -2|x| =
//! k ln 2 + r (k an integer, |r| <= ln 2 / 2); expm1(r) by its Taylor series to r^7 (the first
//! term left out is under 2e-8 of the sum), and expm1(-2|x|) = 2^k expm1(r) + (2^k - 1). This keeps
//! the result accurate relative to itself also for tiny x (no 1 - e^-2x cancellation): within
//! 2e-7 of tanh everywhere (tested). |x| is capped at 9, where tanh is 1 in f32; NaN stays NaN.

/// tanh(x) (module docs).
#[inline(always)]
pub fn tanh(x: f32) -> f32 {
    const SHIFT: f32 = 12_582_912.0; // 1.5 * 2^23: adding it rounds to an integer
    const LN2_HI: f32 = 0.693_145_75; // ln 2 in two parts: k * LN2_HI is exact for |k| < 2^7
    const LN2_LO: f32 = 1.428_606_8e-6;
    let a = x.abs();
    let a = if a > 9.0 { 9.0 } else { a }; // NaN fails the comparison and stays NaN
    let y = -2.0 * a;
    let shifted = y * std::f32::consts::LOG2_E + SHIFT;
    let k = shifted - SHIFT;
    let r = (y - k * LN2_HI) - k * LN2_LO;
    let expm1_r = r
        * (1.0
            + r * (0.5
                + r * (1.0 / 6.0
                    + r * (1.0 / 24.0 + r * (1.0 / 120.0 + r * (1.0 / 720.0 + r / 5040.0))))));
    // k is an integer in [-26, 0], held in the low bits of `shifted`: read it there (a
    // float-to-int conversion would not vectorise); 2^k has exponent bits k + 127.
    let k_int = shifted.to_bits().wrapping_sub(SHIFT.to_bits());
    let two_k = f32::from_bits(k_int.wrapping_add(127) << 23);
    let expm1_y = two_k * expm1_r + (two_k - 1.0);
    (-expm1_y / (2.0 + expm1_y)).copysign(x)
}

/// Replaces every value by its tanh: eight at a time with AVX2 where the CPU has it.
pub fn tanh_in_place(values: &mut [f32]) {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU has AVX2 (checked on the line above), the only requirement of
        // calling a function compiled for it.
        #[allow(unsafe_code)]
        unsafe {
            tanh_in_place_avx2(values)
        };
        return;
    }
    tanh_in_place_body(values);
}

/// [`tanh_in_place`] compiled for AVX2. The same IEEE operations in the same order (Rust never
/// fuses a multiply and an add), so the same bits as the portable build.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn tanh_in_place_avx2(values: &mut [f32]) {
    tanh_in_place_body(values);
}

#[inline(always)]
fn tanh_in_place_body(values: &mut [f32]) {
    values.iter_mut().for_each(|v| *v = tanh(*v));
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn within_2e_7_of_tanh() {
        let (mut worst_abs, mut worst_rel) = (0.0f64, 0.0f64);
        for i in 0..=400_000 {
            let x = (-12.0 + 24.0 * f64::from(i) / 400_000.0) as f32;
            let exact = f64::from(x).tanh();
            let err = (f64::from(tanh(x)) - exact).abs();
            worst_abs = worst_abs.max(err);
            if exact != 0.0 {
                worst_rel = worst_rel.max(err / exact.abs());
            }
        }
        assert!(
            worst_abs < 2e-7 && worst_rel < 2e-7,
            "{worst_abs:e} {worst_rel:e}"
        );
        // Tiny inputs keep their relative accuracy; odd; saturates; NaN stays NaN.
        for x in [1e-30f32, 1e-8, 1e-4] {
            assert!(((tanh(x) - x) / x).abs() < 1e-6, "{x}");
        }
        assert_eq!(tanh(-0.5), -tanh(0.5));
        assert_eq!(tanh(0.0), 0.0);
        assert_eq!(tanh(1e30), 1.0);
        assert_eq!(tanh(f32::NEG_INFINITY), -1.0);
        assert!(tanh(f32::NAN).is_nan());
    }

    #[test]
    fn in_place_is_the_scalar_function() {
        let mut v: Vec<f32> = (0..37).map(|i| (i as f32 - 18.0) * 0.37).collect();
        let expected: Vec<f32> = v.iter().map(|&x| tanh(x)).collect();
        tanh_in_place(&mut v);
        assert_eq!(v, expected);
    }
}
