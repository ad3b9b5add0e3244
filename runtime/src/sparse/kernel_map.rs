//! Kernel maps ("rulebooks"): for every output site and kernel offset, the input row it reads.

use std::time::Instant;

use rayon::prelude::*;

use super::CoordSet;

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

impl KernelMap {
    /// The submanifold map of `set` with an odd `kernel` edge (3 for SG-NN). `None` for an even
    /// or zero kernel.
    pub fn submanifold(set: &CoordSet, kernel: u32) -> Option<KernelMap> {
        if kernel.is_multiple_of(2) {
            return None;
        }
        let t = Instant::now();
        let offsets = cube_offsets(kernel);
        let vol = offsets.len();
        let mut table = vec![NONE; set.len() * vol];
        table.par_chunks_mut(vol * 1024).enumerate().for_each(|(chunk, rows)| {
            for (r, slots) in rows.chunks_mut(vol).enumerate() {
                let c = set.coords()[chunk * 1024 + r];
                for (slot, d) in slots.iter_mut().zip(&offsets) {
                    if let Some(i) = c.offset_key(*d).and_then(|k| set.find_key(k)) {
                        *slot = i;
                    }
                }
            }
        });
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

    /// The table, to rewrite its input rows (the map is no longer the one its sets describe).
    pub(crate) fn table_mut(&mut self) -> &mut [u32] {
        &mut self.table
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
