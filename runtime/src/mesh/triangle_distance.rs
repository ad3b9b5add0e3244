//! Nearest distances to a mesh: a ring-by-ring search over a hash grid, and the exact distance
//! from a point to a triangle. Used by the evaluation's surface metrics and by the simplifier's
//! error measurement.

use rustc_hash::FxHashMap;

use super::TriMesh;

/// Nearest-neighbour search over a hash grid of `cell`-sized cells around `p`: visits the cells
/// ring by ring (Chebyshev distance 0, 1, …, out to `max`), calling `visit(cell, &mut best)` for
/// each, and stops once `best` is within the rings already searched (anything stored in a cell of
/// a farther ring is farther away). Returns `best`, starting from infinity.
pub fn nearest_in_rings(p: [f32; 3], cell: f64, max: f64, mut visit: impl FnMut([i32; 3], &mut f64)) -> f64 {
    let c = p.map(|v| (f64::from(v) / cell).floor() as i32);
    let mut best = f64::INFINITY;
    let rings = (max / cell).ceil() as i32 + 1;
    for r in 0..=rings {
        // Once a point is found, one more ring can still hold a closer one.
        if best <= f64::from((r - 1).max(0)) * cell {
            break;
        }
        for dx in -r..=r {
            for dy in -r..=r {
                for dz in -r..=r {
                    if dx.abs().max(dy.abs()).max(dz.abs()) == r {
                        visit([c[0] + dx, c[1] + dy, c[2] + dz], &mut best);
                    }
                }
            }
        }
    }
    best
}

/// Nearest distance from points to a mesh's triangles, through a hash grid of voxel cells.
pub struct TriangleDistance<'a> {
    mesh: &'a TriMesh,
    cell: f64,
    cells: FxHashMap<[i32; 3], Vec<u32>>,
}

impl<'a> TriangleDistance<'a> {
    /// Indexes `mesh` with cells of `cell` metres.
    pub fn new(mesh: &'a TriMesh, cell: f32) -> TriangleDistance<'a> {
        let cell = f64::from(cell);
        let mut cells: FxHashMap<[i32; 3], Vec<u32>> = FxHashMap::default();
        for (t, tri) in mesh.triangles.iter().enumerate() {
            let ps = tri.map(|i| mesh.positions[i as usize]);
            let lo = [0, 1, 2].map(|k| (f64::from(ps[0][k].min(ps[1][k]).min(ps[2][k])) / cell).floor() as i32);
            let hi = [0, 1, 2].map(|k| (f64::from(ps[0][k].max(ps[1][k]).max(ps[2][k])) / cell).floor() as i32);
            // Marching-cubes triangles span at most 2 cells per axis; a huge triangle (another
            // mesher's) would take memory without bound, so it is indexed in its first cell
            // only (distances to it may then be overestimated).
            let span = (0..3).map(|k| i64::from(hi[k] - lo[k]) + 1).product::<i64>();
            if span > 4096 {
                cells.entry(lo).or_default().push(t as u32);
                continue;
            }
            for x in lo[0]..=hi[0] {
                for y in lo[1]..=hi[1] {
                    for z in lo[2]..=hi[2] {
                        cells.entry([x, y, z]).or_default().push(t as u32);
                    }
                }
            }
        }
        TriangleDistance { mesh, cell, cells }
    }

    /// Distance (metres) from `p` to the nearest triangle, at most `max` metres. Rings of cells
    /// are searched outwards; a triangle's closest point lies in one of its cells, so once the
    /// best distance is within the rings searched, no farther ring can hold a closer one.
    pub fn nearest(&self, p: [f32; 3], max: f64) -> f64 {
        let d = nearest_in_rings(p, self.cell, max, |cell, best| {
            for &t in self.cells.get(&cell).map(Vec::as_slice).unwrap_or(&[]) {
                let tri = self.mesh.triangles[t as usize].map(|i| self.mesh.positions[i as usize]);
                *best = best.min(point_triangle_distance(p, tri));
            }
        });
        d.min(max)
    }
}

fn to64(p: [f32; 3]) -> [f64; 3] {
    p.map(f64::from)
}

fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// Exact distance from `p` to the triangle `t` (metres), by the closest point on the triangle
/// (Ericson, *Real-Time Collision Detection*, §5.1.5).
pub fn point_triangle_distance(p: [f32; 3], t: [[f32; 3]; 3]) -> f64 {
    let (p, a, b, c) = (to64(p), to64(t[0]), to64(t[1]), to64(t[2]));
    let (ab, ac, ap) = (sub(b, a), sub(c, a), sub(p, a));
    let at = |u: f64, v: f64| [0, 1, 2].map(|k| a[k] + u * ab[k] + v * ac[k]);
    let (d1, d2) = (dot(ab, ap), dot(ac, ap));
    let closest = if d1 <= 0.0 && d2 <= 0.0 {
        a
    } else {
        let bp = sub(p, b);
        let (d3, d4) = (dot(ab, bp), dot(ac, bp));
        let cp = sub(p, c);
        let (d5, d6) = (dot(ab, cp), dot(ac, cp));
        let vc = d1 * d4 - d3 * d2;
        let vb = d5 * d2 - d1 * d6;
        let va = d3 * d6 - d5 * d4;
        if d3 >= 0.0 && d4 <= d3 {
            b
        } else if d6 >= 0.0 && d5 <= d6 {
            c
        } else if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
            at(d1 / (d1 - d3), 0.0)
        } else if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
            at(0.0, d2 / (d2 - d6))
        } else if va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0 {
            let w = (d4 - d3) / ((d4 - d3) + (d5 - d6));
            [0, 1, 2].map(|k| b[k] + w * (c[k] - b[k]))
        } else {
            let denom = va + vb + vc;
            if denom.abs() < f64::MIN_POSITIVE {
                // Degenerate (zero-area) triangle: the nearest of its corners.
                let d = |q: [f64; 3]| dot(sub(p, q), sub(p, q));
                if d(a) <= d(b) && d(a) <= d(c) {
                    a
                } else if d(b) <= d(c) {
                    b
                } else {
                    c
                }
            } else {
                at(vb / denom, vc / denom)
            }
        }
    };
    let d = sub(p, closest);
    dot(d, d).sqrt()
}
