//! Mesh metrics against the ground-truth surface: accuracy (prediction → GT), completeness
//! (GT → prediction), Chamfer-ℓ1, precision/recall/F-score at 1 and 2 voxels, all in voxel units,
//! on the meshes' vertices (marching-cubes vertices lie at most one voxel apart). Nearest
//! neighbours come from a hash grid; distances are truncated at [`MAX_DISTANCE_VOXELS`].

use rustc_hash::FxHashMap;
use sgnn_runtime::mesh::{TriMesh, nearest_in_rings};

/// Distances beyond this many voxels count as this many (for accuracy, completeness, Chamfer).
pub const MAX_DISTANCE_VOXELS: f64 = 10.0;

/// Surface metrics in voxel units.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SurfaceMetrics {
    /// Mean distance from the evaluated surface to the ground truth.
    pub accuracy: f64,
    /// Mean distance from the ground truth to the evaluated surface.
    pub completeness: f64,
    /// `(accuracy + completeness) / 2`.
    pub chamfer_l1: f64,
    /// Share of evaluated points within 1 voxel of the ground truth.
    pub precision_1: f64,
    /// Share of ground-truth points within 1 voxel of the evaluated surface (how much of the GT
    /// surface it recovers).
    pub recall_1: f64,
    /// F-score at 1 voxel.
    pub f_score_1: f64,
    /// F-score at 2 voxels.
    pub f_score_2: f64,
    /// Evaluated and ground-truth points.
    pub points: [usize; 2],
}

struct Grid {
    cell: f64,
    cells: FxHashMap<[i32; 3], Vec<[f32; 3]>>,
}

impl Grid {
    fn new(points: &[[f32; 3]], cell: f64) -> Grid {
        let mut cells: FxHashMap<[i32; 3], Vec<[f32; 3]>> = FxHashMap::default();
        for p in points {
            cells.entry(p.map(|c| (c as f64 / cell).floor() as i32)).or_default().push(*p);
        }
        Grid { cell, cells }
    }

    /// Distance to the nearest point, searching rings of cells out to `max`.
    fn nearest(&self, p: [f32; 3], max: f64) -> f64 {
        let d = nearest_in_rings(p, self.cell, max, |cell, best| {
            for q in self.cells.get(&cell).map(Vec::as_slice).unwrap_or(&[]) {
                let d = ((p[0] - q[0]) as f64).powi(2) + ((p[1] - q[1]) as f64).powi(2) + ((p[2] - q[2]) as f64).powi(2);
                *best = best.min(d.sqrt());
            }
        });
        d.min(max)
    }
}

/// Metrics of `mesh` against `gt` (both in metres; `voxel` = voxel edge, metres). `None` if
/// either mesh is empty.
pub fn surface_metrics(mesh: &TriMesh, gt: &TriMesh, voxel: f32) -> Option<SurfaceMetrics> {
    if mesh.positions.is_empty() || gt.positions.is_empty() {
        return None;
    }
    let v = voxel as f64;
    let max = MAX_DISTANCE_VOXELS * v;
    let (gm, gg) = (Grid::new(&mesh.positions, v), Grid::new(&gt.positions, v));
    let to_gt: Vec<f64> = mesh.positions.iter().map(|&p| gg.nearest(p, max) / v).collect();
    let to_mesh: Vec<f64> = gt.positions.iter().map(|&p| gm.nearest(p, max) / v).collect();
    let mean = |d: &[f64]| d.iter().sum::<f64>() / d.len() as f64;
    let share = |d: &[f64], t: f64| d.iter().filter(|&&x| x <= t).count() as f64 / d.len() as f64;
    let f = |t: f64| {
        let (p, r) = (share(&to_gt, t), share(&to_mesh, t));
        if p + r > 0.0 { 2.0 * p * r / (p + r) } else { 0.0 }
    };
    let (accuracy, completeness) = (mean(&to_gt), mean(&to_mesh));
    Some(SurfaceMetrics {
        accuracy,
        completeness,
        chamfer_l1: 0.5 * (accuracy + completeness),
        precision_1: share(&to_gt, 1.0),
        recall_1: share(&to_mesh, 1.0),
        f_score_1: f(1.0),
        f_score_2: f(2.0),
        points: [mesh.positions.len(), gt.positions.len()],
    })
}
