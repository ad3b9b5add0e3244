//! Kernel maps ("rulebooks"): for every output site and kernel offset, the input row it reads.

use std::time::Instant;

use rayon::prelude::*;

use super::{Coord, CoordSet};

/// "No input at this offset" in a neighbour table.
pub const NONE: u32 = u32::MAX;

/// What a kernel map connects.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum MapKind {
    /// Submanifold convolution with an odd kernel size: output set = input set.
    Submanifold {
        /// Kernel edge, odd.
        kernel: u32,
    },
    /// Strided convolution, kernel 2, stride 2: output site `floor(c / 2)`, active if any child is.
    Down,
}

/// A precomputed kernel map between an input and an output coordinate set.
///
/// `table[o · volume + k]` is the input row read by output row `o` at kernel offset `k`, or
/// [`NONE`]. Within one offset the map is injective in both directions, so output rows (and, for
/// the input gradient, input rows) can be processed in parallel without races.
#[derive(Debug)]
pub struct KernelMap {
    kind: MapKind,
    n_in: usize,
    n_out: usize,
    offsets: Vec<[i32; 3]>,
    table: Vec<u32>,
    /// The transpose (input row → output row per offset); `None` for submanifold maps, whose
    /// transpose is the table itself with mirrored offsets.
    transpose: Option<Vec<u32>>,
    pairs: usize,
    build_seconds: f64,
}

/// The offsets of a cubic kernel of odd edge `k`, x-major.
fn cube_offsets(k: u32) -> Vec<[i32; 3]> {
    let r = (k / 2) as i32;
    let mut v = Vec::with_capacity((k * k * k) as usize);
    for dx in -r..=r {
        for dy in -r..=r {
            for dz in -r..=r {
                v.push([dx, dy, dz]);
            }
        }
    }
    v
}

/// The 8 child offsets of a 2×2×2 kernel, in [`Coord::child`] order (bit 0 = x).
fn child_offsets() -> Vec<[i32; 3]> {
    (0..8).map(|o: i32| [o & 1, (o >> 1) & 1, (o >> 2) & 1]).collect()
}

/// A set's rows in a dense array over its bounding box (batch, x, y, z; z fastest), for sets
/// that fill enough of their box: every lookup of [`KernelMap::submanifold`] one array read
/// instead of a hash probe, with the same rows.
struct DenseRows {
    lo: [i64; 4],
    dims: [i64; 4],
    rows: Vec<u32>,
}

impl DenseRows {
    /// Cells of the box allowed per site (a surface band fills its box at 1/3–1/8 on the scenes
    /// measured; a sparser set keeps its hash index).
    const CELLS_PER_SITE: i64 = 16;

    fn of(set: &CoordSet) -> Option<DenseRows> {
        let first = set.coords().first()?;
        let mut lo = [first.batch as i64, first.x as i64, first.y as i64, first.z as i64];
        let mut hi = lo;
        for c in set.coords() {
            let v = [c.batch as i64, c.x as i64, c.y as i64, c.z as i64];
            for k in 0..4 {
                lo[k] = lo[k].min(v[k]);
                hi[k] = hi[k].max(v[k]);
            }
        }
        let dims = [0, 1, 2, 3].map(|k| hi[k] - lo[k] + 1);
        let cells = dims.iter().try_fold(1i64, |a, &d| a.checked_mul(d))?;
        if cells > Self::CELLS_PER_SITE * set.len() as i64 + 4096 {
            return None;
        }
        let mut rows = vec![NONE; cells as usize];
        let g = DenseRows { lo, dims, rows: Vec::new() };
        for (r, c) in set.coords().iter().enumerate() {
            rows[g.cell([c.batch as i64, c.x as i64, c.y as i64, c.z as i64])? as usize] = r as u32;
        }
        Some(DenseRows { rows, ..g })
    }

    /// The cell of `v`, if inside the box.
    #[inline]
    fn cell(&self, v: [i64; 4]) -> Option<i64> {
        let mut i = 0;
        for ((&x, &lo), &d) in v.iter().zip(&self.lo).zip(&self.dims) {
            let l = x - lo;
            if l < 0 || l >= d {
                return None;
            }
            i = i * d + l;
        }
        Some(i)
    }

    /// The row of the site at `c + d`, or [`NONE`].
    #[inline]
    fn row(&self, c: Coord, d: [i32; 3]) -> u32 {
        let v = [c.batch as i64, c.x as i64 + d[0] as i64, c.y as i64 + d[1] as i64, c.z as i64 + d[2] as i64];
        self.cell(v).map_or(NONE, |i| self.rows[i as usize])
    }
}

impl KernelMap {
    /// The submanifold map of `set` with an odd `kernel` edge (3 for SG-NN). `None` for an even
    /// or zero kernel.
    pub fn submanifold(set: &CoordSet, kernel: u32) -> Option<KernelMap> {
        KernelMap::submanifold_via(set, kernel, DenseRows::of(set))
    }

    /// [`KernelMap::submanifold`] looking neighbours up in `grid` if given, else in the set's
    /// hash index (the same rows either way).
    fn submanifold_via(set: &CoordSet, kernel: u32, grid: Option<DenseRows>) -> Option<KernelMap> {
        if kernel.is_multiple_of(2) {
            return None;
        }
        let t = Instant::now();
        let offsets = cube_offsets(kernel);
        let vol = offsets.len();
        let mut table = vec![NONE; set.len() * vol];
        match grid {
            // Sites packed in their bounding box: one array read per neighbour, and the three
            // z-neighbours of an (x, y) column share a cache line.
            Some(grid) => table.par_chunks_mut(vol * 1024).enumerate().for_each(|(chunk, rows)| {
                for (r, slots) in rows.chunks_mut(vol).enumerate() {
                    let c = set.coords()[chunk * 1024 + r];
                    for (slot, d) in slots.iter_mut().zip(&offsets) {
                        *slot = grid.row(c, *d);
                    }
                }
            }),
            None => table.par_chunks_mut(vol * 1024).enumerate().for_each(|(chunk, rows)| {
                for (r, slots) in rows.chunks_mut(vol).enumerate() {
                    let c = set.coords()[chunk * 1024 + r];
                    for (slot, d) in slots.iter_mut().zip(&offsets) {
                        if let Some(i) = c.offset_key(*d).and_then(|k| set.find_key(k)) {
                            *slot = i;
                        }
                    }
                }
            }),
        }
        let pairs = table.iter().filter(|&&i| i != NONE).count();
        let kind = MapKind::Submanifold { kernel };
        Some(KernelMap {
            kind,
            n_in: set.len(),
            n_out: set.len(),
            offsets,
            table,
            transpose: None,
            pairs,
            build_seconds: t.elapsed().as_secs_f64(),
        })
    }

    /// The map of a strided convolution (kernel 2, stride 2) from `fine` to `coarse`, where
    /// `coarse` holds every parent of `fine` (as [`CoordSet::downsample`] makes it). `None` if a
    /// parent is missing from `coarse`.
    pub fn down(fine: &CoordSet, coarse: &CoordSet) -> Option<KernelMap> {
        let t = Instant::now();
        let offsets = child_offsets();
        let mut table = vec![NONE; coarse.len() * 8];
        let mut transpose = vec![NONE; fine.len() * 8];
        for (i, &c) in fine.coords().iter().enumerate() {
            let p = coarse.find_key(c.parent().key_unchecked())?;
            let o = c.child_index();
            table[p as usize * 8 + o] = i as u32;
            transpose[i * 8 + o] = p;
        }
        Some(KernelMap {
            kind: MapKind::Down,
            n_in: fine.len(),
            n_out: coarse.len(),
            offsets,
            table,
            transpose: Some(transpose),
            pairs: fine.len(),
            build_seconds: t.elapsed().as_secs_f64(),
        })
    }

    /// What this map connects.
    pub fn kind(&self) -> MapKind {
        self.kind
    }

    /// Input rows.
    pub fn n_in(&self) -> usize {
        self.n_in
    }

    /// Output rows.
    pub fn n_out(&self) -> usize {
        self.n_out
    }

    /// Kernel volume (27 for 3³, 8 for the strided map).
    pub fn volume(&self) -> usize {
        self.offsets.len()
    }

    /// The kernel offsets, in weight order.
    pub fn offsets(&self) -> &[[i32; 3]] {
        &self.offsets
    }

    /// The neighbour table `[n_out × volume]`.
    pub fn table(&self) -> &[u32] {
        &self.table
    }

    /// Number of (input, output, offset) pairs: the multiply-adds per channel pair.
    pub fn pairs(&self) -> usize {
        self.pairs
    }

    /// Seconds spent building the map.
    pub fn build_seconds(&self) -> f64 {
        self.build_seconds
    }

    /// Bytes of its tables (the map's memory).
    pub fn heap_bytes(&self) -> usize {
        4 * (self.table.capacity() + self.transpose.as_ref().map_or(0, Vec::capacity))
    }

    /// The transposed table `[n_in × volume]` and the offset permutation to apply to the
    /// weights: `(table, None)` means offset `k` of the transpose uses weight `k`; for
    /// submanifold maps the table itself is returned with `Some(mirror)`, offset `k` using
    /// weight `volume − 1 − k`.
    pub(crate) fn transposed(&self) -> (&[u32], bool) {
        match &self.transpose {
            Some(t) => (t, false),
            None => (&self.table, true),
        }
    }

    /// The input row of output row `o` at offset `k`.
    pub fn input_of(&self, o: usize, k: usize) -> Option<u32> {
        let i = self.table[o * self.volume() + k];
        (i != NONE).then_some(i)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_dense_box_lookup_builds_the_hash_lookups_map() {
        // A band-like set (dense in its box), two batches, and a set too sparse for the box.
        let mut band = Vec::new();
        for b in 0..2u32 {
            for x in -5..7 {
                for y in 0..9 {
                    for z in 0..3 {
                        if (x * 7 + y * 3 + z + b as i32) % 4 != 0 {
                            band.push(Coord::new(b, x, y, z + x / 2));
                        }
                    }
                }
            }
        }
        let sparse = vec![Coord::new(0, 0, 0, 0), Coord::new(0, 1, 0, 0), Coord::new(0, 4000, -3000, 900)];
        for coords in [band, sparse] {
            let set = CoordSet::new(coords, 1).expect("distinct");
            let dense = DenseRows::of(&set);
            let hashed = KernelMap::submanifold_via(&set, 3, None).expect("map");
            match dense {
                Some(g) => {
                    let m = KernelMap::submanifold_via(&set, 3, Some(g)).expect("map");
                    assert_eq!(m.table(), hashed.table());
                    assert_eq!(m.pairs, hashed.pairs);
                }
                None => assert!(set.len() == 3, "only the far-apart set falls back to the hash index"),
            }
            assert_eq!(KernelMap::submanifold(&set, 3).expect("map").table(), hashed.table());
        }
    }
}
