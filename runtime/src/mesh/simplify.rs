//! Triangle budgets: quadric-error simplification (meshoptimizer's algorithm, through the
//! pure-Rust `meshoptimizer-rs` port) that keeps open borders and the boundary between observed
//! and completed surface, with the geometric error measured against the unsimplified mesh.

use super::{TriMesh, TriangleDistance};
use meshoptimizer_rs as mo;

/// Why a mesh could not be simplified.
#[derive(Debug, thiserror::Error)]
pub enum SimplifyError {
    /// A budget of no triangle.
    #[error("--max-triangles must be at least 1")]
    ZeroBudget,
    /// The simplifier refused the mesh (non-finite positions, too large).
    #[error("simplifying the mesh: {0}")]
    Simplifier(String),
}

/// What simplification did, with the error it made.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct SimplifyReport {
    /// Triangles before.
    pub triangles_before: usize,
    /// Triangles after (at most the budget unless locked vertices prevented it).
    pub triangles_after: usize,
    /// The budget asked for.
    pub max_triangles: usize,
    /// Vertices locked in place: the observed/completed boundary (open borders are kept by
    /// the simplifier itself).
    pub locked_vertices: usize,
    /// What had to give to meet the budget: 0 nothing, 1 the observed/completed boundary was
    /// released, 2 open borders were released too.
    pub relaxed: u8,
    /// Mean distance from the unsimplified mesh's vertices to the simplified surface, metres.
    pub mean_error_m: f64,
    /// The largest such distance, metres.
    pub max_error_m: f64,
}

/// Scalars whose value change marks a boundary to keep (see [`simplify_mesh`]).
const BOUNDARY_SCALAR: &str = "OBSERVED";

/// Simplifies `mesh` to at most `max_triangles` triangles (a mesh already within the budget is
/// returned unchanged). Open borders stay where they are, and so does every vertex on the
/// boundary between observed and completed surface (where the `OBSERVED` scalar changes along
/// an edge); the other vertices keep their scalars and colours, normals are recomputed from the
/// faces. `cell` (metres, e.g. the voxel size) sizes the grid used to measure the error.
pub fn simplify_mesh(mesh: &TriMesh, max_triangles: usize, cell: f32) -> Result<(TriMesh, SimplifyReport), SimplifyError> {
    if max_triangles == 0 {
        return Err(SimplifyError::ZeroBudget);
    }
    let n = mesh.positions.len();
    let mut report = SimplifyReport {
        triangles_before: mesh.triangles.len(),
        triangles_after: mesh.triangles.len(),
        max_triangles,
        ..SimplifyReport::default()
    };
    if mesh.triangles.len() <= max_triangles {
        return Ok((mesh.clone(), report));
    }
    let mut flags = vec![mo::VertexFlags::EMPTY; n];
    if let Some((_, observed)) = mesh.scalars.iter().find(|(name, _)| name == BOUNDARY_SCALAR) {
        for t in &mesh.triangles {
            let v = t.map(|i| observed[i as usize] > 0.5);
            if v[0] != v[1] || v[1] != v[2] {
                for &i in t {
                    flags[i as usize] = mo::VertexFlags::LOCK;
                }
            }
        }
    }
    let locked = flags.iter().filter(|f| **f == mo::VertexFlags::LOCK).count();
    let indices: Vec<u32> = mesh.triangles.iter().flatten().copied().collect();
    let zeros = vec![0.0f32; n];
    let err = |e: mo::Error| SimplifyError::Simplifier(e.to_string());
    let mut work = mo::Workspace::new(mo::Limits { max_bytes: usize::MAX, max_work: u64::MAX });
    // The budget is a promise: if what is locked keeps the mesh above it, the boundary and then
    // the open borders are released (the report says so).
    let mut simplified = None;
    for relaxed in 0..3u8 {
        let none = vec![mo::VertexFlags::EMPTY; n];
        let vertex_flags = if relaxed == 0 { &flags } else { &none };
        let options = if relaxed < 2 { mo::SimplifyOptions::LOCK_BORDER } else { mo::SimplifyOptions::EMPTY };
        let settings = mo::SimplifySettings {
            target_index_count: 3 * max_triangles,
            // No error bound (relative to the mesh's extent): the budget decides.
            target_error: 1.0,
            options,
        };
        let attributes = mo::Attributes::from_interleaved(&zeros, n, 1, 1, 0).map_err(err)?;
        let positions = mo::Positions::from_packed(&mesh.positions);
        let s = mo::simplify_with_attributes(&indices, positions, attributes, &[0.0], Some(vertex_flags), settings, &mut work)
            .map_err(err)?;
        let fits = s.indices.len() <= 3 * max_triangles;
        report.relaxed = relaxed;
        report.locked_vertices = if relaxed == 0 { locked } else { 0 };
        simplified = Some(s);
        if fits {
            break;
        }
    }
    let simplified = simplified.ok_or_else(|| SimplifyError::Simplifier("no result".into()))?;
    // Keep the vertices still used, in their original order.
    let mut remap = vec![u32::MAX; n];
    let mut out = TriMesh::default();
    for &i in &simplified.indices {
        if remap[i as usize] == u32::MAX {
            remap[i as usize] = out.positions.len() as u32;
            out.positions.push(mesh.positions[i as usize]);
        }
    }
    let kept: Vec<usize> = {
        let mut k = vec![0usize; out.positions.len()];
        for (old, &new) in remap.iter().enumerate() {
            if new != u32::MAX {
                k[new as usize] = old;
            }
        }
        k
    };
    out.triangles =
        simplified.indices.chunks_exact(3).map(|t| [remap[t[0] as usize], remap[t[1] as usize], remap[t[2] as usize]]).collect();
    out.colors = mesh.colors.as_ref().map(|c| kept.iter().map(|&i| c[i]).collect());
    out.scalars = mesh.scalars.iter().map(|(name, v)| (name.clone(), kept.iter().map(|&i| v[i]).collect())).collect();
    out.normals = face_normals(&out);
    report.triangles_after = out.triangles.len();
    // The error: every original vertex's distance to the simplified surface.
    let near = TriangleDistance::new(&out, cell.max(1e-6));
    let cap = 64.0 * f64::from(cell.max(1e-6));
    let (mut sum, mut max) = (0.0f64, 0.0f64);
    for &p in &mesh.positions {
        let d = near.nearest(p, cap);
        sum += d;
        max = max.max(d);
    }
    report.mean_error_m = if n > 0 { sum / n as f64 } else { 0.0 };
    report.max_error_m = max;
    Ok((out, report))
}

/// Unit vertex normals from the area-weighted normals of the adjacent faces (winding kept).
fn face_normals(mesh: &TriMesh) -> Vec<[f32; 3]> {
    let mut acc = vec![[0.0f64; 3]; mesh.positions.len()];
    for (t, tri) in mesh.triangles.iter().enumerate() {
        let n = mesh.face_normal(t);
        for &i in tri {
            for k in 0..3 {
                acc[i as usize][k] += n[k];
            }
        }
    }
    acc.into_iter()
        .map(|n| {
            let l = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
            if l > 0.0 { [(n[0] / l) as f32, (n[1] / l) as f32, (n[2] / l) as f32] } else { [0.0, 0.0, 1.0] }
        })
        .collect()
}
