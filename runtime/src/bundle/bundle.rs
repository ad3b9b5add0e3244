//! Loading and validating a bundle folder: `manifest.json`, `dense.onnx`, `sparse.safetensors`.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use super::{DenseStage, Manifest, Program, Weights, fnv1a64_hex};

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
    /// The plan, compiled and checked at load: what the executor runs.
    pub(super) program: Program,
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
        let manifest = Manifest::parse(&text).map_err(|what| invalid(&mpath, what))?;
        let mut files = HashMap::new();
        for f in &manifest.files {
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
        let program = Program::compile(&manifest, &weights).map_err(|e| invalid(&mpath, format!("plan: {e}")))?;
        Ok(Bundle { dir: dir.into(), manifest, weights, dense, budget: crate::MemoryBudget::default(), program })
    }
}

/// Largest manifest read, bytes.
const MAX_MANIFEST_BYTES: u64 = 64 << 20;
/// Largest weights or ONNX file read, bytes.
const MAX_FILE_BYTES: u64 = 2 << 30;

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

/// Compiles the plan against the weights ([`Program::compile`]): the one check of a plan.
pub fn validate_plan(m: &Manifest, w: &Weights) -> Result<(), String> {
    Program::compile(m, w).map(|_| ())
}
