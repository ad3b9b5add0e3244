//! The sparse convolution op (runtime kernels inside burn's autodiff) against burn's own dense
//! `conv3d` on the densified grid: outputs and the gradients of features and weights.

use std::sync::Arc;

use burn::tensor::module::conv3d;
use burn::tensor::ops::ConvOptions;
use burn::tensor::{Device, Tensor, TensorData};
use sgnn::runtime::SplitMix64;
use sgnn::runtime::sparse::{Coord, CoordSet, KernelMap, KernelMapCache};
use sgnn::sparse::{SparseConvConfig, SparseConvKind, SparseTensor, sparse_conv};

const N: usize = 8;

/// A random set on an 8³ grid (30 % occupied), features and weights.
struct Problem {
    set: Arc<CoordSet>,
    x: Vec<f32>,
    w: Vec<f32>,
    /// Upstream gradient per output row.
    r: Vec<f32>,
    c_in: usize,
    c_out: usize,
    kind: SparseConvKind,
}

fn problem(kind: SparseConvKind, seed: u64) -> Problem {
    let mut rng = SplitMix64::new(seed);
    let mut coords = Vec::new();
    for x in 0..N as i32 {
        for y in 0..N as i32 {
            for z in 0..N as i32 {
                if rng.unit_f64() < 0.3 {
                    coords.push(Coord::new(0, x, y, z));
                }
            }
        }
    }
    let set = Arc::new(CoordSet::new(coords, 1).expect("set"));
    let (c_in, c_out) = (3, 4);
    let vol = if kind == SparseConvKind::Down { 8 } else { 27 };
    let x = (0..set.len() * c_in).map(|_| rng.normal() as f32).collect();
    let w = (0..vol * c_in * c_out).map(|_| rng.normal() as f32 * 0.3).collect();
    let n_out = if kind == SparseConvKind::Down { set.downsample().len() } else { set.len() };
    let r = (0..n_out * c_out).map(|_| rng.normal() as f32).collect();
    Problem { set, x, w, r, c_in, c_out, kind }
}

/// (output, dx, dw) as flat vectors in the sparse layouts.
type Outcome = (Vec<f32>, Vec<f32>, Vec<f32>);

fn vec_of<const D: usize>(t: Tensor<D>) -> Vec<f32> {
    t.into_data().convert::<f32>().try_into_vec::<f32>().expect("f32")
}

/// Ours: the custom op with burn autodiff.
fn ours(p: &Problem) -> Outcome {
    let dev = Device::flex().autodiff();
    let vol = p.w.len() / (p.c_in * p.c_out);
    let x = Tensor::<2>::from_data(TensorData::new(p.x.clone(), [p.set.len(), p.c_in]), &dev).require_grad();
    let w = Tensor::<3>::from_data(TensorData::new(p.w.clone(), [vol, p.c_in, p.c_out]), &dev).require_grad();
    let map = match p.kind {
        SparseConvKind::Submanifold => KernelMap::submanifold(&p.set, 3),
        SparseConvKind::Down => KernelMap::down(&p.set, &p.set.downsample()),
    }
    .expect("map");
    let y = sparse_conv(x.clone(), w.clone(), Arc::new(map));
    let n = y.dims()[0];
    let r = Tensor::<2>::from_data(TensorData::new(p.r.clone(), [n, p.c_out]), &dev);
    let g = (y.clone() * r).sum().backward();
    (vec_of(y), vec_of(x.grad(&g).expect("dx")), vec_of(w.grad(&g).expect("dw")))
}

/// The offset `(kx, ky, kz)` of kernel index `k` in our weight layout.
fn offset(kind: SparseConvKind, k: usize) -> [usize; 3] {
    match kind {
        SparseConvKind::Submanifold => [k / 9, (k / 3) % 3, k % 3],
        SparseConvKind::Down => [k & 1, (k >> 1) & 1, k >> 2],
    }
}

/// Reference: burn's dense conv3d on the densified grid, read back at the active sites.
fn reference(p: &Problem) -> Outcome {
    let dev = Device::flex().autodiff();
    let (ci, co) = (p.c_in, p.c_out);
    let mut dense = vec![0.0f32; ci * N * N * N];
    let cell = |c: Coord| (c.x as usize * N + c.y as usize) * N + c.z as usize;
    for (row, &c) in p.set.coords().iter().enumerate() {
        for i in 0..ci {
            dense[i * N * N * N + cell(c)] = p.x[row * ci + i];
        }
    }
    let (ks, vol) = if p.kind == SparseConvKind::Down { (2, 8) } else { (3, 27) };
    let mut wd = vec![0.0f32; co * ci * ks * ks * ks];
    for k in 0..vol {
        let [a, b, c] = offset(p.kind, k);
        for i in 0..ci {
            for o in 0..co {
                wd[(((o * ci + i) * ks + a) * ks + b) * ks + c] = p.w[(k * ci + i) * co + o];
            }
        }
    }
    let x = Tensor::<5>::from_data(TensorData::new(dense, [1, ci, N, N, N]), &dev).require_grad();
    let w = Tensor::<5>::from_data(TensorData::new(wd, [co, ci, ks, ks, ks]), &dev).require_grad();
    let opts = if p.kind == SparseConvKind::Down {
        ConvOptions::new([2; 3], [0; 3], [1; 3], 1)
    } else {
        ConvOptions::new([1; 3], [1; 3], [1; 3], 1)
    };
    let y = conv3d(x.clone(), w.clone(), None, opts);
    let out_set =
        if p.kind == SparseConvKind::Down { p.set.downsample() } else { CoordSet::new(p.set.coords().to_vec(), 1).expect("set") };
    let m = if p.kind == SparseConvKind::Down { N / 2 } else { N };
    let out_cell = |c: Coord| (c.x as usize * m + c.y as usize) * m + c.z as usize;
    let mut rd = vec![0.0f32; co * m * m * m];
    for (row, &c) in out_set.coords().iter().enumerate() {
        for o in 0..co {
            rd[o * m * m * m + out_cell(c)] = p.r[row * co + o];
        }
    }
    let r = Tensor::<5>::from_data(TensorData::new(rd, [1, co, m, m, m]), &dev);
    let g = (y.clone() * r).sum().backward();
    let (yv, dxv, dwv) = (vec_of(y), vec_of(x.grad(&g).expect("dx")), vec_of(w.grad(&g).expect("dw")));
    let mut y_s = Vec::new();
    for &c in out_set.coords() {
        y_s.extend((0..co).map(|o| yv[o * m * m * m + out_cell(c)]));
    }
    let mut dx_s = Vec::new();
    for &c in p.set.coords() {
        dx_s.extend((0..ci).map(|i| dxv[i * N * N * N + cell(c)]));
    }
    let mut dw_s = vec![0.0; vol * ci * co];
    for k in 0..vol {
        let [a, b, c] = offset(p.kind, k);
        for i in 0..ci {
            for o in 0..co {
                dw_s[(k * ci + i) * co + o] = dwv[(((o * ci + i) * ks + a) * ks + b) * ks + c];
            }
        }
    }
    (y_s, dx_s, dw_s)
}

fn max_diff(a: &[f32], b: &[f32]) -> f32 {
    assert_eq!(a.len(), b.len());
    a.iter().zip(b).map(|(x, y)| (x - y).abs()).fold(0.0, f32::max)
}

#[test]
fn sparse_conv_op_matches_dense_conv3d_with_gradients() {
    for (kind, seed) in [(SparseConvKind::Submanifold, 1), (SparseConvKind::Submanifold, 2), (SparseConvKind::Down, 3)] {
        let p = problem(kind, seed);
        let (a, b) = (ours(&p), reference(&p));
        for (what, x, y) in [("output", &a.0, &b.0), ("input gradient", &a.1, &b.1), ("weight gradient", &a.2, &b.2)] {
            let scale = y.iter().fold(1.0f32, |m, v| m.max(v.abs()));
            let d = max_diff(x, y);
            assert!(d <= 1e-5 * scale, "{kind:?} {what}: max |Δ| {d} (scale {scale})");
        }
    }
}

#[test]
fn sparse_layers_keep_sites_and_handle_empty_sets() {
    let dev = Device::flex();
    let mut rng = SplitMix64::new(7);
    let conv = SparseConvConfig::submanifold(2, 5).init(&mut rng, &dev);
    let down = SparseConvConfig::down(2, 5).init(&mut rng, &dev);
    let maps = KernelMapCache::new();
    let empty = SparseTensor::new(Arc::new(CoordSet::new(vec![], 1).expect("set")), Tensor::zeros([0, 2], &dev));
    assert_eq!(conv.forward(&empty, &maps).features.dims(), [0, 5]);
    assert_eq!(down.forward(&empty, &maps).features.dims(), [0, 5]);
    let p = problem(SparseConvKind::Submanifold, 4);
    let x = SparseTensor::new(
        p.set.clone(),
        Tensor::<2>::from_data(TensorData::new(vec![1.0f32; p.set.len() * 2], [p.set.len(), 2]), &dev),
    );
    let y = conv.forward(&x, &maps);
    assert!(Arc::ptr_eq(&y.set, &x.set));
    let d = down.forward(&x, &maps);
    assert_eq!(d.set.stride(), 2);
    assert_eq!(d.features.dims(), [p.set.downsample().len(), 5]);
    // Unpooling back to the fine set gives every site its parent's row.
    let up = d.unpool_to(&x.set);
    assert_eq!(up.features.dims(), [x.len(), 5]);
    // Dense round trip.
    let dense = x.to_dense(1, [N; 3]);
    let back = SparseTensor::from_dense(dense, x.set.clone());
    assert_eq!(vec_of(back.features), vec_of(x.features.clone()));
}

#[test]
fn the_convolution_of_children_matches_expanding_first_with_gradients() {
    // SG-NN's expansion then a submanifold convolution, computed on the parents
    // (`SparseConv::forward_children`), against the expansion materialised and convolved, both
    // through burn's autodiff: outputs and the gradients of the parents' features and weights.
    let dev = Device::flex().autodiff();
    let mut rng = SplitMix64::new(11);
    let p = problem(SparseConvKind::Submanifold, 5);
    let conv = SparseConvConfig::submanifold(p.c_in, p.c_out).init(&mut rng, &dev);
    let maps = KernelMapCache::new();
    let run = |fused: bool| {
        let x = Tensor::<2>::from_data(TensorData::new(p.x.clone(), [p.set.len(), p.c_in]), &dev).require_grad();
        let parents = SparseTensor::new(p.set.clone(), x.clone());
        let y = if fused {
            conv.forward_children(&parents, &maps).expect("children")
        } else {
            conv.forward(&parents.expand_children().expect("children"), &maps)
        };
        assert_eq!(y.set.coords(), p.set.children().expect("children").coords(), "children in expansion order");
        let r: Vec<f32> = (0..y.len() * p.c_out).map(|i| ((i * 7919) % 13) as f32 / 6.0 - 1.0).collect();
        let r = Tensor::<2>::from_data(TensorData::new(r, [y.len(), p.c_out]), &dev);
        let g = (y.features.clone() * r).sum().backward();
        let dw = conv.weight.val().grad(&g).expect("dw");
        (vec_of(y.features), vec_of(x.grad(&g).expect("dx")), vec_of(dw))
    };
    let (a, b) = (run(true), run(false));
    for (what, x, y) in [("output", &a.0, &b.0), ("input gradient", &a.1, &b.1), ("weight gradient", &a.2, &b.2)] {
        let scale = y.iter().fold(1.0f32, |m, v| m.max(v.abs()));
        let d = max_diff(x, y);
        assert!(d <= 1e-5 * scale, "{what}: max |Δ| {d} (scale {scale})");
    }
}
