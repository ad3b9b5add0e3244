//! One surface from two resolutions: the fine fusion where the scan observed, the network's
//! completion (resampled to the fine grid) only where it did not.
//!
//! The blend is defined on the TSDF, voxel by voxel, so marching cubes over the result gives a
//! single surface: every fine voxel holds exactly one value, from the scan if the scan has one
//! (a fused distance, including voxels just behind a surface, or carved free space), else from
//! the completion. There is no mesh stitching and so no crack or double layer at the seam; where
//! the completion's surface is offset from the observed one by a fraction of a voxel, the seam
//! is a small step of the one surface.
//!
//! # Grids
//! Both volumes are in the same aligned frame (z up, metres) with voxel centres at
//! `index · voxel_size`; the completion's voxel size is an integer multiple `k` of the fine one
//! (`k = 2` for a 4 cm model and a 2 cm scan). A fine voxel `j` lies at coarse index `j / k`;
//! its completed distance is the trilinear interpolation of the completion's distances at the
//! surrounding coarse voxels (those the network predicted; weights renormalised over them, more
//! than half of the weight required, so nothing is extrapolated past the completion), converted
//! from coarse to fine voxel units (× `k`) and clamped to the fine truncation.

use rayon::prelude::*;
use rustc_hash::{FxHashMap, FxHashSet};

use crate::fusion::{BLOCK_SIZE, BLOCK_VOXELS, TsdfVolume, VoxelValue, split_voxel, voxel_of};

/// Why two volumes cannot be blended.
#[derive(Debug, thiserror::Error)]
pub enum BlendError {
    /// The grids do not fit together.
    #[error("cannot blend: {0}")]
    Grids(String),
    /// A voxel left the addressable grid.
    #[error(transparent)]
    OutOfRange(#[from] crate::fusion::OutOfRange),
}

/// What the blend took from where.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct BlendStats {
    /// Completion voxels per fine voxel edge (`k`).
    pub factor: usize,
    /// Fine voxels filled from the completion.
    pub completed_voxels: usize,
    /// Fine blocks visited for the completion.
    pub blocks_visited: usize,
    /// Fine voxels marked free because the network's input saw their coarse voxels free (and
    /// the fine volume had no value there).
    pub free_from_scan: usize,
    /// Per fine block, the bits of the voxels filled from the completion (bit `i` of word
    /// `i / 64` for voxel `i`, as [`crate::fusion::Block::free`]).
    pub completed: FxHashMap<[i32; 3], [u64; 8]>,
}

impl BlendStats {
    /// True if fine voxel `v` was filled from the completion.
    pub fn is_completed(&self, v: [i32; 3]) -> bool {
        let (b, i) = split_voxel(v);
        self.completed.get(&b).is_some_and(|m| m[i >> 6] >> (i & 63) & 1 == 1)
    }

    /// True if fine voxel `v` of the blended volume holds the scan's own value (a fused
    /// distance or free space), not the completion's.
    pub fn from_scan(&self, blended: &TsdfVolume, v: [i32; 3]) -> bool {
        blended.get(v) != VoxelValue::Unobserved && !self.is_completed(v)
    }
}

/// Fine blocks planned in parallel at a time (bounds the memory of the plan).
const BLEND_BATCH: usize = 1024;

/// The integer ratio `coarse / fine` of two voxel sizes, if it is one (within 0.1 %).
pub fn voxel_ratio(coarse: f32, fine: f32) -> Option<usize> {
    if !(coarse > 0.0 && fine > 0.0) {
        return None;
    }
    let r = coarse / fine;
    let k = r.round();
    ((r - k).abs() <= 1e-3 * r && k >= 1.0).then_some(k as usize)
}

/// True if the network's input `scan` saw fine voxel `j` as free space beyond the fine
/// truncation band: every coarse voxel of its trilinear stencil (those with a positive weight)
/// is carved free or fused at least `min_sdf` coarse voxels in front of a surface.
fn seen_free(scan: &TsdfVolume, j: [i32; 3], k: i32, min_sdf: f32) -> bool {
    let base = j.map(|c| c.div_euclid(k));
    let odd = j.map(|c| c.rem_euclid(k) != 0);
    (0..8).all(|o| {
        let d = [o & 1, (o >> 1) & 1, o >> 2];
        (0..3).any(|a| d[a] == 1 && !odd[a])
            || match scan.get([base[0] + d[0], base[1] + d[1], base[2] + d[2]]) {
                VoxelValue::Free => true,
                VoxelValue::Fused { sdf, .. } => sdf >= min_sdf,
                VoxelValue::Unobserved => false,
            }
    })
}

/// The completed distance at fine voxel `j`, fine voxel units, clamped to `±tau_fine`.
fn resample(completion: &TsdfVolume, j: [i32; 3], k: i32, tau_fine: f32) -> Option<f32> {
    let base = j.map(|c| c.div_euclid(k));
    let frac = j.map(|c| c.rem_euclid(k) as f32 / k as f32);
    let (mut sum, mut weight) = (0.0f32, 0.0f32);
    for o in 0..8 {
        let d = [o & 1, (o >> 1) & 1, o >> 2];
        let w: f32 = (0..3).map(|a| if d[a] == 1 { frac[a] } else { 1.0 - frac[a] }).product();
        if w <= 0.0 {
            continue;
        }
        if let VoxelValue::Fused { sdf, .. } = completion.get([base[0] + d[0], base[1] + d[1], base[2] + d[2]]) {
            sum += w * sdf;
            weight += w;
        }
    }
    // More than half of the weight: a fine voxel half a coarse voxel beyond the completion's
    // last voxel (weight exactly ½) is not extrapolated into.
    (weight > 0.5 + 1e-3).then(|| (sum / weight * k as f32).clamp(-tau_fine, tau_fine))
}

/// Fills every voxel of `fine` that the scan never observed from `completion`, where the
/// completion has a distance there (in place: the fine grid and truncation stay; the scan's own
/// values, distances and free space, are kept unchanged). Memory grows with the completion's
/// surface: only fine blocks under completed voxels are visited, and the record of what was
/// filled is one bit per voxel of those blocks.
///
/// `scan` is the network's input: the same frames fused at the completion's voxel size. The
/// free space it saw is the scan's too: a fine voxel whose whole trilinear stencil of coarse
/// voxels `scan` saw as free (carved, or fused in front of a surface beyond the fine band) is
/// marked free in `fine` and never completed. So the fine fusion
/// need not carve free space itself (`sgnn-infer complete` fuses it without carving, which
/// saves a third of its time); a fine volume that was carved keeps its own free space as well.
/// At equal voxel sizes `scan` may be `fine`'s own source (a no-op then).
pub fn blend_completion(fine: &mut TsdfVolume, completion: &TsdfVolume, scan: &TsdfVolume) -> Result<BlendStats, BlendError> {
    let (gf, gc) = (fine.grid(), completion.grid());
    if gf.alignment != gc.alignment || scan.grid().alignment != gc.alignment {
        return Err(BlendError::Grids("the scan and the completion were fused with different up alignments".into()));
    }
    if voxel_ratio(gc.voxel_size, scan.grid().voxel_size) != Some(1) {
        return Err(BlendError::Grids(format!(
            "the network's input has {} m voxels, the completion {} m",
            scan.grid().voxel_size,
            gc.voxel_size
        )));
    }
    let k = voxel_ratio(gc.voxel_size, gf.voxel_size).ok_or_else(|| {
        BlendError::Grids(format!(
            "the completion's voxel size {} m is not an integer multiple of the scan's {} m",
            gc.voxel_size, gf.voxel_size
        ))
    })?;
    let ki = k as i32;
    let tau = fine.truncation();
    // A fine voxel is free if it lies beyond the fine band: every coarse voxel of its stencil at
    // least the fine truncation (in coarse voxels) in front of the surface, so that the
    // interpolated distance is too (as fine carving would have found).
    let min_sdf = (tau / k as f32).min(scan.truncation());
    // Fine blocks that hold a fine voxel whose trilinear stencil touches a completion voxel.
    let mut targets: FxHashSet<[i32; 3]> = FxHashSet::default();
    for b in completion.blocks() {
        if b.band.is_none() {
            continue;
        }
        let lo = b.coord.map(|c| (c * BLOCK_SIZE - 1) * ki);
        let hi = b.coord.map(|c| (c * BLOCK_SIZE + BLOCK_SIZE) * ki);
        let (blo, bhi) = (lo.map(|c| c.div_euclid(BLOCK_SIZE)), hi.map(|c| c.div_euclid(BLOCK_SIZE)));
        for x in blo[0]..=bhi[0] {
            for y in blo[1]..=bhi[1] {
                for z in blo[2]..=bhi[2] {
                    targets.insert([x, y, z]);
                }
            }
        }
    }
    let mut order: Vec<[i32; 3]> = targets.into_iter().collect();
    order.sort_unstable_by_key(|c| [c[2], c[1], c[0]]);
    let mut stats = BlendStats { factor: k, blocks_visited: order.len(), ..BlendStats::default() };
    // Blocks are read in parallel, a batch at a time, and written in order (the result does not
    // depend on the thread count).
    // A block's plan reads only that block of `fine`, so planning a batch before writing the
    // previous one's plans gives the same result as going block by block.
    let plan_block = |fine: &TsdfVolume, b: [i32; 3]| {
        let (mut filled, mut free) = (Vec::new(), [0u64; 8]);
        let block = fine.block(b);
        for i in 0..BLOCK_VOXELS {
            if block.is_some_and(|bl| bl.sample(i).is_some() || bl.is_free(i)) {
                continue;
            }
            let j = voxel_of(b, i);
            if seen_free(scan, j, ki, min_sdf) {
                free[i >> 6] |= 1 << (i & 63);
            } else if let Some(sdf) = resample(completion, j, ki, tau) {
                filled.push((i, sdf));
            }
        }
        (b, free, filled)
    };
    let mut planned = Vec::new();
    for batch in order.chunks(BLEND_BATCH) {
        planned.clear();
        let read = &*fine;
        batch.par_iter().map(|&b| plan_block(read, b)).collect_into_vec(&mut planned);
        for (b, free, filled) in planned.drain(..) {
            if free.iter().any(|&w| w != 0) {
                fine.set_free_mask(b, free)?;
                stats.free_from_scan += free.iter().map(|w| w.count_ones() as usize).sum::<usize>();
            }
            if filled.is_empty() {
                continue;
            }
            let mut mask = [0u64; 8];
            for &(i, sdf) in &filled {
                fine.set_fused(voxel_of(b, i), sdf, 1.0)?;
                mask[i >> 6] |= 1 << (i & 63);
            }
            stats.completed_voxels += filled.len();
            stats.completed.insert(b, mask);
        }
    }
    Ok(stats)
}

/// The two voxels of the marching-cubes edge that vertex `p` (metres) lies on, on a grid of
/// `voxel_size`: floor and ceiling along the axis where `p` is farthest from a voxel centre.
fn edge_voxels(p: [f32; 3], voxel_size: f32) -> [[i32; 3]; 2] {
    let q = p.map(|c| c / voxel_size);
    let off = q.map(|c| (c - c.round()).abs());
    let axis = (0..3).fold(0, |best, a| if off[a] > off[best] { a } else { best });
    let mut lo = q.map(|c| c.round() as i32);
    let mut hi = lo;
    lo[axis] = q[axis].floor() as i32;
    hi[axis] = q[axis].ceil() as i32;
    [lo, hi]
}

/// Adds per-vertex `CONFIDENCE` and `OBSERVED` to a mesh of a blended volume: `OBSERVED` is 1
/// exactly where both voxels of the vertex's marching-cubes edge hold the scan's own values
/// (the vertex comes from the scan), `CONFIDENCE` is 1 there and elsewhere the network's
/// occupancy probability at the nearest voxel of its finest level.
pub fn annotate_blended(mesh: &mut crate::mesh::TriMesh, done: &super::Completion, blended: &TsdfVolume, stats: &BlendStats) {
    annotate_blended_with(mesh, done, blended, stats, &super::completion::occupancy_probabilities(done));
}

/// [`annotate_blended`] with `CONFIDENCE` from `prob` (by voxel of the completion's grid; `None`:
/// 0), e.g. the calibrated acceptance ([`super::CompletedVoxels`]).
pub fn annotate_blended_with(
    mesh: &mut crate::mesh::TriMesh,
    done: &super::Completion,
    blended: &TsdfVolume,
    stats: &BlendStats,
    prob: &dyn Fn([i32; 3]) -> Option<f32>,
) {
    let (vf, vc) = (blended.grid().voxel_size, done.volume.grid().voxel_size);
    let mut confidence = Vec::with_capacity(mesh.positions.len());
    let mut observed = Vec::with_capacity(mesh.positions.len());
    for p in &mesh.positions {
        let seen = edge_voxels(*p, vf).iter().all(|&v| stats.from_scan(blended, v));
        observed.push(if seen { 1.0 } else { 0.0 });
        let c = if seen { 1.0 } else { prob(p.map(|c| (c / vc).round() as i32)).unwrap_or(0.0) };
        confidence.push(c);
    }
    mesh.scalars.push(("CONFIDENCE".into(), confidence));
    mesh.scalars.push(("OBSERVED".into(), observed));
}
