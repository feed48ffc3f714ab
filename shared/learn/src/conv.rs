//! Convolution pieces shared by sophisticated tree nodes and the CNN baselines: a state's patches
//! (ddt-core's [`ddt_core::inference::patch_row`], the code the browser runs) and LeakyReLU.

use ddt_core::inference::patch_row;
use ddt_core::ConvGeometry;

/// LeakyReLU with `slope` for negative inputs.
pub fn leaky(v: f32, slope: f32) -> f32 {
    if v >= 0.0 {
        v
    } else {
        v * slope
    }
}

/// All patches of one state, [P, C*K*K].
pub fn patches(g: &ConvGeometry, x: &[f32], cols: &mut [f32]) {
    let row = g.out_width * g.patch_len();
    for (oy, chunk) in cols.chunks_exact_mut(row).enumerate() {
        patch_row(g, x, oy, chunk);
    }
}
