//! Training data: input/target TSDF pairs from real scans, synthetic scenes with ground truth,
//! and the crop sampler that feeds training.

mod crop_sampler;
mod mesh_scan;
mod scan_pair;
mod scene_grid;
mod synthetic;

pub use crop_sampler::{Batch, CropConfig, CropSampler, LevelTargets, MAX_CROP_CELLS, MAX_CROP_SIDE, MissingRule, Supervision};
pub use mesh_scan::{MeshScanOptions, scan_mesh};
pub use scan_pair::{PairError, PairOptions, PairReport, ScanPair, make_scan_pair};
pub use scene_grid::{MAX_SCENE_CELLS, SceneGrid, SceneGridError};
pub use synthetic::{GenerateError, GenerateOptions, generate_dataset, split_of, write_preview};
