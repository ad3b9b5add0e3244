//! Batch norm + ReLU over the rows of a sparse tensor (SCN `BatchNormReLU`).

use burn::module::Module;
use burn::nn::{BatchNorm, BatchNormConfig};
use burn::tensor::Device;
use burn::tensor::activation::relu;

use super::SparseTensor;

/// Batch normalisation over active sites followed by ReLU.
///
/// Defaults as SCN: ε = 1e-4, running statistics updated with momentum 0.01 (SCN's 0.99 decay).
///
/// # Shapes
/// * features `[n, c]` → `[n, c]`.
#[derive(Module, Debug)]
pub struct BnRelu {
    /// The normalisation.
    pub bn: BatchNorm,
}

impl BnRelu {
    /// A layer over `channels` features.
    pub fn new(channels: usize, device: &Device) -> BnRelu {
        BnRelu { bn: BatchNormConfig::new(channels).with_epsilon(1e-4).with_momentum(0.01).init(device) }
    }

    /// The inference-time per-channel `(scale, shift)` from the running statistics.
    pub fn scale_shift(&self) -> (Vec<f32>, Vec<f32>) {
        batch_norm_scale_shift(&self.bn)
    }

    /// Applies normalisation and ReLU (an empty tensor passes through).
    pub fn forward(&self, x: &SparseTensor) -> SparseTensor {
        if x.is_empty() {
            return x.clone();
        }
        x.with_features(relu(self.bn.forward(x.features.clone())))
    }
}

fn values(t: burn::tensor::Tensor<1>) -> Vec<f32> {
    t.into_data().convert::<f32>().try_into_vec::<f32>().unwrap_or_default()
}

/// `(scale, shift)` of a batch norm in inference mode: `y = x·scale + shift` with
/// `scale = γ / √(running_var + ε)`, `shift = β − running_mean · scale` (burn's inference formula).
pub fn batch_norm_scale_shift(bn: &BatchNorm) -> (Vec<f32>, Vec<f32>) {
    let gamma = values(bn.gamma.val());
    let beta = values(bn.beta.val());
    let mean = values(bn.running_mean.value());
    let var = values(bn.running_var.value());
    let eps = bn.epsilon as f32;
    let scale: Vec<f32> = gamma.iter().zip(&var).map(|(g, v)| g / (v + eps).sqrt()).collect();
    let shift = beta.iter().zip(&mean).zip(&scale).map(|((b, m), s)| b - m * s).collect();
    (scale, shift)
}
