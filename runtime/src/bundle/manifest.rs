//! The bundle manifest (`manifest.json`) and the layer plan of the sparse hierarchy.

use std::collections::BTreeMap;

/// The manifest's `format` value.
pub const BUNDLE_FORMAT: &str = "sgnn-bundle";
/// The manifest version this runtime reads.
pub const BUNDLE_VERSION: u32 = 1;

/// A file of the bundle with its size and checksum.
#[derive(Clone, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FileEntry {
    /// File name inside the bundle folder.
    pub name: String,
    /// Size in bytes.
    pub bytes: u64,
    /// FNV-1a 64 of the content, lowercase hex (integrity, not security).
    pub fnv1a64: String,
}

/// The convolution a [`PlanOp::Conv`] applies.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ConvKind {
    /// Submanifold 3³: output sites = input sites (the kernel map of the input's set).
    Submanifold,
    /// Kernel 2, stride 2: output sites `floor(c/2)` (a new set, with its down map).
    Down,
}

/// One step of the layer plan. Registers hold sparse features (with their site set) or dense
/// grids; every op reads registers written by earlier ops and writes a new one. Tensor names
/// refer to `sparse.safetensors`.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(tag = "op", rename_all = "snake_case", deny_unknown_fields)]
pub enum PlanOp {
    /// Starts a timed stage (encoder, dense, level h, surface).
    Stage {
        /// Stage name.
        name: String,
    },
    /// The input: voxels with `|tsdf| < τ`, one feature (the TSDF, voxel units), at stride 1.
    Input {
        /// Output register.
        output: String,
    },
    /// Sparse convolution `y = x·W (+ b)`, then ReLU if `relu`; weight `[volume, c_in, c_out]`.
    Conv {
        /// Input register.
        input: String,
        /// Output register.
        output: String,
        /// Kind (which kernel map).
        kind: ConvKind,
        /// Weight tensor.
        weight: String,
        /// Bias tensor (a folded batch norm), if any.
        bias: Option<String>,
        /// Fused ReLU.
        relu: bool,
    },
    /// Per-channel `y = x·scale + shift` (a folded batch norm), then ReLU if `relu`.
    Affine {
        /// Input register.
        input: String,
        /// Output register.
        output: String,
        /// `[c]` scale.
        scale: String,
        /// `[c]` shift.
        shift: String,
        /// Fused ReLU.
        relu: bool,
    },
    /// `a + b` on the same sites (residual).
    Add {
        /// First input.
        a: String,
        /// Second input.
        b: String,
        /// Output register.
        output: String,
    },
    /// Channel concatenation on the same sites.
    Concat {
        /// Inputs, in order.
        inputs: Vec<String>,
        /// Output register.
        output: String,
    },
    /// Unpooling: every site of `like`'s set takes its parent's features from `input`.
    Unpool {
        /// Coarse input.
        input: String,
        /// Register whose set is the fine set.
        like: String,
        /// Output register.
        output: String,
    },
    /// Child expansion: each site → its 8 children (row `8r + o`), features copied.
    Expand {
        /// Input register.
        input: String,
        /// Output register.
        output: String,
    },
    /// `y = x·W + b` per site; weight `[c_in, c_out]`, bias `[c_out]`.
    Linear {
        /// Input register.
        input: String,
        /// Output register.
        output: String,
        /// Weight tensor.
        weight: String,
        /// Bias tensor.
        bias: String,
    },
    /// Scatter sparse features into a dense grid at `1/stride` of the padded scene (zeros elsewhere).
    ToDense {
        /// Input register.
        input: String,
        /// Output register (dense).
        output: String,
        /// Tensor stride of the input's set.
        stride: u32,
        /// Append the input's free-space shares ([`super::FreeSpaceGrid`], two channels) after
        /// the features. Absent (false) in bundles from before free-space input.
        #[serde(default, skip_serializing_if = "std::ops::Not::not")]
        free_space: bool,
    },
    /// The dense stage (`dense.onnx`): input `[1, C, X, Y, Z]` → occupancy logits, distances
    /// `[1, 1, X, Y, Z]` and features `[1, F, X, Y, Z]`.
    Dense {
        /// Input register (dense).
        input: String,
        /// Output registers: occupancy, distance, features (dense).
        outputs: [String; 3],
    },
    /// Sparsify the dense prediction: cells with logit > the manifest's occupancy threshold (at most `max_sites`, highest
    /// first) become sites; their features are the channels of `inputs`, concatenated.
    Sparsify {
        /// Dense occupancy logits.
        logits: String,
        /// Dense registers gathered at the kept cells.
        inputs: Vec<String>,
        /// Output register.
        output: String,
        /// Tensor stride of the new set.
        stride: u32,
    },
    /// Keep the rows of `input` whose `logits` > the occupancy threshold (at most `max_sites`, highest first).
    Prune {
        /// One-channel logits on the same sites.
        logits: String,
        /// Input register.
        input: String,
        /// Output register.
        output: String,
    },
    /// Coordinate-matched skip: append `skip`'s features at the identical site (zeros if absent).
    Skip {
        /// Input register.
        input: String,
        /// Skip source.
        skip: String,
        /// Output register.
        output: String,
    },
    /// Marks a level's prediction (level 1 … L−1) on its candidate sites.
    LevelOutput {
        /// Level index.
        level: usize,
        /// Occupancy logits register.
        occ: String,
        /// Distance register.
        sdf: String,
    },
    /// Marks the final distances.
    SurfaceOutput {
        /// Distance register.
        sdf: String,
    },
}

/// The dense stage's interface.
#[derive(Clone, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DenseInterface {
    /// Input name and channels.
    pub input: String,
    /// Input channels.
    pub input_channels: usize,
    /// Output names: occupancy, distance, features.
    pub outputs: [String; 3],
    /// Feature channels.
    pub feature_channels: usize,
    /// Every spatial size must be a multiple of this (the dense U-Net halves twice).
    pub size_multiple: usize,
}

/// `manifest.json`.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Manifest {
    /// Always [`BUNDLE_FORMAT`].
    pub format: String,
    /// [`BUNDLE_VERSION`].
    pub version: u32,
    /// Voxel edge the model was trained at, metres.
    pub voxel_size_m: f32,
    /// Truncation, voxels (input sites have `|tsdf| < truncation`).
    pub truncation_voxels: f32,
    /// Always `"xyz"`, z up, voxel units for distances.
    pub axis_order: String,
    /// Hierarchy levels.
    pub levels: usize,
    /// Encoder widths per scale.
    pub encoder_widths: Vec<usize>,
    /// Refinement feature width.
    pub refine_dim: usize,
    /// Occupancy threshold on the logit, applied by every `Sparsify` and `Prune` (SG-NN and
    /// training: 0, i.e. probability 0.5; `sgnn calibrate` chooses one on validation scenes).
    pub occupancy_logit_threshold: f32,
    /// At most this many sites survive pruning per level (0 = no limit; exported bundles have
    /// none: the training cap is per crop batch, a whole scene is larger).
    pub max_sites: usize,
    /// What the network expects as input.
    pub input_feature: String,
    /// The dense stage.
    pub dense: DenseInterface,
    /// Files with checksums (`dense.onnx`, `sparse.safetensors`).
    pub files: Vec<FileEntry>,
    /// The layer plan.
    pub plan: Vec<PlanOp>,
    /// Provenance (training run, step, config); free-form.
    #[serde(default)]
    pub source: BTreeMap<String, serde_json::Value>,
    /// The calibrated acceptance of completed voxels (`sgnn calibrate --acceptance --apply`),
    /// if fitted: `_CONFIDENCE` and `complete --min-precision` use it. Absent in bundles made
    /// before it existed.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub acceptance: Option<super::AcceptanceModel>,
}

/// FNV-1a 64 of `bytes` as lowercase hex.
pub fn fnv1a64_hex(bytes: &[u8]) -> String {
    let h = bytes.iter().fold(0xcbf2_9ce4_8422_2325u64, |h, &b| (h ^ b as u64).wrapping_mul(0x0000_0100_0000_01b3));
    format!("{h:016x}")
}

/// The files a bundle's manifest may list (besides itself).
pub const BUNDLE_FILES: [&str; 2] = ["dense.onnx", "sparse.safetensors"];
/// Most hierarchy levels a bundle may declare.
pub const MAX_LEVELS: usize = 8;
/// Largest `dense.size_multiple` a bundle may declare (a dense U-Net that halves twice has 4);
/// with [`MAX_LEVELS`] the scene's size multiple stays far inside the coordinate range.
pub const MAX_DENSE_SIZE_MULTIPLE: usize = 64;

impl Manifest {
    /// Parses a manifest's JSON and checks what needs no other file: the format and version, a
    /// finite occupancy threshold, 2 to [`MAX_LEVELS`] levels, and file entries that are the
    /// format's own plain names ([`BUNDLE_FILES`]), each once, and a dense size multiple of 1 to
    /// [`MAX_DENSE_SIZE_MULTIPLE`]. The plan is checked against the
    /// weights by [`super::Program::compile`].
    pub fn parse(text: &str) -> Result<Manifest, String> {
        let m: Manifest = serde_json::from_str(text).map_err(|e| format!("not a bundle manifest: {e}"))?;
        if m.format != BUNDLE_FORMAT {
            return Err(format!("format {:?}, expected {BUNDLE_FORMAT:?}", m.format));
        }
        if m.version != BUNDLE_VERSION {
            return Err(format!("version {}, this runtime reads version {BUNDLE_VERSION}", m.version));
        }
        if !m.occupancy_logit_threshold.is_finite() {
            return Err(format!("occupancy_logit_threshold {} is not a finite number", m.occupancy_logit_threshold));
        }
        if !(2..=MAX_LEVELS).contains(&m.levels) {
            return Err(format!("levels {}: a bundle has 2 to {MAX_LEVELS}", m.levels));
        }
        if !(1..=MAX_DENSE_SIZE_MULTIPLE).contains(&m.dense.size_multiple) {
            return Err(format!(
                "dense.size_multiple {}: a dense stage needs sizes that are multiples of 1 to {MAX_DENSE_SIZE_MULTIPLE}",
                m.dense.size_multiple
            ));
        }
        if let Some(a) = &m.acceptance {
            a.check().map_err(|e| e.to_string())?;
        }
        for (i, f) in m.files.iter().enumerate() {
            // Only the format's own files, as plain names inside the folder: never a path.
            if !BUNDLE_FILES.contains(&f.name.as_str()) {
                return Err(format!("file entry {:?}: a bundle holds only {}", f.name, BUNDLE_FILES.join(" and ")));
            }
            if m.files[..i].iter().any(|g| g.name == f.name) {
                return Err(format!("file entry {:?} appears twice", f.name));
            }
        }
        Ok(m)
    }
}
