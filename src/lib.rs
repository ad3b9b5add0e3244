//! # sgnn
//!
//! The SG-NN toolchain: training data, the sparse generative model and its self-supervised
//! training in `burn`, export, and evaluation. Everything shared with inference (scan readers,
//! fusion, TSDF files, meshing) lives in [`sgnn_runtime`], re-exported here as [`runtime`].
//!
//! * [`data`]: self-supervised training pairs — an input TSDF fused from a subset of a scan's
//!   frames and a target TSDF fused from all of them, on one grid; synthetic scenes; crops.
//! * [`sparse`]: burn layers over the runtime's sparse kernels (a custom autodiff op).
//! * [`model`]: the SG-NN network.
//! * [`train`]: losses, progressive growing, the training loop, checkpoints.
//! * [`export`]: bundles for the portable runtime.
//! * [`eval`]: the paper's metrics and surface metrics against ground truth.

pub mod data;
pub mod eval;
pub mod export;
pub mod model;
pub mod sparse;
pub mod train;

pub use sgnn_runtime as runtime;
