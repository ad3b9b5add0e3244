//! The toolchain's integration tests, one binary (the runtime's are in `runtime/tests`).

mod conformance;
mod data_real;
mod evaluation;
mod onnx_runtimes;
mod sparse_layers;
mod training;
