//! `sgnn export`: a trained checkpoint → a bundle folder (manifest + layer plan, `dense.onnx`,
//! `sparse.safetensors`), written under a temporary name and renamed into place.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use burn::module::Module;
use burn::store::ModuleRecord;
use burn::tensor::{Bytes, Device};
use sgnn_runtime::bundle::{BUNDLE_FORMAT, BUNDLE_VERSION, DenseInterface, FileEntry, Manifest, fnv1a64_hex, validate_plan};

use super::{DENSE_INPUT, DENSE_OUTPUTS, PlanBuilder, dense_onnx};
use crate::model::Sgnn;
use crate::train::{CheckpointState, TrainConfig, latest_checkpoint};

/// Why exporting failed.
#[derive(Debug, thiserror::Error)]
pub enum ExportError {
    /// File system.
    #[error("{path}: {source}")]
    Io {
        /// The path.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// The checkpoint or run is malformed.
    #[error("{path}: {what}")]
    Invalid {
        /// The file or folder.
        path: PathBuf,
        /// What is wrong.
        what: String,
    },
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> ExportError + '_ {
    move |source| ExportError::Io { path: path.into(), source }
}

/// Loads the model of a run folder (its latest checkpoint) or of a checkpoint folder
/// (`RUN/checkpoints/step-N`), on the plain CPU device (inference mode).
pub fn load_trained(path: &Path) -> Result<(Sgnn, TrainConfig, CheckpointState, PathBuf), ExportError> {
    let invalid = |p: &Path, what: String| ExportError::Invalid { path: p.into(), what };
    let (run, ckpt) = if path.join("latest.json").is_file() {
        let c = latest_checkpoint(path)
            .map_err(|e| invalid(path, e.to_string()))?
            .ok_or_else(|| invalid(path, "no checkpoint".into()))?;
        (path.to_path_buf(), c)
    } else if path.join("model.bpk").is_file() {
        let run = path
            .parent()
            .and_then(Path::parent)
            .ok_or_else(|| invalid(path, "a checkpoint folder must lie in RUN/checkpoints/".into()))?;
        (run.to_path_buf(), path.to_path_buf())
    } else {
        return Err(invalid(path, "neither a run folder (latest.json) nor a checkpoint folder (model.bpk)".into()));
    };
    let cpath = run.join("config.json");
    let text = std::fs::read_to_string(&cpath).map_err(io(&cpath))?;
    let config: TrainConfig =
        serde_json::from_str(&text).map_err(|e| invalid(&cpath, format!("not a training configuration: {e}")))?;
    config.validate().map_err(|what| invalid(&cpath, what))?;
    let spath = ckpt.join("state.json");
    let state: CheckpointState = serde_json::from_slice(&std::fs::read(&spath).map_err(io(&spath))?)
        .map_err(|e| invalid(&spath, format!("malformed: {e}")))?;
    let mpath = ckpt.join("model.bpk");
    let bytes = std::fs::read(&mpath).map_err(io(&mpath))?;
    let record = ModuleRecord::from_bytes(Bytes::from_bytes_vec(bytes)).map_err(|e| invalid(&mpath, e.to_string()))?;
    let model =
        config.model.init(config.seed, &Device::flex()).try_load_record(record).map_err(|e| invalid(&mpath, e.to_string()))?;
    Ok((model, config, state, ckpt))
}

/// Exports `model` (trained with `config`) to the bundle folder `out`, replacing it if present.
/// `extras` are further files (relative path, bytes) written into the folder with it — the
/// training configuration, log and curves, say; they are not part of the manifest and the
/// runtime ignores them.
pub fn export_bundle(
    model: &Sgnn,
    config: &TrainConfig,
    source: BTreeMap<String, serde_json::Value>,
    extras: &[(String, Vec<u8>)],
    out: &Path,
) -> Result<Manifest, ExportError> {
    let model = model.valid();
    let mut b = PlanBuilder::default();
    model.export(&mut b);
    let widths = config.model.encoder_widths();
    let c_coarse = *widths.last().unwrap_or(&config.model.encoder_dim);
    let free_space = if model.uses_free_space() { sgnn_runtime::bundle::FREE_SPACE_CHANNELS } else { 0 };
    let onnx = dense_onnx(model.dense_unet(), c_coarse + free_space, config.model.dense.c_out);
    let invalid = |what: String| ExportError::Invalid { path: out.into(), what };
    let sparse = b.weights.to_safetensors().map_err(invalid)?;
    let entry =
        |name: &str, bytes: &[u8]| FileEntry { name: name.into(), bytes: bytes.len() as u64, fnv1a64: fnv1a64_hex(bytes) };
    let manifest = Manifest {
        format: BUNDLE_FORMAT.into(),
        version: BUNDLE_VERSION,
        voxel_size_m: config.voxel_size,
        truncation_voxels: 3.0,
        axis_order: "xyz".into(),
        levels: config.model.levels,
        encoder_widths: widths,
        refine_dim: config.model.refine_dim,
        occupancy_logit_threshold: 0.0,
        max_sites: 0,
        input_feature: if free_space > 0 {
            "one channel: the fused TSDF in voxel units at voxels with |tsdf| < truncation; the dense stage also takes the \
             known-empty and unobserved shares of each coarse cell"
                .into()
        } else {
            "one channel: the fused TSDF in voxel units at voxels with |tsdf| < truncation".into()
        },
        dense: DenseInterface {
            input: DENSE_INPUT.into(),
            input_channels: c_coarse + free_space,
            outputs: DENSE_OUTPUTS.map(String::from),
            feature_channels: config.model.dense.c_out,
            size_multiple: 4,
        },
        files: vec![entry("dense.onnx", &onnx), entry("sparse.safetensors", &sparse)],
        plan: b.ops,
        source,
        acceptance: None,
    };
    validate_plan(&manifest, &b.weights).map_err(|e| invalid(format!("exported plan is inconsistent: {e}")))?;
    let parent = out.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
    std::fs::create_dir_all(parent).map_err(io(parent))?;
    if out.file_name().is_none() {
        return Err(invalid(format!("{}: not a folder name for a bundle", out.display())));
    }
    let tmp = sgnn_runtime::temporary_dir(out).map_err(io(out))?;
    let result = (|| {
        let json = serde_json::to_string_pretty(&manifest).map_err(|e| invalid(e.to_string()))?;
        let files = [("dense.onnx", &onnx[..]), ("sparse.safetensors", &sparse[..]), ("manifest.json", json.as_bytes())];
        for (f, bytes) in files.into_iter().chain(extras.iter().map(|(f, b)| (f.as_str(), &b[..]))) {
            let p = tmp.join(f);
            if Path::new(f).is_absolute() || f.split('/').any(|c| c == "..") {
                return Err(invalid(format!("extra file {f:?} must be a relative path inside the bundle")));
            }
            if let Some(d) = p.parent() {
                std::fs::create_dir_all(d).map_err(io(d))?;
            }
            std::fs::write(&p, bytes).map_err(io(&p))?;
        }
        // One atomic exchange on Linux: there is no moment without a complete bundle at `out`.
        sgnn_runtime::replace_dir(&tmp, out).map_err(io(out))
    })();
    if result.is_err() {
        let _ = std::fs::remove_dir_all(&tmp);
    }
    result?;
    Ok(manifest)
}
