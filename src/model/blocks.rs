//! Building blocks of the sparse parts: the pre-activation residual block and SCN's
//! `FullyConvolutionalNet` (a small sparse U-Net whose output concatenates every scale).

use burn::module::Module;
use burn::tensor::{Device, Tensor};
use sgnn_runtime::SplitMix64;
use sgnn_runtime::sparse::KernelMapCache;

use sgnn_runtime::bundle::PlanOp;

use crate::export::PlanBuilder;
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

    /// Appends the block to a bundle plan (the second batch norm folds into the first conv).
    pub fn export(&self, b: &mut PlanBuilder, x: &str, name: &str) -> String {
        let a = b.affine(x, &self.bnr1, &format!("{name}.bnr1"));
        let c = b.conv(&a, &self.conv1, Some(&self.bnr2), &format!("{name}.conv1"));
        let e = b.conv(&c, &self.conv2, None, &format!("{name}.conv2"));
        b.push(name, |output| PlanOp::Add { a: x.into(), b: e, output })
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

    /// Appends the net to a bundle plan.
    pub fn export(&self, b: &mut PlanBuilder, x: &str, name: &str) -> String {
        self.export_scale(b, 0, x, name)
    }

    fn export_scale(&self, b: &mut PlanBuilder, d: usize, x: &str, name: &str) -> String {
        let y = self.blocks[d].export(b, x, &format!("{name}.block{d}"));
        if d + 1 == self.blocks.len() {
            return y;
        }
        let z = b.affine(&y, &self.down_bnr[d], &format!("{name}.down_bnr{d}"));
        let z = b.conv(&z, &self.down[d], None, &format!("{name}.down{d}"));
        let inner = self.export_scale(b, d + 1, &z, name);
        let up = b.push(&format!("{name}.unpool{d}"), |output| PlanOp::Unpool { input: inner, like: y.clone(), output });
        b.push(&format!("{name}.cat{d}"), |output| PlanOp::Concat { inputs: vec![y, up], output })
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
