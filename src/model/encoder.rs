//! The sparse encoder: per scale a submanifold conv, a residual block and BN-ReLU (the skip
//! feature of that scale), then a strided conv with BN-ReLU to the next scale.

use burn::module::Module;
use burn::tensor::Device;
use sgnn_runtime::SplitMix64;
use sgnn_runtime::sparse::KernelMapCache;

use super::ResBlock;
use crate::export::PlanBuilder;
use crate::sparse::{BnRelu, SparseConv, SparseConvConfig, SparseTensor};

/// One scale of the encoder.
#[derive(Module, Debug)]
pub struct EncoderScale {
    conv: SparseConv,
    res: ResBlock,
    bnr: BnRelu,
    down: SparseConv,
    down_bnr: BnRelu,
}

/// The sparse encoder (SG-NN `SparseEncoderLayer` × (levels − 1)).
///
/// # Shapes
/// * input `[n, 1]` (the TSDF value) at 1/1 → skips `S_k` `[n_k, widths[k]]` at `1/2^k` for
///   `k < levels − 1`, and the coarse features `[n', widths.last()]` at `1/2^(levels−1)`.
#[derive(Module, Debug)]
pub struct SparseEncoder {
    scales: Vec<EncoderScale>,
}

impl SparseEncoder {
    /// An encoder with the given widths per scale (SG-NN: 8, 12, 16), input channels `c_in`.
    pub fn new(c_in: usize, widths: &[usize], rng: &mut SplitMix64, device: &Device) -> SparseEncoder {
        let mut prev = c_in;
        let scales = widths
            .iter()
            .map(|&w| {
                let s = EncoderScale {
                    conv: SparseConvConfig::submanifold(prev, w).init(rng, device),
                    res: ResBlock::new(w, rng, device),
                    bnr: BnRelu::new(w, device),
                    down: SparseConvConfig::down(w, w).init(rng, device),
                    down_bnr: BnRelu::new(w, device),
                };
                prev = w;
                s
            })
            .collect();
        SparseEncoder { scales }
    }

    /// Appends the encoder to a bundle plan; returns the skip registers and the coarse one.
    pub fn export(&self, b: &mut PlanBuilder, x: &str) -> (Vec<String>, String) {
        let mut x = x.to_string();
        let mut skips = Vec::new();
        for (i, s) in self.scales.iter().enumerate() {
            let n = format!("encoder.{i}");
            let a = b.conv(&x, &s.conv, None, &format!("{n}.conv"));
            let r = s.res.export(b, &a, &format!("{n}.res"));
            let skip = b.affine(&r, &s.bnr, &format!("{n}.bnr"));
            x = b.conv(&skip, &s.down, Some(&s.down_bnr), &format!("{n}.down"));
            skips.push(skip);
        }
        (skips, x)
    }

    /// The skips (finest first) and the coarse output.
    pub fn forward(&self, input: &SparseTensor, maps: &KernelMapCache) -> (Vec<SparseTensor>, SparseTensor) {
        let mut x = input.clone();
        let mut skips = Vec::with_capacity(self.scales.len());
        for s in &self.scales {
            let skip = s.bnr.forward(&s.res.forward(&s.conv.forward(&x, maps), maps));
            x = s.down_bnr.forward(&s.down.forward(&skip, maps));
            skips.push(skip);
        }
        (skips, x)
    }
}
