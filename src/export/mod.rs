//! Export: a trained model → a bundle the portable runtime loads (layer plan, ONNX dense stage,
//! sparse weights with batch norm folded).

mod export_bundle;
mod onnx_dense;
mod plan_builder;

pub use export_bundle::{ExportError, export_bundle, load_trained};
pub use onnx_dense::{DENSE_INPUT, DENSE_OUTPUTS, dense_onnx};
pub use plan_builder::PlanBuilder;
