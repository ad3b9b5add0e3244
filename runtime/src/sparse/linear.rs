//! Dense 1×1 (linear) heads over active rows.

/// `y = x · W + b`.
///
/// # Shapes
/// * `w`: `[c_in, c_out]` row-major, `b`: `[c_out]`; input `[rows, c_in]` → `[rows, c_out]`.
#[derive(Clone, Debug, PartialEq)]
pub struct Linear {
    /// Input channels.
    pub c_in: usize,
    /// Output channels.
    pub c_out: usize,
    /// `[c_in, c_out]`.
    pub w: Vec<f32>,
    /// `[c_out]`.
    pub b: Vec<f32>,
}

impl Linear {
    /// Applies the layer to `[rows, c_in]` features.
    pub fn forward(&self, x: &[f32]) -> Vec<f32> {
        let rows = x.len() / self.c_in.max(1);
        let mut y: Vec<f32> = (0..rows).flat_map(|_| self.b.iter().copied()).collect();
        if rows > 0 && self.c_in > 0 && self.c_out > 0 {
            // SAFETY: x is rows×c_in, w is c_in×c_out, y is rows×c_out, all row-major.
            unsafe {
                matrixmultiply::sgemm(
                    rows,
                    self.c_in,
                    self.c_out,
                    1.0,
                    x.as_ptr(),
                    self.c_in as isize,
                    1,
                    self.w.as_ptr(),
                    self.c_out as isize,
                    1,
                    1.0,
                    y.as_mut_ptr(),
                    self.c_out as isize,
                    1,
                );
            }
        }
        y
    }
}
