//! Row maps between coordinate sets: unpooling (child ← parent), child expansion, and
//! coordinate-matched skip joins; gathers and their adjoint scatter-adds.

use rayon::prelude::*;

use super::{CoordSet, NONE};

/// Rows per parallel work item of the gathers and lookups (each row is independent, so the
/// results are the same at any thread count).
const ROWS_PER_TASK: usize = 4096;

/// For every destination row, the source row it reads (or [`NONE`]).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct RowMap {
    src: Vec<u32>,
    n_src: usize,
}

impl RowMap {
    /// Unpooling: every site of `fine` reads its parent `floor(c / 2)` in `coarse`. `None` if a
    /// parent is missing.
    pub fn parents(fine: &CoordSet, coarse: &CoordSet) -> Option<RowMap> {
        let src = fine
            .coords()
            .par_iter()
            .with_min_len(ROWS_PER_TASK)
            .map(|c| coarse.find_key(c.parent().key_unchecked()))
            .collect::<Option<Vec<u32>>>()?;
        Some(RowMap { src, n_src: coarse.len() })
    }

    /// Child expansion: row `8r + o` of [`CoordSet::children`] reads parent row `r`.
    pub fn expansion(parents: usize) -> RowMap {
        RowMap { src: (0..parents as u32).flat_map(|r| std::iter::repeat_n(r, 8)).collect(), n_src: parents }
    }

    /// Skip join: every site of `dst` reads the same site of `src`, if present.
    pub fn matching(dst: &CoordSet, src: &CoordSet) -> RowMap {
        let rows = dst
            .coords()
            .par_iter()
            .with_min_len(ROWS_PER_TASK)
            .map(|c| src.find_key(c.key_unchecked()).unwrap_or(NONE))
            .collect();
        RowMap { src: rows, n_src: src.len() }
    }

    /// Destination rows.
    pub fn len(&self) -> usize {
        self.src.len()
    }

    /// True if there are no destination rows.
    pub fn is_empty(&self) -> bool {
        self.src.is_empty()
    }

    /// Source rows.
    pub fn n_src(&self) -> usize {
        self.n_src
    }

    /// The source row of each destination row ([`NONE`] = absent).
    pub fn sources(&self) -> &[u32] {
        &self.src
    }
}

/// `out[r] = x[map(r)]` (zeros where absent).
///
/// # Shapes
/// * `x`: `[map.n_src(), c]` → `[map.len(), c]`.
pub fn gather_rows(x: &[f32], c: usize, map: &RowMap) -> Vec<f32> {
    debug_assert_eq!(x.len(), map.n_src * c);
    let mut out = vec![0.0; map.len() * c];
    if c == 0 {
        return out;
    }
    out.par_chunks_mut(ROWS_PER_TASK * c).zip(map.src.par_chunks(ROWS_PER_TASK)).for_each(|(out, src)| {
        for (dst, &s) in out.chunks_exact_mut(c).zip(src) {
            if s != NONE {
                dst.copy_from_slice(&x[s as usize * c..][..c]);
            }
        }
    });
    out
}

/// The adjoint of [`gather_rows`]: `dx[s] = Σ_{r: map(r) = s} dy[r]`, summed in row order.
///
/// # Shapes
/// * `dy`: `[map.len(), c]` → `[map.n_src(), c]`.
pub fn scatter_add_rows(dy: &[f32], c: usize, map: &RowMap) -> Vec<f32> {
    debug_assert_eq!(dy.len(), map.len() * c);
    let mut dx = vec![0.0; map.n_src * c];
    if c == 0 {
        return dx;
    }
    for (src, &s) in dy.chunks_exact(c).zip(&map.src) {
        if s != NONE {
            dx[s as usize * c..][..c].iter_mut().zip(src).for_each(|(d, v)| *d += v);
        }
    }
    dx
}

/// SG-NN's skip concatenation: `[dst features | src features at the same site, or zeros]`.
///
/// # Shapes
/// * `dst`: `[n, c_dst]`, `src`: `[map.n_src(), c_src]` → `[n, c_dst + c_src]`.
pub fn concat_skip(dst: &[f32], c_dst: usize, src: &[f32], c_src: usize, map: &RowMap) -> Vec<f32> {
    let c = c_dst + c_src;
    let mut out = vec![0.0; map.len() * c];
    if c == 0 {
        return out;
    }
    out.par_chunks_mut(ROWS_PER_TASK * c).enumerate().for_each(|(t, out)| {
        for (i, row) in out.chunks_exact_mut(c).enumerate() {
            let r = t * ROWS_PER_TASK + i;
            row[..c_dst].copy_from_slice(&dst[r * c_dst..][..c_dst]);
            let s = map.src[r];
            if s != NONE {
                row[c_dst..].copy_from_slice(&src[s as usize * c_src..][..c_src]);
            }
        }
    });
    out
}

/// The adjoint of [`concat_skip`]: `(d_dst [n, c_dst], d_src [n_src, c_src])`.
pub fn concat_skip_backward(d_out: &[f32], c_dst: usize, c_src: usize, map: &RowMap) -> (Vec<f32>, Vec<f32>) {
    let c = c_dst + c_src;
    let mut d_dst = vec![0.0; map.len() * c_dst];
    let mut d_src = vec![0.0; map.n_src * c_src];
    for (r, row) in d_out.chunks_exact(c.max(1)).enumerate().take(map.len()) {
        d_dst[r * c_dst..][..c_dst].copy_from_slice(&row[..c_dst]);
        let s = map.src[r];
        if s != NONE {
            d_src[s as usize * c_src..][..c_src].iter_mut().zip(&row[c_dst..]).for_each(|(d, v)| *d += v);
        }
    }
    (d_dst, d_src)
}
