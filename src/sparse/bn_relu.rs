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

    /// Applies normalisation and ReLU (an empty tensor passes through).
    pub fn forward(&self, x: &SparseTensor) -> SparseTensor {
        if x.is_empty() {
            return x.clone();
        }
        x.with_features(relu(self.bn.forward(x.features.clone())))
    }
}
