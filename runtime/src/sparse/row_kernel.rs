//! The register-blocked AVX2 + FMA kernels of the sparse convolution: forward pass and input
//! gradient for output widths up to 48 channels (every width the SG-NN model uses, including the
//! input gradients of its 26–48-channel skip joins), and the weight gradient.
//!
//! Per chunk of output rows and per kernel offset `k`, the rows that read an input at `k` are
//! taken `R` at a time: their accumulators (`R × NB` AVX registers of 8 lanes) are loaded once,
//! each input channel's weight row `W_k[c]` (NB registers) is loaded once and broadcast against
//! the `R` gathered inputs, and the accumulators are stored back. The gather is fused into the
//! product (inputs are read in place, never copied), `W_k` stays in L1, and rows without an input
//! at `k` cost nothing.
//!
//! Every output row sums `bias + Σ_k Σ_c x[in(o,k)][c] · W_k[c]` in the same order (offsets
//! ascending, channels ascending, one FMA per term) whatever its block, chunk or thread, so
//! results are bit-identical at any thread count.

#[cfg(target_arch = "x86_64")]
use std::arch::x86_64::{__m256, _mm256_broadcast_ss, _mm256_fmadd_ps, _mm256_loadu_ps, _mm256_setzero_ps, _mm256_storeu_ps};

/// Widest output these kernels handle (6 AVX registers per row).
pub(super) const MAX_OUT: usize = 48;

/// Weights and bias padded to whole 8-lane registers: `w[(k·c_in + c)·P + o]`, `P = 8·NB`.
pub(super) struct PackedWeights {
    nb: usize,
    c_in: usize,
    w: Vec<f32>,
    bias: Vec<f32>,
}

impl PackedWeights {
    /// Packs `w` (`[vol, c_in, c_out]`) for the kernel, or `None` if this CPU or width does not
    /// suit it (then the portable path runs).
    pub(super) fn new(w: &[f32], vol: usize, c_in: usize, c_out: usize, bias: Option<&[f32]>) -> Option<PackedWeights> {
        if c_out == 0 || c_out > MAX_OUT || c_in == 0 || !cpu_has_avx2_fma() {
            return None;
        }
        let nb = c_out.div_ceil(8);
        let p = nb * 8;
        let mut packed = vec![0.0f32; vol * c_in * p];
        for (dst, src) in packed.chunks_exact_mut(p).zip(w.chunks_exact(c_out)) {
            dst[..c_out].copy_from_slice(src);
        }
        let mut b = vec![0.0f32; p];
        if let Some(bias) = bias {
            b[..c_out].copy_from_slice(&bias[..c_out]);
        }
        Some(PackedWeights { nb, c_in, w: packed, bias: b })
    }

    /// Padded row width `P`.
    fn width(&self) -> usize {
        self.nb * 8
    }
}

fn cpu_has_avx2_fma() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// Scratch reused across the chunks of one thread.
#[derive(Default)]
pub(super) struct Scratch {
    acc: Vec<f32>,
    rows: Vec<(u32, u32)>,
}

/// One chunk of output rows `o0 .. o0 + out.len() / c_out`: `out[r] = act(b + Σ_k x[table[(o0+r)·vol + k]] · W_k)`.
#[allow(clippy::too_many_arguments)]
pub(super) fn chunk(
    x: &[f32],
    table: &[u32],
    vol: usize,
    packed: &PackedWeights,
    c_out: usize,
    o0: usize,
    relu: bool,
    out: &mut [f32],
    scratch: &mut Scratch,
) {
    let n = out.len() / c_out;
    let table = &table[o0 * vol..][..n * vol];
    let n_in = x.len() / packed.c_in.max(1);
    let fill = |k: usize, rows: &mut Vec<(u32, u32)>| {
        list_in_range(rows, n_in, table.chunks_exact(vol).enumerate().map(|(r, t)| (r as u32, t[k])));
    };
    // SAFETY: `fill` lists output rows r < n (one per table row of the chunk, each once per
    // offset) and input rows < n_in only.
    unsafe { offsets_into(x, vol, packed, c_out, relu, out, scratch, fill) };
}

/// One chunk of the children of parents `p0 .. p0 + out.len() / (8·c_out)` (children rows
/// `8p + s`, as [`super::CoordSet::children`] orders them): `out[8p + s] = act(b + Σ_j
/// x[pmap[p·27 + parent_offset[s][j]]] · W̃_{8s + j})`, where `W̃` holds 64 folded offsets (see
/// `children_conv`) and `pmap` is the parents' submanifold 3³ map.
#[allow(clippy::too_many_arguments)]
pub(super) fn children_chunk(
    x: &[f32],
    pmap: &[u32],
    parent_offset: &[[usize; 8]; 8],
    packed: &PackedWeights,
    c_out: usize,
    p0: usize,
    relu: bool,
    out: &mut [f32],
    scratch: &mut Scratch,
) {
    let np = out.len() / (8 * c_out);
    let pmap = &pmap[p0 * 27..][..np * 27];
    let n_in = x.len() / packed.c_in.max(1);
    let fill = |v: usize, rows: &mut Vec<(u32, u32)>| {
        let (s, k) = (v / 8, parent_offset[v / 8][v % 8]);
        list_in_range(rows, n_in, pmap.chunks_exact(27).enumerate().map(|(p, t)| ((8 * p + s) as u32, t[k])));
    };
    // SAFETY: `fill` lists output rows 8p + s < 8·np = n (each once per slot, s < 8 fixed per
    // slot) and input rows < n_in only.
    unsafe { offsets_into(x, 64, packed, c_out, relu, out, scratch, fill) };
}

/// One chunk of parents `q0 .. q0 + out.len() / c_in` of the input gradient of the children's
/// convolution: `out[q] = Σ_{s, j} dy[8·pmap[q·27 + 26 − parent_offset[s][j]] + s] · W̃ᵀ_{8s + j}`
/// (the parent `p` whose child `s` reads `q` in slot `j` is `q`'s neighbour at the mirrored
/// offset), with `packed` the transposed folded weights (`[64, c_out, c_in]`).
#[allow(clippy::too_many_arguments)]
pub(super) fn children_input_grad_chunk(
    dy: &[f32],
    pmap: &[u32],
    parent_offset: &[[usize; 8]; 8],
    packed: &PackedWeights,
    c_in: usize,
    q0: usize,
    out: &mut [f32],
    scratch: &mut Scratch,
) {
    let nq = out.len() / c_in;
    let n_dy = dy.len() / packed.c_in.max(1);
    let pmap = &pmap[q0 * 27..][..nq * 27];
    let fill = |v: usize, rows: &mut Vec<(u32, u32)>| {
        let (s, k) = (v / 8, 26 - parent_offset[v / 8][v % 8]);
        // An absent neighbour (NONE) maps past every row of `dy`.
        let child = |p: u32| (8 * p as usize + s).min(u32::MAX as usize) as u32;
        list_in_range(rows, n_dy, pmap.chunks_exact(27).enumerate().map(|(q, t)| (q as u32, child(t[k]))));
    };
    // SAFETY: `fill` lists output rows q < nq (each once per slot) and input rows < n_dy only.
    unsafe { offsets_into(dy, 64, packed, c_in, false, out, scratch, fill) };
}

/// Replaces `rows` with the `(output row, input row)` pairs of `pairs` whose input row is below
/// `n_in`, branch-free: every pair is written and the count advances only for those in range
/// ([`super::NONE`] never is: no set has that many rows).
fn list_in_range(rows: &mut Vec<(u32, u32)>, n_in: usize, pairs: impl ExactSizeIterator<Item = (u32, u32)>) {
    rows.resize(pairs.len(), (0, 0));
    let mut m = 0;
    for (o, i) in pairs {
        rows[m] = (o, i);
        m += usize::from((i as usize) < n_in);
    }
    rows.truncate(m);
}

/// The kernel's core for one chunk of `out.len() / c_out` output rows: for each of `vol`
/// offsets, `fill(k, rows)` lists the `(output row in the chunk, input row)` pairs that read an
/// input at `k`, and those rows accumulate `x[input] · W_k`, offsets in order; then
/// bias-initialised sums are written out, ReLU'd if asked.
///
/// # Safety
/// Every pair `fill` lists must have an output row `< out.len() / c_out` and an input row
/// `< x.len() / c_in`, and no output row twice for one offset (the rows are read and written
/// through raw pointers).
#[allow(clippy::too_many_arguments)]
unsafe fn offsets_into(
    x: &[f32],
    vol: usize,
    packed: &PackedWeights,
    c_out: usize,
    relu: bool,
    out: &mut [f32],
    scratch: &mut Scratch,
    mut fill: impl FnMut(usize, &mut Vec<(u32, u32)>),
) {
    let (p, c_in) = (packed.width(), packed.c_in);
    let n = out.len() / c_out;
    let n_in = x.len() / c_in;
    scratch.acc.clear();
    for _ in 0..n {
        scratch.acc.extend_from_slice(&packed.bias);
    }
    for k in 0..vol {
        fill(k, &mut scratch.rows);
        debug_assert!(scratch.rows.iter().all(|&(r, i)| (i as usize) < n_in && (r as usize) < n), "row out of range");
        if scratch.rows.is_empty() {
            continue;
        }
        let wk = &packed.w[k * c_in * p..][..c_in * p];
        #[cfg(target_arch = "x86_64")]
        // SAFETY: `PackedWeights::new` checked AVX2 + FMA; every row index is < n_in (inputs) or
        // < n (accumulators) and the rows of one offset are distinct (the caller's contract), and
        // `wk` holds c_in·P weights.
        unsafe {
            // Wide rows in panels of at most 3 registers (24 channels), so that the
            // accumulators of R rows stay in the 16 AVX registers.
            let rows = &scratch.rows;
            let acc = &mut scratch.acc;
            match packed.nb {
                1 => accumulate::<1, 6, 8, 0>(x, c_in, rows, wk, acc),
                2 => accumulate::<2, 4, 16, 0>(x, c_in, rows, wk, acc),
                3 => accumulate::<3, 3, 24, 0>(x, c_in, rows, wk, acc),
                4 => accumulate::<4, 2, 32, 0>(x, c_in, rows, wk, acc),
                5 => {
                    accumulate::<3, 3, 40, 0>(x, c_in, rows, wk, acc);
                    accumulate::<2, 4, 40, 24>(x, c_in, rows, wk, acc);
                }
                _ => {
                    accumulate::<3, 3, 48, 0>(x, c_in, rows, wk, acc);
                    accumulate::<3, 3, 48, 24>(x, c_in, rows, wk, acc);
                }
            }
        }
        #[cfg(not(target_arch = "x86_64"))]
        let _ = wk;
    }
    for (dst, src) in out.chunks_exact_mut(c_out).zip(scratch.acc.chunks_exact(p)) {
        if relu {
            dst.iter_mut().zip(src).for_each(|(d, &s)| *d = s.max(0.0));
        } else {
            dst.copy_from_slice(&src[..c_out]);
        }
    }
}

/// `acc[r][COL..COL + 8·NB] += x[i] · W_k[.., COL..COL + 8·NB]` for every `(r, i)` in `rows`,
/// `R` rows at a time; `acc` and `wk` rows are `P` floats wide (the padded output width).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn accumulate<const NB: usize, const R: usize, const P: usize, const COL: usize>(
    x: &[f32],
    c_in: usize,
    rows: &[(u32, u32)],
    wk: &[f32],
    acc: &mut [f32],
) {
    assert!(COL + NB * 8 <= P && wk.len() >= c_in * P, "row-kernel panel out of range");
    let mut blocks = rows.chunks_exact(R);
    for block in &mut blocks {
        // SAFETY: forwarded from the caller; the panel lies inside every row (asserted).
        unsafe { rows_block::<NB, R, P, COL>(x, c_in, block, wk, acc) };
    }
    for one in blocks.remainder().chunks_exact(1) {
        // SAFETY: as above.
        unsafe { rows_block::<NB, 1, P, COL>(x, c_in, one, wk, acc) };
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
#[inline]
unsafe fn rows_block<const NB: usize, const R: usize, const P: usize, const COL: usize>(
    x: &[f32],
    c_in: usize,
    block: &[(u32, u32)],
    wk: &[f32],
    acc: &mut [f32],
) {
    assert_eq!(block.len(), R, "row block of the wrong length");
    let mut xp = [x.as_ptr(); R];
    let mut ap = [acc.as_mut_ptr(); R];
    for ((xj, aj), &(r, i)) in xp.iter_mut().zip(ap.iter_mut()).zip(block) {
        *xj = x[i as usize * c_in..][..c_in].as_ptr();
        *aj = acc[r as usize * P + COL..][..NB * 8].as_mut_ptr();
    }
    let wp = wk[COL..].as_ptr();
    // SAFETY: each `xp[j]` points at c_in readable floats and each `ap[j]` at the panel's 8·NB
    // floats of distinct rows (checked by the slicing above); `wp` at c_in rows of P floats,
    // of which the panel reads 8·NB from column COL (the caller asserted COL + 8·NB ≤ P).
    unsafe {
        let mut a = [[_mm256_setzero_ps(); NB]; R];
        for (row, &aj) in a.iter_mut().zip(&ap) {
            for (b, v) in row.iter_mut().enumerate() {
                *v = _mm256_loadu_ps(aj.add(b * 8));
            }
        }
        for c in 0..c_in {
            let mut w: [__m256; NB] = [_mm256_setzero_ps(); NB];
            for (b, wb) in w.iter_mut().enumerate() {
                *wb = _mm256_loadu_ps(wp.add(c * P + b * 8));
            }
            for (row, &xj) in a.iter_mut().zip(&xp) {
                let v = _mm256_broadcast_ss(&*xj.add(c));
                for (acc, &wb) in row.iter_mut().zip(&w) {
                    *acc = _mm256_fmadd_ps(v, wb, *acc);
                }
            }
        }
        for (row, &aj) in a.iter().zip(&ap) {
            for (b, v) in row.iter().enumerate() {
                _mm256_storeu_ps(aj.add(b * 8), *v);
            }
        }
    }
}

/// Output rows per block of the weight gradient: its `dy` and `x` rows stay in L2 while every
/// channel tile passes over them.
const GRAD_BLOCK: usize = 1024;

/// The weight gradient over output rows `start..end`, `dW_k[c][o] = Σ x[in(o', k)][c] · dy[o'][o]`
/// (`[vol, c_in, c_out]`), or `None` if this CPU or width does not suit the kernel.
///
/// Every element sums its terms in output-row order, one FMA each, so a fixed row range gives the
/// same bits on any thread.
#[allow(clippy::too_many_arguments)]
pub(super) fn weight_grad_range(
    x: &[f32],
    c_in: usize,
    dy: &[f32],
    c_out: usize,
    table: &[u32],
    vol: usize,
    start: usize,
    end: usize,
) -> Option<Vec<f32>> {
    let n_in = x.len() / c_in.max(1);
    let end = end.min(dy.len() / c_out.max(1));
    let blocks = (start..end).step_by(GRAD_BLOCK).map(|o0| (o0, (o0 + GRAD_BLOCK).min(end)));
    let fill = |(o0, o1): (usize, usize), k: usize, rows: &mut Vec<(u32, u32)>| {
        rows.extend((o0..o1).filter_map(|o| {
            let i = table[o * vol + k];
            ((i as usize) < n_in).then_some((o as u32, i))
        }));
    };
    // SAFETY: `fill` lists output rows o < end ≤ dy's rows and input rows < n_in only.
    unsafe { weight_grad_lists(x, c_in, dy, c_out, vol, blocks, fill) }
}

/// The weight gradient of the children's convolution (`children_conv`) over parents
/// `start..end`, per folded slot `v = 8s + j`: `dW̃_v[c][o] = Σ_p x[pmap[p·27 + parent_offset[s][j]]][c]
/// · dy[8p + s][o]` (`[64, c_in, c_out]`), or `None` if this CPU or width does not suit the kernel.
/// Parents in order, one FMA per term: a fixed range gives the same bits on any thread.
#[allow(clippy::too_many_arguments)]
pub(super) fn children_weight_grad_range(
    x: &[f32],
    c_in: usize,
    dy: &[f32],
    c_out: usize,
    pmap: &[u32],
    parent_offset: &[[usize; 8]; 8],
    start: usize,
    end: usize,
) -> Option<Vec<f32>> {
    let n_in = x.len() / c_in.max(1);
    let end = end.min(dy.len() / c_out.max(1) / 8).min(pmap.len() / 27);
    let blocks = (start..end).step_by(GRAD_BLOCK / 8).map(|p0| (p0, (p0 + GRAD_BLOCK / 8).min(end)));
    let fill = |(p0, p1): (usize, usize), v: usize, rows: &mut Vec<(u32, u32)>| {
        let (s, k) = (v / 8, parent_offset[v / 8][v % 8]);
        rows.extend((p0..p1).filter_map(|p| {
            let i = pmap[p * 27 + k];
            ((i as usize) < n_in).then_some(((8 * p + s) as u32, i))
        }));
    };
    // SAFETY: `fill` lists output rows 8p + s < 8·end ≤ dy's rows and input rows < n_in only.
    unsafe { weight_grad_lists(x, c_in, dy, c_out, 64, blocks, fill) }
}

/// The weight-gradient core: for each block of output rows and each of `vol` offsets,
/// `fill(block, k, rows)` appends the `(output row, input row)` pairs at `k`, and
/// `dW_k += Σ x[input]ᵀ · dy[output]` over them, in the order listed; `None` if this CPU or width
/// does not suit the kernel.
///
/// # Safety
/// Every pair `fill` lists must have an output row `< dy.len() / c_out` and an input row
/// `< x.len() / c_in`.
unsafe fn weight_grad_lists(
    x: &[f32],
    c_in: usize,
    dy: &[f32],
    c_out: usize,
    vol: usize,
    blocks: impl Iterator<Item = (usize, usize)>,
    mut fill: impl FnMut((usize, usize), usize, &mut Vec<(u32, u32)>),
) -> Option<Vec<f32>> {
    if c_out == 0 || c_out > MAX_OUT || c_in == 0 || !cpu_has_avx2_fma() {
        return None;
    }
    let nb = c_out.div_ceil(8);
    let p = nb * 8;
    let mut dwp = vec![0.0f32; vol * c_in * p];
    let mut rows: Vec<(u32, u32)> = Vec::new();
    for block in blocks {
        for k in 0..vol {
            rows.clear();
            fill(block, k, &mut rows);
            debug_assert!(rows.iter().all(|&(o, i)| (i as usize) < x.len() / c_in && (o as usize) < dy.len() / c_out));
            if rows.is_empty() {
                continue;
            }
            let dwk = &mut dwp[k * c_in * p..][..c_in * p];
            #[cfg(target_arch = "x86_64")]
            // SAFETY: AVX2 + FMA checked above; input and output rows in range (the caller's
            // contract).
            unsafe {
                match nb {
                    1 => weight_grad_tiles::<1, 8, 8, 0>(x, c_in, dy, c_out, &rows, dwk, c_out),
                    2 => weight_grad_tiles::<2, 6, 16, 0>(x, c_in, dy, c_out, &rows, dwk, c_out),
                    3 => weight_grad_tiles::<3, 3, 24, 0>(x, c_in, dy, c_out, &rows, dwk, c_out),
                    // Two 16-wide panels of 6 channels each: 12 accumulators and 8 loads per 12
                    // FMAs, against 8 accumulators and 6 loads per 8 FMAs in one 32-wide panel.
                    4 => {
                        weight_grad_tiles::<2, 6, 32, 0>(x, c_in, dy, c_out, &rows, dwk, 16);
                        weight_grad_tiles::<2, 6, 32, 16>(x, c_in, dy, c_out, &rows, dwk, c_out - 16);
                    }
                    5 => {
                        weight_grad_tiles::<3, 3, 40, 0>(x, c_in, dy, c_out, &rows, dwk, 24);
                        weight_grad_tiles::<2, 6, 40, 24>(x, c_in, dy, c_out, &rows, dwk, c_out - 24);
                    }
                    _ => {
                        weight_grad_tiles::<3, 3, 48, 0>(x, c_in, dy, c_out, &rows, dwk, 24);
                        weight_grad_tiles::<3, 3, 48, 24>(x, c_in, dy, c_out, &rows, dwk, c_out - 24);
                    }
                }
            }
            #[cfg(not(target_arch = "x86_64"))]
            let _ = dwk;
        }
    }
    let mut dw = vec![0.0f32; vol * c_in * c_out];
    for (dst, src) in dw.chunks_exact_mut(c_out).zip(dwp.chunks_exact(p)) {
        dst.copy_from_slice(&src[..c_out]);
    }
    Some(dw)
}

/// `dwk[c][COL..COL + width] += Σ_(o,i) x[i][c] · dy[o][COL..COL + width]` for every input
/// channel, `RC` channels per pass; `dwk` rows are `P` floats wide (the padded output width).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn weight_grad_tiles<const NB: usize, const RC: usize, const P: usize, const COL: usize>(
    x: &[f32],
    c_in: usize,
    dy: &[f32],
    c_out: usize,
    rows: &[(u32, u32)],
    dwk: &mut [f32],
    width: usize,
) {
    let mut c0 = 0;
    while c0 + RC <= c_in {
        // SAFETY: forwarded from the caller; channels c0..c0+RC < c_in.
        unsafe { weight_grad_tile::<NB, RC, P, COL>(x, c_in, dy, c_out, rows, dwk, width, c0) };
        c0 += RC;
    }
    // The rest in tiles of 4, 2 and 1 channels (each pass re-reads the rows' gradients).
    if RC > 4 && c0 + 4 <= c_in {
        // SAFETY: as above.
        unsafe { weight_grad_tile::<NB, 4, P, COL>(x, c_in, dy, c_out, rows, dwk, width, c0) };
        c0 += 4;
    }
    if RC > 2 && c0 + 2 <= c_in {
        // SAFETY: as above.
        unsafe { weight_grad_tile::<NB, 2, P, COL>(x, c_in, dy, c_out, rows, dwk, width, c0) };
        c0 += 2;
    }
    while c0 < c_in {
        // SAFETY: as above.
        unsafe { weight_grad_tile::<NB, 1, P, COL>(x, c_in, dy, c_out, rows, dwk, width, c0) };
        c0 += 1;
    }
}

/// Lane masks: `MASKS[8 - n..][..8]` enables the first `n` lanes.
#[cfg(target_arch = "x86_64")]
static MASKS: [i32; 16] = [-1, -1, -1, -1, -1, -1, -1, -1, 0, 0, 0, 0, 0, 0, 0, 0];

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
#[inline]
#[allow(clippy::too_many_arguments)]
unsafe fn weight_grad_tile<const NB: usize, const RC: usize, const P: usize, const COL: usize>(
    x: &[f32],
    c_in: usize,
    dy: &[f32],
    c_out: usize,
    rows: &[(u32, u32)],
    dwk: &mut [f32],
    width: usize,
    c0: usize,
) {
    use std::arch::x86_64::{__m256i, _mm256_loadu_si256, _mm256_maskload_ps};
    let (p, col) = (P, COL);
    assert!(
        width > (NB - 1) * 8 && width <= NB * 8 && col + NB * 8 <= p && col + width <= c_out,
        "weight-gradient panel out of range"
    );
    let tail = width - (NB - 1) * 8;
    assert!(dwk.len() >= c_in * p && c0 + RC <= c_in, "weight-gradient tile out of range");
    // SAFETY: MASKS has 16 entries and 1 ≤ tail ≤ 8; dwk holds c_in·P floats (asserted), and
    // each row slice below is bounds-checked before its pointer is used.
    unsafe {
        let mask = _mm256_loadu_si256(MASKS[8 - tail..].as_ptr() as *const __m256i);
        let dp = dwk.as_mut_ptr().add(c0 * p + col);
        let mut acc = [[_mm256_setzero_ps(); NB]; RC];
        for (j, row) in acc.iter_mut().enumerate() {
            for (b, a) in row.iter_mut().enumerate() {
                *a = _mm256_loadu_ps(dp.add(j * p + b * 8));
            }
        }
        for &(o, i) in rows {
            let g = dy[o as usize * c_out + col..][..width].as_ptr();
            let xr = x[i as usize * c_in + c0..][..RC].as_ptr();
            let mut d = [_mm256_setzero_ps(); NB];
            for (b, db) in d.iter_mut().enumerate() {
                *db = if b + 1 == NB { _mm256_maskload_ps(g.add(b * 8), mask) } else { _mm256_loadu_ps(g.add(b * 8)) };
            }
            for (j, row) in acc.iter_mut().enumerate() {
                let v = _mm256_broadcast_ss(&*xr.add(j));
                for (a, &db) in row.iter_mut().zip(&d) {
                    *a = _mm256_fmadd_ps(v, db, *a);
                }
            }
        }
        for (j, row) in acc.iter().enumerate() {
            for (b, a) in row.iter().enumerate() {
                _mm256_storeu_ps(dp.add(j * p + b * 8), *a);
            }
        }
    }
}
