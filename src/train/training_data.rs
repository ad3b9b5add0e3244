//! The scenes a run trains and validates on: synthetic datasets (`dataset.json` with `train/`
//! and `val/` splits) and real input/target pairs (`input.tsdf` + `target.tsdf`).

use std::path::{Path, PathBuf};
use std::sync::Arc;

use indicatif::ProgressBar;
use rayon::prelude::*;

use super::DataSource;
use crate::data::{SceneGrid, SceneGridError};

/// Why training data could not be loaded.
#[derive(Debug, thiserror::Error)]
pub enum TrainingDataError {
    /// A folder is neither a synthetic dataset nor a scan pair.
    #[error("{0}: neither a synthetic dataset (dataset.json) nor a scan pair (input.tsdf + target.tsdf)")]
    NotData(PathBuf),
    /// A folder could not be listed.
    #[error("{path}: {source}")]
    Io {
        /// The folder.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// A scene failed to load.
    #[error(transparent)]
    Scene(#[from] SceneGridError),
    /// A scene has the wrong voxel size.
    #[error(
        "{dir}: voxel size {found} m, but the configuration trains at {expected} m (regenerate the data with --voxel-size {expected})"
    )]
    VoxelSize {
        /// The scene folder.
        dir: PathBuf,
        /// Its voxel size.
        found: f32,
        /// The configured one.
        expected: f32,
    },
    /// No training scene.
    #[error("no training scenes in {0:?}")]
    Empty(Vec<PathBuf>),
}

/// Loaded scenes.
#[derive(Debug, Default)]
pub struct TrainingData {
    /// Training scenes.
    pub train: Vec<Arc<SceneGrid>>,
    /// Validation scenes (synthetic `val/` splits).
    pub val: Vec<Arc<SceneGrid>>,
    /// Where they came from, one entry per source (saved as the run's `data.json`).
    pub sources: Vec<DataSource>,
}

fn scene_dirs(split: &Path) -> Result<Vec<PathBuf>, TrainingDataError> {
    if !split.is_dir() {
        return Ok(Vec::new());
    }
    let io = |source| TrainingDataError::Io { path: split.into(), source };
    let mut dirs: Vec<PathBuf> = std::fs::read_dir(split)
        .map_err(io)?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.join("target.tsdf").is_file() && p.join("input.tsdf").is_file())
        .collect();
    dirs.sort();
    Ok(dirs)
}

impl TrainingData {
    /// Loads every source; `voxel_size` must match the data.
    pub fn load(sources: &[PathBuf], voxel_size: f32, progress: &ProgressBar) -> Result<TrainingData, TrainingDataError> {
        let (mut train_dirs, mut val_dirs, mut described) = (Vec::new(), Vec::new(), Vec::new());
        for src in sources {
            if src.join("dataset.json").is_file() {
                let (train, val) = (scene_dirs(&src.join("train"))?, scene_dirs(&src.join("val"))?);
                described.push(DataSource::describe(src, "synthetic", &train, &val));
                train_dirs.extend(train);
                val_dirs.extend(val);
            } else if src.join("input.tsdf").is_file() && src.join("target.tsdf").is_file() {
                described.push(DataSource::describe(src, "pair", std::slice::from_ref(src), &[]));
                train_dirs.push(src.clone());
            } else {
                return Err(TrainingDataError::NotData(src.clone()));
            }
        }
        if train_dirs.is_empty() {
            return Err(TrainingDataError::Empty(sources.to_vec()));
        }
        progress.set_length((train_dirs.len() + val_dirs.len()) as u64);
        let load = |dirs: &[PathBuf]| -> Result<Vec<Arc<SceneGrid>>, TrainingDataError> {
            dirs.par_iter()
                .map(|d| {
                    let s = SceneGrid::load(d)?;
                    progress.inc(1);
                    if (s.voxel_size - voxel_size).abs() > 1e-6 {
                        return Err(TrainingDataError::VoxelSize { dir: d.clone(), found: s.voxel_size, expected: voxel_size });
                    }
                    Ok(Arc::new(s))
                })
                .collect()
        };
        Ok(TrainingData { train: load(&train_dirs)?, val: load(&val_dirs)?, sources: described })
    }
}
