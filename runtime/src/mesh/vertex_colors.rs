//! Vertex colours for the parts of a mesh no camera coloured: the colour of the nearest coloured
//! vertex along the surface, else the nearest in space, else a flat grey.

use std::cmp::Reverse;
use std::collections::BinaryHeap;

use rustc_hash::FxHashMap;

/// The colour of vertices that no coloured vertex reaches (linear RGB, a mid grey).
pub const FLAT_COLOR: [f32; 3] = [0.35, 0.35, 0.35];

/// A colour spreads first only to vertices whose normal is within about 35° (this cosine) of
/// the normal of the vertex it came from; elsewhere only where it could not reach otherwise.
pub const CREASE_COS: f32 = 0.82;

/// Fills the `None` entries of `colors` (one per vertex of `positions`/`triangles`):
///
/// 1. the colour of the coloured vertex nearest along the mesh's edges (geodesic distance over
///    edge lengths, multi-source Dijkstra), first only onto vertices facing the way the colour's
///    source faces (normals within [`CREASE_COS`], if `normals` are given), so a filled hole in a
///    floor takes the floor's colour and not that of the box standing in it (even across a
///    rounded junction) or the table above it; then over all edges for what is left;
/// 2. for vertices whose component has no colour at all: the nearest coloured vertex in space
///    within `max_distance` metres;
/// 3. otherwise [`FLAT_COLOR`].
///
/// Deterministic: ties go to the lower vertex index.
pub fn fill_vertex_colors(
    positions: &[[f32; 3]],
    normals: Option<&[[f32; 3]]>,
    triangles: &[[u32; 3]],
    colors: &[Option<[f32; 3]>],
    max_distance: f32,
) -> Vec<[f32; 3]> {
    let n = positions.len();
    let mut out: Vec<Option<[f32; 3]>> = colors.to_vec();
    if out.iter().all(Option::is_some) {
        return out.into_iter().map(|c| c.unwrap_or(FLAT_COLOR)).collect();
    }
    // Adjacency (compressed rows).
    let mut degree = vec![0u32; n + 1];
    for t in triangles {
        for k in 0..3 {
            degree[t[k] as usize] += 2;
        }
    }
    let mut start = vec![0usize; n + 1];
    for i in 0..n {
        start[i + 1] = start[i] + degree[i] as usize;
    }
    let mut fill = start.clone();
    let mut adj = vec![0u32; start[n]];
    for t in triangles {
        for k in 0..3 {
            let (a, b, c) = (t[k] as usize, t[(k + 1) % 3], t[(k + 2) % 3]);
            adj[fill[a]] = b;
            adj[fill[a] + 1] = c;
            fill[a] += 2;
        }
    }
    let len = |a: usize, b: usize| {
        let (p, q) = (positions[a], positions[b]);
        (((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2)) as f64).sqrt()
    };
    let facing = |i: usize, j: usize| {
        normals.is_none_or(|nv| {
            let (a, b) = (nv[i], nv[j]);
            a[0] * b[0] + a[1] * b[1] + a[2] * b[2] >= CREASE_COS
        })
    };
    // The coloured vertex each vertex's colour came from.
    let mut source: Vec<u32> = (0..n as u32).collect();
    // Dijkstra from every coloured vertex at once; a vertex inherits its source's colour. Pass 1
    // spreads over smooth edges from the fused colours, pass 2 over every edge from all colours so far.
    for pass in 0..2 {
        if normals.is_none() && pass == 1 {
            break;
        }
        let mut dist = vec![f64::INFINITY; n];
        let mut heap: BinaryHeap<Reverse<(OrderedF64, u32)>> = BinaryHeap::new();
        for (i, c) in out.iter().enumerate() {
            if c.is_some() {
                dist[i] = 0.0;
                heap.push(Reverse((OrderedF64(0.0), i as u32)));
            }
        }
        while let Some(Reverse((OrderedF64(d), i))) = heap.pop() {
            let i = i as usize;
            if d > dist[i] {
                continue;
            }
            let (c, src) = (out[i], source[i]);
            for &j in &adj[start[i]..start[i + 1]] {
                let j = j as usize;
                if pass == 0 && !facing(src as usize, j) {
                    continue;
                }
                let nd = d + len(i, j);
                if nd < dist[j] {
                    dist[j] = nd;
                    out[j] = c;
                    source[j] = src;
                    heap.push(Reverse((OrderedF64(nd), j as u32)));
                }
            }
        }
    }
    // Components without colour: nearest coloured vertex in space.
    if out.iter().any(Option::is_none) {
        let cell = (max_distance / 8.0).max(1e-4);
        let key = |p: [f32; 3]| p.map(|c| (c / cell).floor() as i32);
        let mut grid: FxHashMap<[i32; 3], Vec<u32>> = FxHashMap::default();
        for (i, c) in colors.iter().enumerate() {
            if c.is_some() {
                grid.entry(key(positions[i])).or_default().push(i as u32);
            }
        }
        let rings: i32 = 8;
        for i in 0..n {
            if out[i].is_some() {
                continue;
            }
            let p = positions[i];
            let k = key(p);
            let mut best: Option<(f32, u32)> = None;
            for r in 0..=rings {
                // Shell r of cells; once a candidate is found, one more shell can still hold a
                // nearer point (cells are cubes), so stop after the shell beyond it.
                for dz in -r..=r {
                    for dy in -r..=r {
                        for dx in -r..=r {
                            if dx.abs().max(dy.abs()).max(dz.abs()) != r {
                                continue;
                            }
                            let Some(list) = grid.get(&[k[0] + dx, k[1] + dy, k[2] + dz]) else { continue };
                            for &j in list {
                                let q = positions[j as usize];
                                let d = (p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2);
                                if best.is_none_or(|(bd, bj)| d < bd || (d == bd && j < bj)) {
                                    best = Some((d, j));
                                }
                            }
                        }
                    }
                }
                if let Some((d, _)) = best
                    && d.sqrt() <= r as f32 * cell
                {
                    break;
                }
            }
            out[i] = best.filter(|&(d, _)| d.sqrt() <= max_distance).and_then(|(_, j)| colors[j as usize]);
        }
    }
    out.into_iter().map(|c| c.unwrap_or(FLAT_COLOR)).collect()
}

/// An `f64` ordered by `total_cmp` (for the heap).
#[derive(Clone, Copy, PartialEq)]
struct OrderedF64(f64);

impl Eq for OrderedF64 {}

impl PartialOrd for OrderedF64 {
    fn partial_cmp(&self, other: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(other))
    }
}

impl Ord for OrderedF64 {
    fn cmp(&self, other: &Self) -> std::cmp::Ordering {
        self.0.total_cmp(&other.0)
    }
}

/// Linear RGB in `[0, 1]` → the normalised 8-bit RGBA that glTF's `COLOR_0` holds (linear).
pub fn to_rgba8(c: [f32; 3]) -> [u8; 4] {
    let q = |x: f32| (x.clamp(0.0, 1.0) * 255.0).round() as u8;
    [q(c[0]), q(c[1]), q(c[2]), 255]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn holes_take_the_colour_along_the_surface_and_islands_the_nearest_in_space() {
        // A strip of three triangles: vertex 0 red, vertex 5 blue, the rest uncoloured; and an
        // island triangle near vertex 5.
        let positions = [
            [0.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [1.0, 0.0, 0.0],
            [1.0, 1.0, 0.0],
            [2.0, 0.0, 0.0],
            [3.0, 1.0, 0.0],
            [3.0, 0.0, 0.5],
            [3.2, 0.0, 0.5],
            [3.0, 0.2, 0.5],
        ];
        let triangles = [[0, 2, 1], [1, 2, 3], [2, 4, 3], [3, 4, 5], [6, 7, 8]];
        let red = [1.0, 0.0, 0.0];
        let blue = [0.0, 0.0, 1.0];
        let mut colors = vec![None; positions.len()];
        colors[0] = Some(red);
        colors[5] = Some(blue);
        let out = fill_vertex_colors(&positions, None, &triangles, &colors, 2.0);
        assert_eq!(out[0], red);
        assert_eq!(out[1], red);
        assert_eq!(out[2], red);
        assert_eq!(out[4], blue);
        assert_eq!(out[5], blue);
        assert_eq!(out[6], blue, "island: nearest in space");
        let far = fill_vertex_colors(&positions, None, &triangles, &colors, 0.1);
        assert_eq!(far[6], FLAT_COLOR, "nothing within the limit");
    }

    #[test]
    fn colour_does_not_turn_a_corner_while_the_surface_offers_another_source() {
        // A floor strip (z = 0, normal +z) meeting a wall (x = 0, normal +x) along the y axis
        // through a rounded junction (vertices 2 and 3 face half-way).
        // The wall and the far end of the floor are coloured; the floor vertices next to the
        // wall are not, and are nearer the wall's colour along the edges than the floor's.
        let positions = [
            [0.0, 0.0, 1.0],
            [0.0, 1.0, 1.0],
            [0.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [0.2, 0.0, 0.0],
            [0.2, 1.0, 0.0],
            [3.0, 0.0, 0.0],
            [3.0, 1.0, 0.0],
        ];
        let up = [0.0, 0.0, 1.0];
        let wall = [1.0, 0.0, 0.0];
        let half = [std::f32::consts::FRAC_1_SQRT_2, 0.0, std::f32::consts::FRAC_1_SQRT_2];
        let normals = [wall, wall, half, half, up, up, up, up];
        let triangles = [[0, 2, 1], [1, 2, 3], [2, 4, 3], [3, 4, 5], [4, 6, 5], [5, 6, 7]];
        let (red, white) = ([1.0, 0.0, 0.0], [0.9, 0.9, 0.9]);
        let colors = [Some(red), Some(red), None, None, None, None, Some(white), Some(white)];
        let plain = fill_vertex_colors(&positions, None, &triangles, &colors, 5.0);
        assert_eq!(plain[4], red, "without normals the wall is nearer along the edges");
        let out = fill_vertex_colors(&positions, Some(&normals), &triangles, &colors, 5.0);
        for (i, c) in out.iter().enumerate().take(6).skip(4) {
            assert_eq!(*c, white, "floor vertex {i}");
        }
    }
}
