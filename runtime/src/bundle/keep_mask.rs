//! The region a completion rule keeps, as a pyramid the network's levels prune against: a site
//! of a level is dropped as soon as nothing of the rule's region lies within one site of its
//! cube, since the rule would delete everything it could grow into. The finest levels then never
//! compute the completion the rule removes afterwards (on the kitchen, 46 % of the predicted
//! voxels), and what the rule keeps is predicted with the same neighbourhood as before to within
//! a site's margin.
//!
//! # Grid
//! Local voxel coordinates of the network's grid (`[0, dims)`, x fastest, as
//! [`super::SceneInput`]); level `k` of the pyramid has stride `2^k` (cell `c` covers voxels
//! `c · 2^k .. (c + 1) · 2^k`).

use crate::sparse::Coord;

/// One stride of the pyramid: a bit per cell, set if the region reaches the cell or one of its 26
/// neighbours.
#[derive(Clone, Debug, PartialEq)]
struct MaskLevel {
    dims: [usize; 3],
    bits: Vec<u64>,
}

impl MaskLevel {
    fn index(&self, c: [usize; 3]) -> usize {
        c[0] + self.dims[0] * (c[1] + self.dims[1] * c[2])
    }

    fn get(&self, c: [usize; 3]) -> bool {
        let i = self.index(c);
        self.bits[i >> 6] >> (i & 63) & 1 == 1
    }

    fn from_fn(dims: [usize; 3], f: impl Fn([usize; 3]) -> bool) -> MaskLevel {
        let n = dims.iter().product::<usize>();
        let mut level = MaskLevel { dims, bits: vec![0; n.div_ceil(64)] };
        for z in 0..dims[2] {
            for y in 0..dims[1] {
                for x in 0..dims[0] {
                    if f([x, y, z]) {
                        let i = level.index([x, y, z]);
                        level.bits[i >> 6] |= 1 << (i & 63);
                    }
                }
            }
        }
        level
    }

    /// Cells set here or in a 26-neighbour: the 3 × 3 × 3 dilation as three dilations along one
    /// axis each (the same cells; 9 lookups per cell instead of up to 27).
    fn dilated(&self) -> MaskLevel {
        let d = self.dims;
        let mut out = self.clone();
        for axis in 0..3 {
            let prev = out;
            out = MaskLevel::from_fn(d, |c| {
                (c[axis].saturating_sub(1)..(c[axis] + 2).min(d[axis])).any(|v| {
                    let mut n = c;
                    n[axis] = v;
                    prev.get(n)
                })
            });
        }
        out
    }
}

/// Where the network's levels may keep sites (see the module docs).
#[derive(Clone, Debug, PartialEq)]
pub struct KeepMask {
    /// Dilated cells per stride `2^k`.
    levels: Vec<MaskLevel>,
    /// Voxels of the region, and of the grid.
    kept_voxels: usize,
    voxels: usize,
}

impl KeepMask {
    /// The pyramid of `region` (one flag per voxel of `dims`, x fastest) up to stride
    /// `max_stride` (a power of two).
    pub fn new(region: &[bool], dims: [usize; 3], max_stride: u32) -> KeepMask {
        let voxels = dims.iter().product::<usize>();
        let kept_voxels = region.iter().filter(|&&k| k).count();
        let base = MaskLevel::from_fn(dims, |c| region.get(c[0] + dims[0] * (c[1] + dims[1] * c[2])).copied().unwrap_or(true));
        let mut levels = vec![base.dilated()];
        let mut plain = base;
        let mut stride = 1;
        while stride < max_stride {
            let d = plain.dims.map(|n| n.div_ceil(2));
            let prev = &plain;
            let pooled = MaskLevel::from_fn(d, |c| {
                (0..8).any(|o| {
                    let f = [2 * c[0] + (o & 1), 2 * c[1] + ((o >> 1) & 1), 2 * c[2] + (o >> 2)];
                    (0..3).all(|k| f[k] < prev.dims[k]) && prev.get(f)
                })
            });
            levels.push(pooled.dilated());
            plain = pooled;
            stride *= 2;
        }
        KeepMask { levels, kept_voxels, voxels }
    }

    /// True if a site at `c` (coordinates of its level, stride `stride`) may be kept. Sites
    /// outside the grid, and strides beyond the pyramid, are kept.
    pub fn keeps(&self, stride: u32, c: Coord) -> bool {
        let k = stride.trailing_zeros() as usize;
        let Some(level) = self.levels.get(k).filter(|_| stride.is_power_of_two()) else { return true };
        let p = [c.x, c.y, c.z];
        if (0..3).any(|i| p[i] < 0 || p[i] as usize >= level.dims[i]) {
            return true;
        }
        level.get(p.map(|v| v as usize))
    }

    /// The share of the grid's voxels in the region.
    pub fn kept_share(&self) -> f64 {
        self.kept_voxels as f64 / self.voxels.max(1) as f64
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The pyramid voxel by voxel: a site is kept if some region voxel lies within one site of
    /// its cube.
    fn reference(region: &[bool], dims: [usize; 3], stride: u32, c: [i32; 3]) -> bool {
        let s = stride as i32;
        (0..dims[2] as i32).any(|z| {
            (0..dims[1] as i32).any(|y| {
                (0..dims[0] as i32).any(|x| {
                    let v = [x, y, z];
                    region[x as usize + dims[0] * (y as usize + dims[1] * z as usize)]
                        && (0..3).all(|k| v[k] >= (c[k] - 1) * s && v[k] < (c[k] + 2) * s)
                })
            })
        })
    }

    #[test]
    fn the_pyramid_matches_the_voxel_by_voxel_reference() {
        let dims = [12, 9, 7];
        let mut seed = 7u64;
        let region: Vec<bool> = (0..dims.iter().product::<usize>())
            .map(|_| {
                seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
                seed >> 60 == 0
            })
            .collect();
        let mask = KeepMask::new(&region, dims, 4);
        for stride in [1u32, 2, 4] {
            let d = dims.map(|n| n.div_ceil(stride as usize));
            for z in 0..d[2] as i32 {
                for y in 0..d[1] as i32 {
                    for x in 0..d[0] as i32 {
                        let want = reference(&region, dims, stride, [x, y, z]);
                        assert_eq!(mask.keeps(stride, Coord::new(0, x, y, z)), want, "stride {stride} site {:?}", [x, y, z]);
                    }
                }
            }
        }
        assert!(mask.keeps(8, Coord::new(0, 0, 0, 0)), "beyond the pyramid: kept");
        assert!(mask.keeps(1, Coord::new(0, -1, 0, 0)), "outside the grid: kept");
    }
}
