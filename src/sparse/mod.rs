//! Sparse layers for training: burn glue over the runtime's coordinate sets, kernel maps and
//! convolution kernels (one implementation for training and inference).

mod bn_relu;
mod conv_op;
mod sparse_conv;
mod sparse_tensor;

pub use bn_relu::{BnRelu, batch_norm_scale_shift};
pub use conv_op::{sparse_conv, sparse_conv_of_children, sparse_kernel_seconds};
pub use sparse_conv::{SparseConv, SparseConvConfig, SparseConvKind};
pub use sparse_tensor::{SparseTensor, dense_cell, gather_rows, index_tensor};
