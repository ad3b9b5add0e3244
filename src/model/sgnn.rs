//! The SG-NN network: sparse encoder → dense coarse U-Net → sparsify → refinement levels →
//! surface prediction (`../shared/reference/sgnn-reference.md` §3).

use std::sync::Arc;

use burn::module::Module;
use burn::tensor::{Device, Tensor, TensorData};
use sgnn_runtime::SplitMix64;
use sgnn_runtime::bundle::{FREE_SPACE_CHANNELS, FreeSpaceGrid, PlanOp, keep_rows};
use sgnn_runtime::sparse::{Coord, CoordError, CoordSet, KernelMapCache};

use super::{DenseOutput, DenseUnet, DenseUnetConfig, Refinement, SparseEncoder, SurfacePrediction};
use crate::export::PlanBuilder;
use crate::sparse::SparseTensor;

/// The hierarchy levels a network (and its training crops) may have.
pub const LEVELS: std::ops::RangeInclusive<usize> = 2..=6;

/// The network's configuration. Defaults reproduce the paper's network (643,735 parameters in
/// the reference count; this implementation also counts the batch-norm affine parameters the
/// same way).
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SgnnConfig {
    /// Hierarchy levels `L` (≥ 2): occupancy at `1/2^(L−1)` (dense) … 1/1. Default 4.
    pub levels: usize,
    /// Base encoder width; scale `k` has `⌊dim · (1 + k/(L−2))⌋` channels (8, 12, 16). Default 8.
    pub encoder_dim: usize,
    /// The dense U-Net's widths.
    pub dense: DenseUnetConfig,
    /// Width of the refinement features and of every FCN scale. Default 16.
    pub refine_dim: usize,
    /// Scales of each FCN. Default 3.
    pub fcn_scales: usize,
    /// Predict occupancy only (no surface-prediction stage; an ablation). Default false.
    pub occupancy_only: bool,
    /// At most this many sites survive pruning per level and batch (the highest logits win);
    /// a guard against an untrained level that predicts everything occupied. Default 400 000.
    pub max_sites: usize,
    /// Feed the dense stage the input's free-space evidence: per coarse cell the share of its
    /// voxels the scan saw as empty and the share it never observed
    /// ([`sgnn_runtime::bundle::FreeSpaceGrid`], two extra input channels), so the network can
    /// tell carved free space from space nobody looked at. Default false (the paper's network).
    pub free_space_input: bool,
}

impl Default for SgnnConfig {
    fn default() -> Self {
        SgnnConfig {
            levels: 4,
            encoder_dim: 8,
            dense: DenseUnetConfig::default(),
            refine_dim: 16,
            fcn_scales: 3,
            occupancy_only: false,
            max_sites: 400_000,
            free_space_input: false,
        }
    }
}

impl SgnnConfig {
    /// The encoder widths per scale.
    pub fn encoder_widths(&self) -> Vec<usize> {
        let l = self.levels;
        (0..l - 1)
            .map(
                |k| if l > 2 { (self.encoder_dim as f64 * (1.0 + k as f64 / (l - 2) as f64)) as usize } else { self.encoder_dim },
            )
            .collect()
    }

    /// Checks the configuration.
    pub fn validate(&self) -> Result<(), String> {
        if !LEVELS.contains(&self.levels) {
            return Err(format!("levels must be {LEVELS:?} (got {})", self.levels));
        }
        if self.encoder_dim == 0 || self.refine_dim == 0 || self.fcn_scales == 0 || self.dense.c_out == 0 {
            return Err("widths and fcn_scales must be positive".into());
        }
        Ok(())
    }

    /// The network; all weights from `seed` (sparse layers from our generator, dense layers
    /// from burn's generator seeded with it).
    pub fn init(&self, seed: u64, device: &Device) -> Sgnn {
        device.seed(seed);
        let mut rng = SplitMix64::new(seed ^ 0x5_6E_4E);
        let widths = self.encoder_widths();
        let c_coarse = *widths.last().unwrap_or(&self.encoder_dim);
        let encoder = SparseEncoder::new(1, &widths, &mut rng, device);
        let free_space = if self.free_space_input { FREE_SPACE_CHANNELS } else { 0 };
        let dense = self.dense.init(c_coarse + free_space, device);
        let planes = vec![self.refine_dim; self.fcn_scales];
        let refinements = (1..self.levels)
            .map(|h| {
                let c_feat_in = if h == 1 { self.dense.c_out } else { self.refine_dim };
                let skip = if h == 1 { c_coarse } else { widths[self.levels - h] };
                Refinement::new(2 + c_feat_in + skip, &planes, self.refine_dim, &mut rng, device)
            })
            .collect();
        let surface =
            (!self.occupancy_only).then(|| SurfacePrediction::new(2 + self.refine_dim + widths[0], &planes, &mut rng, device));
        Sgnn { encoder, dense, refinements, surface, levels: self.levels, max_sites: self.max_sites, free_space }
    }
}

/// The network.
///
/// # Shapes
/// * input: sites at 1/1 with one feature (the input TSDF, voxel units, `|sdf| < τ`), crop size
///   `dims` (multiples of `4·2^(L−1)`), and the free-space shares `[B, 2, X, Y, Z]` on the dense
///   grid (`dims / 2^(L−1)`; used only with [`SgnnConfig::free_space_input`]);
/// * output: see [`SgnnOutput`].
#[derive(Module, Debug)]
pub struct Sgnn {
    encoder: SparseEncoder,
    dense: DenseUnet,
    refinements: Vec<Refinement>,
    surface: Option<SurfacePrediction>,
    levels: usize,
    max_sites: usize,
    /// Free-space channels appended to the dense stage's input (0 or 2).
    free_space: usize,
}

/// The network's input: the sparse TSDF band and the free-space shares on the dense grid.
#[derive(Clone, Debug)]
pub struct SgnnInput {
    /// Sites at 1/1 with their TSDF value `[n, 1]`.
    pub sites: SparseTensor,
    /// `[B, 2, X, Y, Z]`: known-empty and unobserved shares per dense cell.
    pub free_space: Tensor<5>,
}

/// A sparse level's prediction on its candidate sites.
#[derive(Clone, Debug)]
pub struct LevelOutput {
    /// Candidate sites (all children of the previous level's kept sites), stride `2^(L−1−h)`.
    pub set: Arc<CoordSet>,
    /// Occupancy logits `[n, 1]`.
    pub occ: Tensor<2>,
    /// Distances `[n, 1]` (level-0 voxel units).
    pub sdf: Tensor<2>,
}

/// Everything the network predicts (what the losses need).
#[derive(Clone, Debug)]
pub struct SgnnOutput {
    /// Level 0: the dense coarse prediction over the whole crop.
    pub dense: DenseOutput,
    /// Levels 1 … L−1 that ran (a level is skipped when its weight is 0 or nothing survived).
    pub levels: Vec<LevelOutput>,
    /// Final distances at full resolution, on the sites level L−1 kept.
    pub surface: Option<(Arc<CoordSet>, Tensor<2>)>,
}

fn values(t: &Tensor<2>) -> Vec<f32> {
    t.clone().into_data().convert::<f32>().try_into_vec::<f32>().unwrap_or_default()
}

/// Counts the elements of parameters that require gradients (not batch-norm running statistics).
struct TrainableCounter(usize);

impl burn::module::ModuleVisitor for TrainableCounter {
    fn visit_float<const D: usize>(&mut self, param: &burn::module::Param<Tensor<D>>) {
        let t = param.val();
        if t.is_require_grad() {
            self.0 += t.dims().iter().product::<usize>();
        }
    }
}

impl Sgnn {
    /// Trainable parameters (weights, biases, batch-norm scales and shifts; not the running
    /// statistics, which [`Module::num_params`] also counts). Meaningful on an autodiff device,
    /// where trainable tensors require gradients; the paper's default network has 643,735.
    pub fn trainable_parameters(&self) -> usize {
        let mut c = TrainableCounter(0);
        self.visit(&mut c);
        c.0
    }

    /// Hierarchy levels.
    pub fn levels(&self) -> usize {
        self.levels
    }

    /// The rows to keep: logit > 0, at most `max_sites` (highest logits), in row order (the
    /// runtime's [`keep_rows`], shared with inference).
    pub fn keep(&self, logits: &[f32]) -> Vec<u32> {
        keep_rows(logits, 0.0, self.max_sites)
    }

    /// At most this many sites survive pruning per level.
    pub fn max_sites(&self) -> usize {
        self.max_sites
    }

    /// The dense stage (for the ONNX exporter).
    pub fn dense_unet(&self) -> &DenseUnet {
        &self.dense
    }

    /// True if the dense stage takes the free-space channels.
    pub fn uses_free_space(&self) -> bool {
        self.free_space > 0
    }

    /// Appends the whole network to a bundle plan.
    pub fn export(&self, b: &mut PlanBuilder) {
        let l = self.levels;
        let scale = 1u32 << (l - 1);
        b.stage("encoder");
        let x = b.input();
        let (skips, coarse) = self.encoder.export(b, &x);
        b.stage("dense");
        let grid = b.push("to_dense", |output| PlanOp::ToDense {
            input: coarse.clone(),
            output,
            stride: scale,
            free_space: self.uses_free_space(),
        });
        let outputs = b.dense_outputs();
        b.mark(PlanOp::Dense { input: grid, outputs: outputs.clone() });
        let sp = b.push("sparsify", |output| PlanOp::Sparsify {
            logits: outputs[0].clone(),
            inputs: outputs.to_vec(),
            output,
            stride: scale,
        });
        let mut x = b.push("skip.coarse", |output| PlanOp::Skip { input: sp, skip: coarse.clone(), output });
        for (h, r) in self.refinements.iter().enumerate().map(|(i, r)| (i + 1, r)) {
            b.stage(&format!("level{h}"));
            let (cat, occ) = r.export(b, &x, h);
            let kept = b.push(&format!("level{h}.prune"), |output| PlanOp::Prune { logits: occ, input: cat, output });
            let skip = skips[l - 1 - h].clone();
            x = b.push(&format!("level{h}.skip"), |output| PlanOp::Skip { input: kept, skip, output });
        }
        if let Some(s) = &self.surface {
            b.stage("surface");
            s.export(b, &x);
        }
    }

    /// The forward pass over a batch of `batch` crops of `dims` voxels. `run[h]` says whether
    /// level `h` (1 ≤ h < L) runs and `run[L]` whether the surface prediction runs (progressive
    /// growing; a level that does not run stops the hierarchy there).
    ///
    /// # Errors
    /// If sites leave the coordinate range.
    pub fn forward(
        &self,
        input: &SgnnInput,
        batch: usize,
        dims: [usize; 3],
        run: &[bool],
        maps: &KernelMapCache,
    ) -> Result<SgnnOutput, CoordError> {
        self.forward_with_pruning(input, batch, dims, run, maps, &mut |_, logits| self.keep(logits))
    }

    /// [`Sgnn::forward`] with the pruning decision supplied: `prune(h, logits)` returns the rows
    /// of level `h`'s candidates to keep (level 0: cells of the dense grid). Used to hold the
    /// sparse structure fixed, e.g. for finite-difference checks.
    pub fn forward_with_pruning(
        &self,
        input: &SgnnInput,
        batch: usize,
        dims: [usize; 3],
        run: &[bool],
        maps: &KernelMapCache,
        prune: &mut dyn FnMut(usize, &[f32]) -> Vec<u32>,
    ) -> Result<SgnnOutput, CoordError> {
        let l = self.levels;
        let (skips, coarse) = self.encoder.forward(&input.sites, maps);
        let scale = 1usize << (l - 1);
        let cdims = dims.map(|d| d / scale);
        let grid = coarse.to_dense(batch, cdims);
        let grid = if self.uses_free_space() { Tensor::cat(vec![grid, input.free_space.clone()], 1) } else { grid };
        let dense = self.dense.forward(grid);
        let mut out = SgnnOutput { dense, levels: Vec::new(), surface: None };
        if !run.get(1).copied().unwrap_or(false) {
            return Ok(out);
        }
        // Sparsify the dense prediction.
        let occ0 = values(&out.dense.occ.clone().reshape([batch * cdims[0] * cdims[1] * cdims[2], 1]));
        let kept = prune(0, &occ0);
        let sites: Vec<Coord> = kept
            .iter()
            .map(|&cell| {
                let c = cell as usize;
                let z = c % cdims[2];
                let y = (c / cdims[2]) % cdims[1];
                let x = (c / (cdims[2] * cdims[1])) % cdims[0];
                let b = c / (cdims[0] * cdims[1] * cdims[2]);
                Coord::new(b as u32, x as i32, y as i32, z as i32)
            })
            .collect();
        let set = Arc::new(CoordSet::new(sites, scale as u32)?);
        let d = &out.dense;
        let feats = Tensor::cat(vec![d.occ.clone(), d.sdf.clone(), d.features.clone()], 1);
        let mut x = SparseTensor::from_dense(feats, set).concat_skip(&coarse);
        for (h, refinement) in self.refinements.iter().enumerate().map(|(i, r)| (i + 1, r)) {
            if x.is_empty() || !run.get(h).copied().unwrap_or(false) {
                return Ok(out);
            }
            let r = refinement.forward(&x, maps)?;
            let level = LevelOutput { set: r.features.set.clone(), occ: r.occ.clone(), sdf: r.sdf.clone() };
            out.levels.push(level);
            let kept = prune(h, &values(&r.occ));
            let next = r.features.with_features(Tensor::cat(vec![r.features.features.clone(), r.occ, r.sdf], 1));
            let skip = &skips[l - 1 - h];
            x = next.select_rows(&kept).concat_skip(skip);
        }
        if let Some(surface) = &self.surface
            && !x.is_empty()
            && run.get(l).copied().unwrap_or(false)
        {
            let sdf = surface.forward(&x, maps);
            out.surface = Some((x.set.clone(), sdf));
        }
        Ok(out)
    }

    /// The input of a batch: sites, their TSDF values, and one free-space grid per crop (all
    /// of one size).
    ///
    /// # Errors
    /// If sites leave the coordinate range.
    ///
    /// # Panics
    /// If the grids differ in size (a sampler's crops all have one size).
    pub fn input(
        coords: Vec<Coord>,
        sdf: Vec<f32>,
        free_space: &[FreeSpaceGrid],
        device: &Device,
    ) -> Result<SgnnInput, CoordError> {
        let sites = Sgnn::input_tensor(coords, sdf, device)?;
        Ok(SgnnInput::new(sites, free_space, device))
    }

    /// The sparse part of an input: sites and their TSDF values.
    pub fn input_tensor(coords: Vec<Coord>, sdf: Vec<f32>, device: &Device) -> Result<SparseTensor, CoordError> {
        let n = coords.len();
        let set = Arc::new(CoordSet::new(coords, 1)?);
        Ok(SparseTensor::new(set, Tensor::<2>::from_data(TensorData::new(sdf, [n, 1]), device)))
    }
}

impl SgnnInput {
    /// An input from its sparse part and one free-space grid per crop.
    ///
    /// # Panics
    /// If the grids differ in size (a sampler's crops all have one size).
    pub fn new(sites: SparseTensor, free_space: &[FreeSpaceGrid], device: &Device) -> SgnnInput {
        let dims = free_space.first().map_or([0; 3], |g| g.dims);
        let mut data = Vec::with_capacity(free_space.iter().map(|g| g.data.len()).sum());
        for g in free_space {
            assert_eq!(g.dims, dims, "free-space grids of different sizes in one batch");
            data.extend_from_slice(&g.data);
        }
        let shape = [free_space.len(), FREE_SPACE_CHANNELS, dims[0], dims[1], dims[2]];
        let free_space = Tensor::<5>::from_data(TensorData::new(data, shape), device);
        SgnnInput { sites, free_space }
    }
}
