//! A triangle mesh → a TSDF on a voxel grid: exact point-to-triangle distances at voxel centres
//! within the truncation band, signed by the side of the nearest triangle (its normal points to
//! the positive, free side). Used to put baseline meshes (Poisson) on our grid.

use rustc_hash::FxHashMap;

use super::TriMesh;
use crate::fusion::{TsdfVolume, VoxelGrid};

type V3 = [f64; 3];

fn sub(a: V3, b: V3) -> V3 {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}
fn dot(a: V3, b: V3) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}
fn cross(a: V3, b: V3) -> V3 {
    [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
}
fn add_scaled(a: V3, b: V3, s: f64) -> V3 {
    [a[0] + b[0] * s, a[1] + b[1] * s, a[2] + b[2] * s]
}

/// The closest point of triangle `abc` to `p` (Ericson, Real-Time Collision Detection §5.1.5).
pub fn closest_point_on_triangle(p: V3, a: V3, b: V3, c: V3) -> V3 {
    let (ab, ac, ap) = (sub(b, a), sub(c, a), sub(p, a));
    let (d1, d2) = (dot(ab, ap), dot(ac, ap));
    if d1 <= 0.0 && d2 <= 0.0 {
        return a;
    }
    let bp = sub(p, b);
    let (d3, d4) = (dot(ab, bp), dot(ac, bp));
    if d3 >= 0.0 && d4 <= d3 {
        return b;
    }
    let vc = d1 * d4 - d3 * d2;
    if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
        return add_scaled(a, ab, d1 / (d1 - d3));
    }
    let cp = sub(p, c);
    let (d5, d6) = (dot(ab, cp), dot(ac, cp));
    if d6 >= 0.0 && d5 <= d6 {
        return c;
    }
    let vb = d5 * d2 - d1 * d6;
    if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
        return add_scaled(a, ac, d2 / (d2 - d6));
    }
    let va = d3 * d6 - d5 * d4;
    if va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0 {
        return add_scaled(b, sub(c, b), (d4 - d3) / ((d4 - d3) + (d5 - d6)));
    }
    let denom = 1.0 / (va + vb + vc);
    add_scaled(add_scaled(a, ab, vb * denom), ac, vc * denom)
}

/// The TSDF of `mesh` (positions in the grid's aligned frame, metres) on `grid`, truncated at
/// `tau` voxels: every voxel whose centre lies within `tau` voxels of a triangle gets the signed
/// distance (voxel units).
pub fn mesh_to_tsdf(mesh: &TriMesh, grid: VoxelGrid, tau: f32) -> TsdfVolume {
    let vs = grid.voxel_size as f64;
    let t = tau as f64;
    let mut best: FxHashMap<[i32; 3], (f64, f64)> = FxHashMap::default();
    for tri in &mesh.triangles {
        let [a, b, c] = tri.map(|i| mesh.positions[i as usize].map(|v| v as f64 / vs));
        let n = cross(sub(b, a), sub(c, a));
        if dot(n, n) < 1e-24 {
            continue;
        }
        let lo = [0, 1, 2].map(|k| (a[k].min(b[k]).min(c[k]) - t).ceil() as i32);
        let hi = [0, 1, 2].map(|k| (a[k].max(b[k]).max(c[k]) + t).floor() as i32);
        for x in lo[0]..=hi[0] {
            for y in lo[1]..=hi[1] {
                for z in lo[2]..=hi[2] {
                    let p = [x as f64, y as f64, z as f64];
                    let q = closest_point_on_triangle(p, a, b, c);
                    let d = sub(p, q);
                    let dist = dot(d, d).sqrt();
                    if dist >= t {
                        continue;
                    }
                    let side = dot(d, n);
                    let e = best.entry([x, y, z]).or_insert((f64::INFINITY, 1.0));
                    // Ties (the same closest point on a shared edge or vertex) keep the larger
                    // |side| vote, which follows the more facing triangle.
                    if dist < e.0 - 1e-9 || ((dist - e.0).abs() <= 1e-9 && side.abs() > e.1.abs()) {
                        *e = (dist, side);
                    }
                }
            }
        }
    }
    let mut keys: Vec<_> = best.into_iter().collect();
    keys.sort_unstable_by_key(|(k, _)| *k);
    let mut volume = TsdfVolume::new(grid, tau);
    for (v, (dist, side)) in keys {
        let s = if side < 0.0 { -dist } else { dist };
        // In range by construction (mesh coordinates are finite and within the grid's range).
        let _ = volume.set_fused(v, s as f32, 1.0);
    }
    volume
}
