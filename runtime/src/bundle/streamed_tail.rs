//! The finest level and the surface stage of a chunked run, streamed chunk by chunk into the
//! completion instead of gathered into scene-sized site sets.
//!
//! A chunked run keeps, per chunk, what the finest level and the surface stage predict inside the
//! chunk's core ([`super::complete_volume_chunked`]). Gathered over the scene, those two outputs
//! are the largest of a run: coordinates, a hash index, logits and distances for every candidate
//! and every predicted voxel of the scene's surface band (≈ 110 bytes per predicted voxel).
//! Streamed, each core's predicted distances go straight into the predicted volume — which the
//! completion returns anyway — and the finest level's occupancy probabilities into 8³ blocks of
//! `f32` ([`FinestProbabilities`], ≈ 10 bytes per candidate), read by the completion rule's
//! `conf` tests and the mesh's `CONFIDENCE`; the site funnel's counts are summed per core. So the
//! fine stages' memory is the chunk's, plus the outputs a user gets.
//!
//! The counts are exact: cores are aligned to the network's size multiple, so a site's parent and
//! grandparent lie in the core of the site, and distinct parents per core sum to the scene's.

use rustc_hash::{FxHashMap, FxHashSet};

use super::{ExecuteError, PlanResult, keep_rows};
use crate::fusion::{BLOCK_VOXELS, TsdfVolume, split_voxel};
use crate::sparse::Coord;

/// The finest level's occupancy probability (sigmoid of the logit) per candidate voxel, by voxel
/// index on the input's grid, in 8³ blocks (`NaN` where a block's voxel was no candidate).
#[derive(Clone, Debug, Default)]
pub struct FinestProbabilities {
    blocks: FxHashMap<[i32; 3], Box<[f32; BLOCK_VOXELS]>>,
}

impl FinestProbabilities {
    /// The probability of the candidate at voxel `v`, if it was one.
    pub fn get(&self, v: [i32; 3]) -> Option<f32> {
        let (b, i) = split_voxel(v);
        self.blocks.get(&b).map(|p| p[i]).filter(|p| !p.is_nan())
    }

    /// Records the candidate at voxel `v` with occupancy logit `logit`.
    pub fn insert_logit(&mut self, v: [i32; 3], logit: f32) {
        let (b, i) = split_voxel(v);
        self.blocks.entry(b).or_insert_with(|| Box::new([f32::NAN; BLOCK_VOXELS]))[i] = 1.0 / (1.0 + (-logit).exp());
    }

    /// Adds `other`'s candidates (a disjoint grid's, as parts of a scene have).
    pub fn absorb(&mut self, other: FinestProbabilities) {
        for (b, p) in other.blocks {
            match self.blocks.get_mut(&b) {
                None => {
                    self.blocks.insert(b, p);
                }
                Some(mine) => mine.iter_mut().zip(p.iter()).filter(|(_, q)| !q.is_nan()).for_each(|(m, q)| *m = *q),
            }
        }
    }

    /// Bytes held.
    pub fn bytes(&self) -> usize {
        self.blocks.len() * (std::mem::size_of::<[f32; BLOCK_VOXELS]>() + 32)
    }
}

/// What the site funnel needs of the streamed stages ([`super::SiteFunnel::of_completion`]).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct TailCounts {
    /// The finest level's index (0: nothing streamed yet); its sites are at full resolution.
    pub level: usize,
    /// Its candidates.
    pub candidates: usize,
    /// Distinct grandparents of its candidates (sites two strides up).
    pub candidate_grandparents: usize,
    /// Sites of the surface stage (the finest level's kept sites).
    pub surface_sites: usize,
    /// Distinct parents of the surface sites.
    pub surface_parents: usize,
    /// Surface sites whose predicted distance is under one voxel.
    pub surface_near: usize,
}

impl TailCounts {
    /// Adds another part's counts.
    pub fn add(&mut self, o: &TailCounts) {
        self.level = self.level.max(o.level);
        self.candidates += o.candidates;
        self.candidate_grandparents += o.candidate_grandparents;
        self.surface_sites += o.surface_sites;
        self.surface_parents += o.surface_parents;
        self.surface_near += o.surface_near;
    }
}

/// The finest level and surface stage of a chunked run, streamed (see the module docs).
#[derive(Clone, Debug, Default)]
pub struct StreamedTail {
    /// The finest level's occupancy probabilities.
    pub probabilities: FinestProbabilities,
    /// The streamed stages' site counts.
    pub counts: TailCounts,
}

/// Receives each chunk's core outputs of the streamed stages ([`super::Bundle`]'s chunked run).
pub(super) struct TailSink {
    /// Voxel index of the scene grid's local cell (0, 0, 0).
    lo: [i32; 3],
    tau: f32,
    threshold: f32,
    /// The predicted volume, filled core by core.
    pub(super) volume: TsdfVolume,
    pub(super) tail: StreamedTail,
}

impl TailSink {
    /// A sink writing into an empty volume on `grid` with truncation `tau`; the scene grid starts
    /// at voxel `lo`; `threshold` is the occupancy logit a plan without a surface stage keeps.
    pub(super) fn new(grid: crate::fusion::VoxelGrid, tau: f32, threshold: f32, lo: [i32; 3]) -> TailSink {
        TailSink { lo, tau, threshold, volume: TsdfVolume::new(grid, tau), tail: StreamedTail::default() }
    }

    /// One chunk's outputs `r` (chunk-local coordinates); `core` says whether a site of a stride
    /// lies in the chunk's core, `origin` is the chunk's voxel origin on the scene grid. Writes in
    /// the order the gathered run would (`predicted_volume` of the merged sets), so the volume is
    /// the same.
    pub(super) fn take(
        &mut self,
        r: &PlanResult,
        origin: [i32; 3],
        core: &dyn Fn(&Coord, i32) -> bool,
    ) -> Result<(), ExecuteError> {
        let lo = self.lo;
        let voxel = |c: &Coord| [c.x + origin[0] + lo[0], c.y + origin[1] + lo[1], c.z + origin[2] + lo[2]];
        let range = |e: crate::fusion::OutOfRange| ExecuteError::Input(e.to_string());
        let last = r.levels.last();
        if let Some(l) = last {
            if l.set.stride() != 1 {
                return Err(ExecuteError::Input(format!(
                    "the finest level {} has stride {}: only a full-resolution level streams",
                    l.level,
                    l.set.stride()
                )));
            }
            self.tail.counts.level = l.level;
            let mut grand = FxHashSet::default();
            for (i, p) in l.set.coords().iter().enumerate() {
                if core(p, 1) {
                    self.tail.probabilities.insert_logit(voxel(p), l.occ[i]);
                    self.tail.counts.candidates += 1;
                    grand.insert([p.x >> 2, p.y >> 2, p.z >> 2]);
                }
            }
            self.tail.counts.candidate_grandparents += grand.len();
        }
        let tau = self.tau;
        match (&r.surface, last) {
            (Some((set, sdf)), _) => {
                let mut parents = FxHashSet::default();
                for (p, &s) in set.coords().iter().zip(sdf) {
                    if core(p, 1) {
                        self.volume.set_fused(voxel(p), s.clamp(-tau, tau), 1.0).map_err(range)?;
                        parents.insert([p.x >> 1, p.y >> 1, p.z >> 1]);
                        self.tail.counts.surface_sites += 1;
                        self.tail.counts.surface_near += usize::from(s.abs() < 1.0);
                    }
                }
                self.tail.counts.surface_parents += parents.len();
            }
            (None, Some(l)) => {
                for row in keep_rows(&l.occ, self.threshold, 0) {
                    let (p, s) = (&l.set.coords()[row as usize], l.sdf[row as usize]);
                    if core(p, 1) {
                        self.volume.set_fused(voxel(p), s.clamp(-tau, tau), 1.0).map_err(range)?;
                    }
                }
            }
            (None, None) => {}
        }
        Ok(())
    }
}
