//! The sparse convolution as a differentiable burn operation: forward and both gradients are
//! the runtime's kernels ([`sgnn_runtime::sparse::conv_forward`] and friends), so training and
//! inference run one implementation.
//!
//! The op works on the `flex` CPU backend, with and without autodiff. On an autodiff device it
//! registers a backward step through burn's backend-extension API (see
//! `docs/notes/burn-custom-autodiff-op.md`).

use std::cell::Cell;
use std::sync::Arc;
use std::time::Instant;

use burn::backend::autodiff::checkpoint::base::Checkpointer;
use burn::backend::autodiff::checkpoint::strategy::NoCheckpointing;
use burn::backend::autodiff::grads::Gradients;
use burn::backend::autodiff::ops::{Backward, Ops, OpsKind};
use burn::backend::flex::FlexTensor;
use burn::backend::{Autodiff, Flex, TensorMetadata};
use burn::tensor::{Tensor, TensorData};
use sgnn_runtime::sparse::{
    ConvWeights, KernelMap, conv_forward, conv_forward_of_children, conv_input_grad, conv_input_grad_of_children,
    conv_weight_grad, conv_weight_grad_of_children,
};

type Ad = Autodiff<Flex>;

fn contiguous_f32(t: FlexTensor) -> FlexTensor {
    if t.as_slice::<f32>().is_some() { t } else { t.to_contiguous() }
}

fn slice(t: &FlexTensor) -> &[f32] {
    t.as_slice::<f32>().expect("sparse conv: features and weights must be contiguous f32 tensors on the flex backend")
}

fn flex(values: Vec<f32>, shape: Vec<usize>) -> FlexTensor {
    FlexTensor::from_data(TensorData::new(values, shape))
}

fn weights(w: &FlexTensor) -> ConvWeights {
    let s = w.shape();
    ConvWeights { volume: s[0], c_in: s[1], c_out: s[2], w: slice(w).to_vec(), bias: None }
}

thread_local! {
    static KERNEL_SECONDS: Cell<f64> = const { Cell::new(0.0) };
}

/// Seconds this thread has spent inside the runtime's sparse-convolution kernels (forward and
/// both gradients) so far; the difference of two readings times the kernels between them (the
/// training loop's profile).
pub fn sparse_kernel_seconds() -> f64 {
    KERNEL_SECONDS.with(Cell::get)
}

fn timed<T>(f: impl FnOnce() -> T) -> T {
    let t = Instant::now();
    let out = f();
    KERNEL_SECONDS.with(|c| c.set(c.get() + t.elapsed().as_secs_f64()));
    out
}

/// Which convolution a map drives: its own (input and output sets of the map), or that of all
/// eight children of every site of the map's (submanifold) set, each child carrying its parent's
/// features (SG-NN's expansion followed by a submanifold convolution, computed on the parents).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Over {
    Map,
    Children,
}

fn forward(x: &FlexTensor, w: &FlexTensor, map: &KernelMap, over: Over) -> FlexTensor {
    let cw = weights(w);
    let (y, rows) = match over {
        Over::Map => (timed(|| conv_forward(slice(x), map, &cw, false)), map.n_out()),
        Over::Children => (timed(|| conv_forward_of_children(slice(x), map, &cw, false)), 8 * map.n_in()),
    };
    flex(y.expect("sparse conv: feature rows, weights and kernel map disagree"), vec![rows, cw.c_out])
}

#[derive(Debug)]
struct SparseConvBackward {
    map: Arc<KernelMap>,
    over: Over,
}

impl Backward<Flex, 2> for SparseConvBackward {
    type State = (FlexTensor, FlexTensor);

    fn backward(self, ops: Ops<Self::State, 2>, grads: &mut Gradients, _checkpointer: &mut Checkpointer) {
        let [node_x, node_w] = ops.parents;
        let dy = contiguous_f32(grads.consume::<Flex>(&ops.node));
        let (x, w) = ops.state;
        let cw = weights(&w);
        if let Some(node) = node_x {
            let dx = timed(|| match self.over {
                Over::Map => conv_input_grad(slice(&dy), &self.map, &cw),
                Over::Children => conv_input_grad_of_children(slice(&dy), &self.map, &cw),
            })
            .expect("sparse conv backward: shapes");
            grads.register::<Flex>(node.id, flex(dx, vec![self.map.n_in(), cw.c_in]));
        }
        if let Some(node) = node_w {
            let (dw, _) = timed(|| match self.over {
                Over::Map => conv_weight_grad(slice(&x), slice(&dy), &self.map, &cw),
                Over::Children => conv_weight_grad_of_children(slice(&x), slice(&dy), &self.map, &cw),
            })
            .expect("sparse conv backward: shapes");
            grads.register::<Flex>(node.id, flex(dw, vec![cw.volume, cw.c_in, cw.c_out]));
        }
    }
}

/// `y = conv(x, w)` over `map`, differentiable in `x` and `w` on an autodiff flex device.
///
/// # Shapes
/// * `x`: `[map.n_in(), c_in]`, `w`: `[map.volume(), c_in, c_out]` → `[map.n_out(), c_out]`.
///
/// # Panics
/// If the tensors are not on the flex backend or their shapes disagree with the map (both are
/// programming errors: the model builds maps and features together).
pub fn sparse_conv(x: Tensor<2>, w: Tensor<3>, map: Arc<KernelMap>) -> Tensor<2> {
    tracked_conv(x, w, map, Over::Map)
}

/// The submanifold 3³ convolution of the eight children of every site of `parent_map`'s set
/// (child `o` of row `r` at row `8r + o`), each child carrying its parent's features `x`: SG-NN's
/// expansion followed by a submanifold convolution, computed on the parents with the parents' map
/// ([`conv_forward_of_children`]), differentiable in `x` and `w`.
///
/// # Shapes
/// * `x`: `[parent_map.n_in(), c_in]`, `w`: `[27, c_in, c_out]` → `[8 · parent_map.n_in(), c_out]`.
///
/// # Panics
/// As [`sparse_conv`].
pub fn sparse_conv_of_children(x: Tensor<2>, w: Tensor<3>, parent_map: Arc<KernelMap>) -> Tensor<2> {
    tracked_conv(x, w, parent_map, Over::Children)
}

fn tracked_conv(x: Tensor<2>, w: Tensor<3>, map: Arc<KernelMap>, over: Over) -> Tensor<2> {
    assert_eq!(x.dims()[0], map.n_in(), "sparse conv: {} feature rows for a map with {} inputs", x.dims()[0], map.n_in());
    assert_eq!(w.dims()[0], map.volume(), "sparse conv: weight volume {} for a map of volume {}", w.dims()[0], map.volume());
    assert_eq!(x.dims()[1], w.dims()[1], "sparse conv: {} feature channels for weights with {} inputs", x.dims()[1], w.dims()[1]);
    if x.is_autodiff() || w.is_autodiff() {
        let (x, w) = (x.autodiff(), w.autodiff());
        let xa = x.try_into_primitive::<Ad>().expect("sparse conv: an autodiff flex tensor (no checkpointing) expected");
        let wa = w.try_into_primitive::<Ad>().expect("sparse conv: an autodiff flex tensor (no checkpointing) expected");
        let xp = contiguous_f32(xa.primitive().clone());
        let wp = contiguous_f32(wa.primitive().clone());
        let step = SparseConvBackward { map: map.clone(), over };
        let out = match <SparseConvBackward as Backward<Flex, 2>>::prepare::<NoCheckpointing>(step, [xa.node(), wa.node()])
            .compute_bound()
            .stateful()
        {
            OpsKind::Tracked(prep) => {
                let y = forward(&xp, &wp, &map, over);
                prep.finish((xp, wp), y)
            }
            OpsKind::UnTracked(prep) => prep.finish(forward(&xp, &wp, &map, over)),
        };
        Tensor::<2>::from_primitive::<Ad>(out)
    } else {
        let xp = contiguous_f32(x.try_into_primitive::<Flex>().expect("sparse conv: a flex tensor expected"));
        let wp = contiguous_f32(w.try_into_primitive::<Flex>().expect("sparse conv: a flex tensor expected"));
        Tensor::<2>::from_primitive::<Flex>(forward(&xp, &wp, &map, over))
    }
}
