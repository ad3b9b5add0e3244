//! Sparse TSDF fusion: hashed voxel blocks, projective integration, known-state mask.

mod band_kernel;
mod block;
mod block_traversal;
mod fuse_scan;
mod integrator;
mod known_state;
mod plane_factors;
mod tsdf_volume;
mod voxel_grid;

pub use block::{
    BLOCK_SIZE, BLOCK_VOXELS, BandData, Block, ColorData, MAX_BLOCK_COORD, VOXEL_RANGE, block_key, block_of_key, split_voxel,
    voxel_of,
};
pub use fuse_scan::{FuseScanError, FusionReport, fuse_scan, fuse_scan_multi, fuse_scan_multi_within};
pub use integrator::{
    BAND_BYTES, BLOCK_BYTES, COLOR_BYTES, FusionError, FusionParams, IntegrationTimings, Integrator, PreparedFrame,
};
pub use known_state::KnownState;
pub use tsdf_volume::{OutOfRange, TsdfVolume, VolumeStats, VoxelValue};
pub use voxel_grid::VoxelGrid;
