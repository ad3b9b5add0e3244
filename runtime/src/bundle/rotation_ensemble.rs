//! Completion as a vote of the network over quarter turns of the scene about the up axis.
//!
//! The network is not rotation-equivariant (its grids, strided convolutions and pruning see the
//! scene on a lattice), and a room turned a quarter about +z is as plausible a room as the
//! original. Completing the scene turned 0, 1, 2 and 3 quarters and turning each completion back
//! gives several guesses of the same unseen space; a voxel is kept where at least `min_votes` of
//! them predicted it, with the mean of their distances and weights. What one guess invents and
//! the others do not is dropped; what most agree on is kept with less noise.
//!
//! # Grid
//! Voxel indices of the input's grid (z up, as every gravity-aligned volume of this project).
//! Voxel `v` covers `[v, v + 1)`; a quarter turn maps its centre `(x + ½, y + ½)` to
//! `(−y − ½, x + ½)`, i.e. the index `(−1 − y, x, z)`.

use rustc_hash::FxHashMap;

use super::{Bundle, CompleteError, CompletionRule, PartsCompletion, PartsError, complete_parts};
use crate::fusion::{BLOCK_VOXELS, TsdfVolume, voxel_of};

/// Voxel `v` turned `turns` quarters counter-clockwise about +z (see the module docs).
pub fn turn_voxel(v: [i32; 3], turns: u8) -> [i32; 3] {
    let [x, y, z] = v;
    match turns % 4 {
        0 => [x, y, z],
        1 => [-1 - y, x, z],
        2 => [-1 - x, -1 - y, z],
        _ => [y, -1 - x, z],
    }
}

/// `volume` turned `turns` quarters about +z: distances, weights and free space (no colour).
pub fn turn_volume(volume: &TsdfVolume, turns: u8) -> Result<TsdfVolume, CompleteError> {
    let mut out = TsdfVolume::new(*volume.grid(), volume.truncation());
    let out_of_range = |v: [i32; 3]| CompleteError::Mismatch(format!("voxel {v:?} turned leaves the coordinate range"));
    let mut free: FxHashMap<[i32; 3], [u64; 8]> = FxHashMap::default();
    for b in volume.blocks() {
        for i in 0..BLOCK_VOXELS {
            let v = turn_voxel(voxel_of(b.coord, i), turns);
            if let Some((s, w)) = b.sample(i) {
                out.set_fused(v, s, w).map_err(|_| out_of_range(v))?;
            }
            if b.is_free(i) {
                let (bc, j) = (v.map(|c| c.div_euclid(8)), v.map(|c| c.rem_euclid(8)));
                let k = (j[0] + 8 * j[1] + 64 * j[2]) as usize;
                free.entry(bc).or_insert([0; 8])[k >> 6] |= 1 << (k & 63);
            }
        }
    }
    for (bc, mask) in free {
        out.set_free_mask(bc, mask).map_err(|_| out_of_range(bc.map(|c| c * 8)))?;
    }
    Ok(out)
}

/// How [`complete_turned`] votes.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct TurnEnsemble {
    /// Quarter turns to complete the scene at (e.g. `[0, 1, 2, 3]`).
    pub turns: Vec<u8>,
    /// Least number of completions that must predict a voxel for it to be kept.
    pub min_votes: usize,
}

impl TurnEnsemble {
    /// `n` turns (0 … n−1 quarters, n ≤ 4), keeping what at least `min_votes` predict.
    pub fn new(n: usize, min_votes: usize) -> Result<TurnEnsemble, String> {
        if !(1..=4).contains(&n) || min_votes == 0 || min_votes > n {
            return Err(format!("{n} turns with at least {min_votes} votes: need 1 ≤ votes ≤ turns ≤ 4"));
        }
        Ok(TurnEnsemble { turns: (0..n as u8).collect(), min_votes })
    }

    /// `n` turns keeping what a strict majority predicts (`n / 2 + 1` votes: 1, 2, 2, 3).
    pub fn majority(n: usize) -> Result<TurnEnsemble, String> {
        TurnEnsemble::new(n, n / 2 + 1)
    }
}

/// What the vote of [`complete_turned`] did.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub struct VoteStats {
    /// Completions voting (quarter turns).
    pub turns: usize,
    /// Votes a voxel needed.
    pub min_votes: usize,
    /// Voxels at least one completion predicted.
    pub candidates: usize,
    /// Voxels kept (at least `min_votes` predicted them).
    pub kept: usize,
}

/// The vote of `ensemble` over completions of `input` (each as [`complete_parts`] with `chunk`
/// and `rule` computes it, turned back), on the input's grid.
///
/// The returned completion's volume is the vote; its plan outputs, grids and rule counts are
/// those of the unturned pass (turn 0, or the first turn listed), with the stage seconds and
/// kernel-map counts summed over every pass, and `vote` says what the vote kept.
pub fn complete_turned(
    bundle: &Bundle,
    input: &TsdfVolume,
    chunk: Option<usize>,
    rule: Option<&CompletionRule>,
    ensemble: &TurnEnsemble,
) -> Result<PartsCompletion, PartsError> {
    // Per voxel: the sums of distance and weight, and the votes.
    let mut acc: FxHashMap<[i32; 3], (f32, f32, u32)> = FxHashMap::default();
    let mut first: Option<PartsCompletion> = None;
    for &t in &ensemble.turns {
        let turned = if t % 4 == 0 { None } else { Some(turn_volume(input, t)?) };
        let mut done = complete_parts(bundle, turned.as_ref().unwrap_or(input), chunk, rule)?;
        let back = (4 - t % 4) % 4;
        for b in done.completion.volume.blocks() {
            for i in 0..BLOCK_VOXELS {
                if let Some((s, w)) = b.sample(i) {
                    let e = acc.entry(turn_voxel(voxel_of(b.coord, i), back)).or_insert((0.0, 0.0, 0));
                    e.0 += s;
                    e.1 += w;
                    e.2 += 1;
                }
            }
        }
        match &mut first {
            None => {
                // Keep this pass's outputs (not its volume, which the vote replaces).
                done.completion.volume = TsdfVolume::new(*input.grid(), input.truncation());
                first = Some(done);
            }
            Some(f) => {
                let (r, pass) = (&mut f.completion.result, done.completion.result);
                r.add_stages(pass.stages);
                r.kernel_maps.then(&pass.kernel_maps);
            }
        }
    }
    let mut first = first.ok_or_else(|| CompleteError::Mismatch("a vote over no turns".into()))?;
    let candidates = acc.len();
    let mut out = TsdfVolume::new(*input.grid(), input.truncation());
    let mut kept: Vec<_> = acc.into_iter().filter(|(_, e)| e.2 as usize >= ensemble.min_votes).collect();
    kept.sort_unstable_by_key(|(v, _)| *v);
    let n_kept = kept.len();
    for (v, (s, w, n)) in kept {
        let n = n as f32;
        out.set_fused(v, s / n, w / n).map_err(|_| CompleteError::Mismatch(format!("voxel {v:?} out of range")))?;
    }
    first.completion.volume = out;
    first.vote = Some(VoteStats { turns: ensemble.turns.len(), min_votes: ensemble.min_votes, candidates, kept: n_kept });
    Ok(first)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn four_quarter_turns_are_the_identity_and_one_turns_x_into_y() {
        let v = [3, -5, 7];
        assert_eq!(turn_voxel(v, 1), [4, 3, 7]);
        let mut w = v;
        for _ in 0..4 {
            w = turn_voxel(w, 1);
        }
        assert_eq!(w, v);
        for t in 0..4u8 {
            assert_eq!(turn_voxel(turn_voxel(v, t), (4 - t) % 4), v, "turn {t} and back");
            assert_eq!(turn_voxel(turn_voxel(v, 1), t), turn_voxel(v, t + 1));
        }
    }

    #[test]
    fn a_turned_volume_keeps_every_value_and_free_voxel() {
        let grid = crate::fusion::VoxelGrid { voxel_size: 0.04, alignment: crate::geometry::UpAlignment::NONE };
        let mut v = TsdfVolume::new(grid, 3.0);
        v.set_fused([1, 2, 3], 0.5, 2.0).unwrap();
        v.set_fused([-9, 4, 0], -1.5, 1.0).unwrap();
        let mut mask = [0u64; 8];
        mask[0] = 1 << 5; // voxel (5, 0, 0) of block (1, 0, 0): voxel (13, 0, 0)
        v.set_free_mask([1, 0, 0], mask).unwrap();
        for t in 0..4u8 {
            let r = turn_volume(&v, t).unwrap();
            assert_eq!(r.sdf(turn_voxel([1, 2, 3], t)), Some(0.5));
            assert_eq!(r.sdf(turn_voxel([-9, 4, 0], t)), Some(-1.5));
            assert_eq!(r.get(turn_voxel([13, 0, 0], t)).known_state(), crate::fusion::KnownState::KnownEmpty);
            let back = turn_volume(&r, (4 - t) % 4).unwrap();
            assert_eq!(back.observed_voxels(), v.observed_voxels());
            assert_eq!(back.get([13, 0, 0]).known_state(), crate::fusion::KnownState::KnownEmpty);
        }
        assert!(TurnEnsemble::new(4, 2).is_ok() && TurnEnsemble::new(5, 2).is_err() && TurnEnsemble::new(2, 3).is_err());
    }
}
