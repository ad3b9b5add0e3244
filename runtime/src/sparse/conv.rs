//! Sparse convolution by gather → GEMM → scatter over a precomputed kernel map: the forward
//! pass and both gradients, multithreaded and deterministic at any thread count.
//!
//! The work is split into fixed chunks of output rows (not per thread), and each chunk sums
//! its kernel offsets in order, so results are bit-identical whatever the number of threads.

use rayon::prelude::*;

use super::row_kernel::{self, PackedWeights, Scratch};
use super::{KernelMap, NONE};

/// Output rows per work item: the chunk's output (≤ 256 × C floats) and gathered inputs stay in cache.
const CHUNK: usize = 256;
/// The weight gradient is reduced over this many fixed groups of output rows, in order.
pub(super) const WEIGHT_GRAD_GROUPS: usize = 16;

/// Weights of a sparse convolution in GEMM layout.
///
/// # Shapes
/// * `w`: `[volume, c_in, c_out]` row-major — `w[(k·c_in + ci)·c_out + co]` is the weight from
///   input channel `ci` to output channel `co` at kernel offset `k`;
/// * `bias`: `[c_out]` (SG-NN's convolutions have none; folded batch norm adds one).
#[derive(Clone, Debug, PartialEq)]
pub struct ConvWeights {
    /// Kernel volume.
    pub volume: usize,
    /// Input channels.
    pub c_in: usize,
    /// Output channels.
    pub c_out: usize,
    /// `[volume, c_in, c_out]`.
    pub w: Vec<f32>,
    /// `[c_out]`, if any.
    pub bias: Option<Vec<f32>>,
}

/// Mismatched shapes between features, weights and a kernel map.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("sparse convolution: {what} has {found} values, expected {expected}")]
pub struct SparseConvError {
    /// Which operand.
    pub what: &'static str,
    /// Expected length.
    pub expected: usize,
    /// Actual length.
    pub found: usize,
}

pub(super) fn check(what: &'static str, found: usize, expected: usize) -> Result<(), SparseConvError> {
    if found == expected { Ok(()) } else { Err(SparseConvError { what, expected, found }) }
}

impl ConvWeights {
    /// Zero weights (and bias if `bias`).
    pub fn zeros(volume: usize, c_in: usize, c_out: usize, bias: bool) -> ConvWeights {
        ConvWeights { volume, c_in, c_out, w: vec![0.0; volume * c_in * c_out], bias: bias.then(|| vec![0.0; c_out]) }
    }

    fn validate(&self, map: &KernelMap) -> Result<(), SparseConvError> {
        check("kernel volume of the weights", self.volume, map.volume())?;
        check("weight tensor", self.w.len(), self.volume * self.c_in * self.c_out)?;
        if let Some(b) = &self.bias {
            check("bias", b.len(), self.c_out)?;
        }
        Ok(())
    }

    /// `[volume, c_out, c_in]`: each offset's matrix transposed, offsets optionally mirrored
    /// (`k ↦ volume − 1 − k`), for the input gradient.
    pub(super) fn transposed(&self, mirror: bool) -> Vec<f32> {
        let (vol, ci, co) = (self.volume, self.c_in, self.c_out);
        let mut t = vec![0.0; self.w.len()];
        for k in 0..vol {
            let src = if mirror { vol - 1 - k } else { k };
            let w = &self.w[src * ci * co..][..ci * co];
            let dst = &mut t[k * ci * co..][..ci * co];
            for i in 0..ci {
                for o in 0..co {
                    dst[o * ci + i] = w[i * co + o];
                }
            }
        }
        t
    }
}

/// `c (m×n) = a (m×k) · b (k×n) + beta · c`, all row-major and contiguous.
#[inline]
fn gemm(m: usize, k: usize, n: usize, a: &[f32], b: &[f32], beta: f32, c: &mut [f32]) {
    // Checked in release builds too: the GEMM below reads and writes through raw pointers.
    assert!(a.len() >= m * k && b.len() >= k * n && c.len() >= m * n, "gemm: operands smaller than {m}×{k}·{k}×{n}");
    // SAFETY: the slices hold at least m×k, k×n and m×n elements with the given row-major strides.
    unsafe {
        matrixmultiply::sgemm(
            m,
            k,
            n,
            1.0,
            a.as_ptr(),
            k as isize,
            1,
            b.as_ptr(),
            n as isize,
            1,
            beta,
            c.as_mut_ptr(),
            n as isize,
            1,
        );
    }
}

/// Largest channel counts for the portable fetch-on-demand kernel (accumulators stay in
/// registers), which runs where the AVX2 row kernel cannot (other CPUs). Measured on the kitchen
/// set (scripts/bench_sparse_conv.sh): at C = 16 it was 1.6× the gather-GEMM-scatter path; at
/// C = 32 GEMM won.
const DIRECT_MAX_OUT: usize = 16;
const DIRECT_MAX_IN: usize = 32;

/// Fetch-on-demand for small channel counts: for every output row, read each neighbour's input
/// row straight from `x` and accumulate `x_row · W_k` in registers — no gather copy, no GEMM call
/// overhead, no scatter. The same summation order for any chunking.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn direct_rows<const CO: usize>(
    x: &[f32],
    c_in: usize,
    table: &[u32],
    vol: usize,
    w: &[f32],
    o0: usize,
    bias: Option<&[f32]>,
    relu: bool,
    out: &mut [f32],
) {
    for (r, row) in out.chunks_exact_mut(CO).enumerate() {
        let mut acc = [0.0f32; CO];
        if let Some(b) = bias {
            acc.copy_from_slice(&b[..CO]);
        }
        let t = &table[(o0 + r) * vol..][..vol];
        for (k, &i) in t.iter().enumerate() {
            if i == NONE {
                continue;
            }
            let xr = &x[i as usize * c_in..][..c_in];
            let wk = &w[k * c_in * CO..][..c_in * CO];
            for (a, &xa) in xr.iter().enumerate() {
                let wr: &[f32; CO] = wk[a * CO..][..CO].try_into().unwrap_or(&[0.0; CO]);
                for b in 0..CO {
                    acc[b] += xa * wr[b];
                }
            }
        }
        if relu {
            acc.iter_mut().for_each(|v| *v = v.max(0.0));
        }
        row.copy_from_slice(&acc);
    }
}

/// The fetch-on-demand kernel for one chunk, if the channel counts suit it.
#[allow(clippy::too_many_arguments)]
fn direct_chunk(
    x: &[f32],
    c_in: usize,
    table: &[u32],
    vol: usize,
    w: &[f32],
    c_out: usize,
    o0: usize,
    bias: Option<&[f32]>,
    relu: bool,
    out: &mut [f32],
) -> bool {
    if c_in > DIRECT_MAX_IN {
        return false;
    }
    match c_out {
        1 => direct_rows::<1>(x, c_in, table, vol, w, o0, bias, relu, out),
        2 => direct_rows::<2>(x, c_in, table, vol, w, o0, bias, relu, out),
        4 => direct_rows::<4>(x, c_in, table, vol, w, o0, bias, relu, out),
        8 => direct_rows::<8>(x, c_in, table, vol, w, o0, bias, relu, out),
        12 => direct_rows::<12>(x, c_in, table, vol, w, o0, bias, relu, out),
        16 => direct_rows::<16>(x, c_in, table, vol, w, o0, bias, relu, out),
        _ => return false,
    }
    debug_assert!(c_out <= DIRECT_MAX_OUT);
    true
}

/// `out[o] = act(b + Σ_k x[table[o·vol + k]] · w[k])` over all output rows, in fixed chunks.
/// `w` is `[vol, c_in, c_out]`; `out` may hold anything (every row is overwritten).
#[allow(clippy::too_many_arguments)]
fn table_conv(
    x: &[f32],
    c_in: usize,
    table: &[u32],
    vol: usize,
    w: &[f32],
    c_out: usize,
    bias: Option<&[f32]>,
    relu: bool,
    out: &mut [f32],
) {
    if c_out == 0 {
        return;
    }
    // Packed once per call (vol·c_in·c_out floats, small beside the rows).
    let packed = PackedWeights::new(w, vol, c_in, c_out, bias);
    out.par_chunks_mut(CHUNK * c_out).enumerate().for_each_init(
        || (Vec::<f32>::new(), Vec::<f32>::new(), Vec::<(u32, u32)>::new(), Scratch::default()),
        |(a, c, rows, scratch), (chunk, out)| {
            if let Some(packed) = &packed {
                row_kernel::chunk(x, table, vol, packed, c_out, chunk * CHUNK, relu, out, scratch);
                return;
            }
            if direct_chunk(x, c_in, table, vol, w, c_out, chunk * CHUNK, bias, relu, out) {
                return;
            }
            // Writing the chunk first (not reading it) matters: reading fresh zeroed pages maps
            // the shared zero page, and the later write then costs a TLB shootdown on every core.
            match bias {
                Some(b) => out.chunks_exact_mut(c_out).for_each(|row| row.copy_from_slice(b)),
                None => out.fill(0.0),
            }
            let o0 = chunk * CHUNK;
            let n = out.len() / c_out;
            for k in 0..vol {
                if c_in == 0 {
                    break;
                }
                rows.clear();
                for r in 0..n {
                    let i = table[(o0 + r) * vol + k];
                    if i != NONE {
                        rows.push((r as u32, i));
                    }
                }
                if rows.is_empty() {
                    continue;
                }
                let m = rows.len();
                a.resize(m * c_in, 0.0);
                for (dst, &(_, i)) in a.chunks_exact_mut(c_in).zip(rows.iter()) {
                    dst.copy_from_slice(&x[i as usize * c_in..][..c_in]);
                }
                let wk = &w[k * c_in * c_out..][..c_in * c_out];
                if m == n {
                    gemm(m, c_in, c_out, a, wk, 1.0, out);
                } else {
                    c.resize(m * c_out, 0.0);
                    gemm(m, c_in, c_out, a, wk, 0.0, c);
                    for (src, &(r, _)) in c.chunks_exact(c_out).zip(rows.iter()) {
                        let dst = &mut out[r as usize * c_out..][..c_out];
                        for (d, s) in dst.iter_mut().zip(src) {
                            *d += s;
                        }
                    }
                }
            }
            if relu {
                out.iter_mut().for_each(|v| *v = v.max(0.0));
            }
        },
    );
}

/// The forward pass: `y[o] = Σ_k x[in(o, k)] · W_k + b`, then ReLU if `relu`.
///
/// # Shapes
/// * `x`: `[map.n_in(), c_in]` → returns `[map.n_out(), c_out]`.
pub fn conv_forward(x: &[f32], map: &KernelMap, weights: &ConvWeights, relu: bool) -> Result<Vec<f32>, SparseConvError> {
    weights.validate(map)?;
    let (ci, co) = (weights.c_in, weights.c_out);
    check("input features", x.len(), map.n_in() * ci)?;
    // calloc'd and untouched: `table_conv` writes every chunk before reading it.
    let mut y = vec![0.0f32; map.n_out() * co];
    table_conv(x, ci, map.table(), map.volume(), &weights.w, co, weights.bias.as_deref(), relu, &mut y);
    Ok(y)
}

/// The input gradient `dx[i] = Σ_{(o,k): in(o,k) = i} dy[o] · W_kᵀ`.
///
/// # Shapes
/// * `dy`: `[map.n_out(), c_out]` → returns `[map.n_in(), c_in]`.
pub fn conv_input_grad(dy: &[f32], map: &KernelMap, weights: &ConvWeights) -> Result<Vec<f32>, SparseConvError> {
    weights.validate(map)?;
    let (ci, co) = (weights.c_in, weights.c_out);
    check("output gradient", dy.len(), map.n_out() * co)?;
    let (table, mirror) = map.transposed();
    let wt = weights.transposed(mirror);
    let mut dx = vec![0.0f32; map.n_in() * ci];
    table_conv(dy, co, table, map.volume(), &wt, ci, None, false, &mut dx);
    Ok(dx)
}

/// The weight gradient `dW_k = Σ_o x[in(o, k)]ᵀ · dy[o]` and the bias gradient `Σ_o dy[o]`.
///
/// # Shapes
/// * `x`: `[n_in, c_in]`, `dy`: `[n_out, c_out]` → `([volume, c_in, c_out], [c_out])`.
pub fn conv_weight_grad(
    x: &[f32],
    dy: &[f32],
    map: &KernelMap,
    weights: &ConvWeights,
) -> Result<(Vec<f32>, Vec<f32>), SparseConvError> {
    weights.validate(map)?;
    let (ci, co, vol) = (weights.c_in, weights.c_out, map.volume());
    check("input features", x.len(), map.n_in() * ci)?;
    check("output gradient", dy.len(), map.n_out() * co)?;
    let n_out = map.n_out();
    let table = map.table();
    let per_group = n_out.div_ceil(WEIGHT_GRAD_GROUPS).max(1);
    let partials: Vec<(Vec<f32>, Vec<f32>)> = (0..WEIGHT_GRAD_GROUPS)
        .into_par_iter()
        .map(|g| {
            let mut db = vec![0.0f32; co];
            let (start, end) = ((g * per_group).min(n_out), ((g + 1) * per_group).min(n_out));
            for row in dy[start * co..end * co].chunks_exact(co.max(1)) {
                db.iter_mut().zip(row).for_each(|(d, v)| *d += v);
            }
            if let Some(dw) = row_kernel::weight_grad_range(x, ci, dy, co, table, vol, start, end) {
                return (dw, db);
            }
            let mut dw = vec![0.0f32; vol * ci * co];
            let (mut a, mut b, mut rows) = (Vec::new(), Vec::new(), Vec::new());
            for o0 in (start..end).step_by(CHUNK * 4) {
                let o1 = (o0 + CHUNK * 4).min(end);
                for k in 0..vol {
                    rows.clear();
                    rows.extend((o0..o1).filter_map(|o| {
                        let i = table[o * vol + k];
                        (i != NONE).then_some((o as u32, i))
                    }));
                    let m = rows.len();
                    if m == 0 || ci == 0 || co == 0 {
                        continue;
                    }
                    a.resize(m * ci, 0.0);
                    b.resize(m * co, 0.0);
                    for (j, &(o, i)) in rows.iter().enumerate() {
                        a[j * ci..][..ci].copy_from_slice(&x[i as usize * ci..][..ci]);
                        b[j * co..][..co].copy_from_slice(&dy[o as usize * co..][..co]);
                    }
                    let dwk = &mut dw[k * ci * co..][..ci * co];
                    // dwk (ci×co) += aᵀ (ci×m) · b (m×co)
                    // SAFETY: a is m×ci row-major, read transposed with strides (1, ci); b is m×co; dwk is ci×co.
                    unsafe {
                        matrixmultiply::sgemm(
                            ci,
                            m,
                            co,
                            1.0,
                            a.as_ptr(),
                            1,
                            ci as isize,
                            b.as_ptr(),
                            co as isize,
                            1,
                            1.0,
                            dwk.as_mut_ptr(),
                            co as isize,
                            1,
                        );
                    }
                }
            }
            (dw, db)
        })
        .collect();
    let mut dw = vec![0.0f32; vol * ci * co];
    let mut db = vec![0.0f32; co];
    for (pw, pb) in &partials {
        dw.iter_mut().zip(pw).for_each(|(d, p)| *d += p);
        db.iter_mut().zip(pb).for_each(|(d, p)| *d += p);
    }
    Ok((dw, db))
}

/// All gradients of a sparse convolution (without activation: apply the ReLU mask to `dy` first).
#[derive(Clone, Debug, PartialEq)]
pub struct ConvGrads {
    /// `[n_in, c_in]`, if requested.
    pub dx: Option<Vec<f32>>,
    /// `[volume, c_in, c_out]`.
    pub dw: Vec<f32>,
    /// `[c_out]` (the bias gradient, whether or not the layer has a bias).
    pub db: Vec<f32>,
}

/// The backward pass: the weight and bias gradients, and the input gradient if `want_dx`.
pub fn conv_backward(
    x: &[f32],
    dy: &[f32],
    map: &KernelMap,
    weights: &ConvWeights,
    want_dx: bool,
) -> Result<ConvGrads, SparseConvError> {
    let dx = if want_dx { Some(conv_input_grad(dy, map, weights)?) } else { None };
    let (dw, db) = conv_weight_grad(x, dy, map, weights)?;
    Ok(ConvGrads { dx, dw, db })
}
