//! Scans whose surfaces form parts far apart — a tracking jump the stray-frame filter let
//! through, two rooms scanned into one world frame, a pose that drifted metres away — are
//! completed part by part: each part gets its own grid, so neither the dense coarse stage (whose
//! memory grows with the grid's volume) nor the completion rule spans the empty space between
//! them. A part never needs what lies farther than [`PART_GAP_M`] away: the default rule keeps
//! no completion across a gap that wide, and the network's completions stay near the surfaces
//! they continue.
//!
//! # Parts
//! The input's band blocks (8³ voxels) are bucketed into cells of `⌈gap / 8 voxels⌉` blocks;
//! 26-adjacent occupied cells belong to one part. So two surfaces closer than the gap are always
//! in one part, and different parts are at least the gap apart. Parts whose grids (bounding boxes
//! padded by the network's size multiple) would overlap are merged, so the grids are disjoint and
//! every predicted voxel comes from one part. Each part's grid origin is anchored to the scene's
//! lowest corner plus a multiple of the size multiple, so all parts share the network's coarse
//! lattices (as chunks do). A scene that is one part is completed exactly as before.

use std::collections::BTreeMap;

use rustc_hash::FxHashMap;

use super::chunked::Merged;
use super::completion::complete_anchored;
use super::{Bundle, CompleteError, Completion, CompletionRule, LevelResult, PlanResult, RuleStats};
use crate::fusion::{BLOCK_SIZE, BLOCK_VOXELS, TsdfVolume, voxel_of};
use crate::sparse::{Coord, CoordSet};

/// Surfaces at least this far apart (metres, along some axis) may be completed as separate parts.
pub const PART_GAP_M: f32 = 4.0;

/// A whole scan completed part by part ([`complete_parts`]).
#[derive(Clone, Debug)]
pub struct PartsCompletion {
    /// The parts' completions merged: the predicted volume of every part, and plan outputs on the
    /// grid from the lowest part origin (stage seconds and kernel-map counts summed).
    pub completion: Completion,
    /// Each part's grid: origin (voxel index), padded dims and input sites, in order.
    pub parts: Vec<([i32; 3], [usize; 3], usize)>,
    /// What the completion rule removed, over all parts (if a rule was given).
    pub rule: Option<RuleStats>,
    /// What a vote over turns kept ([`super::complete_turned`]; `None` for one completion).
    pub vote: Option<super::VoteStats>,
}

/// Why a scene could not be completed part by part.
#[derive(Debug, thiserror::Error)]
pub enum PartsError {
    /// Completing a part failed.
    #[error(transparent)]
    Complete(#[from] CompleteError),
    /// The completion rule failed on a part.
    #[error(transparent)]
    Rule(#[from] super::CompletionRuleError),
}

/// The input split into parts at least `gap_m` apart (see the module docs), as volumes on the
/// input's grid holding each part's band blocks and the free-space-only blocks inside its padded
/// grid; `None` if the scene is one part. `margin` is the padding in voxels (the network's size
/// multiple).
pub fn split_parts(input: &TsdfVolume, gap_m: f32, margin: usize) -> Option<Vec<TsdfVolume>> {
    let vs = input.grid().voxel_size;
    let cell = ((gap_m / (BLOCK_SIZE as f32 * vs)).ceil() as i32).max(1);
    let band: Vec<usize> = (0..input.blocks().len()).filter(|&i| input.blocks()[i].band.is_some()).collect();
    // Occupied cells, labelled by flood fill over 26-neighbours.
    let cell_of = |c: [i32; 3]| c.map(|v| v.div_euclid(cell));
    let mut label: FxHashMap<[i32; 3], usize> = FxHashMap::default();
    for &i in &band {
        label.insert(cell_of(input.blocks()[i].coord), usize::MAX);
    }
    let mut cells: Vec<[i32; 3]> = label.keys().copied().collect();
    cells.sort_unstable();
    let mut parts = 0;
    for &start in &cells {
        if label[&start] != usize::MAX {
            continue;
        }
        let mut stack = vec![start];
        label.insert(start, parts);
        while let Some(c) = stack.pop() {
            for d in 0..27 {
                let n = [c[0] + d % 3 - 1, c[1] + (d / 3) % 3 - 1, c[2] + d / 9 - 1];
                if label.get(&n) == Some(&usize::MAX) {
                    label.insert(n, parts);
                    stack.push(n);
                }
            }
        }
        parts += 1;
    }
    if parts < 2 {
        return None;
    }
    // Voxel bounds of each part's band blocks, padded by the margin; overlapping boxes merge.
    let m = margin as i32;
    let mut boxes: Vec<Option<([i32; 3], [i32; 3])>> = vec![None; parts];
    for &i in &band {
        let c = input.blocks()[i].coord;
        let (lo, hi) = (c.map(|v| v * BLOCK_SIZE - m), c.map(|v| v * BLOCK_SIZE + BLOCK_SIZE - 1 + m));
        let b = &mut boxes[label[&cell_of(c)]];
        *b = Some(match *b {
            None => (lo, hi),
            Some((l, h)) => ([0, 1, 2].map(|k| l[k].min(lo[k])), [0, 1, 2].map(|k| h[k].max(hi[k]))),
        });
    }
    let mut group: Vec<usize> = (0..parts).collect();
    let mut merged: Vec<([i32; 3], [i32; 3])> = boxes.into_iter().flatten().collect();
    loop {
        let overlap = (0..merged.len()).find_map(|a| {
            ((a + 1)..merged.len())
                .find(|&b| (0..3).all(|k| merged[a].0[k] <= merged[b].1[k] && merged[b].0[k] <= merged[a].1[k]))
                .map(|b| (a, b))
        });
        let Some((a, b)) = overlap else { break };
        let (l, h) = merged.remove(b);
        merged[a] = ([0, 1, 2].map(|k| merged[a].0[k].min(l[k])), [0, 1, 2].map(|k| merged[a].1[k].max(h[k])));
        for g in &mut group {
            if *g == b {
                *g = a;
            } else if *g > b {
                *g -= 1;
            }
        }
    }
    if merged.len() < 2 {
        return None;
    }
    let mut out: Vec<TsdfVolume> = merged.iter().map(|_| TsdfVolume::new(*input.grid(), input.truncation())).collect();
    for b in input.blocks() {
        let part = if b.band.is_some() {
            Some(group[label[&cell_of(b.coord)]])
        } else {
            let (lo, hi) = (b.coord.map(|v| v * BLOCK_SIZE), b.coord.map(|v| v * BLOCK_SIZE + BLOCK_SIZE - 1));
            merged.iter().position(|(l, h)| (0..3).all(|k| lo[k] <= h[k] && l[k] <= hi[k]))
        };
        if let Some(p) = part {
            // The block's coordinate is valid in the input, so it is in range here too.
            let _ = out[p].insert_block(b);
        }
    }
    Some(out)
}

/// Completes `input` (with `chunk`, chunked; with `rule`, then the completion rule) part by part
/// if its surfaces form parts at least [`PART_GAP_M`] apart, else on one grid as
/// [`super::complete_volume`] / [`super::complete_volume_chunked`] do.
pub fn complete_parts(
    bundle: &Bundle,
    input: &TsdfVolume,
    chunk: Option<usize>,
    rule: Option<&CompletionRule>,
) -> Result<PartsCompletion, PartsError> {
    let multiple = bundle.size_multiple();
    let run = |part: &TsdfVolume, anchor: Option<[i32; 3]>| -> Result<(Completion, Option<RuleStats>), PartsError> {
        let (mut done, region) = complete_anchored(bundle, part, chunk, anchor, rule)?;
        let stats = match rule {
            Some(r) => {
                let t = std::time::Instant::now();
                let (kept, stats) = r.apply_to(&done, part, &bundle.budget, region.as_ref())?;
                done.volume = kept;
                done.result.add_stages([(super::RULE_STAGE.to_string(), t.elapsed().as_secs_f64())]);
                Some(stats)
            }
            None => None,
        };
        Ok((done, stats))
    };
    let Some(parts) = split_parts(input, PART_GAP_M, multiple) else {
        let (done, rule) = run(input, None)?;
        let parts = vec![(done.origin, done.dims, done.input_sites)];
        return Ok(PartsCompletion { completion: done, parts, rule, vote: None });
    };
    // The anchor: the lowest corner of every part's surface voxels.
    let mut anchor = [i32::MAX; 3];
    for p in &parts {
        for b in p.blocks().iter().filter(|b| b.band.is_some()) {
            for i in 0..BLOCK_VOXELS {
                if b.sample(i).is_some_and(|(s, _)| s.abs() < input.truncation()) {
                    let v = voxel_of(b.coord, i);
                    anchor = [0, 1, 2].map(|k| anchor[k].min(v[k]));
                }
            }
        }
    }
    let mut done = Vec::with_capacity(parts.len());
    let mut rule_stats: Option<RuleStats> = None;
    for p in &parts {
        let (d, r) = run(p, Some(anchor))?;
        if let Some(r) = r {
            let t = rule_stats.get_or_insert_with(RuleStats::default);
            t.unobserved_predicted += r.unobserved_predicted;
            t.removed += r.removed;
        }
        done.push(d);
    }
    let infos = done.iter().map(|d| (d.origin, d.dims, d.input_sites)).collect();
    Ok(PartsCompletion { completion: merge(input, done)?, parts: infos, rule: rule_stats, vote: None })
}

/// One completion of the parts' disjoint grids (origins anchored alike).
fn merge(input: &TsdfVolume, parts: Vec<Completion>) -> Result<Completion, CompleteError> {
    let lo = [0, 1, 2].map(|k| parts.iter().map(|p| p.origin[k]).min().unwrap_or(0));
    let hi = [0, 1, 2].map(|k| parts.iter().map(|p| p.origin[k] + p.dims[k] as i32).max().unwrap_or(0));
    let dims = [0, 1, 2].map(|k| (hi[k] - lo[k]).max(0) as usize);
    let mut volume = TsdfVolume::new(*input.grid(), parts.first().map_or(input.truncation(), |p| p.volume.truncation()));
    let mut result = PlanResult::default();
    let mut levels: BTreeMap<usize, (u32, Merged)> = BTreeMap::new();
    let (mut surface, mut surface_sdf, mut has_surface) = (Vec::new(), Vec::new(), false);
    let mut input_sites = 0;
    let mut streamed: Option<super::StreamedTail> = None;
    let range = |e: crate::fusion::OutOfRange| CompleteError::Mismatch(e.to_string());
    for p in parts {
        input_sites += p.input_sites;
        if let Some(t) = p.streamed {
            let all = streamed.get_or_insert_with(Default::default);
            all.probabilities.absorb(t.probabilities);
            all.counts.add(&t.counts);
        }
        for b in p.volume.blocks() {
            if volume.block(b.coord).is_none() {
                volume.insert_block(b).map_err(range)?;
                continue;
            }
            // Two parts' grids are disjoint but may meet inside one 8³ block: voxel by voxel.
            for i in 0..BLOCK_VOXELS {
                if let Some((sdf, weight)) = b.sample(i) {
                    volume.set_fused(voxel_of(b.coord, i), sdf, weight).map_err(range)?;
                }
            }
        }
        let shift = [0, 1, 2].map(|k| p.origin[k] - lo[k]);
        let moved = |c: &Coord, s: i32| Coord::new(0, c.x + shift[0] / s, c.y + shift[1] / s, c.z + shift[2] / s);
        let r = p.result;
        for l in r.levels {
            let s = l.set.stride() as i32;
            let (_, e) = levels.entry(l.level).or_insert_with(|| (l.set.stride(), Merged::default()));
            e.coords.extend(l.set.coords().iter().map(|c| moved(c, s)));
            e.occ.extend(l.occ);
            e.sdf.extend(l.sdf);
        }
        if let Some((set, sdf)) = r.surface {
            has_surface = true;
            surface.extend(set.coords().iter().map(|c| moved(c, 1)));
            surface_sdf.extend(sdf);
        }
        result.add_stages(r.stages);
        result.kernel_maps.then(&r.kernel_maps);
    }
    let set = |coords: Vec<Coord>, stride: u32| {
        CoordSet::new(coords, stride).map(std::sync::Arc::new).map_err(|e| CompleteError::Execute(e.into()))
    };
    for (level, (stride, m)) in levels {
        result.levels.push(LevelResult { level, set: set(m.coords, stride)?, occ: m.occ, sdf: m.sdf });
    }
    if has_surface {
        result.surface = Some((set(surface, 1)?, surface_sdf));
    }
    Ok(Completion { volume, origin: lo, dims, input_sites, result, streamed })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fusion::VoxelGrid;
    use crate::geometry::UpAlignment;

    fn part(origin: [i32; 3], voxels: &[[i32; 3]]) -> Completion {
        let mut volume = TsdfVolume::new(VoxelGrid { voxel_size: 0.04, alignment: UpAlignment::NONE }, 3.0);
        for (k, &v) in voxels.iter().enumerate() {
            volume.set_fused(v, k as f32 * 0.1, 1.0).expect("in range");
        }
        Completion { volume, origin, dims: [8; 3], input_sites: voxels.len(), result: PlanResult::default(), streamed: None }
    }

    #[test]
    fn parts_meeting_inside_a_block_keep_every_voxel() {
        // Two parts whose voxels share the 8³ block at the origin (x 0..3 and x 4..7).
        let a = part([0, 0, 0], &[[1, 1, 1], [3, 2, 1]]);
        let b = part([4, 0, 0], &[[4, 1, 1], [6, 5, 2]]);
        let input = TsdfVolume::new(*a.volume.grid(), 3.0);
        let merged = merge(&input, vec![a.clone(), b.clone()]).expect("merge");
        let mut want: Vec<[i32; 3]> = a.volume.observed_voxels();
        want.extend(b.volume.observed_voxels());
        want.sort_unstable();
        let mut got = merged.volume.observed_voxels();
        got.sort_unstable();
        assert_eq!(got, want, "no voxel of either part lost");
        for v in a.volume.observed_voxels() {
            assert_eq!(merged.volume.get(v), a.volume.get(v));
        }
        for v in b.volume.observed_voxels() {
            assert_eq!(merged.volume.get(v), b.volume.get(v));
        }
        assert_eq!((merged.origin, merged.input_sites), ([0, 0, 0], 4));
    }
}
