//! Evaluation: the paper's ℓ1 metrics, surface metrics against ground truth, invented surface and
//! agreement with the scans, per-scene results and summary tables.

mod acceptance_fit;
mod calibration;
mod distance_metrics;
mod evaluation;
mod invention_metrics;
mod poisson_baseline;
mod surface_metrics;

pub use acceptance_fit::{
    AcceptanceData, ConfidenceCheck, ConfidenceMetrics, FittedAcceptance, LABEL_VOXELS, VertexConfidence, auroc, ece, fit,
    fit_on_scenes, keep_min_precision, label, scene_samples, score_confidence,
};
pub use calibration::{CalibrateError, Calibration, Objective, ThresholdResult, calibrate, calibration_table, threshold_result};
pub use distance_metrics::{DistanceMetrics, Reference, distance_metrics, unsigned_distance};
pub use evaluation::{Completer, EvalError, SceneData, SceneEval, evaluate_scene, summary_table};
pub use invention_metrics::{
    Facing, InventionMetrics, Region, RegionRecall, RegionShare, ScanAgreement, VoxelAgreement, invention_metrics,
    scan_agreement, voxel_agreement,
};
pub use poisson_baseline::{DEFAULT_POISSON_TRIMS, PoissonBaseline, PoissonVariant, trim_by_density, trim_name};
pub use surface_metrics::{MAX_DISTANCE_VOXELS, SurfaceMetrics, surface_metrics};
