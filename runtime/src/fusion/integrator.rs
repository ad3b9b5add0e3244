//! Projective TSDF integration of depth frames (Curless & Levoy 1996, as in KinectFusion and
//! voxel hashing), with free-space carving for the known-state mask.

use rayon::prelude::*;
use std::sync::atomic::{AtomicU64, Ordering};

use super::block::{BLOCK_SIZE, BandData, Block, block_key};
use super::block_traversal::{fast_floor, traverse_cells};
use super::plane_factors::plane_factors;
use super::{TsdfVolume, VoxelGrid};
use crate::geometry::{CameraToWorld, ColorCamera, PinholeIntrinsics, UpAlignment};
use crate::scan::{ColorImage, DepthImage};

/// Parameters of fusion.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct FusionParams {
    /// Voxel edge, metres. Default 0.02 (SG-NN's 2 cm).
    pub voxel_size: f32,
    /// Truncation distance, voxels. Default 3 (SG-NN's τ).
    pub truncation_voxels: f32,
    /// Depths below this (metres) are ignored. Default 0.4.
    pub depth_min: f32,
    /// Depths above this (metres) are ignored. Default 4.0.
    pub depth_max: f32,
    /// Mark voxels seen as free space far from surfaces (needed for the known-state mask). Default on.
    pub carve_free_space: bool,
    /// Free space is traced along every `carve_ray_stride`-th pixel row and column to find the
    /// blocks to test; each voxel of those blocks is then tested exactly. Default 4.
    pub carve_ray_stride: u32,
    /// Distance model. `true` (default): point-to-plane — the distance along the ray times the
    /// cosine between the ray and the surface normal estimated from the depth image, weighted by
    /// that cosine (exact for planes at any viewing angle). `false`: the plain projective
    /// distance (camera-z difference, unit weight), as KinectFusion, Open3D and SG-NN's data
    /// generation use; it overestimates distances seen at oblique angles.
    #[serde(default = "default_true")]
    pub point_to_plane: bool,
    /// Fuse the colour frames of scans that have them (a running average of linear RGB per
    /// voxel within the truncation band, with the distance's weights). Default on. A choice of
    /// the run, not a property of the volume (a `.tsdf` header says whether it holds colour), so
    /// it is not serialised: provenance and datasets written before colour existed keep their
    /// exact bytes (training-data fingerprints count file sizes).
    #[serde(skip_serializing, default = "default_true")]
    pub color: bool,
}

fn default_true() -> bool {
    true
}

impl Default for FusionParams {
    fn default() -> Self {
        FusionParams {
            voxel_size: 0.02,
            truncation_voxels: 3.0,
            depth_min: 0.4,
            depth_max: 4.0,
            carve_free_space: true,
            carve_ray_stride: 4,
            point_to_plane: true,
            color: true,
        }
    }
}

/// Invalid fusion parameters.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum FusionError {
    /// Voxel size not a positive finite number.
    #[error("voxel size must be a positive number of metres, got {0}")]
    VoxelSize(f32),
    /// Truncation not a positive finite number.
    #[error("truncation must be a positive number of voxels, got {0}")]
    Truncation(f32),
    /// Depth range empty or negative.
    #[error("depth range must satisfy 0 ≤ min < max, got {0}..{1} m")]
    DepthRange(f32, f32),
    /// Stride zero.
    #[error("carve ray stride must be at least 1")]
    Stride,
}

impl FusionParams {
    /// Checks the parameters.
    pub fn validate(&self) -> Result<(), FusionError> {
        if !(self.voxel_size.is_finite() && self.voxel_size > 0.0) {
            return Err(FusionError::VoxelSize(self.voxel_size));
        }
        if !(self.truncation_voxels.is_finite() && self.truncation_voxels > 0.0) {
            return Err(FusionError::Truncation(self.truncation_voxels));
        }
        if !(self.depth_min >= 0.0 && self.depth_max > self.depth_min && self.depth_max.is_finite()) {
            return Err(FusionError::DepthRange(self.depth_min, self.depth_max));
        }
        if self.carve_ray_stride == 0 {
            return Err(FusionError::Stride);
        }
        Ok(())
    }
}

/// Integrates depth frames into a [`TsdfVolume`].
#[derive(Debug)]
pub struct Integrator {
    params: FusionParams,
    volume: TsdfVolume,
    frames: u32,
    timings: IntegrationTimings,
    /// Blocks a frame's band or carving reached beyond [`super::VOXEL_RANGE`] (not fused).
    out_of_range: u64,
    /// The memory the volume may take, bytes ([`Integrator::set_memory_limit`]).
    memory_limit: u64,
    /// The bytes the first frame refused for the limit would have brought the volume to.
    over_limit: Option<u64>,
    /// [`Integrator::memory_bytes`], counted once after each frame.
    bytes: u64,
    /// Update the band voxel by voxel, never with the AVX2 kernel (its reference in tests).
    scalar_band: bool,
}

/// Bytes one allocated block takes (its entry, free bits and bookkeeping, and its hash slot).
pub const BLOCK_BYTES: u64 = std::mem::size_of::<Block>() as u64 + 16;
/// Bytes the distances and weights of one block in a truncation band take.
pub const BAND_BYTES: u64 = std::mem::size_of::<super::block::BandData>() as u64;
/// Bytes the colours of one block in a truncation band take (when colour is fused).
pub const COLOR_BYTES: u64 = std::mem::size_of::<super::block::ColorData>() as u64;

/// Seconds spent in each phase of [`Integrator::integrate`], summed over frames.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct IntegrationTimings {
    /// Depth filtering, tile minima and point-to-plane factors.
    pub prepare: f64,
    /// Finding the blocks of the truncation band (ray traversal) and allocating them.
    pub allocate_band: f64,
    /// Finding the blocks seen as free space (strided ray traversal).
    pub allocate_free: f64,
    /// Updating distances and free-space bits voxel by voxel.
    pub update: f64,
}

/// Camera-from-aligned transform in voxel units: `p_cam = A·v + t` for voxel index `v`.
#[derive(Clone, Copy)]
struct VoxelToCamera {
    a: [[f32; 3]; 3],
    t: [f32; 3],
}

impl VoxelToCamera {
    #[inline]
    fn apply(&self, v: [f32; 3]) -> [f32; 3] {
        let a = &self.a;
        std::array::from_fn(|r| a[r][0] * v[0] + a[r][1] * v[1] + a[r][2] * v[2] + self.t[r])
    }
}

/// One frame prepared for integration: depths filtered to the valid range, and an 8×8-tile
/// minimum for whole-block free-space tests. It depends only on the depth range and the
/// point-to-plane setting, so volumes of other voxel sizes can share it
/// ([`Integrator::prepare`], [`Integrator::integrate_prepared`]).
pub struct PreparedFrame {
    width: usize,
    height: usize,
    depth: Vec<f32>,
    /// Per pixel: factor from camera-z difference to point-to-plane distance, and the weight of
    /// the pixel's observation (0 = no usable normal: the pixel only carves free space).
    plane: Vec<(f32, f32)>,
    tile_min: Vec<f32>,
    tiles_x: usize,
    k: [f32; 4],
    /// Per pixel: the linear colour the colour camera saw at the pixel's surface point (NaN
    /// where it saw none), if the frame has a colour image.
    color: Option<Vec<[f32; 3]>>,
}

const TILE: usize = 8;

impl PreparedFrame {
    fn new(image: &DepthImage, k: &PinholeIntrinsics, p: &FusionParams) -> PreparedFrame {
        let (width, height) = (image.width as usize, image.height as usize);
        let (lo, hi) = (p.depth_min, p.depth_max);
        let depth: Vec<f32> =
            image.depth.par_iter().map(|&d| if d >= lo && d <= hi && d.is_finite() { d } else { 0.0 }).collect();
        let tiles_x = width.div_ceil(TILE);
        let tiles_y = height.div_ceil(TILE);
        let mut tile_min = vec![f32::INFINITY; tiles_x * tiles_y];
        tile_min.par_chunks_mut(tiles_x).enumerate().for_each(|(ty, trow)| {
            for row in depth.chunks_exact(width).skip(ty * TILE).take(TILE) {
                for (t, chunk) in trow.iter_mut().zip(row.chunks(TILE)) {
                    *t = chunk.iter().fold(*t, |m, &d| m.min(d));
                }
            }
        });
        let k = [k.fx as f32, k.fy as f32, k.cx as f32, k.cy as f32];
        let plane = if p.point_to_plane { plane_factors(&depth, width, height, k) } else { vec![(1.0, 1.0); depth.len()] };
        PreparedFrame { width, height, depth, plane, tile_min, tiles_x, k, color: None }
    }

    /// Looks up, for every valid depth pixel, the colour at its back-projected point in the colour
    /// image (bilinear, linear RGB).
    fn add_color(&mut self, image: &ColorImage, camera: &ColorCamera) {
        let [fx, fy, cx, cy] = self.k;
        let ck = &camera.intrinsics;
        let (cfx, cfy, ccx, ccy) = (ck.fx as f32, ck.fy as f32, ck.cx as f32, ck.cy as f32);
        let r = camera.depth_to_color.rotation.rows.map(|row| row.map(|v| v as f32));
        let t = camera.depth_to_color.translation.to_f32();
        let width = self.width;
        let mut color = vec![[f32::NAN; 3]; self.depth.len()];
        color.par_chunks_mut(width).zip(self.depth.par_chunks(width)).enumerate().for_each(|(v, (out, row))| {
            let y = (v as f32 - cy) / fy;
            for (u, (slot, &d)) in out.iter_mut().zip(row).enumerate() {
                if d <= 0.0 {
                    continue;
                }
                let p = [(u as f32 - cx) / fx * d, y * d, d];
                let q: [f32; 3] = std::array::from_fn(|i| r[i][0] * p[0] + r[i][1] * p[1] + r[i][2] * p[2] + t[i]);
                if q[2] <= 1e-6 {
                    continue;
                }
                if let Some(c) = image.sample_linear(cfx * q[0] / q[2] + ccx, cfy * q[1] / q[2] + ccy) {
                    *slot = c;
                }
            }
        });
        self.color = Some(color);
    }

    /// The pixel that camera point `p` projects to, if it has a valid depth.
    #[inline]
    fn pixel_at(&self, p: [f32; 3]) -> Option<usize> {
        if p[2] <= 1e-6 {
            return None;
        }
        let inv = 1.0 / p[2];
        // Nearest pixel: truncation is floor for the non-negative values that pass the test.
        let u = self.k[0] * p[0] * inv + self.k[2] + 0.5;
        let v = self.k[1] * p[1] * inv + self.k[3] + 0.5;
        if !(u >= 0.0 && v >= 0.0 && u < self.width as f32 && v < self.height as f32) {
            return None;
        }
        let i = v as usize * self.width + u as usize;
        (self.depth[i] > 0.0).then_some(i)
    }

    /// The valid depth at the pixel that camera point `p` projects to, or `None`.
    #[inline]
    fn depth_at(&self, p: [f32; 3]) -> Option<f32> {
        self.pixel_at(p).map(|i| self.depth[i])
    }

    /// Minimum depth (0 if any pixel is invalid) over the pixel rectangle, by tiles (conservative).
    fn min_depth(&self, u0: f32, u1: f32, v0: f32, v1: f32) -> f32 {
        let (tx0, tx1) = ((u0.max(0.0) as usize) / TILE, (u1 as usize).min(self.width - 1) / TILE);
        let (ty0, ty1) = ((v0.max(0.0) as usize) / TILE, (v1 as usize).min(self.height - 1) / TILE);
        let mut m = f32::INFINITY;
        for ty in ty0..=ty1 {
            for t in &self.tile_min[ty * self.tiles_x + tx0..=ty * self.tiles_x + tx1] {
                m = m.min(*t);
            }
        }
        m
    }
}

impl Integrator {
    /// A new, empty volume on the grid of `params` with the given up alignment.
    pub fn new(params: FusionParams, alignment: UpAlignment) -> Result<Integrator, FusionError> {
        params.validate()?;
        let grid = VoxelGrid { voxel_size: params.voxel_size, alignment };
        Ok(Integrator {
            params,
            volume: TsdfVolume::new(grid, params.truncation_voxels),
            frames: 0,
            timings: IntegrationTimings::default(),
            out_of_range: 0,
            memory_limit: u64::MAX,
            over_limit: None,
            bytes: 0,
            scalar_band: false,
        })
    }

    /// Updates the truncation band voxel by voxel even where the AVX2 band kernel would run (the
    /// two give bit-identical volumes; for tests and measurements).
    #[doc(hidden)]
    pub fn force_scalar_band(&mut self, scalar: bool) {
        self.scalar_band = scalar;
    }

    /// Limits the memory of the volume to `bytes`: a frame whose new blocks would take the
    /// volume past it is not fused, and [`Integrator::over_limit`] reports it (checked before
    /// the blocks are allocated, from the frame's block keys).
    pub fn set_memory_limit(&mut self, bytes: u64) {
        self.memory_limit = bytes;
    }

    /// The bytes the volume's blocks take now ([`BLOCK_BYTES`] each, [`BAND_BYTES`] more for
    /// each block holding distances).
    pub fn memory_bytes(&self) -> u64 {
        self.bytes
    }

    /// Counts the volume's blocks for [`Integrator::memory_bytes`].
    fn count_bytes(&self) -> u64 {
        let blocks = self.volume.blocks();
        let bands = blocks.par_iter().filter(|b| b.band.is_some()).count() as u64;
        let colors = blocks.par_iter().filter(|b| b.color.is_some()).count() as u64;
        blocks.len() as u64 * BLOCK_BYTES + bands * BAND_BYTES + colors * COLOR_BYTES
    }

    /// If a frame was refused for the memory limit: the bytes it would have brought the volume to.
    pub fn over_limit(&self) -> Option<u64> {
        self.over_limit
    }

    /// The parameters.
    pub fn params(&self) -> &FusionParams {
        &self.params
    }

    /// The volume so far.
    pub fn volume(&self) -> &TsdfVolume {
        &self.volume
    }

    /// Frames integrated so far.
    pub fn frames(&self) -> u32 {
        self.frames
    }

    /// Seconds per phase so far.
    pub fn timings(&self) -> IntegrationTimings {
        self.timings
    }

    /// Blocks the frames so far reached beyond the coordinate range ([`super::VOXEL_RANGE`]) and
    /// that were therefore not fused (0 for any scan within ±2¹⁷ voxels of its origin).
    pub fn out_of_range_blocks(&self) -> u64 {
        self.out_of_range
    }

    /// Finishes and returns the volume.
    pub fn into_volume(self) -> TsdfVolume {
        self.volume
    }

    /// Integrates one depth frame (metres, 0 = invalid) seen from `pose` through `k`.
    /// The image size must match `k` (the scan readers check it).
    pub fn integrate(&mut self, image: &DepthImage, k: &PinholeIntrinsics, pose: &CameraToWorld) {
        self.integrate_rgbd(image, None, k, pose);
    }

    /// Integrates one depth frame and, if given and [`FusionParams::color`] is on, its colour
    /// image taken by `color`'s camera.
    pub fn integrate_rgbd(
        &mut self,
        image: &DepthImage,
        color: Option<(&ColorImage, &ColorCamera)>,
        k: &PinholeIntrinsics,
        pose: &CameraToWorld,
    ) {
        let t0 = std::time::Instant::now();
        let frame = self.prepare_rgbd(image, color, k);
        self.timings.prepare += t0.elapsed().as_secs_f64();
        self.integrate_prepared(&frame, pose);
    }

    /// Prepares a frame for [`Integrator::integrate_prepared`] (the work that does not depend
    /// on the voxel size or truncation).
    pub fn prepare(&self, image: &DepthImage, k: &PinholeIntrinsics) -> PreparedFrame {
        PreparedFrame::new(image, k, &self.params)
    }

    /// [`Integrator::prepare`] with the frame's colour image (looked up per depth pixel through
    /// the colour camera); the colour is left out if [`FusionParams::color`] is off.
    pub fn prepare_rgbd(
        &self,
        image: &DepthImage,
        color: Option<(&ColorImage, &ColorCamera)>,
        k: &PinholeIntrinsics,
    ) -> PreparedFrame {
        let mut frame = PreparedFrame::new(image, k, &self.params);
        if let (Some((im, camera)), true) = (color, self.params.color) {
            frame.add_color(im, camera);
        }
        frame
    }

    /// Adds `seconds` of frame preparation done elsewhere for this volume to its timings.
    pub fn count_preparation(&mut self, seconds: f64) {
        self.timings.prepare += seconds;
    }

    /// True if frames prepared by `other` integrate here exactly as our own would (the same
    /// depth range and point-to-plane setting).
    pub fn shares_preparation(&self, other: &Integrator) -> bool {
        let (a, b) = (&self.params, &other.params);
        a.depth_min == b.depth_min && a.depth_max == b.depth_max && a.point_to_plane == b.point_to_plane
    }

    /// Integrates a prepared frame seen from `pose` (its preparation's time is not counted
    /// here; [`Integrator::integrate`] counts it).
    pub fn integrate_prepared(&mut self, frame: &PreparedFrame, pose: &CameraToWorld) {
        let p = self.params;
        let t1 = std::time::Instant::now();
        let vs = p.voxel_size;
        let tau_m = p.truncation_voxels * vs;
        // aligned-from-camera, then voxel units.
        let aligned_from_cam = self.volume.grid().alignment.as_rigid().compose(&pose.0);
        let cam_from_aligned = aligned_from_cam.inverse();
        let r = cam_from_aligned.rotation.rows;
        let to_cam = VoxelToCamera {
            a: std::array::from_fn(|i| std::array::from_fn(|j| (r[i][j] * vs as f64) as f32)),
            t: cam_from_aligned.translation.to_f32(),
        };
        let ra = aligned_from_cam.rotation.rows;
        let to_block = BlockSpace {
            r: std::array::from_fn(|i| std::array::from_fn(|j| (ra[i][j] / vs as f64) as f32)),
            t: aligned_from_cam.translation.to_f32().map(|c| c / vs),
        };

        let dropped = AtomicU64::new(0);
        let band_keys = collect_band_keys(frame, tau_m, BLOCK_SIZE as f32 * vs, &to_block, &dropped);
        let t2 = std::time::Instant::now();
        let carve_keys = if p.carve_free_space {
            let near = p.depth_min;
            let segment = |d: f32| (d - tau_m > near).then_some((near, d - tau_m));
            collect_keys(frame, p.carve_ray_stride as usize, segment, &to_block, &dropped)
        } else {
            Vec::new()
        };

        if self.memory_limit < u64::MAX {
            // An upper bound: every key not yet allocated becomes a block, every band key gets
            // distances.
            let new = band_keys.iter().chain(&carve_keys).filter(|&&k| !self.volume.has_block_key(k)).count() as u64;
            let per_band = BAND_BYTES + if frame.color.is_some() && p.color { COLOR_BYTES } else { 0 };
            let needed = self.memory_bytes() + new * BLOCK_BYTES + band_keys.len() as u64 * per_band;
            if needed > self.memory_limit {
                self.over_limit.get_or_insert(needed);
                return;
            }
        }
        let t3 = std::time::Instant::now();
        let stamp = self.frames;
        for &key in &band_keys {
            let bi = self.volume.block_index_or_insert(key);
            let block = &mut self.volume.blocks_mut()[bi];
            block.stamp = stamp;
            block.band.get_or_insert_with(Default::default);
        }
        for &key in &carve_keys {
            let bi = self.volume.block_index_or_insert(key);
            self.volume.blocks_mut()[bi].carve_stamp = stamp;
        }

        let color = if p.color { frame.color.as_deref() } else { None };
        let (trunc, inv_vs, depth_min) = (p.truncation_voxels, 1.0 / vs, p.depth_min);
        let kernel = if self.scalar_band {
            None
        } else {
            super::band_kernel::BandFrame {
                depth: &frame.depth,
                plane: &frame.plane,
                width: frame.width,
                height: frame.height,
                k: frame.k,
                tau_m,
                trunc,
                inv_vs,
                depth_min,
            }
            .checked()
        };
        let ctx = FrameContext { frame, kernel, color, to_cam, tau_m, trunc, inv_vs, depth_min };
        self.volume.blocks_mut().par_iter_mut().filter(|b| b.stamp == stamp || b.carve_stamp == stamp).for_each(|block| {
            let mut carve = block.carve_stamp == stamp && !block.all_free();
            if carve && ctx.block_entirely_free(block) {
                block.free = [u64::MAX; 8];
                carve = false;
            }
            // Blocks in both sets are updated in one pass (one projection per voxel).
            if block.stamp == stamp {
                ctx.integrate_band(block, carve);
            } else if carve {
                ctx.carve(block);
            }
        });
        self.frames += 1;
        self.bytes = self.count_bytes();
        self.out_of_range += dropped.into_inner();
        let t4 = std::time::Instant::now();
        let tm = &mut self.timings;
        tm.allocate_band += (t2 - t1).as_secs_f64();
        tm.allocate_free += (t3 - t2).as_secs_f64();
        tm.update += (t4 - t3).as_secs_f64();
    }
}

/// Aligned-from-camera in block-grid units: block coordinate `b = (R·p_cam + t + 0.5) / 8`.
struct BlockSpace {
    r: [[f32; 3]; 3],
    t: [f32; 3],
}

impl BlockSpace {
    /// Continuous block coordinates of the camera point at depth `z` on unit-depth ray `ray`.
    #[inline]
    fn at(&self, ray: [f32; 3], z: f32) -> [f32; 3] {
        let r = &self.r;
        std::array::from_fn(|i| {
            ((r[i][0] * ray[0] + r[i][1] * ray[1] + r[i][2]) * z + self.t[i] + 0.5) * (1.0 / BLOCK_SIZE as f32)
        })
    }
}

/// The sorted, unique keys of the blocks that the truncation band `[d − τ, d + τ]` of every valid
/// pixel passes through.
///
/// Per 8×8 pixel tile whose depths span at most `flat` metres, the blocks overlapping the
/// bounding box of the tile's frustum piece `[d_min − τ, d_max + τ]` are taken (a superset of the
/// per-ray traversal, 64 times cheaper); tiles with depth discontinuities are traversed ray by ray.
fn collect_band_keys(frame: &PreparedFrame, tau_m: f32, flat: f32, space: &BlockSpace, dropped: &AtomicU64) -> Vec<u64> {
    let [fx, fy, cx, cy] = frame.k;
    let tiles_y = frame.height.div_ceil(TILE);
    let tiles_x = frame.width.div_ceil(TILE);
    let mut keys: Vec<u64> = (0..tiles_y)
        .into_par_iter()
        .flat_map_iter(|ty| {
            let mut out: Vec<u64> = Vec::new();
            let (v0, v1) = (ty * TILE, ((ty + 1) * TILE).min(frame.height));
            for tx in 0..tiles_x {
                let (u0, u1) = (tx * TILE, ((tx + 1) * TILE).min(frame.width));
                let (mut dmin, mut dmax) = (f32::INFINITY, 0.0f32);
                for v in v0..v1 {
                    for &d in &frame.depth[v * frame.width + u0..v * frame.width + u1] {
                        if d > 0.0 {
                            dmin = dmin.min(d);
                            dmax = dmax.max(d);
                        }
                    }
                }
                if dmax <= 0.0 {
                    continue;
                }
                if dmax - dmin <= flat {
                    let (z0, z1) = (dmin - tau_m, dmax + tau_m);
                    let (mut lo, mut hi) = ([i32::MAX; 3], [i32::MIN; 3]);
                    for (u, v, z) in [(u0, v0), (u1 - 1, v0), (u0, v1 - 1), (u1 - 1, v1 - 1)]
                        .into_iter()
                        .flat_map(|(u, v)| [(u, v, z0), (u, v, z1)])
                    {
                        let ray = [(u as f32 - cx) / fx, (v as f32 - cy) / fy, 1.0];
                        let c = space.at(ray, z).map(fast_floor);
                        lo = std::array::from_fn(|k| lo[k].min(c[k]));
                        hi = std::array::from_fn(|k| hi[k].max(c[k]));
                    }
                    for x in lo[0]..=hi[0] {
                        for y in lo[1]..=hi[1] {
                            for z in lo[2]..=hi[2] {
                                match block_key([x, y, z]) {
                                    Some(key) => out.push(key),
                                    None => {
                                        dropped.fetch_add(1, Ordering::Relaxed);
                                    }
                                }
                            }
                        }
                    }
                } else {
                    let mut last = u64::MAX;
                    for v in v0..v1 {
                        let y = (v as f32 - cy) / fy;
                        for u in u0..u1 {
                            let d = frame.depth[v * frame.width + u];
                            if d <= 0.0 {
                                continue;
                            }
                            let ray = [(u as f32 - cx) / fx, y, 1.0];
                            trace_ray(space, ray, d - tau_m, d + tau_m, |c| match block_key(c) {
                                Some(key) if key != last => {
                                    out.push(key);
                                    last = key;
                                }
                                Some(_) => {}
                                None => {
                                    dropped.fetch_add(1, Ordering::Relaxed);
                                }
                            });
                        }
                    }
                }
            }
            out.sort_unstable();
            out.dedup();
            out
        })
        .collect();
    keys.par_sort_unstable();
    keys.dedup();
    keys
}

/// Visits the blocks that the ray `ray` (unit camera depth) crosses between depths `z0` and `z1`.
#[inline]
fn trace_ray(space: &BlockSpace, ray: [f32; 3], z0: f32, z1: f32, mut visit: impl FnMut([i32; 3])) {
    let (a, b) = (space.at(ray, z0), space.at(ray, z1));
    let (ca, cb) = (a.map(fast_floor), b.map(fast_floor));
    if ca == cb {
        // Both ends in one block: the traversal would visit just that block.
        visit(ca);
    } else {
        traverse_cells(a, b, 4096, visit);
    }
}

/// Slots of the table of recently pushed keys in [`collect_keys`] (a power of two).
const SEEN_SLOTS: usize = 1024;

/// The slot of `key` in that table (Fibonacci hashing: the top bits of a multiplicative hash).
#[inline]
fn seen_slot(key: u64) -> usize {
    (key.wrapping_mul(0x9E37_79B9_7F4A_7C15) >> (64 - SEEN_SLOTS.trailing_zeros())) as usize
}

/// The sorted, unique keys of the blocks crossed by the segments `segment(depth)` along the rays of
/// every `stride`-th valid pixel.
fn collect_keys(
    frame: &PreparedFrame,
    stride: usize,
    segment: impl Fn(f32) -> Option<(f32, f32)> + Sync,
    space: &BlockSpace,
    dropped: &AtomicU64,
) -> Vec<u64> {
    let rows: Vec<usize> = (0..frame.height).step_by(stride).collect();
    let cols: Vec<usize> = (0..frame.width).step_by(stride).collect();
    let [fx, fy, cx, cy] = frame.k;
    let mut keys: Vec<u64> = rows
        .par_chunks(8)
        .flat_map_iter(|chunk| {
            let mut out: Vec<u64> = Vec::new();
            // Neighbouring rays cross the same blocks, each ray a few dozen: walk 8×8 pixel
            // tiles and skip keys already in a small direct-mapped table of the keys pushed, so
            // the sort below sees few duplicates (the set of keys is the same either way).
            let mut seen = [u64::MAX; SEEN_SLOTS];
            for tile in cols.chunks(8) {
                for &v in chunk {
                    let y = (v as f32 - cy) / fy;
                    for &u in tile {
                        let d = frame.depth[v * frame.width + u];
                        if d <= 0.0 {
                            continue;
                        }
                        let Some((z0, z1)) = segment(d) else { continue };
                        let ray = [(u as f32 - cx) / fx, y, 1.0];
                        trace_ray(space, ray, z0, z1, |c| match block_key(c) {
                            Some(key) => {
                                let slot = &mut seen[seen_slot(key)];
                                if *slot != key {
                                    *slot = key;
                                    out.push(key);
                                }
                            }
                            None => {
                                dropped.fetch_add(1, Ordering::Relaxed);
                            }
                        });
                    }
                }
            }
            out.sort_unstable();
            out.dedup();
            out
        })
        .collect();
    keys.par_sort_unstable();
    keys.dedup();
    keys
}

struct FrameContext<'a> {
    frame: &'a PreparedFrame,
    /// The frame for the AVX2 band kernel, if this CPU runs it and the scalar loops are not
    /// forced (checked once per frame).
    kernel: Option<super::band_kernel::CheckedFrame<'a>>,
    /// The frame's per-pixel colours, if colour is fused.
    color: Option<&'a [[f32; 3]]>,
    to_cam: VoxelToCamera,
    tau_m: f32,
    trunc: f32,
    inv_vs: f32,
    depth_min: f32,
}

impl FrameContext<'_> {
    /// Camera coordinates of the voxel centres of `block`, voxel by voxel (x fastest).
    #[inline]
    fn for_each_voxel(&self, block: &Block, mut f: impl FnMut(usize, [f32; 3])) {
        let o = block.coord.map(|c| (c * BLOCK_SIZE) as f32);
        let a = &self.to_cam.a;
        let base = self.to_cam.apply(o);
        let mut i = 0;
        for lz in 0..BLOCK_SIZE {
            for ly in 0..BLOCK_SIZE {
                let (fy, fz) = (ly as f32, lz as f32);
                let row: [f32; 3] = std::array::from_fn(|r| base[r] + a[r][1] * fy + a[r][2] * fz);
                for lx in 0..BLOCK_SIZE {
                    let fx = lx as f32;
                    f(i, std::array::from_fn(|r| row[r] + a[r][0] * fx));
                    i += 1;
                }
            }
        }
    }

    /// Running weighted average of the truncated projective distance, for voxels with sdf ≥ −τ;
    /// of the colour too, for voxels strictly inside the band (|sdf| < τ) whose pixel has one;
    /// and, if `carve`, the free-space marks of [`FrameContext::carve`] in the same pass.
    fn integrate_band(&self, block: &mut Block, carve: bool) {
        let mut band = block.band.take().unwrap_or_default();
        // Allocated on the first colour a block receives.
        let mut colors = block.color.take();
        let mut updated = false;
        let mut free = block.free;
        if let Some(kernel) = self.kernel.as_ref().filter(|_| self.color.is_none()) {
            let o = block.coord.map(|c| (c * BLOCK_SIZE) as f32);
            let BandData { sdf, weight } = &mut *band;
            let updated = kernel.update_block(self.to_cam.apply(o), &self.to_cam.a, sdf, weight, &mut free, carve);
            block.free = free;
            if updated || band.weight.iter().any(|&w| w > 0.0) {
                block.band = Some(band);
            }
            return;
        }
        self.for_each_voxel(block, |i, p| {
            let Some(px) = self.frame.pixel_at(p) else { return };
            if carve && p[2] >= self.depth_min && self.frame.depth[px] - p[2] > self.tau_m {
                free[i >> 6] |= 1 << (i & 63);
            }
            let dz = self.frame.depth[px] - p[2];
            if dz < -self.tau_m {
                return;
            }
            let (factor, w_obs) = self.frame.plane[px];
            if w_obs <= 0.0 {
                return;
            }
            let raw = dz * factor * self.inv_vs;
            let tsdf = raw.clamp(-self.trunc, self.trunc);
            let w = band.weight[i];
            band.sdf[i] = (band.sdf[i] * w + tsdf * w_obs) / (w + w_obs);
            band.weight[i] = w + w_obs;
            updated = true;
            if let Some(pixels) = self.color {
                let c = pixels[px];
                if raw.abs() < self.trunc && !c[0].is_nan() {
                    colors.get_or_insert_with(Default::default).update(i, c, w_obs);
                }
            }
        });
        block.free = free;
        block.color = colors;
        // A block allocated by the conservative tile test that no voxel of which was updated
        // (and never was) holds no distances: keep it free-space only.
        if updated || band.weight.iter().any(|&w| w > 0.0) {
            block.band = Some(band);
        }
    }

    /// Marks voxels seen as free space farther than τ in front of the measured surface (the
    /// caller has tested [`FrameContext::block_entirely_free`]).
    fn carve(&self, block: &mut Block) {
        let mut free = block.free;
        if let Some(kernel) = &self.kernel {
            let o = block.coord.map(|c| (c * BLOCK_SIZE) as f32);
            kernel.carve_block(self.to_cam.apply(o), &self.to_cam.a, &mut free);
            block.free = free;
            return;
        }
        self.for_each_voxel(block, |i, p| {
            if p[2] < self.depth_min {
                return;
            }
            if let Some(d) = self.frame.depth_at(p)
                && d - p[2] > self.tau_m
            {
                free[i >> 6] |= 1 << (i & 63);
            }
        });
        block.free = free;
    }

    /// True if the whole block (its bounding cube) projects inside the image, in front of
    /// `depth_min`, and lies more than τ in front of every depth it covers.
    fn block_entirely_free(&self, block: &Block) -> bool {
        let f = self.frame;
        let o = block.coord.map(|c| (c * BLOCK_SIZE) as f32 - 0.5);
        let (mut u0, mut u1, mut v0, mut v1, mut zmax) = (f32::MAX, f32::MIN, f32::MAX, f32::MIN, f32::MIN);
        for c in 0..8 {
            let corner = [0, 1, 2].map(|k| o[k] + if c >> k & 1 == 1 { BLOCK_SIZE as f32 } else { 0.0 });
            let p = self.to_cam.apply(corner);
            if p[2] < self.depth_min {
                return false;
            }
            let u = f.k[0] * p[0] / p[2] + f.k[2];
            let v = f.k[1] * p[1] / p[2] + f.k[3];
            (u0, u1, v0, v1, zmax) = (u0.min(u), u1.max(u), v0.min(v), v1.max(v), zmax.max(p[2]));
        }
        if u0 < -0.5 || v0 < -0.5 || u1 >= f.width as f32 - 0.5 || v1 >= f.height as f32 - 0.5 {
            return false;
        }
        zmax + self.tau_m < f.min_depth(u0 + 0.5, u1 + 0.5, v0 + 0.5, v1 + 0.5)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn params_are_validated() {
        let bad = FusionParams { voxel_size: 0.0, ..Default::default() };
        assert_eq!(bad.validate(), Err(FusionError::VoxelSize(0.0)));
        let bad = FusionParams { voxel_size: -0.01, ..Default::default() };
        assert!(bad.validate().is_err());
        let bad = FusionParams { depth_min: 2.0, depth_max: 1.0, ..Default::default() };
        assert!(bad.validate().is_err());
        assert!(FusionParams::default().validate().is_ok());
    }
}
