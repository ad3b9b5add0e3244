//! The dense coarse U-Net at the encoder's coarsest scale (SG-NN `TSDFEncoder`): it sees the
//! whole crop at once and is the only part that can place geometry anywhere.

use burn::module::Module;
use burn::nn::conv::{Conv3d, Conv3dConfig, ConvTranspose3d, ConvTranspose3dConfig};
use burn::nn::{BatchNorm, BatchNormConfig, PaddingConfig3d};
use burn::tensor::activation::relu;
use burn::tensor::{Device, Tensor};

/// Widths of the dense U-Net.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DenseUnetConfig {
    /// Encoder widths at 1/2 and 1/4 of the dense grid. Default `[24, 32]`.
    pub enc: [usize; 2],
    /// Decoder widths back at 1/2 and 1/1. Default `[32, 28]`.
    pub dec: [usize; 2],
    /// Output feature width `F0`. Default 16.
    pub c_out: usize,
}

impl Default for DenseUnetConfig {
    fn default() -> Self {
        DenseUnetConfig { enc: [24, 32], dec: [32, 28], c_out: 16 }
    }
}

/// Conv + batch norm (+ ReLU in the forward pass).
#[derive(Module, Debug)]
pub struct DenseLayer {
    /// The convolution.
    pub conv: Conv3d,
    /// Its batch norm.
    pub bn: BatchNorm,
}

/// Transposed conv + batch norm (+ ReLU in the forward pass).
#[derive(Module, Debug)]
pub struct DenseUpLayer {
    /// The transposed convolution.
    pub conv: ConvTranspose3d,
    /// Its batch norm.
    pub bn: BatchNorm,
}

/// The dense coarse U-Net.
///
/// Layers (no convolution has a bias): enc0 Conv3d k4 s2 p1 `c_in→enc[0]`, enc1 Conv3d k4 s2 p1
/// `enc[0]→enc[1]`, bottleneck 1×1 `enc[1]→enc[1]`, dec0 ConvTranspose3d k4 s2 p1 on
/// `[bottleneck, enc1]` → `dec[0]`, dec1 on `[dec0, enc0]` → `dec[1]`, final 1×1 → `c_out`, each
/// with batch norm and ReLU; heads 1×1 `c_out→1` for occupancy logit and distance.
///
/// # Shapes
/// * `[B, c_in, X, Y, Z]` with X, Y, Z multiples of 4 → features `[B, c_out, X, Y, Z]`,
///   occupancy logits and distances `[B, 1, X, Y, Z]`.
#[derive(Module, Debug)]
pub struct DenseUnet {
    /// Layer (see the struct docs).
    pub enc0: DenseLayer,
    /// Layer (see the struct docs).
    pub enc1: DenseLayer,
    /// Layer (see the struct docs).
    pub bottleneck: DenseLayer,
    /// Layer (see the struct docs).
    pub dec0: DenseUpLayer,
    /// Layer (see the struct docs).
    pub dec1: DenseUpLayer,
    /// Layer (see the struct docs).
    pub last: DenseLayer,
    /// Layer (see the struct docs).
    pub occ: Conv3d,
    /// Layer (see the struct docs).
    pub sdf: Conv3d,
}

fn conv(c_in: usize, c_out: usize, k: usize, device: &Device) -> Conv3d {
    let (stride, pad) = if k == 4 { ([2; 3], 1) } else { ([1; 3], 0) };
    Conv3dConfig::new([c_in, c_out], [k; 3])
        .with_stride(stride)
        .with_padding(PaddingConfig3d::Explicit(pad, pad, pad))
        .with_bias(false)
        .init(device)
}

fn up(c_in: usize, c_out: usize, device: &Device) -> ConvTranspose3d {
    ConvTranspose3dConfig::new([c_in, c_out], [4; 3]).with_stride([2; 3]).with_padding([1; 3]).with_bias(false).init(device)
}

fn bn(c: usize, device: &Device) -> BatchNorm {
    BatchNormConfig::new(c).init(device)
}

impl DenseUnetConfig {
    /// The network on `c_in` input channels (weights from burn's seeded generator).
    pub fn init(&self, c_in: usize, device: &Device) -> DenseUnet {
        let [e0, e1] = self.enc;
        let [d0, d1] = self.dec;
        DenseUnet {
            enc0: DenseLayer { conv: conv(c_in, e0, 4, device), bn: bn(e0, device) },
            enc1: DenseLayer { conv: conv(e0, e1, 4, device), bn: bn(e1, device) },
            bottleneck: DenseLayer { conv: conv(e1, e1, 1, device), bn: bn(e1, device) },
            dec0: DenseUpLayer { conv: up(2 * e1, d0, device), bn: bn(d0, device) },
            dec1: DenseUpLayer { conv: up(d0 + e0, d1, device), bn: bn(d1, device) },
            last: DenseLayer { conv: conv(d1, self.c_out, 1, device), bn: bn(self.c_out, device) },
            occ: conv(self.c_out, 1, 1, device),
            sdf: conv(self.c_out, 1, 1, device),
        }
    }
}

/// The dense stage's outputs.
#[derive(Clone, Debug)]
pub struct DenseOutput {
    /// `F0`: `[B, c_out, X, Y, Z]`.
    pub features: Tensor<5>,
    /// Occupancy logits `[B, 1, X, Y, Z]`.
    pub occ: Tensor<5>,
    /// Distances `[B, 1, X, Y, Z]` (level-0 voxel units).
    pub sdf: Tensor<5>,
}

impl DenseUnet {
    /// Applies the network.
    pub fn forward(&self, x: Tensor<5>) -> DenseOutput {
        let e0 = relu(self.enc0.bn.forward(self.enc0.conv.forward(x)));
        let e1 = relu(self.enc1.bn.forward(self.enc1.conv.forward(e0.clone())));
        let b = relu(self.bottleneck.bn.forward(self.bottleneck.conv.forward(e1.clone())));
        let d0 = relu(self.dec0.bn.forward(self.dec0.conv.forward(Tensor::cat(vec![b, e1], 1))));
        let d1 = relu(self.dec1.bn.forward(self.dec1.conv.forward(Tensor::cat(vec![d0, e0], 1))));
        let f = relu(self.last.bn.forward(self.last.conv.forward(d1)));
        DenseOutput { occ: self.occ.forward(f.clone()), sdf: self.sdf.forward(f.clone()), features: f }
    }
}
