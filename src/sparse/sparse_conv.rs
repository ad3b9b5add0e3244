//! Sparse convolution layers (submanifold 3³ and strided 2³) as burn modules over the
//! runtime's kernel maps.

use std::sync::Arc;

use burn::module::{Module, Param};
use burn::tensor::{Device, Tensor, TensorData};
use sgnn_runtime::SplitMix64;
use sgnn_runtime::sparse::{CoordError, KernelMapCache};

use super::{SparseTensor, sparse_conv, sparse_conv_of_children};

/// What a [`SparseConv`] connects.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum SparseConvKind {
    /// Submanifold convolution with a 3³ kernel: output sites = input sites (SCN `SubmanifoldConvolution`).
    Submanifold,
    /// Kernel 2, stride 2: output site `floor(c / 2)`, active iff any child is (SCN `Convolution(2, 2)`).
    Down,
}

/// Configuration of a [`SparseConv`].
#[derive(Clone, Copy, Debug)]
pub struct SparseConvConfig {
    /// Input channels.
    pub c_in: usize,
    /// Output channels.
    pub c_out: usize,
    /// Kind of convolution.
    pub kind: SparseConvKind,
}

/// A sparse convolution without bias (SG-NN's convolutions have none).
///
/// Weights are initialised `N(0, 2 / (c_in · volume))` (SCN's initialisation).
///
/// # Shapes
/// * `weight`: `[volume, c_in, c_out]` (27 offsets x-major for submanifold, 8 children for down);
/// * input features `[n_in, c_in]` → output features `[n_out, c_out]`.
#[derive(Module, Debug)]
pub struct SparseConv {
    /// `[volume, c_in, c_out]`.
    pub weight: Param<Tensor<3>>,
    /// 0 = submanifold 3³, 1 = down 2³.
    pub kind: usize,
}

impl SparseConvConfig {
    /// A submanifold 3³ convolution.
    pub fn submanifold(c_in: usize, c_out: usize) -> SparseConvConfig {
        SparseConvConfig { c_in, c_out, kind: SparseConvKind::Submanifold }
    }

    /// A strided 2³ convolution.
    pub fn down(c_in: usize, c_out: usize) -> SparseConvConfig {
        SparseConvConfig { c_in, c_out, kind: SparseConvKind::Down }
    }

    /// Kernel volume.
    pub fn volume(&self) -> usize {
        match self.kind {
            SparseConvKind::Submanifold => 27,
            SparseConvKind::Down => 8,
        }
    }

    /// The layer with weights drawn from `rng`.
    pub fn init(&self, rng: &mut SplitMix64, device: &Device) -> SparseConv {
        let vol = self.volume();
        let std = (2.0 / (self.c_in * vol).max(1) as f64).sqrt();
        let w: Vec<f32> = (0..vol * self.c_in * self.c_out).map(|_| (rng.normal() * std) as f32).collect();
        let weight = Tensor::<3>::from_data(TensorData::new(w, [vol, self.c_in, self.c_out]), device);
        SparseConv { weight: Param::from_tensor(weight), kind: usize::from(self.kind == SparseConvKind::Down) }
    }
}

impl SparseConv {
    /// Kind of convolution.
    pub fn kind(&self) -> SparseConvKind {
        if self.kind == 1 { SparseConvKind::Down } else { SparseConvKind::Submanifold }
    }

    /// The weight's shape `[volume, c_in, c_out]` and values.
    pub fn weight_values(&self) -> (Vec<usize>, Vec<f32>) {
        let w = self.weight.val();
        (w.dims().to_vec(), w.into_data().convert::<f32>().try_into_vec::<f32>().unwrap_or_default())
    }

    /// Output channels.
    pub fn c_out(&self) -> usize {
        self.weight.dims()[2]
    }

    /// Applies the convolution; kernel maps come from (and go into) `maps`.
    pub fn forward(&self, x: &SparseTensor, maps: &KernelMapCache) -> SparseTensor {
        let out_set = match self.kind() {
            SparseConvKind::Submanifold => x.set.clone(),
            SparseConvKind::Down => Arc::new(x.set.downsample()),
        };
        if x.is_empty() {
            let device = x.features.device();
            return SparseTensor::new(out_set, Tensor::zeros([0, self.c_out()], &device));
        }
        let map = match self.kind() {
            SparseConvKind::Submanifold => maps.submanifold(&x.set, 3),
            SparseConvKind::Down => maps.down(&x.set, &out_set),
        }
        .expect("kernel maps of a downsampled or identical set always exist");
        SparseTensor::new(out_set, sparse_conv(x.features.clone(), self.weight.val(), map))
    }

    /// This submanifold convolution applied to SG-NN's generative upsampling of `x` — the eight
    /// children of every site (child `o` of row `r` at row `8r + o`), each with its parent's
    /// features — computed on the parents ([`sparse_conv_of_children`]): the same as
    /// `self.forward(&x.expand_children()?, maps)` up to rounding, without the 8× copy or a
    /// kernel map over the children.
    ///
    /// # Errors
    /// If children leave the coordinate range.
    ///
    /// # Panics
    /// If this is a strided convolution.
    pub fn forward_children(&self, x: &SparseTensor, maps: &KernelMapCache) -> Result<SparseTensor, CoordError> {
        assert_eq!(self.kind(), SparseConvKind::Submanifold, "the convolution of children is a submanifold one");
        let children = Arc::new(x.set.children()?);
        if x.is_empty() {
            let device = x.features.device();
            return Ok(SparseTensor::new(children, Tensor::zeros([0, self.c_out()], &device)));
        }
        let map = maps.submanifold(&x.set, 3).expect("a 3³ submanifold map always exists");
        Ok(SparseTensor::new(children, sparse_conv_of_children(x.features.clone(), self.weight.val(), map)))
    }
}
