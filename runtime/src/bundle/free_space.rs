//! Free-space evidence for the dense stage: per coarse cell, how much of it the input scan saw
//! as empty and how much it never observed.
//!
//! The sparse input holds only the `|tsdf| < τ` band, so without this the network cannot tell
//! space a camera carved free from space nobody looked at, and it fills both alike. A bundle
//! whose plan asks for it ([`super::PlanOp::ToDense`] with `free_space`) appends these two
//! channels to the dense stage's input.

use crate::fusion::{BLOCK_VOXELS, KnownState, TsdfVolume, voxel_of};

/// Channels the grid adds to the dense stage's input: known-empty share, unobserved share.
pub const FREE_SPACE_CHANNELS: usize = 2;

/// Per cell of the dense grid (`stride`³ input voxels each), the share of its voxels the input
/// saw as free space ([`KnownState::KnownEmpty`]) and the share it never observed
/// ([`KnownState::Unobserved`], which includes space seen only behind a surface). The rest of
/// each cell is near an observed surface. Voxels outside the scene count as unobserved.
///
/// # Layout
/// `data` is `[2, X, Y, Z]` channel-major (the dense stage's layout): the known-empty shares of
/// every cell `(x·Y + y)·Z + z`, then the unobserved shares.
#[derive(Clone, Debug, PartialEq)]
pub struct FreeSpaceGrid {
    /// Dense cells per axis (the padded scene's voxels divided by `stride`).
    pub dims: [usize; 3],
    /// Input voxels per cell edge.
    pub stride: usize,
    /// The shares, `[2, X, Y, Z]`.
    pub data: Vec<f32>,
}

/// Counts one voxel of `cell`: known-empty voxels in `empty`, every observed one in `seen`.
fn count(empty: &mut [u32], seen: &mut [u32], cell: usize, state: KnownState) {
    match state {
        KnownState::KnownEmpty => {
            empty[cell] += 1;
            seen[cell] += 1;
        }
        KnownState::NearSurface => seen[cell] += 1,
        KnownState::Unobserved => {}
    }
}

impl FreeSpaceGrid {
    fn cells(dims: [usize; 3]) -> usize {
        dims[0] * dims[1] * dims[2]
    }

    fn from_counts(dims: [usize; 3], stride: usize, empty: &[u32], seen: &[u32]) -> FreeSpaceGrid {
        let per_cell = (stride * stride * stride) as f32;
        let mut data = Vec::with_capacity(FREE_SPACE_CHANNELS * empty.len());
        data.extend(empty.iter().map(|&n| n as f32 / per_cell));
        data.extend(seen.iter().map(|&n| (per_cell - n as f32) / per_cell));
        FreeSpaceGrid { dims, stride, data }
    }

    /// The grid of a scene of `fine_dims` voxels (multiples of `stride`) whose voxel `v` (local
    /// index) has state `state(v)`; visits every voxel (the reference, and crops in training).
    pub fn from_states(fine_dims: [usize; 3], stride: usize, state: impl Fn([i32; 3]) -> KnownState) -> FreeSpaceGrid {
        let s = stride.max(1);
        let dims = fine_dims.map(|n| n / s);
        let cells = Self::cells(dims);
        let (mut empty, mut seen) = (vec![0u32; cells], vec![0u32; cells]);
        for x in 0..dims[0] * s {
            for y in 0..dims[1] * s {
                for z in 0..dims[2] * s {
                    let cell = ((x / s) * dims[1] + y / s) * dims[2] + z / s;
                    count(&mut empty, &mut seen, cell, state([x as i32, y as i32, z as i32]));
                }
            }
        }
        Self::from_counts(dims, s, &empty, &seen)
    }

    /// The grid of `volume` over the padded scene whose local cell (0, 0, 0) is voxel `origin`
    /// and which spans `fine_dims` voxels; visits only the allocated blocks (same result as
    /// [`FreeSpaceGrid::from_states`] with the volume's known states).
    pub fn from_volume(volume: &TsdfVolume, origin: [i32; 3], fine_dims: [usize; 3], stride: usize) -> FreeSpaceGrid {
        let s = stride.max(1);
        let dims = fine_dims.map(|n| n / s);
        let cells = Self::cells(dims);
        let (mut empty, mut seen) = (vec![0u32; cells], vec![0u32; cells]);
        for b in volume.blocks() {
            for i in 0..BLOCK_VOXELS {
                let state = match b.sample(i) {
                    Some((sdf, _)) => KnownState::from_sdf(sdf),
                    None if b.is_free(i) => KnownState::KnownEmpty,
                    None => continue,
                };
                let v = voxel_of(b.coord, i);
                let l = [0, 1, 2].map(|k| i64::from(v[k]) - i64::from(origin[k]));
                if (0..3).any(|k| l[k] < 0 || l[k] as usize >= dims[k] * s) {
                    continue;
                }
                let cell = ((l[0] as usize / s) * dims[1] + l[1] as usize / s) * dims[2] + l[2] as usize / s;
                count(&mut empty, &mut seen, cell, state);
            }
        }
        Self::from_counts(dims, s, &empty, &seen)
    }

    /// The known-empty share of cell `(x·Y + y)·Z + z`.
    pub fn empty(&self, cell: usize) -> f32 {
        self.data[cell]
    }

    /// The unobserved share of cell `(x·Y + y)·Z + z`.
    pub fn unobserved(&self, cell: usize) -> f32 {
        self.data[Self::cells(self.dims) + cell]
    }
}
