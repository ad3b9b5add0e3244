//! Indexed triangle meshes and their checks (closedness, area, components).

use rustc_hash::FxHashMap;

/// An indexed triangle mesh.
///
/// Positions are metres in the z-up aligned frame of the grid it came from; triangles are
/// counter-clockwise seen from outside (their normal points out of the surface).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct TriMesh {
    /// Vertex positions, metres.
    pub positions: Vec<[f32; 3]>,
    /// Unit vertex normals, pointing outward (towards free space).
    pub normals: Vec<[f32; 3]>,
    /// Optional per-vertex RGBA colours.
    pub colors: Option<Vec<[u8; 4]>>,
    /// Triangles as vertex indices.
    pub triangles: Vec<[u32; 3]>,
    /// Custom per-vertex scalars (written to glTF as `_NAME` float attributes), e.g.
    /// `CONFIDENCE` and `OBSERVED` from completion.
    pub scalars: Vec<(String, Vec<f32>)>,
}

fn sub(a: [f32; 3], b: [f32; 3]) -> [f64; 3] {
    [(a[0] - b[0]) as f64, (a[1] - b[1]) as f64, (a[2] - b[2]) as f64]
}

fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
}

impl TriMesh {
    /// Number of triangles.
    pub fn triangle_count(&self) -> usize {
        self.triangles.len()
    }

    /// The area-weighted (unnormalised, twice the area) normal of triangle `t`.
    pub fn face_normal(&self, t: usize) -> [f64; 3] {
        let [a, b, c] = self.triangles[t].map(|i| self.positions[i as usize]);
        cross(sub(b, a), sub(c, a))
    }

    /// Total surface area, square metres.
    pub fn area(&self) -> f64 {
        (0..self.triangles.len())
            .map(|t| {
                let n = self.face_normal(t);
                0.5 * (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt()
            })
            .sum()
    }

    /// Signed enclosed volume, cubic metres (positive for a closed, outward-wound mesh).
    pub fn signed_volume(&self) -> f64 {
        self.triangles
            .iter()
            .map(|t| {
                let [a, b, c] = t.map(|i| self.positions[i as usize].map(|x| x as f64));
                let bc = cross(b, c);
                (a[0] * bc[0] + a[1] * bc[1] + a[2] * bc[2]) / 6.0
            })
            .sum()
    }

    /// Edges used by exactly one triangle (holes, or the mesh's open border).
    /// A closed, consistently oriented mesh has none, and no edge used twice in one direction.
    pub fn edge_report(&self) -> EdgeReport {
        use rayon::slice::ParallelSliceMut;
        // The directed edges as sorted `from << 32 | to` keys: 8 bytes an edge (a hash map of
        // them held 3–4× that while growing, the largest allocation of a big scene's summary).
        let mut edges: Vec<u64> = Vec::with_capacity(3 * self.triangles.len());
        edges
            .extend(self.triangles.iter().flat_map(|t| (0..3).map(move |k| (u64::from(t[k]) << 32) | u64::from(t[(k + 1) % 3]))));
        edges.par_sort_unstable();
        let mut r = EdgeReport::default();
        for run in edges.chunk_by(|a, b| a == b) {
            if run.len() > 1 {
                r.non_manifold += 1;
            }
            let reverse = run[0].rotate_left(32);
            if edges.binary_search(&reverse).is_err() {
                r.boundary += 1;
            }
        }
        r
    }

    /// Sizes (in triangles) of the connected components, largest first.
    pub fn component_sizes(&self) -> Vec<usize> {
        let mut parent: Vec<u32> = (0..self.positions.len() as u32).collect();
        fn find(p: &mut [u32], mut x: u32) -> u32 {
            while p[x as usize] != x {
                p[x as usize] = p[p[x as usize] as usize];
                x = p[x as usize];
            }
            x
        }
        for t in &self.triangles {
            for k in 1..3 {
                let (a, b) = (find(&mut parent, t[0]), find(&mut parent, t[k]));
                if a != b {
                    parent[a as usize] = b;
                }
            }
        }
        let mut sizes: FxHashMap<u32, usize> = FxHashMap::default();
        for t in &self.triangles {
            *sizes.entry(find(&mut parent, t[0])).or_default() += 1;
        }
        let mut v: Vec<usize> = sizes.into_values().collect();
        v.sort_unstable_by(|a, b| b.cmp(a));
        v
    }

    /// Colours every vertex by its height (z, metres) over the mesh's z range: a blue → green →
    /// yellow → red ramp, opaque. An empty mesh stays uncoloured.
    pub fn color_by_height(&mut self) {
        let Some((lo, hi)) = self.bounds() else { return };
        let span = (hi[2] - lo[2]).max(1e-6);
        const RAMP: [[f32; 3]; 4] = [[0.19, 0.35, 0.78], [0.30, 0.72, 0.42], [0.93, 0.82, 0.30], [0.85, 0.30, 0.22]];
        let colors = self
            .positions
            .iter()
            .map(|p| {
                let t = ((p[2] - lo[2]) / span).clamp(0.0, 1.0) * 3.0;
                let i = (t as usize).min(2);
                let f = t - i as f32;
                let c: [f32; 3] = std::array::from_fn(|k| RAMP[i][k] * (1.0 - f) + RAMP[i + 1][k] * f);
                [(c[0] * 255.0).round() as u8, (c[1] * 255.0).round() as u8, (c[2] * 255.0).round() as u8, 255]
            })
            .collect();
        self.colors = Some(colors);
    }

    /// Axis-aligned bounds of the positions, `None` for an empty mesh.
    pub fn bounds(&self) -> Option<([f32; 3], [f32; 3])> {
        let first = *self.positions.first()?;
        Some(self.positions.iter().fold((first, first), |(lo, hi), p| {
            (std::array::from_fn(|k| lo[k].min(p[k])), std::array::from_fn(|k| hi[k].max(p[k])))
        }))
    }
}

/// Edge statistics of a mesh (see [`TriMesh::edge_report`]).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct EdgeReport {
    /// Directed edges without a reverse twin.
    pub boundary: usize,
    /// Directed edges used by more than one triangle.
    pub non_manifold: usize,
}

impl EdgeReport {
    /// True for a closed, consistently oriented, edge-manifold mesh.
    pub fn is_closed(&self) -> bool {
        self.boundary == 0 && self.non_manifold == 0
    }
}
