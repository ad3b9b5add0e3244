//! Dense 1×1 (linear) heads over active rows.

/// `y = x · W + b`.
///
/// # Shapes
/// * `w`: `[c_in, c_out]` row-major, `b`: `[c_out]`; input `[rows, c_in]` → `[rows, c_out]`.
///
/// The fields are private: [`Linear::new`] checks the weight and bias sizes once, so that
/// [`Linear::forward`] can hand them to the GEMM.
#[derive(Clone, Debug, PartialEq)]
pub struct Linear {
    c_in: usize,
    c_out: usize,
    w: Vec<f32>,
    b: Vec<f32>,
}

/// Weights or features of the wrong size for a [`Linear`] layer.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("linear layer {c_in}→{c_out}: {what} has {found} values, expected {expected}")]
pub struct LinearError {
    /// Input channels.
    pub c_in: usize,
    /// Output channels.
    pub c_out: usize,
    /// Which operand.
    pub what: &'static str,
    /// Its length.
    pub found: usize,
    /// The length it needs.
    pub expected: usize,
}

impl Linear {
    /// A layer with weights `w` (`[c_in, c_out]`) and bias `b` (`[c_out]`), sizes checked.
    pub fn new(c_in: usize, c_out: usize, w: Vec<f32>, b: Vec<f32>) -> Result<Linear, LinearError> {
        let err = |what, found, expected| LinearError { c_in, c_out, what, found, expected };
        let weights = c_in.checked_mul(c_out).ok_or(err("the weight", w.len(), usize::MAX))?;
        if w.len() != weights {
            return Err(err("the weight", w.len(), weights));
        }
        if b.len() != c_out {
            return Err(err("the bias", b.len(), c_out));
        }
        Ok(Linear { c_in, c_out, w, b })
    }

    /// Input channels.
    pub fn c_in(&self) -> usize {
        self.c_in
    }

    /// Output channels.
    pub fn c_out(&self) -> usize {
        self.c_out
    }

    /// Applies the layer to `[rows, c_in]` features.
    pub fn forward(&self, x: &[f32]) -> Result<Vec<f32>, LinearError> {
        if self.c_in == 0 || !x.len().is_multiple_of(self.c_in) {
            let expected = x.len().div_ceil(self.c_in.max(1)) * self.c_in;
            return Err(LinearError { c_in: self.c_in, c_out: self.c_out, what: "the input", found: x.len(), expected });
        }
        let rows = x.len() / self.c_in;
        let mut y: Vec<f32> = (0..rows).flat_map(|_| self.b.iter().copied()).collect();
        if rows > 0 && self.c_out > 0 {
            // SAFETY: x is rows×c_in (checked above), w is c_in×c_out and b is c_out (checked by
            // `new`, the fields are private), so y is rows×c_out; all row-major.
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
        Ok(y)
    }
}
