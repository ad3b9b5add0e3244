//! Trained-model bundles: a manifest with the layer plan of the sparse hierarchy, the dense
//! coarse stage as ONNX (run through tract), and the sparse weights in safetensors (batch norm
//! folded, GEMM layout); and the executor that runs a plan on one scene.

mod acceptance;
mod blend;
#[allow(clippy::module_inception)]
mod bundle;
mod chunked;
mod completion;
mod completion_rule;
mod dense_stage;
mod executor;
mod free_space;
mod golden;
mod keep_mask;
mod line_sweep;
mod manifest;
mod program;
mod rotation_ensemble;
mod scene_domain;
mod scene_parts;
mod site_funnel;
mod streamed_tail;
mod weights;

pub use acceptance::{
    ACCEPTANCE_FEATURES, ACCEPTANCE_VERSION, AcceptStats, AcceptanceError, AcceptanceModel, CompletedVoxels, FEATURES, accept,
    precision_threshold,
};
pub use blend::{BlendError, BlendStats, annotate_blended, annotate_blended_with, blend_completion, voxel_ratio};
pub use bundle::{Bundle, BundleError, validate_plan};
pub use chunked::{chunk_layout, complete_volume_chunked};
pub use completion::{
    CompleteError, Completion, RULE_STAGE, SceneInput, SurfaceAreas, annotate_mesh, annotate_mesh_with, complete_volume,
    input_surface_areas, occupancy_probabilities, predicted_volume, scene_input, surface_areas,
};
pub use completion_rule::{
    CompletionRule, CompletionRuleError, DEFAULT_RULE, LINE_DIRECTIONS, MAX_RULE_VOXELS, RULE_BYTES_PER_THREAD_VOXEL,
    RULE_BYTES_PER_VOXEL, RuleKind, RuleRegion, RuleStats,
};
pub use dense_stage::DenseStage;
pub use executor::{ExecuteError, LevelResult, PlanResult, keep_rows};
pub use free_space::{FREE_SPACE_CHANNELS, FreeSpaceGrid};
pub use golden::{Golden, GoldenLevel};
pub use keep_mask::KeepMask;
pub use manifest::{
    BUNDLE_FILES, BUNDLE_FORMAT, BUNDLE_VERSION, ConvKind, DenseInterface, FileEntry, MAX_DENSE_SIZE_MULTIPLE, MAX_LEVELS,
    Manifest, PlanOp, fnv1a64_hex,
};
pub use program::Program;
pub use rotation_ensemble::{TurnEnsemble, VoteStats, complete_turned, turn_volume, turn_voxel};
pub use scene_domain::{
    DomainSignal, FLOOR_MIN_AREA_M2, FLOOR_MIN_SPAN_M, HorizontalSurface, OBJECT_RULE, ROOM_MIN_EXTENT_M,
    ROOM_MIN_MEDIAN_DEPTH_M, SceneDomain, SceneKind,
};
pub use scene_parts::{PART_GAP_M, PartsCompletion, PartsError, complete_parts, split_parts};
pub use site_funnel::{SiteFunnel, StageSites};
pub use streamed_tail::{FinestProbabilities, StreamedTail, TailCounts};
pub use weights::Weights;
