//! The voxel grid: voxel size, axis convention and the map between voxel indices and the world.

use crate::geometry::{Mat3, Rigid3, UpAlignment, Vec3};

/// A regular voxel grid in the z-up *aligned* frame.
///
/// * Axis order is `(x, y, z)`, right-handed; `z` is up when an up vector was given
///   ([`UpAlignment`]), otherwise the world axes are kept as they are.
/// * Voxel `(i, j, k)` has its **centre** at aligned coordinates `(i, j, k)·voxel_size` metres and
///   covers `±voxel_size/2` around it. Indices are signed; the grid is unbounded (sparse).
/// * `world = Rᵀ · aligned`, where `R` is the up alignment's aligned-from-world rotation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct VoxelGrid {
    /// Edge length of a voxel, metres (> 0).
    pub voxel_size: f32,
    /// Rotation from the input world frame to the aligned frame.
    pub alignment: UpAlignment,
}

impl VoxelGrid {
    /// The aligned-frame point (metres) of voxel-index coordinates `q` (continuous).
    pub fn index_to_aligned(&self, q: [f32; 3]) -> [f32; 3] {
        q.map(|c| c * self.voxel_size)
    }

    /// The row-major 4×4 grid-to-world matrix: `world = M · (i, j, k, 1)ᵀ`.
    pub fn grid_to_world(&self) -> [[f64; 4]; 4] {
        let s = self.voxel_size as f64;
        let r = self.alignment.rotation.transpose();
        let mut m = [[0.0; 4]; 4];
        for (i, row) in m.iter_mut().take(3).enumerate() {
            for (j, v) in row.iter_mut().take(3).enumerate() {
                *v = r.rows[i][j] * s;
            }
        }
        m[3][3] = 1.0;
        m
    }

    /// Recovers a grid from a grid-to-world matrix written by [`VoxelGrid::grid_to_world`].
    /// `None` if it is not a uniform scale times a rotation with no translation.
    pub fn from_grid_to_world(m: &[[f64; 4]; 4], up: Option<Vec3>) -> Option<VoxelGrid> {
        let col = |j: usize| Vec3::new(m[0][j], m[1][j], m[2][j]);
        let s = col(0).norm();
        if !(s.is_finite() && s > 0.0) || m[3] != [0.0, 0.0, 0.0, 1.0] || m[0][3] != 0.0 || m[1][3] != 0.0 || m[2][3] != 0.0 {
            return None;
        }
        let rows: [[f64; 3]; 3] = std::array::from_fn(|i| std::array::from_fn(|j| m[i][j] / s));
        let world_from_aligned = Mat3 { rows };
        let mut rigid = [[0.0; 4]; 4];
        for i in 0..3 {
            rigid[i][..3].copy_from_slice(&rows[i]);
        }
        rigid[3][3] = 1.0;
        Rigid3::from_matrix(rigid).ok()?;
        if world_from_aligned.orthonormality_error() > 1e-5 {
            return None;
        }
        Some(VoxelGrid { voxel_size: s as f32, alignment: UpAlignment { up, rotation: world_from_aligned.transpose() } })
    }
}
