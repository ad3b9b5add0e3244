//! Loading and validating a bundle folder: `manifest.json`, `dense.onnx`, `sparse.safetensors`.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use super::{BUNDLE_FORMAT, BUNDLE_VERSION, ConvKind, DenseStage, Manifest, PlanOp, Weights, fnv1a64_hex};

/// Why a bundle could not be loaded. Every variant names the file.
#[derive(Debug, thiserror::Error)]
pub enum BundleError {
    /// A file could not be read.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// A file is malformed or inconsistent with the manifest.
    #[error("{path}: {what}")]
    Invalid {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        what: String,
    },
    /// An occupancy logit threshold that is not a finite number.
    #[error("occupancy logit threshold {0}: must be a finite number")]
    Threshold(f32),
}

/// A loaded, validated bundle.
#[derive(Debug)]
pub struct Bundle {
    /// Folder it was loaded from.
    pub dir: PathBuf,
    /// The manifest.
    pub manifest: Manifest,
    /// Sparse weights.
    pub weights: Weights,
    /// The dense stage.
    pub dense: DenseStage,
    /// Memory the buffers sized by a scene may take (default: half the machine's memory).
    pub budget: crate::MemoryBudget,
}

/// What a register holds, for plan validation.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Slot {
    Sparse(usize),
    Dense(usize),
}

impl Bundle {
    /// Overrides the manifest's occupancy logit threshold for this run: a site is kept where its
    /// occupancy logit is greater than `threshold` (0 is probability 0.5; higher keeps fewer).
    /// The bundle on disk is not changed. A non-finite threshold is refused and nothing changes.
    pub fn set_occupancy_threshold(&mut self, threshold: f32) -> Result<(), BundleError> {
        if !threshold.is_finite() {
            return Err(BundleError::Threshold(threshold));
        }
        self.manifest.occupancy_logit_threshold = threshold;
        Ok(())
    }

    /// Loads `dir`, checking the format version, every file's size and checksum, the weights'
    /// shapes against the plan, and that the dense stage parses.
    pub fn load(dir: &Path) -> Result<Bundle, BundleError> {
        let mpath = dir.join("manifest.json");
        let invalid = |path: &Path, what: String| BundleError::Invalid { path: path.into(), what };
        let bytes = read_regular(&mpath, MAX_MANIFEST_BYTES, None)?;
        let text = String::from_utf8(bytes).map_err(|_| invalid(&mpath, "not UTF-8 text".into()))?;
        let manifest: Manifest =
            serde_json::from_str(&text).map_err(|e| invalid(&mpath, format!("not a bundle manifest: {e}")))?;
        if manifest.format != BUNDLE_FORMAT {
            return Err(invalid(&mpath, format!("format {:?}, expected {BUNDLE_FORMAT:?}", manifest.format)));
        }
        if manifest.version != BUNDLE_VERSION {
            return Err(invalid(&mpath, format!("version {}, this runtime reads version {BUNDLE_VERSION}", manifest.version)));
        }
        if !manifest.occupancy_logit_threshold.is_finite() {
            return Err(invalid(
                &mpath,
                format!("occupancy_logit_threshold {} is not a finite number", manifest.occupancy_logit_threshold),
            ));
        }
        if !(2..=MAX_LEVELS).contains(&manifest.levels) {
            return Err(invalid(&mpath, format!("levels {}: a bundle has 2 to {MAX_LEVELS}", manifest.levels)));
        }
        let mut files = HashMap::new();
        for f in &manifest.files {
            // Only the format's own files, as plain names inside the folder: never a path.
            if !BUNDLE_FILES.contains(&f.name.as_str()) {
                return Err(invalid(
                    &mpath,
                    format!("file entry {:?}: a bundle holds only {}", f.name, BUNDLE_FILES.join(" and ")),
                ));
            }
            if files.contains_key(&f.name) {
                return Err(invalid(&mpath, format!("file entry {:?} appears twice", f.name)));
            }
            let p = dir.join(&f.name);
            let bytes = read_regular(&p, MAX_FILE_BYTES, Some(f.bytes))?;
            let sum = fnv1a64_hex(&bytes);
            if sum != f.fnv1a64 {
                return Err(invalid(&p, format!("checksum {sum} does not match the manifest's {}", f.fnv1a64)));
            }
            files.insert(f.name.clone(), bytes);
        }
        let get = |name: &str| files.get(name).ok_or_else(|| invalid(&mpath, format!("the manifest lists no {name}")));
        let wpath = dir.join("sparse.safetensors");
        let weights = Weights::from_safetensors(get("sparse.safetensors")?).map_err(|e| invalid(&wpath, e))?;
        let dpath = dir.join("dense.onnx");
        let dense =
            DenseStage::parse(get("dense.onnx")?).map_err(|e| invalid(&dpath, format!("not a loadable ONNX model: {e}")))?;
        validate_plan(&manifest, &weights).map_err(|e| invalid(&mpath, format!("plan: {e}")))?;
        Ok(Bundle { dir: dir.into(), manifest, weights, dense, budget: crate::MemoryBudget::default() })
    }
}

/// The files a bundle's manifest may list (besides itself).
pub const BUNDLE_FILES: [&str; 2] = ["dense.onnx", "sparse.safetensors"];
/// Largest manifest read, bytes.
const MAX_MANIFEST_BYTES: u64 = 64 << 20;
/// Largest weights or ONNX file read, bytes.
const MAX_FILE_BYTES: u64 = 2 << 30;
/// Most hierarchy levels a bundle may declare.
const MAX_LEVELS: usize = 8;

/// Reads `path` if it is a regular file (not a symlink, device or folder) of at most `limit`
/// bytes, and of exactly `expect` bytes if given, checked before anything is read.
fn read_regular(path: &Path, limit: u64, expect: Option<u64>) -> Result<Vec<u8>, BundleError> {
    let io = |source| BundleError::Io { path: path.into(), source };
    let invalid = |what: String| BundleError::Invalid { path: path.into(), what };
    let meta = std::fs::symlink_metadata(path).map_err(io)?;
    if !meta.file_type().is_file() {
        return Err(invalid("not a regular file (a bundle's files are plain files inside its folder)".into()));
    }
    if let Some(n) = expect
        && meta.len() != n
    {
        return Err(invalid(format!("{} bytes, the manifest says {n}", meta.len())));
    }
    if meta.len() > limit {
        return Err(invalid(format!("{} bytes, more than the {limit} a bundle file may have", meta.len())));
    }
    use std::io::Read;
    let mut bytes = Vec::with_capacity(meta.len() as usize);
    std::fs::File::open(path).map_err(io)?.take(limit + 1).read_to_end(&mut bytes).map_err(io)?;
    if let Some(n) = expect
        && bytes.len() as u64 != n
    {
        return Err(invalid(format!("{} bytes read, the manifest says {n}", bytes.len())));
    }
    Ok(bytes)
}

/// Follows the channel counts through the plan and checks every weight shape.
pub fn validate_plan(m: &Manifest, w: &Weights) -> Result<(), String> {
    let mut regs: HashMap<&str, Slot> = HashMap::new();
    let (mut levels, mut surface) = (Vec::new(), false);
    let shape = |name: &str| {
        w.get(name).map(|(s, _)| s.to_vec()).ok_or_else(|| format!("tensor {name:?} is missing from sparse.safetensors"))
    };
    for (i, op) in m.plan.iter().enumerate() {
        let at = |e: String| format!("op {i} ({op:?}): {e}");
        let sparse = |r: &HashMap<&str, Slot>, name: &str| match r.get(name) {
            Some(Slot::Sparse(c)) => Ok(*c),
            Some(Slot::Dense(_)) => Err(format!("register {name:?} is dense, a sparse one is needed")),
            None => Err(format!("register {name:?} is read before it is written")),
        };
        let dense = |r: &HashMap<&str, Slot>, name: &str| match r.get(name) {
            Some(Slot::Dense(c)) => Ok(*c),
            Some(Slot::Sparse(_)) => Err(format!("register {name:?} is sparse, a dense one is needed")),
            None => Err(format!("register {name:?} is read before it is written")),
        };
        let (out, slot): (Vec<&str>, Vec<Slot>) = match op {
            PlanOp::Stage { .. } => (vec![], vec![]),
            PlanOp::Input { output } => (vec![output], vec![Slot::Sparse(1)]),
            PlanOp::Conv { input, output, kind, weight, bias, .. } => {
                let c = sparse(&regs, input).map_err(at)?;
                let s = shape(weight).map_err(at)?;
                let vol = if *kind == ConvKind::Down { 8 } else { 27 };
                if s.len() != 3 || s[0] != vol || s[1] != c {
                    return Err(at(format!("weight {weight:?} has shape {s:?}, expected [{vol}, {c}, c_out]")));
                }
                if let Some(b) = bias
                    && shape(b).map_err(at)? != vec![s[2]]
                {
                    return Err(at(format!("bias {b:?} must have shape [{}]", s[2])));
                }
                (vec![output], vec![Slot::Sparse(s[2])])
            }
            PlanOp::Affine { input, output, scale, shift, .. } => {
                let c = sparse(&regs, input).map_err(at)?;
                for t in [scale, shift] {
                    if shape(t).map_err(at)? != vec![c] {
                        return Err(at(format!("{t:?} must have shape [{c}]")));
                    }
                }
                (vec![output], vec![Slot::Sparse(c)])
            }
            PlanOp::Add { a, b, output } => {
                let (ca, cb) = (sparse(&regs, a).map_err(at)?, sparse(&regs, b).map_err(at)?);
                if ca != cb {
                    return Err(at(format!("adding {ca} to {cb} channels")));
                }
                (vec![output], vec![Slot::Sparse(ca)])
            }
            PlanOp::Concat { inputs, output } => {
                let c = inputs.iter().map(|r| sparse(&regs, r)).sum::<Result<usize, _>>().map_err(at)?;
                (vec![output], vec![Slot::Sparse(c)])
            }
            PlanOp::Unpool { input, like, output } => {
                sparse(&regs, like).map_err(at)?;
                (vec![output], vec![Slot::Sparse(sparse(&regs, input).map_err(at)?)])
            }
            PlanOp::Expand { input, output } => (vec![output], vec![Slot::Sparse(sparse(&regs, input).map_err(at)?)]),
            PlanOp::Linear { input, output, weight, bias } => {
                let c = sparse(&regs, input).map_err(at)?;
                let s = shape(weight).map_err(at)?;
                if s.len() != 2 || s[0] != c || shape(bias).map_err(at)? != vec![s[1]] {
                    return Err(at(format!("linear {weight:?} {s:?} / {bias:?} do not fit {c} input channels")));
                }
                (vec![output], vec![Slot::Sparse(s[1])])
            }
            PlanOp::ToDense { input, output, free_space, .. } => {
                let extra = if *free_space { super::FREE_SPACE_CHANNELS } else { 0 };
                (vec![output], vec![Slot::Dense(sparse(&regs, input).map_err(at)? + extra)])
            }
            PlanOp::Dense { input, outputs } => {
                let c = dense(&regs, input).map_err(at)?;
                if c != m.dense.input_channels {
                    return Err(at(format!("the dense stage takes {} channels, got {c}", m.dense.input_channels)));
                }
                let [a, b, f] = outputs;
                (vec![a, b, f], vec![Slot::Dense(1), Slot::Dense(1), Slot::Dense(m.dense.feature_channels)])
            }
            PlanOp::Sparsify { logits, inputs, output, .. } => {
                if dense(&regs, logits).map_err(at)? != 1 {
                    return Err(at("logits must have one channel".into()));
                }
                let c = inputs.iter().map(|r| dense(&regs, r)).sum::<Result<usize, _>>().map_err(at)?;
                (vec![output], vec![Slot::Sparse(c)])
            }
            PlanOp::Prune { logits, input, output } => {
                if sparse(&regs, logits).map_err(at)? != 1 {
                    return Err(at("logits must have one channel".into()));
                }
                (vec![output], vec![Slot::Sparse(sparse(&regs, input).map_err(at)?)])
            }
            PlanOp::Skip { input, skip, output } => {
                let c = sparse(&regs, input).map_err(at)? + sparse(&regs, skip).map_err(at)?;
                (vec![output], vec![Slot::Sparse(c)])
            }
            PlanOp::LevelOutput { level, occ, sdf } => {
                if sparse(&regs, occ).map_err(at)? != 1 || sparse(&regs, sdf).map_err(at)? != 1 {
                    return Err(at("level outputs must have one channel".into()));
                }
                levels.push(*level);
                (vec![], vec![])
            }
            PlanOp::SurfaceOutput { sdf } => {
                if sparse(&regs, sdf).map_err(at)? != 1 {
                    return Err(at("the surface output must have one channel".into()));
                }
                surface = true;
                (vec![], vec![])
            }
        };
        for (o, s) in out.into_iter().zip(slot) {
            if regs.insert(o, s).is_some() {
                return Err(format!("op {i}: register {o:?} is written twice"));
            }
        }
    }
    if levels != (1..m.levels).collect::<Vec<_>>() {
        return Err(format!("level outputs {levels:?}, expected 1..{} in order", m.levels));
    }
    if !surface && levels.is_empty() {
        return Err("the plan has no output".into());
    }
    Ok(())
}
