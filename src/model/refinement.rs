//! A refinement level (SG-NN `Refinement`): sparse features at one scale → a sparse U-Net →
//! every site's 8 children one scale finer → occupancy and distance heads.

use burn::module::Module;
use burn::nn::{Linear, LinearConfig};
use burn::tensor::{Device, Tensor};
use sgnn_runtime::SplitMix64;
use sgnn_runtime::sparse::KernelMapCache;

use super::Fcn;
use sgnn_runtime::bundle::PlanOp;

use crate::export::PlanBuilder;
use crate::sparse::{BnRelu, SparseConv, SparseConvConfig, SparseTensor};

/// One refinement level.
///
/// Layers: submanifold `c_in → planes[0]`, [`Fcn`] (`→ Σ planes`), BN-ReLU, child expansion
/// (each child copies its parent's features), submanifold `Σ planes → c_feat` on the children,
/// BN-ReLU (the level's features `F`), `Linear c_feat → 1` heads (with bias) for the occupancy
/// logit and the distance.
///
/// # Shapes
/// * `[n, c_in]` at stride `s` → children `[8n, c_feat]` at stride `s/2`, heads `[8n, 1]`.
#[derive(Module, Debug)]
pub struct Refinement {
    conv_in: SparseConv,
    fcn: Fcn,
    bnr: BnRelu,
    conv_up: SparseConv,
    bnr_up: BnRelu,
    occ: Linear,
    sdf: Linear,
}

/// A refinement level's outputs on all children of its input sites.
#[derive(Clone, Debug)]
pub struct RefinementOutput {
    /// The children with their features `F` `[8n, c_feat]`.
    pub features: SparseTensor,
    /// Occupancy logits `[8n, 1]`.
    pub occ: Tensor<2>,
    /// Distances `[8n, 1]` (level-0 voxel units).
    pub sdf: Tensor<2>,
}

impl Refinement {
    /// A level on `c_in` input channels with FCN `planes` and `c_feat` output features.
    pub fn new(c_in: usize, planes: &[usize], c_feat: usize, rng: &mut SplitMix64, device: &Device) -> Refinement {
        let fcn = Fcn::new(planes, rng, device);
        let c_mid = fcn.out_channels();
        Refinement {
            conv_in: SparseConvConfig::submanifold(c_in, planes[0]).init(rng, device),
            fcn,
            bnr: BnRelu::new(c_mid, device),
            conv_up: SparseConvConfig::submanifold(c_mid, c_feat).init(rng, device),
            bnr_up: BnRelu::new(c_feat, device),
            occ: LinearConfig::new(c_feat, 1).init(device),
            sdf: LinearConfig::new(c_feat, 1).init(device),
        }
    }

    /// Appends the level to a bundle plan; returns the next level's features `[F, occ, sdf]`
    /// on all children and the occupancy register.
    pub fn export(&self, b: &mut PlanBuilder, x: &str, level: usize) -> (String, String) {
        let n = format!("level{level}");
        let a = b.conv(x, &self.conv_in, None, &format!("{n}.conv_in"));
        let f = self.fcn.export(b, &a, &format!("{n}.fcn"));
        let g = b.affine(&f, &self.bnr, &format!("{n}.bnr"));
        let ch = b.push(&format!("{n}.expand"), |output| PlanOp::Expand { input: g, output });
        let h = b.conv(&ch, &self.conv_up, Some(&self.bnr_up), &format!("{n}.conv_up"));
        let occ = b.linear(&h, &self.occ, &format!("{n}.occ"));
        let sdf = b.linear(&h, &self.sdf, &format!("{n}.sdf"));
        b.mark(PlanOp::LevelOutput { level, occ: occ.clone(), sdf: sdf.clone() });
        let cat = b.push(&format!("{n}.cat"), |output| PlanOp::Concat { inputs: vec![h, occ.clone(), sdf], output });
        (cat, occ)
    }

    /// Applies the level.
    ///
    /// # Errors
    /// If children leave the coordinate range.
    pub fn forward(&self, x: &SparseTensor, maps: &KernelMapCache) -> Result<RefinementOutput, sgnn_runtime::sparse::CoordError> {
        let y = self.bnr.forward(&self.fcn.forward(&self.conv_in.forward(x, maps), maps));
        // The expansion and the convolution after it, computed on the parents.
        let f = self.bnr_up.forward(&self.conv_up.forward_children(&y, maps)?);
        let occ = self.occ.forward(f.features.clone());
        let sdf = self.sdf.forward(f.features.clone());
        Ok(RefinementOutput { features: f, occ, sdf })
    }
}

/// The surface prediction at full resolution (SG-NN `SurfacePrediction`): submanifold
/// `c_in → planes[0]`, [`Fcn`], BN-ReLU, `Linear Σ planes → 1` = the final distance.
///
/// # Shapes
/// * `[n, c_in]` → `[n, 1]`.
#[derive(Module, Debug)]
pub struct SurfacePrediction {
    conv_in: SparseConv,
    fcn: Fcn,
    bnr: BnRelu,
    head: Linear,
}

impl SurfacePrediction {
    /// The stage on `c_in` input channels.
    pub fn new(c_in: usize, planes: &[usize], rng: &mut SplitMix64, device: &Device) -> SurfacePrediction {
        let fcn = Fcn::new(planes, rng, device);
        let c_mid = fcn.out_channels();
        SurfacePrediction {
            conv_in: SparseConvConfig::submanifold(c_in, planes[0]).init(rng, device),
            fcn,
            bnr: BnRelu::new(c_mid, device),
            head: LinearConfig::new(c_mid, 1).init(device),
        }
    }

    /// Appends the stage to a bundle plan.
    pub fn export(&self, b: &mut PlanBuilder, x: &str) {
        let a = b.conv(x, &self.conv_in, None, "surface.conv_in");
        let f = self.fcn.export(b, &a, "surface.fcn");
        let g = b.affine(&f, &self.bnr, "surface.bnr");
        let sdf = b.linear(&g, &self.head, "surface.head");
        b.mark(PlanOp::SurfaceOutput { sdf });
    }

    /// The final distances at `x`'s sites.
    pub fn forward(&self, x: &SparseTensor, maps: &KernelMapCache) -> Tensor<2> {
        let y = self.bnr.forward(&self.fcn.forward(&self.conv_in.forward(x, maps), maps));
        self.head.forward(y.features)
    }
}
