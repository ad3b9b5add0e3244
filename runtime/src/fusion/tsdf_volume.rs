//! The sparse TSDF volume: hashed 8³ blocks with distances, weights and free-space bits.

use rustc_hash::FxHashMap;

use super::block::{BLOCK_VOXELS, Block, block_key, split_voxel, voxel_of};
use super::{KnownState, VoxelGrid};

/// What the volume holds at one voxel.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum VoxelValue {
    /// Updated by integration: fused signed distance (voxel units, in `[−τ, τ]`) and weight.
    Fused {
        /// Signed distance, voxel units.
        sdf: f32,
        /// Accumulated weight.
        weight: f32,
    },
    /// Seen as free space beyond the truncation band (its distance is ≥ τ).
    Free,
    /// Never seen.
    Unobserved,
}

impl VoxelValue {
    /// The known state of this value.
    pub fn known_state(self) -> KnownState {
        match self {
            VoxelValue::Fused { sdf, .. } => KnownState::from_sdf(sdf),
            VoxelValue::Free => KnownState::KnownEmpty,
            VoxelValue::Unobserved => KnownState::Unobserved,
        }
    }
}

/// Voxel counts of a volume.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub struct VolumeStats {
    /// Allocated blocks.
    pub blocks: usize,
    /// Blocks holding distances (within a truncation band).
    pub band_blocks: usize,
    /// Voxels with a fused distance.
    pub fused_voxels: usize,
    /// Fused voxels within 1 voxel of the surface.
    pub near_surface: usize,
    /// Voxels known to be empty: fused with distance > 1 voxel, or carved free space.
    pub known_empty: usize,
    /// Fused voxels behind a surface (distance < −1 voxel); they count as unobserved.
    pub behind_surface: usize,
}

/// A sparse TSDF volume (voxel hashing with 8³ blocks; memory grows with what was observed).
///
/// Distances are stored in **voxel units**, truncated to `±truncation`.
#[derive(Clone, Debug)]
pub struct TsdfVolume {
    grid: VoxelGrid,
    truncation: f32,
    index: FxHashMap<u64, u32>,
    blocks: Vec<Block>,
}

/// A voxel coordinate outside the range that block keys can pack.
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
#[error("voxel {0:?} is outside the addressable grid (±2²³ voxels per axis)")]
pub struct OutOfRange(pub [i32; 3]);

impl TsdfVolume {
    /// An empty volume. `truncation` is in voxels (> 0).
    pub fn new(grid: VoxelGrid, truncation: f32) -> TsdfVolume {
        TsdfVolume { grid, truncation, index: FxHashMap::default(), blocks: Vec::new() }
    }

    /// The grid.
    pub fn grid(&self) -> &VoxelGrid {
        &self.grid
    }

    /// Truncation distance, voxels.
    pub fn truncation(&self) -> f32 {
        self.truncation
    }

    /// All allocated blocks, in allocation order.
    pub fn blocks(&self) -> &[Block] {
        &self.blocks
    }

    pub(crate) fn blocks_mut(&mut self) -> &mut [Block] {
        &mut self.blocks
    }

    /// The block at block coordinate `b`, if allocated.
    pub fn block(&self, b: [i32; 3]) -> Option<&Block> {
        let i = *self.index.get(&block_key(b)?)?;
        Some(&self.blocks[i as usize])
    }

    /// Adds a copy of `block` (from a volume on the same grid); a block already at its
    /// coordinate is replaced.
    pub(crate) fn insert_block(&mut self, block: &Block) -> Result<(), OutOfRange> {
        let key = block_key(block.coord).ok_or(OutOfRange(voxel_of(block.coord, 0)))?;
        let bi = self.block_index_or_insert(key);
        self.blocks[bi] = block.clone();
        Ok(())
    }

    /// True if the block with key `key` is allocated.
    pub(crate) fn has_block_key(&self, key: u64) -> bool {
        self.index.contains_key(&key)
    }

    /// The index of the block with key `key`, allocating it if needed.
    pub(crate) fn block_index_or_insert(&mut self, key: u64) -> usize {
        let blocks = &mut self.blocks;
        *self.index.entry(key).or_insert_with(|| {
            blocks.push(Block::new(super::block::block_of_key(key)));
            (blocks.len() - 1) as u32
        }) as usize
    }

    fn block_mut_or_insert(&mut self, v: [i32; 3]) -> Result<(&mut Block, usize), OutOfRange> {
        let (b, i) = split_voxel(v);
        let key = block_key(b).ok_or(OutOfRange(v))?;
        let bi = self.block_index_or_insert(key);
        Ok((&mut self.blocks[bi], i))
    }

    /// The value at voxel `v`.
    pub fn get(&self, v: [i32; 3]) -> VoxelValue {
        let (b, i) = split_voxel(v);
        match self.block(b) {
            Some(block) => match block.sample(i) {
                Some((sdf, weight)) => VoxelValue::Fused { sdf, weight },
                None if block.is_free(i) => VoxelValue::Free,
                None => VoxelValue::Unobserved,
            },
            None => VoxelValue::Unobserved,
        }
    }

    /// The signed distance at `v` as SG-NN sees it: fused distance, `+τ` in free space, `None` if unobserved.
    pub fn sdf(&self, v: [i32; 3]) -> Option<f32> {
        match self.get(v) {
            VoxelValue::Fused { sdf, .. } => Some(sdf),
            VoxelValue::Free => Some(self.truncation),
            VoxelValue::Unobserved => None,
        }
    }

    /// Sets a fused voxel (used when reading files).
    pub fn set_fused(&mut self, v: [i32; 3], sdf: f32, weight: f32) -> Result<(), OutOfRange> {
        let (block, i) = self.block_mut_or_insert(v)?;
        let band = block.band.get_or_insert_with(Default::default);
        band.sdf[i] = sdf;
        band.weight[i] = weight;
        Ok(())
    }

    /// [`TsdfVolume::set_fused`] for a voxel without a fused value: `Ok(false)`, and nothing
    /// changed, if it already has one (a reader's duplicate check without a set of every voxel).
    pub fn set_fused_new(&mut self, v: [i32; 3], sdf: f32, weight: f32) -> Result<bool, OutOfRange> {
        let (block, i) = self.block_mut_or_insert(v)?;
        let band = block.band.get_or_insert_with(Default::default);
        if band.weight[i] > 0.0 {
            return Ok(false);
        }
        band.sdf[i] = sdf;
        band.weight[i] = weight;
        Ok(true)
    }

    /// The fused linear colour at voxel `v`, if any.
    pub fn color(&self, v: [i32; 3]) -> Option<[f32; 3]> {
        let (b, i) = split_voxel(v);
        self.block(b)?.color(i)
    }

    /// Sets the linear colour and colour weight of voxel `v` (used when reading files and
    /// blending).
    pub fn set_color(&mut self, v: [i32; 3], rgb: [f32; 3], weight: f32) -> Result<(), OutOfRange> {
        let (block, i) = self.block_mut_or_insert(v)?;
        block.color.get_or_insert_with(Default::default).set(i, rgb, weight);
        Ok(())
    }

    /// True if any voxel holds a colour.
    pub fn has_color(&self) -> bool {
        self.blocks.iter().any(|b| b.color.as_ref().is_some_and(|c| c.weight.iter().any(|&w| w > 0.0)))
    }

    /// Removes every colour (e.g. when the output is asked for without colour).
    pub fn clear_colors(&mut self) {
        for b in &mut self.blocks {
            b.color = None;
        }
    }

    /// Sets the free-space bits of block `b` (OR-ed into what is there).
    pub fn set_free_mask(&mut self, b: [i32; 3], mask: [u64; 8]) -> Result<(), OutOfRange> {
        let key = block_key(b).ok_or(OutOfRange(voxel_of(b, 0)))?;
        let bi = self.block_index_or_insert(key);
        for (w, m) in self.blocks[bi].free.iter_mut().zip(mask) {
            *w |= m;
        }
        Ok(())
    }

    /// Counts of blocks and voxels by state.
    pub fn stats(&self) -> VolumeStats {
        let mut s = VolumeStats { blocks: self.blocks.len(), ..Default::default() };
        for block in &self.blocks {
            s.band_blocks += usize::from(block.band.is_some());
            for i in 0..BLOCK_VOXELS {
                match block.sample(i) {
                    Some((sdf, _)) => {
                        s.fused_voxels += 1;
                        match KnownState::from_sdf(sdf) {
                            KnownState::KnownEmpty => s.known_empty += 1,
                            KnownState::NearSurface => s.near_surface += 1,
                            KnownState::Unobserved => s.behind_surface += 1,
                        }
                    }
                    None => s.known_empty += usize::from(block.is_free(i)),
                }
            }
        }
        s
    }

    /// Voxels that are observed (fused or free), as a sorted list: handy for comparing volumes.
    pub fn observed_voxels(&self) -> Vec<[i32; 3]> {
        let mut v: Vec<[i32; 3]> = self
            .blocks
            .iter()
            .flat_map(|b| {
                (0..BLOCK_VOXELS).filter(move |&i| b.sample(i).is_some() || b.is_free(i)).map(move |i| voxel_of(b.coord, i))
            })
            .collect();
        v.sort_unstable_by_key(|c| [c[2], c[1], c[0]]);
        v
    }

    /// Block indices sorted by block coordinate (z, y, x): a deterministic order for output.
    pub fn sorted_block_indices(&self) -> Vec<usize> {
        let mut order: Vec<usize> = (0..self.blocks.len()).collect();
        order.sort_unstable_by_key(|&i| {
            let c = self.blocks[i].coord;
            [c[2], c[1], c[0]]
        });
        order
    }
}
