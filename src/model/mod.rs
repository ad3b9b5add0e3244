//! The SG-NN model in burn: sparse encoder, dense coarse U-Net, refinement levels and surface
//! prediction, with the sparse layers running on the runtime's kernels.

mod blocks;
mod dense_unet;
mod encoder;
mod refinement;
mod scene_prediction;
mod sgnn;

pub use blocks::{Fcn, ResBlock};
pub use dense_unet::{DenseLayer, DenseOutput, DenseUnet, DenseUnetConfig, DenseUpLayer};
pub use encoder::{EncoderScale, SparseEncoder};
pub use refinement::{Refinement, RefinementOutput, SurfacePrediction};
pub use sgnn::{LEVELS, LevelOutput, Sgnn, SgnnConfig, SgnnInput, SgnnOutput};
