//! The submanifold convolution that follows SG-NN's generative upsampling, computed on the
//! parents: the forward pass (inference and training) and both gradients (training).
//!
//! An expansion gives every kept site all eight children, each carrying its parent's features.
//! For a child `2p + b` (`b ∈ {0, 1}³`) the 3³ neighbour at offset `d` exists exactly when its
//! parent `⌊(2p + b + d) / 2⌋ = p + e` does, and carries that parent's features; per axis `e` is
//! `−1` or `0` for `b = 0` and `0` or `+1` for `b = 1`. So each child reads only 8 parent rows,
//! through folded weights `W̃_{b,e} = Σ_{d → e} W_d` (1, 2, 4 or 8 of the 27 taps each):
//! 27 / 8 ≈ 3.4× fewer multiply-adds than the convolution of the expanded children, and no kernel
//! map over the children (the parents' own submanifold map gives the 8 neighbours).
//!
//! The input gradient goes to the parents directly (the expansion's adjoint, a sum over the eight
//! children, is folded in: a parent `q` read by child `s` of `p` in slot `j` is `p`'s neighbour at
//! the slot's offset, so `p` is `q`'s at the mirrored one); the weight gradient is taken per slot
//! and unfolded onto the 27 taps. Every result equals the children's convolution's up to the
//! rounding of the folded sums (the taps are added before the product instead of after); each is
//! deterministic and bit-identical at any thread count (fixed chunks and groups, fixed order).

use rayon::prelude::*;

use super::conv::{SparseConvError, WEIGHT_GRAD_GROUPS, check};
use super::row_kernel::{self, PackedWeights, Scratch};
use super::{ConvWeights, KernelMap, MapKind, NONE};

/// Parents per work item (their 8 children's accumulators, ≤ 1024 × 48 floats, stay in L2).
const PARENTS_PER_CHUNK: usize = 128;

/// Index of offset `e` in the x-major 3³ cube.
fn cube_index(e: [i32; 3]) -> usize {
    ((e[0] + 1) * 9 + (e[1] + 1) * 3 + (e[2] + 1)) as usize
}

/// The parent offset read by child `s` (bit 0 = x, as [`super::Coord::child`]) in its folded
/// slot `j` (bit `a` chooses the lower or upper parent on axis `a`), as an index into the parents'
/// 3³ map.
fn parent_offset(s: usize, j: usize) -> [i32; 3] {
    [0, 1, 2].map(|a| ((s >> a) & 1) as i32 + ((j >> a) & 1) as i32 - 1)
}

/// `[s][j]` → the parents' map offset index of [`parent_offset`].
fn parent_offsets() -> [[usize; 8]; 8] {
    std::array::from_fn(|s| std::array::from_fn(|j| cube_index(parent_offset(s, j))))
}

/// The 27 child-level taps folded into slot `(s, j)`, ascending.
fn folded_taps(s: usize, j: usize) -> impl Iterator<Item = usize> {
    let e = parent_offset(s, j);
    (0..27).filter(move |&k| {
        let d = [k as i32 / 9 - 1, (k as i32 / 3) % 3 - 1, k as i32 % 3 - 1];
        (0..3).all(|a| (((s >> a) & 1) as i32 + d[a]).div_euclid(2) == e[a])
    })
}

/// The folded weights `[64, c_in, c_out]`, slot `8s + j`, each the sum of its taps in ascending
/// order.
fn folded(w: &ConvWeights) -> Vec<f32> {
    let block = w.c_in * w.c_out;
    let mut out = vec![0.0f32; 64 * block];
    for (v, dst) in out.chunks_exact_mut(block).enumerate() {
        for k in folded_taps(v / 8, v % 8) {
            dst.iter_mut().zip(&w.w[k * block..][..block]).for_each(|(d, s)| *d += s);
        }
    }
    out
}

/// The submanifold 3³ convolution of the children of a set (all eight per site, child row
/// `8r + o` = child `o` of site `r`, as [`super::CoordSet::children`] makes them), each child
/// carrying its parent's features, computed from the parents' rows and the parents' own
/// submanifold 3³ map. Equal to [`super::conv_forward`] on the expanded rows with the children's
/// map up to rounding (see the module).
///
/// # Shapes
/// * `parents`: `[parent_map.n_in(), c_in]` → returns `[8 · parent_map.n_in(), c_out]`;
/// * `weights`: 27 taps (`[27, c_in, c_out]`).
pub fn conv_forward_of_children(
    parents: &[f32],
    parent_map: &KernelMap,
    weights: &ConvWeights,
    relu: bool,
) -> Result<Vec<f32>, SparseConvError> {
    validate(parent_map, weights)?;
    let (ci, co) = (weights.c_in, weights.c_out);
    let n = parent_map.n_in();
    check("parent features", parents.len(), n * ci)?;
    let mut y = vec![0.0f32; 8 * n * co];
    if co == 0 {
        return Ok(y);
    }
    let w = folded(weights);
    let offsets = parent_offsets();
    let table = parent_map.table();
    let bias = weights.bias.as_deref();
    match PackedWeights::new(&w, 64, ci, co, bias) {
        Some(packed) => {
            y.par_chunks_mut(PARENTS_PER_CHUNK * 8 * co).enumerate().for_each_init(Scratch::default, |scratch, (c, out)| {
                row_kernel::children_chunk(parents, table, &offsets, &packed, co, c * PARENTS_PER_CHUNK, relu, out, scratch)
            })
        }
        None => y.par_chunks_mut(PARENTS_PER_CHUNK * 8 * co).enumerate().for_each(|(c, out)| {
            for (r, row) in out.chunks_exact_mut(co).enumerate() {
                let (p, s) = (c * PARENTS_PER_CHUNK + r / 8, r % 8);
                match bias {
                    Some(b) => row.copy_from_slice(b),
                    None => row.fill(0.0),
                }
                for (j, &k) in offsets[s].iter().enumerate() {
                    let i = table[p * 27 + k];
                    if i == NONE {
                        continue;
                    }
                    let wv = &w[(8 * s + j) * ci * co..][..ci * co];
                    for (&xa, wr) in parents[i as usize * ci..][..ci].iter().zip(wv.chunks_exact(co)) {
                        row.iter_mut().zip(wr).for_each(|(o, &wb)| *o += xa * wb);
                    }
                }
                if relu {
                    row.iter_mut().for_each(|v| *v = v.max(0.0));
                }
            }
        }),
    }
    Ok(y)
}

/// The parents' map must be a submanifold 3³ one, the weights 27 taps of matching sizes.
fn validate(parent_map: &KernelMap, weights: &ConvWeights) -> Result<(), SparseConvError> {
    check("kernel volume of the weights", weights.volume, 27)?;
    let kernel = match parent_map.kind() {
        MapKind::Submanifold { kernel } => kernel as usize,
        MapKind::Down => 0,
    };
    check("kernel edge of the parents' submanifold map", kernel, 3)?;
    check("weights", weights.w.len(), 27 * weights.c_in * weights.c_out)?;
    if let Some(b) = &weights.bias {
        check("bias", b.len(), weights.c_out)?;
    }
    Ok(())
}

/// The input gradient of [`conv_forward_of_children`] with respect to the parents' features:
/// `d_parents[q] = Σ_{(p, s, j): p's child s reads q in slot j} dy[8p + s] · W̃ᵀ_{s,j}` — the
/// expansion's adjoint (the sum over a parent's eight children) folded in.
///
/// # Shapes
/// * `dy`: `[8 · parent_map.n_in(), c_out]` → returns `[parent_map.n_in(), c_in]`.
pub fn conv_input_grad_of_children(
    dy: &[f32],
    parent_map: &KernelMap,
    weights: &ConvWeights,
) -> Result<Vec<f32>, SparseConvError> {
    validate(parent_map, weights)?;
    let (ci, co) = (weights.c_in, weights.c_out);
    let n = parent_map.n_in();
    check("output gradient of the children", dy.len(), 8 * n * co)?;
    let mut dx = vec![0.0f32; n * ci];
    if ci == 0 {
        return Ok(dx);
    }
    // W̃ᵀ per slot: [64, c_out, c_in].
    let wt = ConvWeights { volume: 64, c_in: ci, c_out: co, w: folded(weights), bias: None }.transposed(false);
    let offsets = parent_offsets();
    let table = parent_map.table();
    match PackedWeights::new(&wt, 64, co, ci, None) {
        Some(packed) => {
            dx.par_chunks_mut(PARENTS_PER_CHUNK * ci).enumerate().for_each_init(Scratch::default, |scratch, (c, out)| {
                row_kernel::children_input_grad_chunk(dy, table, &offsets, &packed, ci, c * PARENTS_PER_CHUNK, out, scratch)
            })
        }
        None => dx.par_chunks_mut(PARENTS_PER_CHUNK * ci).enumerate().for_each(|(c, out)| {
            for (r, row) in out.chunks_exact_mut(ci).enumerate() {
                let q = c * PARENTS_PER_CHUNK + r;
                for v in 0..64 {
                    let (s, k) = (v / 8, 26 - offsets[v / 8][v % 8]);
                    let p = table[q * 27 + k];
                    if p == NONE {
                        continue;
                    }
                    let g = &dy[(8 * p as usize + s) * co..][..co];
                    for (&gb, wr) in g.iter().zip(wt[v * ci * co..][..ci * co].chunks_exact(ci)) {
                        row.iter_mut().zip(wr).for_each(|(d, &wv)| *d += gb * wv);
                    }
                }
            }
        }),
    }
    Ok(dx)
}

/// The weight and bias gradients of [`conv_forward_of_children`]: `dW_k = Σ_{slots (s, j) ∋ k}
/// Σ_p x[p's neighbour in slot j]ᵀ · dy[8p + s]` (`[27, c_in, c_out]`) and `Σ dy` (`[c_out]`),
/// summed over fixed groups of parents in order (the same bits at any thread count).
///
/// # Shapes
/// * `parents`: `[parent_map.n_in(), c_in]`, `dy`: `[8 · parent_map.n_in(), c_out]`.
pub fn conv_weight_grad_of_children(
    parents: &[f32],
    dy: &[f32],
    parent_map: &KernelMap,
    weights: &ConvWeights,
) -> Result<(Vec<f32>, Vec<f32>), SparseConvError> {
    validate(parent_map, weights)?;
    let (ci, co) = (weights.c_in, weights.c_out);
    let n = parent_map.n_in();
    check("parent features", parents.len(), n * ci)?;
    check("output gradient of the children", dy.len(), 8 * n * co)?;
    let offsets = parent_offsets();
    let table = parent_map.table();
    let per_group = n.div_ceil(WEIGHT_GRAD_GROUPS).max(1);
    let partials: Vec<(Vec<f32>, Vec<f32>)> = (0..WEIGHT_GRAD_GROUPS)
        .into_par_iter()
        .map(|g| {
            let (start, end) = ((g * per_group).min(n), ((g + 1) * per_group).min(n));
            let mut db = vec![0.0f32; co];
            for row in dy[8 * start * co..8 * end * co].chunks_exact(co.max(1)) {
                db.iter_mut().zip(row).for_each(|(d, v)| *d += v);
            }
            if let Some(dw) = row_kernel::children_weight_grad_range(parents, ci, dy, co, table, &offsets, start, end) {
                return (dw, db);
            }
            let mut dw = vec![0.0f32; 64 * ci * co];
            for p in start..end {
                for (v, dwv) in dw.chunks_exact_mut((ci * co).max(1)).enumerate().take(64) {
                    let (s, k) = (v / 8, offsets[v / 8][v % 8]);
                    let i = table[p * 27 + k];
                    if i == NONE {
                        continue;
                    }
                    let (xr, g) = (&parents[i as usize * ci..][..ci], &dy[(8 * p + s) * co..][..co]);
                    for (&xa, dr) in xr.iter().zip(dwv.chunks_exact_mut(co.max(1))) {
                        dr.iter_mut().zip(g).for_each(|(d, &gb)| *d += xa * gb);
                    }
                }
            }
            (dw, db)
        })
        .collect();
    let mut dws = vec![0.0f32; 64 * ci * co];
    let mut db = vec![0.0f32; co];
    for (pw, pb) in &partials {
        dws.iter_mut().zip(pw).for_each(|(d, p)| *d += p);
        db.iter_mut().zip(pb).for_each(|(d, p)| *d += p);
    }
    // Unfold: each tap's gradient is the sum of its slots' (ascending).
    let block = ci * co;
    let mut dw = vec![0.0f32; 27 * block];
    for v in 0..64 {
        for k in folded_taps(v / 8, v % 8) {
            dw[k * block..][..block].iter_mut().zip(&dws[v * block..][..block]).for_each(|(d, s)| *d += s);
        }
    }
    Ok((dw, db))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_tap_folds_into_exactly_one_slot_per_child() {
        for s in 0..8 {
            let mut seen = [0; 27];
            for j in 0..8 {
                let taps: Vec<usize> = folded_taps(s, j).collect();
                assert!(!taps.is_empty() && taps.len() <= 8, "slot ({s}, {j}): {taps:?}");
                taps.iter().for_each(|&k| seen[k] += 1);
            }
            assert_eq!(seen, [1; 27], "child {s}");
        }
        // Child 0 on axis x: tap dx = −1 reads the parent at −1, taps 0 and +1 the parent itself.
        assert_eq!(parent_offset(0, 0), [-1, -1, -1]);
        assert_eq!(parent_offset(7, 7), [1, 1, 1]);
        assert_eq!(folded_taps(0, 7).count(), 8);
        assert_eq!(folded_taps(0, 0).collect::<Vec<_>>(), vec![0]);
    }
}
