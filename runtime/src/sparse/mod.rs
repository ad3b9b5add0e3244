//! Sparse tensors: coordinate sets, precomputed kernel maps, and the sparse convolution kernels
//! (forward and both gradients) that training and inference share.
//!
//! Conventions: a site is a [`Coord`] `(batch, x, y, z)` in the index units of its level; a
//! [`CoordSet`] records its tensor stride (1 at full resolution, 2 after one strided conv, …).
//! Features are row-major `[rows × channels]` `f32` matrices, one row per site in set order.
//! Kernel offsets are enumerated x-major: offset `(dx, dy, dz)` of a kernel of size `K` with
//! radius `r = K / 2` has index `((dx + r)·K + (dy + r))·K + (dz + r)`; a dense `[N, C, X, Y, Z]`
//! convolution weight `w[co][ci][kx][ky][kz]` is our `W[k][ci][co]`.

mod batch_norm;
mod children_conv;
mod conv;
mod coord;
mod coord_set;
mod dense_grid;
mod kernel_map;
mod linear;
mod map_cache;
mod row_kernel;
mod rows;

pub use batch_norm::BatchNorm;
pub use children_conv::{conv_forward_of_children, conv_input_grad_of_children, conv_weight_grad_of_children};
pub use conv::{ConvGrads, ConvWeights, SparseConvError, conv_backward, conv_forward, conv_input_grad, conv_weight_grad};
pub use coord::{BATCH_BITS, COORD_MAX, COORD_MIN, Coord, CoordError, MAX_BATCH, sort_for_locality};
pub use coord_set::CoordSet;
pub use dense_grid::{DenseGrid, DenseGridError};
pub use kernel_map::{KernelMap, MapKind, NONE};
pub use linear::{Linear, LinearError};
pub use map_cache::{CacheStats, KernelMapCache, MapKey};
pub use rows::{RowMap, concat_skip, concat_skip_backward, gather_rows, scatter_add_rows};
