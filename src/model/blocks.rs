//! Building blocks of the sparse parts: the pre-activation residual block and SCN's
//! `FullyConvolutionalNet` (a small sparse U-Net whose output concatenates every scale).

use burn::module::Module;
use burn::tensor::{Device, Tensor};
use sgnn_runtime::SplitMix64;
use sgnn_runtime::sparse::KernelMapCache;

use crate::sparse::{BnRelu, SparseConv, SparseConvConfig, SparseTensor};

/// `x + conv(bnr(conv(bnr(x))))` with submanifold 3³ convolutions.
///
/// # Shapes
/// * `[n, c]` → `[n, c]`.
#[derive(Module, Debug)]
pub struct ResBlock {
    bnr1: BnRelu,
    conv1: SparseConv,
    bnr2: BnRelu,
    conv2: SparseConv,
}

impl ResBlock {
    /// A block over `c` channels.
    pub fn new(c: usize, rng: &mut SplitMix64, device: &Device) -> ResBlock {
        ResBlock {
            bnr1: BnRelu::new(c, device),
            conv1: SparseConvConfig::submanifold(c, c).init(rng, device),
            bnr2: BnRelu::new(c, device),
            conv2: SparseConvConfig::submanifold(c, c).init(rng, device),
        }
    }

    /// Applies the block.
    pub fn forward(&self, x: &SparseTensor, maps: &KernelMapCache) -> SparseTensor {
        let y = self.conv2.forward(&self.bnr2.forward(&self.conv1.forward(&self.bnr1.forward(x), maps)), maps);
        x.with_features(x.features.clone() + y.features)
    }
}

/// SCN `FullyConvolutionalNet(reps = 1, planes, residual)`: at each scale a residual block, then
/// (except at the coarsest) BN-ReLU → strided conv → the next scale → unpool, concatenated to
/// this scale's features. The output lies on the input's sites with `Σ planes` channels.
///
/// # Shapes
/// * `[n, planes[0]]` → `[n, Σ planes]`.
#[derive(Module, Debug)]
pub struct Fcn {
    blocks: Vec<ResBlock>,
    down_bnr: Vec<BnRelu>,
    down: Vec<SparseConv>,
}

impl Fcn {
    /// A net with the given planes per scale (SG-NN: `[16, 16, 16]`).
    pub fn new(planes: &[usize], rng: &mut SplitMix64, device: &Device) -> Fcn {
        let blocks = planes.iter().map(|&p| ResBlock::new(p, rng, device)).collect();
        let down_bnr = planes.windows(2).map(|w| BnRelu::new(w[0], device)).collect();
        let down = planes.windows(2).map(|w| SparseConvConfig::down(w[0], w[1]).init(rng, device)).collect();
        Fcn { blocks, down_bnr, down }
    }

    /// Output channels.
    pub fn out_channels(&self) -> usize {
        self.blocks.iter().map(|b| b.conv2.c_out()).sum()
    }

    /// Applies the net.
    pub fn forward(&self, x: &SparseTensor, maps: &KernelMapCache) -> SparseTensor {
        self.scale(0, x, maps)
    }

    fn scale(&self, d: usize, x: &SparseTensor, maps: &KernelMapCache) -> SparseTensor {
        let y = self.blocks[d].forward(x, maps);
        if d + 1 == self.blocks.len() {
            return y;
        }
        let coarse = self.down[d].forward(&self.down_bnr[d].forward(&y), maps);
        let inner = self.scale(d + 1, &coarse, maps);
        let up = inner.unpool_to(&y.set);
        y.with_features(Tensor::cat(vec![y.features.clone(), up.features], 1))
    }
}
