//! The complete ground-truth TSDF of an analytic scene: exact signed distances at voxel centres
//! on the same grid as fused scans (not fusion), sign from inside/outside.

use rayon::prelude::*;

use super::AnalyticScene;
use crate::fusion::{BLOCK_SIZE, TsdfVolume, VoxelGrid};
use crate::geometry::Vec3;

/// Why a ground-truth volume could not be built.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum GroundTruthError {
    /// The box is empty or not finite.
    #[error("ground-truth box must satisfy min < max (metres, aligned frame), got {0:?} .. {1:?}")]
    Bounds([f64; 3], [f64; 3]),
    /// The truncation is not positive.
    #[error("truncation must be a positive number of voxels, got {0}")]
    Truncation(f32),
    /// A voxel lies outside the volume's coordinate range.
    #[error("the box reaches voxel {0:?}, outside the volume's coordinate range")]
    OutOfRange([i32; 3]),
}

/// One block's ground truth: its coordinate, band voxels with distances, free-space bits.
type BlockTruth = ([i32; 3], Vec<([i32; 3], f32)>, [u64; 8]);

impl AnalyticScene {
    /// The ground-truth TSDF over the aligned-frame box `lo..hi` (metres) on `grid`.
    ///
    /// Voxels within `truncation` voxels of the surface get their exact signed distance (voxel
    /// units, weight 1); voxels farther outside every solid are known empty (free); voxels deep
    /// inside a solid stay unobserved — exactly the known state SG-NN's loss masks.
    pub fn ground_truth_volume(
        &self,
        grid: VoxelGrid,
        truncation: f32,
        lo: [f64; 3],
        hi: [f64; 3],
    ) -> Result<TsdfVolume, GroundTruthError> {
        if !(0..3).all(|k| lo[k].is_finite() && hi[k].is_finite() && lo[k] < hi[k]) {
            return Err(GroundTruthError::Bounds(lo, hi));
        }
        if !(truncation.is_finite() && truncation > 0.0) {
            return Err(GroundTruthError::Truncation(truncation));
        }
        let vs = grid.voxel_size as f64;
        let world_from_aligned = grid.alignment.rotation.transpose();
        let at = |v: [i32; 3]| world_from_aligned.apply(Vec3::new(v[0] as f64 * vs, v[1] as f64 * vs, v[2] as f64 * vs));
        let b = BLOCK_SIZE;
        let block_range = |k: usize| ((lo[k] / vs).floor() as i32).div_euclid(b)..=((hi[k] / vs).ceil() as i32).div_euclid(b);
        let blocks: Vec<[i32; 3]> =
            block_range(0).flat_map(|x| block_range(1).flat_map(move |y| block_range(2).map(move |z| [x, y, z]))).collect();
        let tau = truncation as f64;
        // Half the diagonal of a block plus τ, in metres: farther than this, no voxel is in the band.
        let reach = ((3.0f64).sqrt() * b as f64 / 2.0 + tau) * vs;
        let inside_box = |v: [i32; 3]| (0..3).all(|k| (v[k] as f64 * vs) >= lo[k] && (v[k] as f64 * vs) <= hi[k]);
        let per_block: Vec<BlockTruth> = blocks
            .par_iter()
            .filter_map(|&bc| {
                let centre = bc.map(|c| c * b + b / 2).map(|c| c as f64 - 0.5);
                let c = world_from_aligned.apply(Vec3::new(centre[0] * vs, centre[1] * vs, centre[2] * vs));
                let d = self.signed_distance(c);
                if d < -reach {
                    return None;
                }
                let mut band = Vec::new();
                let mut free = [0u64; 8];
                for i in 0..(b * b * b) as usize {
                    let v = [bc[0] * b + (i % 8) as i32, bc[1] * b + ((i / 8) % 8) as i32, bc[2] * b + (i / 64) as i32];
                    if !inside_box(v) {
                        continue;
                    }
                    let s = if d > reach { tau + 1.0 } else { self.signed_distance(at(v)) / vs };
                    if s.abs() <= tau {
                        band.push((v, s as f32));
                    } else if s > tau {
                        free[i >> 6] |= 1 << (i & 63);
                    }
                }
                Some((bc, band, free))
            })
            .collect();
        let mut volume = TsdfVolume::new(grid, truncation);
        for (bc, band, free) in per_block {
            if free.iter().any(|&m| m != 0) {
                volume.set_free_mask(bc, free).map_err(|e| GroundTruthError::OutOfRange(e.0))?;
            }
            for (v, s) in band {
                volume.set_fused(v, s, 1.0).map_err(|e| GroundTruthError::OutOfRange(e.0))?;
            }
        }
        Ok(volume)
    }
}
