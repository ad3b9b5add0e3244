//! Batch normalisation (inference) over active rows, and folding it into a convolution.

use super::ConvWeights;

/// Inference-time batch norm: `y = (x − mean) / √(var + eps) · gamma + beta` per channel.
#[derive(Clone, Debug, PartialEq)]
pub struct BatchNorm {
    /// Scale γ, `[c]`.
    pub gamma: Vec<f32>,
    /// Shift β, `[c]`.
    pub beta: Vec<f32>,
    /// Running mean, `[c]`.
    pub mean: Vec<f32>,
    /// Running (unbiased) variance, `[c]`.
    pub var: Vec<f32>,
    /// ε (SparseConvNet: 1e-4; PyTorch dense: 1e-5).
    pub eps: f32,
}

impl BatchNorm {
    /// The equivalent per-channel `(scale, shift)`: `y = x·scale + shift`.
    pub fn scale_shift(&self) -> (Vec<f32>, Vec<f32>) {
        let scale: Vec<f32> = self.gamma.iter().zip(&self.var).map(|(g, v)| g / (v + self.eps).sqrt()).collect();
        let shift = self.beta.iter().zip(&self.mean).zip(&scale).map(|((b, m), s)| b - m * s).collect();
        (scale, shift)
    }

    /// Applies the norm (and ReLU if `relu`) in place to `[rows, c]` features.
    pub fn apply(&self, x: &mut [f32], relu: bool) {
        let (scale, shift) = self.scale_shift();
        let c = scale.len().max(1);
        for row in x.chunks_exact_mut(c) {
            for ((v, s), t) in row.iter_mut().zip(&scale).zip(&shift) {
                *v = *v * s + t;
                if relu {
                    *v = v.max(0.0);
                }
            }
        }
    }

    /// Folds this norm, applied after `conv`, into the convolution's weights and bias.
    pub fn fold_into(&self, conv: &mut ConvWeights) {
        let (scale, shift) = self.scale_shift();
        let co = conv.c_out;
        for row in conv.w.chunks_exact_mut(co.max(1)) {
            row.iter_mut().zip(&scale).for_each(|(w, s)| *w *= s);
        }
        let bias = conv.bias.get_or_insert_with(|| vec![0.0; co]);
        for ((b, s), t) in bias.iter_mut().zip(&scale).zip(&shift) {
            *b = *b * s + t;
        }
    }
}
