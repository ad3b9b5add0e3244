//! Voxel blocks: the unit of sparse storage (8³ voxels), and their packed hash keys.

/// Voxels along one edge of a block.
pub const BLOCK_SIZE: i32 = 8;
/// Voxels in a block.
pub const BLOCK_VOXELS: usize = 512;

/// The pipeline's one coordinate range: voxel indices on every axis lie in
/// `-VOXEL_RANGE..VOXEL_RANGE` (±2¹⁷ voxels: ±2.6 km at 2 cm, ±5.2 km at 4 cm), the range of the
/// sparse tensors ([`crate::sparse::COORD_MIN`]..=[`crate::sparse::COORD_MAX`]). Fusion, the
/// `.tsdf` format, completion and meshing all accept exactly this range.
pub const VOXEL_RANGE: i32 = 1 << 17;

/// Largest block coordinate: blocks `-VOXEL_RANGE/8 ..= MAX_BLOCK_COORD` hold exactly the voxels
/// of [`VOXEL_RANGE`].
pub const MAX_BLOCK_COORD: i32 = VOXEL_RANGE / BLOCK_SIZE - 1;

/// Packs a block coordinate into a `u64` hash key (21 bits per axis, offset binary).
/// `None` outside `-VOXEL_RANGE/8 ..= MAX_BLOCK_COORD`.
#[inline]
pub fn block_key(b: [i32; 3]) -> Option<u64> {
    if b.iter().any(|&c| !(-VOXEL_RANGE / BLOCK_SIZE..=MAX_BLOCK_COORD).contains(&c)) {
        return None;
    }
    let f = |c: i32| (c + (1 << 20)) as u64;
    Some(f(b[0]) | (f(b[1]) << 21) | (f(b[2]) << 42))
}

/// Inverse of [`block_key`].
#[inline]
pub fn block_of_key(key: u64) -> [i32; 3] {
    let f = |s: u32| ((key >> s) & ((1 << 21) - 1)) as i32 - (1 << 20);
    [f(0), f(21), f(42)]
}

/// The block holding voxel `v` and the voxel's linear index inside it (`x` fastest).
#[inline]
pub fn split_voxel(v: [i32; 3]) -> ([i32; 3], usize) {
    let b = v.map(|c| c.div_euclid(BLOCK_SIZE));
    let l = v.map(|c| c.rem_euclid(BLOCK_SIZE) as usize);
    (b, l[0] + 8 * l[1] + 64 * l[2])
}

/// The voxel at linear index `i` of block `b`.
#[inline]
pub fn voxel_of(b: [i32; 3], i: usize) -> [i32; 3] {
    let l = [(i & 7) as i32, ((i >> 3) & 7) as i32, (i >> 6) as i32];
    [b[0] * BLOCK_SIZE + l[0], b[1] * BLOCK_SIZE + l[1], b[2] * BLOCK_SIZE + l[2]]
}

/// Signed distances and weights of a block near a surface.
#[derive(Clone, Debug, PartialEq)]
pub struct BandData {
    /// Fused truncated signed distance per voxel, voxel units, in `[−τ, τ]`.
    pub sdf: [f32; BLOCK_VOXELS],
    /// Accumulated integration weight per voxel; 0 = never updated.
    pub weight: [f32; BLOCK_VOXELS],
}

impl Default for BandData {
    fn default() -> Self {
        BandData { sdf: [0.0; BLOCK_VOXELS], weight: [0.0; BLOCK_VOXELS] }
    }
}

/// Colours of a block near a surface, fused beside its distances.
#[derive(Clone, Debug, PartialEq)]
pub struct ColorData {
    /// Running weighted average of the observed **linear** RGB per voxel, `0..=65535` for `0..=1`.
    pub rgb: [[u16; 3]; BLOCK_VOXELS],
    /// Accumulated colour weight per voxel (the distance's observation weights, summed over the
    /// frames whose colour image saw the voxel); 0 = no colour.
    pub weight: [f32; BLOCK_VOXELS],
}

impl Default for ColorData {
    fn default() -> Self {
        ColorData { rgb: [[0; 3]; BLOCK_VOXELS], weight: [0.0; BLOCK_VOXELS] }
    }
}

impl ColorData {
    /// The linear colour of voxel `i`, if it has one.
    #[inline]
    pub fn get(&self, i: usize) -> Option<[f32; 3]> {
        (self.weight[i] > 0.0).then(|| self.rgb[i].map(|c| f32::from(c) / 65535.0))
    }

    /// Folds an observation `rgb` (linear, clamped to `[0, 1]`) of weight `w` into voxel `i`.
    #[inline]
    pub fn update(&mut self, i: usize, rgb: [f32; 3], w: f32) {
        let w0 = self.weight[i];
        let total = w0 + w;
        for (slot, o) in self.rgb[i].iter_mut().zip(rgb) {
            let c = (f32::from(*slot) / 65535.0 * w0 + o.clamp(0.0, 1.0) * w) / total;
            *slot = (c * 65535.0).round() as u16;
        }
        self.weight[i] = total;
    }

    /// Sets voxel `i` to `rgb` (linear) with weight `w`.
    #[inline]
    pub fn set(&mut self, i: usize, rgb: [f32; 3], w: f32) {
        self.rgb[i] = rgb.map(|c| (c.clamp(0.0, 1.0) * 65535.0).round() as u16);
        self.weight[i] = w;
    }
}

/// One allocated block: free-space bits for every block the cameras looked through, plus
/// distances and weights for blocks within the truncation band of a surface.
#[derive(Clone, Debug, PartialEq)]
pub struct Block {
    /// Block coordinate (voxel index / 8, floored).
    pub coord: [i32; 3],
    /// Bit `i` set: voxel `i` was seen as free space farther than the truncation in front of a surface.
    pub free: [u64; 8],
    /// Distances and weights, if any voxel of the block was in a truncation band.
    pub band: Option<Box<BandData>>,
    /// Colours, if colour frames were fused into the block's band.
    pub color: Option<Box<ColorData>>,
    /// Last frame whose truncation band touched the block (fusion bookkeeping).
    pub(crate) stamp: u32,
    /// Last frame whose free-space rays passed through the block (fusion bookkeeping).
    pub(crate) carve_stamp: u32,
}

impl Block {
    /// An empty block at `coord`.
    pub fn new(coord: [i32; 3]) -> Block {
        Block { coord, free: [0; 8], band: None, color: None, stamp: u32::MAX, carve_stamp: u32::MAX }
    }

    /// True if voxel `i` is marked free.
    #[inline]
    pub fn is_free(&self, i: usize) -> bool {
        self.free[i >> 6] >> (i & 63) & 1 == 1
    }

    /// Marks voxel `i` free.
    #[inline]
    pub fn set_free(&mut self, i: usize) {
        self.free[i >> 6] |= 1 << (i & 63);
    }

    /// True if every voxel is marked free.
    pub fn all_free(&self) -> bool {
        self.free.iter().all(|&w| w == u64::MAX)
    }

    /// The fused `(sdf, weight)` of voxel `i` if it was updated by integration.
    #[inline]
    pub fn sample(&self, i: usize) -> Option<(f32, f32)> {
        let band = self.band.as_deref()?;
        (band.weight[i] > 0.0).then(|| (band.sdf[i], band.weight[i]))
    }

    /// The fused linear colour of voxel `i`, if any.
    #[inline]
    pub fn color(&self, i: usize) -> Option<[f32; 3]> {
        self.color.as_deref()?.get(i)
    }
}
