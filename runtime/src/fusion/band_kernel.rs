//! The truncation-band update of one block, eight voxels (one x row) at a time with AVX2.
//!
//! It computes exactly what the scalar loop of `FrameContext::integrate_band` computes, voxel by
//! voxel, in the same order of IEEE operations (multiplies and adds kept apart, no fused
//! multiply-add, a true division for `1/z`), so the fused volume is bit-identical on any CPU;
//! only frames without colour take this path. Chosen at run time (`is_x86_feature_detected`).

use super::BLOCK_VOXELS;

/// What the band update reads of one frame and its camera (see `FrameContext`).
pub(super) struct BandFrame<'a> {
    /// Depth per pixel, metres (0 = invalid), row-major.
    pub depth: &'a [f32],
    /// Per pixel: the point-to-plane factor and the observation's weight.
    pub plane: &'a [(f32, f32)],
    pub width: usize,
    pub height: usize,
    /// `fx, fy, cx, cy`.
    pub k: [f32; 4],
    /// Truncation, metres and voxels.
    pub tau_m: f32,
    pub trunc: f32,
    /// 1 / voxel size.
    pub inv_vs: f32,
    pub depth_min: f32,
}

/// Where the two floats of a plane pair lie, in floats (a tuple's layout is the compiler's).
const FACTOR: usize = std::mem::offset_of!((f32, f32), 0) / 4;
const WEIGHT: usize = std::mem::offset_of!((f32, f32), 1) / 4;
const _: () = assert!(std::mem::size_of::<(f32, f32)>() == 8 && FACTOR + WEIGHT == 1);

impl<'a> BandFrame<'a> {
    /// This frame for the kernels, if this CPU has AVX2; checked once per frame: the images hold
    /// `width · height` pixels, whose indices fit the gathers' `i32`.
    pub(super) fn checked(self) -> Option<CheckedFrame<'a>> {
        let pixels = self.width * self.height;
        assert!(self.depth.len() >= pixels && self.plane.len() >= pixels, "band kernel: images smaller than the frame");
        assert!(pixels <= i32::MAX as usize, "band kernel: {pixels} pixels exceed the gathers' indices");
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            return Some(CheckedFrame(self));
        }
        None
    }
}

/// A [`BandFrame`] the kernels may run on: AVX2 present, image sizes checked
/// ([`BandFrame::checked`]).
pub(super) struct CheckedFrame<'a>(BandFrame<'a>);

impl CheckedFrame<'_> {
    /// Updates the distances and weights of one block whose voxel `(x, y, z)` (local) lies at
    /// camera point `base + a·(x, y, z)` (`a` by rows, camera from local voxel units), and with
    /// `carve` its free-space bits; true if any voxel was updated.
    pub(super) fn update_block(
        &self,
        base: [f32; 3],
        a: &[[f32; 3]; 3],
        sdf: &mut [f32; BLOCK_VOXELS],
        weight: &mut [f32; BLOCK_VOXELS],
        free: &mut [u64; 8],
        carve: bool,
    ) -> bool {
        // SAFETY: a CheckedFrame exists only with AVX2 and checked image sizes; every gather
        // reads only lanes whose pixel index lies inside the image (masked).
        #[cfg(target_arch = "x86_64")]
        return unsafe { update_block_avx2(&self.0, base, a, sdf, weight, free, carve) };
        #[cfg(not(target_arch = "x86_64"))]
        unreachable!("no CheckedFrame without AVX2: {:?}", (base, a, sdf.len(), weight.len(), free, carve))
    }

    /// Sets the free-space bits of one block (`FrameContext::carve`: voxels in front of
    /// `depth_min` excluded, seen more than τ in front of the measured surface).
    pub(super) fn carve_block(&self, base: [f32; 3], a: &[[f32; 3]; 3], free: &mut [u64; 8]) {
        // SAFETY: as in `update_block`.
        #[cfg(target_arch = "x86_64")]
        unsafe {
            carve_block_avx2(&self.0, base, a, free)
        };
        #[cfg(not(target_arch = "x86_64"))]
        unreachable!("no CheckedFrame without AVX2: {:?}", (base, a, free))
    }
}

/// The eight voxels of row `(ly, lz)`: their camera points, and the pixels they project to with
/// a valid depth (`PreparedFrame::pixel_at`) as `(mask, pixel, depth)`.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[inline]
unsafe fn project_row(
    f: &BandFrame<'_>,
    base: [f32; 3],
    a: &[[f32; 3]; 3],
    ly: usize,
    lz: usize,
) -> ([std::arch::x86_64::__m256; 3], std::arch::x86_64::__m256, std::arch::x86_64::__m256i, std::arch::x86_64::__m256) {
    use std::arch::x86_64::*;
    let set = |v: f32| _mm256_set1_ps(v);
    let lanes = _mm256_setr_ps(0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0);
    let (fy, fz) = (ly as f32, lz as f32);
    // As the scalar loop: the row's origin, then x·a[r][0] per voxel.
    let row: [f32; 3] = std::array::from_fn(|r| base[r] + a[r][1] * fy + a[r][2] * fz);
    let p = [0, 1, 2].map(|r| _mm256_add_ps(set(row[r]), _mm256_mul_ps(set(a[r][0]), lanes)));
    let zero = set(0.0);
    let in_front = _mm256_cmp_ps::<_CMP_GT_OQ>(p[2], set(1e-6));
    let inv = _mm256_div_ps(set(1.0), p[2]);
    let u = _mm256_add_ps(_mm256_add_ps(_mm256_mul_ps(_mm256_mul_ps(set(f.k[0]), p[0]), inv), set(f.k[2])), set(0.5));
    let v = _mm256_add_ps(_mm256_add_ps(_mm256_mul_ps(_mm256_mul_ps(set(f.k[1]), p[1]), inv), set(f.k[3])), set(0.5));
    let inside = _mm256_and_ps(
        _mm256_and_ps(_mm256_cmp_ps::<_CMP_GE_OQ>(u, zero), _mm256_cmp_ps::<_CMP_GE_OQ>(v, zero)),
        _mm256_and_ps(_mm256_cmp_ps::<_CMP_LT_OQ>(u, set(f.width as f32)), _mm256_cmp_ps::<_CMP_LT_OQ>(v, set(f.height as f32))),
    );
    let mask = _mm256_and_ps(in_front, inside);
    let pixel =
        _mm256_add_epi32(_mm256_mullo_epi32(_mm256_cvttps_epi32(v), _mm256_set1_epi32(f.width as i32)), _mm256_cvttps_epi32(u));
    if _mm256_movemask_ps(mask) == 0 {
        return (p, mask, pixel, zero);
    }
    // SAFETY: masked lanes only, each pixel index inside the image (`inside`), which the callers
    // bound by the depth slice's length.
    let d = unsafe { _mm256_mask_i32gather_ps::<4>(zero, f.depth.as_ptr(), pixel, mask) };
    (p, _mm256_and_ps(mask, _mm256_cmp_ps::<_CMP_GT_OQ>(d, zero)), pixel, d)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn carve_block_avx2(f: &BandFrame<'_>, base: [f32; 3], a: &[[f32; 3]; 3], free: &mut [u64; 8]) {
    use std::arch::x86_64::*;
    let (tau, depth_min) = (_mm256_set1_ps(f.tau_m), _mm256_set1_ps(f.depth_min));
    for lz in 0..8usize {
        for ly in 0..8usize {
            // SAFETY: forwarded from the caller.
            let (p, mask, _, d) = unsafe { project_row(f, base, a, ly, lz) };
            let seen_free = _mm256_and_ps(
                mask,
                _mm256_and_ps(
                    _mm256_cmp_ps::<_CMP_GE_OQ>(p[2], depth_min),
                    _mm256_cmp_ps::<_CMP_GT_OQ>(_mm256_sub_ps(d, p[2]), tau),
                ),
            );
            let i = (lz * 8 + ly) * 8;
            free[i >> 6] |= (_mm256_movemask_ps(seen_free) as u64) << (i & 63);
        }
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn update_block_avx2(
    f: &BandFrame<'_>,
    base: [f32; 3],
    a: &[[f32; 3]; 3],
    sdf: &mut [f32; BLOCK_VOXELS],
    weight: &mut [f32; BLOCK_VOXELS],
    free: &mut [u64; 8],
    carve: bool,
) -> bool {
    use std::arch::x86_64::*;
    let set = |v: f32| _mm256_set1_ps(v);
    let zero = set(0.0);
    let (tau, neg_tau, trunc, neg_trunc) = (set(f.tau_m), set(-f.tau_m), set(f.trunc), set(-f.trunc));
    let (inv_vs, depth_min) = (set(f.inv_vs), set(f.depth_min));
    let plane = f.plane.as_ptr() as *const f32;
    let mut updated = false;
    for lz in 0..8usize {
        for ly in 0..8usize {
            // SAFETY: forwarded from the caller.
            let (p, mut mask, pixel, d) = unsafe { project_row(f, base, a, ly, lz) };
            if _mm256_movemask_ps(mask) == 0 {
                continue;
            }
            let dz = _mm256_sub_ps(d, p[2]);
            let i = (lz * 8 + ly) * 8;
            if carve {
                let seen_free = _mm256_and_ps(
                    mask,
                    _mm256_and_ps(_mm256_cmp_ps::<_CMP_GE_OQ>(p[2], depth_min), _mm256_cmp_ps::<_CMP_GT_OQ>(dz, tau)),
                );
                let bits = _mm256_movemask_ps(seen_free) as u64;
                free[i >> 6] |= bits << (i & 63);
            }
            // Not behind the band (`dz < −τ` skips), with a usable normal (`w_obs <= 0` skips).
            mask = _mm256_and_ps(mask, _mm256_cmp_ps::<_CMP_NLT_UQ>(dz, neg_tau));
            if _mm256_movemask_ps(mask) == 0 {
                continue;
            }
            let pair = _mm256_slli_epi32::<1>(pixel);
            // SAFETY: as above, two floats per pixel.
            let (factor, w_obs) = unsafe {
                (
                    _mm256_mask_i32gather_ps::<4>(zero, plane.add(FACTOR), pair, mask),
                    _mm256_mask_i32gather_ps::<4>(zero, plane.add(WEIGHT), pair, mask),
                )
            };
            mask = _mm256_and_ps(mask, _mm256_cmp_ps::<_CMP_NLE_UQ>(w_obs, zero));
            if _mm256_movemask_ps(mask) == 0 {
                continue;
            }
            let raw = _mm256_mul_ps(_mm256_mul_ps(dz, factor), inv_vs);
            let tsdf = _mm256_min_ps(_mm256_max_ps(raw, neg_trunc), trunc);
            // SAFETY: `i + 8 <= 512`: the row's eight voxels inside the block's arrays.
            let (s_ptr, w_ptr) = unsafe { (sdf.as_mut_ptr().add(i), weight.as_mut_ptr().add(i)) };
            let (s0, w0) = unsafe { (_mm256_loadu_ps(s_ptr), _mm256_loadu_ps(w_ptr)) };
            let w1 = _mm256_add_ps(w0, w_obs);
            let s1 = _mm256_div_ps(_mm256_add_ps(_mm256_mul_ps(s0, w0), _mm256_mul_ps(tsdf, w_obs)), w1);
            // SAFETY: as the loads.
            unsafe {
                _mm256_storeu_ps(s_ptr, _mm256_blendv_ps(s0, s1, mask));
                _mm256_storeu_ps(w_ptr, _mm256_blendv_ps(w0, w1, mask));
            }
            updated = true;
        }
    }
    updated
}
