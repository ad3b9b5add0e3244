//! # sgnn-runtime
//!
//! The portable half of the SG-NN toolchain: everything that training and inference share,
//! with no `burn` dependency.
//!
//! * [`bundle`]: trained-model bundles (layer plan, ONNX dense stage, sparse weights) and
//!   their executor.
//! * [`scan`]: RGB-D scan readers (this project's layout, 7-Scenes/3DMatch, TUM RGB-D, ScanNet),
//!   depth images, frame subsets.
//! * [`fusion`]: TSDF fusion (point-to-plane by default, projective on request) into a sparse
//!   volume of hashed 8³ blocks, with the
//!   known-state mask (known empty / near surface / unobserved) that self-supervision needs.
//! * [`tsdf`]: the versioned `.tsdf` file format.
//! * [`mesh`]: marching cubes over the sparse volume, GLB (metres, +Y up) and PLY output.
//! * [`sparse`]: coordinate sets, cached kernel maps, gather-GEMM-scatter sparse convolution
//!   (forward and both gradients) and the other sparse layers.
//! * [`scene`]: analytic scenes with exact depth rendering and signed distance, procedural
//!   rooms, mesh scenes, trajectories, exact ground truth and a depth-sensor model (tests, demo,
//!   synthetic data).
//! * [`geometry`]: the conventions — camera-to-world poses in metres, pinhole intrinsics,
//!   up alignment.
//!
//! Conventions, stated once: world and grid coordinates are metres, right-handed; poses map
//! camera to world with OpenCV camera axes (x right, y down, z forward); the grid is z-up after
//! the optional up alignment; voxel `(i, j, k)` has its centre at `(i, j, k)·voxel_size`;
//! distances inside volumes and files are in voxel units.

pub mod bundle;
pub mod fusion;
pub mod geometry;
pub mod mesh;
pub mod scan;
pub mod scene;
pub mod sparse;
pub mod tsdf;

mod atomic_write;
mod error_chain;
mod memory_budget;
mod rng;

pub use atomic_write::{
    AtomicWriteError, atomic_write, atomic_write_bytes, replace_dir, sync_dir_tree, sync_parent, temporary_dir, temporary_path,
};
pub use error_chain::error_chain;
pub use memory_budget::{BudgetError, MemoryBudget};
pub use rng::SplitMix64;
