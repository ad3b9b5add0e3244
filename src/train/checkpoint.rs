//! Atomic checkpoints: `checkpoints/step-NNNNNNN/{model.bpk, optimizer.bpk, state.json}` is
//! written under a temporary name and renamed, then `latest.json` (written atomically) points
//! at it. A process killed at any moment leaves the previous checkpoint intact.

use std::path::{Path, PathBuf};

use burn::module::Module;
use burn::optim::ModuleOptimizer;
use burn::store::ModuleRecord;
use burn::tensor::Bytes;

use crate::model::Sgnn;

/// What a checkpoint holds besides weights and optimizer state.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct CheckpointState {
    /// Iterations completed.
    pub step: usize,
    /// State of the crop-sampling generator after `step` iterations.
    pub rng_state: u64,
    /// Wall seconds of training so far (all sessions).
    pub train_seconds: f64,
}

/// Why a checkpoint could not be written or read.
#[derive(Debug, thiserror::Error)]
pub enum CheckpointError {
    /// File system.
    #[error("{path}: {source}")]
    Io {
        /// The path.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// A record could not be encoded or decoded.
    #[error("{path}: {message}")]
    Record {
        /// The file.
        path: PathBuf,
        /// What burn said.
        message: String,
    },
    /// `state.json` or `latest.json` is malformed.
    #[error("{path}: {message}")]
    Json {
        /// The file.
        path: PathBuf,
        /// The parse error.
        message: String,
    },
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> CheckpointError + '_ {
    move |source| CheckpointError::Io { path: path.into(), source }
}

#[derive(serde::Serialize, serde::Deserialize)]
struct Latest {
    checkpoint: String,
    step: usize,
}

/// Writes a checkpoint of `model`, `optimizer` and `state` into `run/checkpoints/` and points
/// `run/latest.json` at it; keeps the newest `keep` checkpoints.
pub fn save_checkpoint(
    run: &Path,
    model: &Sgnn,
    optimizer: &ModuleOptimizer,
    state: &CheckpointState,
    keep: usize,
) -> Result<PathBuf, CheckpointError> {
    let dir = run.join("checkpoints");
    std::fs::create_dir_all(&dir).map_err(io(&dir))?;
    let name = format!("step-{:07}", state.step);
    let final_dir = dir.join(&name);
    let tmp = sgnn_runtime::temporary_dir(&final_dir).map_err(io(&final_dir))?;
    let record = |path: &Path, r: Result<Bytes, burn::store::RecordError>| -> Result<(), CheckpointError> {
        let bytes = r.map_err(|e| CheckpointError::Record { path: path.into(), message: e.to_string() })?;
        std::fs::write(path, &bytes[..]).map_err(io(path))
    };
    record(&tmp.join("model.bpk"), model.clone().into_record().into_bytes())?;
    record(&tmp.join("optimizer.bpk"), optimizer.into_bytes())?;
    let p = tmp.join("state.json");
    std::fs::write(&p, serde_json::to_string_pretty(state).unwrap_or_default()).map_err(io(&p))?;
    // Synced, then swapped in atomically (a checkpoint of this step written before is replaced
    // without a moment in which neither exists).
    sgnn_runtime::replace_dir(&tmp, &final_dir).map_err(io(&final_dir))?;
    let latest = serde_json::to_string_pretty(&Latest { checkpoint: name.clone(), step: state.step }).unwrap_or_default();
    let p = run.join("latest.json");
    sgnn_runtime::atomic_write_bytes(&p, latest.as_bytes()).map_err(io(&p))?;
    // Prune old checkpoints (never the one just written).
    let mut old: Vec<PathBuf> = std::fs::read_dir(&dir)
        .map_err(io(&dir))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.file_name().is_some_and(|n| n.to_string_lossy().starts_with("step-")) && *p != final_dir)
        .collect();
    old.sort();
    let excess = (old.len() + 1).saturating_sub(keep.max(1));
    for p in old.into_iter().take(excess) {
        std::fs::remove_dir_all(&p).map_err(io(&p))?;
    }
    Ok(final_dir)
}

/// Keeps the model validated at `state.step` as `run/validated/step-N` (`model.bpk`,
/// `state.json`; no optimizer), so that the step to ship can be chosen on the validation split
/// afterwards (`sgnn export RUN/validated/step-N`); written atomically, never pruned.
pub fn save_validated(run: &Path, model: &Sgnn, state: &CheckpointState) -> Result<PathBuf, CheckpointError> {
    let dir = run.join("validated");
    std::fs::create_dir_all(&dir).map_err(io(&dir))?;
    let final_dir = dir.join(format!("step-{:07}", state.step));
    let tmp = sgnn_runtime::temporary_dir(&final_dir).map_err(io(&final_dir))?;
    let p = tmp.join("model.bpk");
    let bytes = model
        .clone()
        .into_record()
        .into_bytes()
        .map_err(|e| CheckpointError::Record { path: p.clone(), message: e.to_string() })?;
    std::fs::write(&p, &bytes[..]).map_err(io(&p))?;
    let p = tmp.join("state.json");
    std::fs::write(&p, serde_json::to_string_pretty(state).unwrap_or_default()).map_err(io(&p))?;
    sgnn_runtime::replace_dir(&tmp, &final_dir).map_err(io(&final_dir))?;
    Ok(final_dir)
}

/// The newest checkpoint of `run`, if any.
pub fn latest_checkpoint(run: &Path) -> Result<Option<PathBuf>, CheckpointError> {
    let p = run.join("latest.json");
    if !p.exists() {
        return Ok(None);
    }
    let text = std::fs::read_to_string(&p).map_err(io(&p))?;
    let latest: Latest =
        serde_json::from_str(&text).map_err(|e| CheckpointError::Json { path: p.clone(), message: e.to_string() })?;
    Ok(Some(run.join("checkpoints").join(latest.checkpoint)))
}

/// The iteration a checkpoint was saved at (its `state.json`).
pub fn checkpoint_step(dir: &Path) -> Result<usize, CheckpointError> {
    let p = dir.join("state.json");
    let bytes = std::fs::read(&p).map_err(io(&p))?;
    let state: CheckpointState =
        serde_json::from_slice(&bytes).map_err(|e| CheckpointError::Json { path: p.clone(), message: e.to_string() })?;
    Ok(state.step)
}

/// Loads a checkpoint into `model` and `optimizer` (built from the run's configuration).
pub fn load_checkpoint(
    dir: &Path,
    model: Sgnn,
    optimizer: ModuleOptimizer,
) -> Result<(Sgnn, ModuleOptimizer, CheckpointState), CheckpointError> {
    let read = |name: &str| -> Result<Vec<u8>, CheckpointError> {
        let p = dir.join(name);
        std::fs::read(&p).map_err(io(&p))
    };
    let rec = |name: &str, e: burn::store::RecordError| CheckpointError::Record { path: dir.join(name), message: e.to_string() };
    let record = ModuleRecord::from_bytes(Bytes::from_bytes_vec(read("model.bpk")?)).map_err(|e| rec("model.bpk", e))?;
    let model = model.try_load_record(record).map_err(|e| rec("model.bpk", e))?;
    let optimizer = optimizer.from_bytes(Bytes::from_bytes_vec(read("optimizer.bpk")?)).map_err(|e| rec("optimizer.bpk", e))?;
    let p = dir.join("state.json");
    let state: CheckpointState = serde_json::from_slice(&read("state.json")?)
        .map_err(|e| CheckpointError::Json { path: p.clone(), message: e.to_string() })?;
    Ok((model, optimizer, state))
}
