//! A sparse feature tensor (sites + feature rows) and the row operations of the SG-NN
//! hierarchy, as burn tensor ops over the runtime's row maps: unpooling, child expansion,
//! coordinate-matched skips, pruning, and conversion to and from dense grids.

use std::sync::Arc;

use burn::tensor::{Device, Int, Tensor, TensorData};
use sgnn_runtime::sparse::{Coord, CoordSet, NONE, RowMap};

/// Sites and their features.
///
/// # Shapes
/// * `features`: `[set.len(), channels]`.
#[derive(Clone, Debug)]
pub struct SparseTensor {
    /// The active sites (shared between tensors of one level, so kernel maps are reused).
    pub set: Arc<CoordSet>,
    /// One row per site, in set order.
    pub features: Tensor<2>,
}

/// An index tensor from row numbers.
pub fn index_tensor(rows: impl IntoIterator<Item = u32>, device: &Device) -> Tensor<1, Int> {
    let v: Vec<i64> = rows.into_iter().map(i64::from).collect();
    let n = v.len();
    Tensor::<1, Int>::from_data(TensorData::new(v, [n]), device)
}

/// `out[r] = x[src(r)]`, zeros where `src(r)` is [`NONE`] (gather through a zero row).
///
/// # Shapes
/// * `x`: `[n_src, c]` → `[sources.len(), c]`.
pub fn gather_rows(x: Tensor<2>, sources: &[u32]) -> Tensor<2> {
    let [n, c] = x.dims();
    let device = x.device();
    if sources.is_empty() {
        return Tensor::zeros([0, c], &device);
    }
    let any_absent = sources.contains(&NONE);
    let (x, pad) = if any_absent { (Tensor::cat(vec![x, Tensor::zeros([1, c], &device)], 0), n as u32) } else { (x, 0) };
    let idx = index_tensor(sources.iter().map(|&s| if s == NONE { pad } else { s }), &device);
    x.select(0, idx)
}

impl SparseTensor {
    /// A tensor on `set`.
    pub fn new(set: Arc<CoordSet>, features: Tensor<2>) -> SparseTensor {
        debug_assert_eq!(features.dims()[0], set.len());
        SparseTensor { set, features }
    }

    /// Feature channels.
    pub fn channels(&self) -> usize {
        self.features.dims()[1]
    }

    /// Number of sites.
    pub fn len(&self) -> usize {
        self.set.len()
    }

    /// True if there are no sites.
    pub fn is_empty(&self) -> bool {
        self.set.is_empty()
    }

    /// The same sites with other features.
    pub fn with_features(&self, features: Tensor<2>) -> SparseTensor {
        SparseTensor::new(self.set.clone(), features)
    }

    /// Unpooling: every site of `fine` takes its parent's features (SCN `UnPooling`).
    ///
    /// # Panics
    /// If a site of `fine` has no parent in this tensor (the fine set must be a refinement).
    pub fn unpool_to(&self, fine: &Arc<CoordSet>) -> SparseTensor {
        let map = RowMap::parents(fine, &self.set).expect("unpool: every fine site needs its parent in the coarse set");
        SparseTensor::new(fine.clone(), gather_rows(self.features.clone(), map.sources()))
    }

    /// SG-NN's generative upsampling: the 8 children of every site, each with a copy of its
    /// parent's features (nearest neighbour). Child `o` of row `r` is row `8r + o`.
    pub fn expand_children(&self) -> Result<SparseTensor, sgnn_runtime::sparse::CoordError> {
        let children = Arc::new(self.set.children()?);
        let map = RowMap::expansion(self.len());
        Ok(SparseTensor::new(children, gather_rows(self.features.clone(), map.sources())))
    }

    /// The sites at `rows` (pruning), with their features.
    pub fn select_rows(&self, rows: &[u32]) -> SparseTensor {
        let set = Arc::new(self.set.select(rows));
        SparseTensor::new(set, gather_rows(self.features.clone(), rows))
    }

    /// Coordinate-matched skip join (`concat_skip`): every site keeps its features and appends
    /// `skip`'s features at the identical site, or zeros where `skip` has none.
    pub fn concat_skip(&self, skip: &SparseTensor) -> SparseTensor {
        let map = RowMap::matching(&self.set, &skip.set);
        let joined = gather_rows(skip.features.clone(), map.sources());
        self.with_features(Tensor::cat(vec![self.features.clone(), joined], 1))
    }

    /// Scatter into a dense `[batch, channels, X, Y, Z]` grid (zeros at inactive cells); sites
    /// must lie in `[0, dims)`.
    ///
    /// # Panics
    /// If a site lies outside the grid or its batch index is ≥ `batch`.
    pub fn to_dense(&self, batch: usize, dims: [usize; 3]) -> Tensor<5> {
        let c = self.channels();
        let cells = batch * dims[0] * dims[1] * dims[2];
        let mut sources = vec![NONE; cells];
        for (row, &s) in self.set.coords().iter().enumerate() {
            let cell = dense_cell(s, batch, dims).expect("to_dense: site outside the dense grid");
            sources[cell] = row as u32;
        }
        gather_rows(self.features.clone(), &sources).reshape([batch, dims[0], dims[1], dims[2], c]).permute([0, 4, 1, 2, 3])
    }

    /// The features of a dense `[batch, channels, X, Y, Z]` grid at `set`'s sites.
    ///
    /// # Panics
    /// If a site lies outside the grid.
    pub fn from_dense(dense: Tensor<5>, set: Arc<CoordSet>) -> SparseTensor {
        let [b, c, x, y, z] = dense.dims();
        let rows: Vec<u32> = set
            .coords()
            .iter()
            .map(|&s| dense_cell(s, b, [x, y, z]).expect("from_dense: site outside the dense grid") as u32)
            .collect();
        let flat = dense.permute([0, 2, 3, 4, 1]).reshape([b * x * y * z, c]);
        SparseTensor::new(set, gather_rows(flat, &rows))
    }
}

/// The flat cell index `((b·X + x)·Y + y)·Z + z` of a site in a dense grid, if inside.
pub fn dense_cell(c: Coord, batch: usize, dims: [usize; 3]) -> Option<usize> {
    let inside = (c.batch as usize) < batch
        && c.x >= 0
        && c.y >= 0
        && c.z >= 0
        && (c.x as usize) < dims[0]
        && (c.y as usize) < dims[1]
        && (c.z as usize) < dims[2];
    inside.then(|| ((c.batch as usize * dims[0] + c.x as usize) * dims[1] + c.y as usize) * dims[2] + c.z as usize)
}
