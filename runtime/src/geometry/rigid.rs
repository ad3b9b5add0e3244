//! Rigid transforms and the camera-to-world pose.

use super::{Mat3, Vec3};

/// A rigid transform `p ↦ R·p + t` (rotation + translation, metres).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Rigid3 {
    /// Rotation part (orthonormal, determinant +1).
    pub rotation: Mat3,
    /// Translation part, metres.
    pub translation: Vec3,
}

/// Why a 4×4 matrix is not a rigid transform.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum RigidError {
    /// Some entry is NaN or infinite.
    #[error("matrix has a non-finite entry ({0})")]
    NonFinite(f64),
    /// The last row is not `0 0 0 1`.
    #[error("last row is {0:?}, expected [0, 0, 0, 1]")]
    LastRow([f64; 4]),
    /// The 3×3 block is not a rotation.
    #[error("rotation block is not orthonormal (|RᵀR − I| = {orthonormality:.2e}, det = {determinant:.4})")]
    NotRotation {
        /// Largest entry of `RᵀR − I`.
        orthonormality: f64,
        /// Determinant of the block.
        determinant: f64,
    },
}

impl Rigid3 {
    /// The identity transform.
    pub const IDENTITY: Rigid3 = Rigid3 { rotation: Mat3::IDENTITY, translation: Vec3::ZERO };

    /// Tolerance on `|RᵀR − I|` accepted by [`Rigid3::from_matrix`]: tracked poses in real datasets
    /// are stored with 6–9 digits and drift slightly from orthonormal.
    pub const ORTHONORMAL_TOLERANCE: f64 = 1e-3;

    /// A transform from a row-major 4×4 matrix, validated to be rigid.
    /// The rotation is re-orthonormalised so that small errors in stored poses do not accumulate.
    pub fn from_matrix(m: [[f64; 4]; 4]) -> Result<Rigid3, RigidError> {
        if let Some(bad) = m.iter().flatten().find(|v| !v.is_finite()) {
            return Err(RigidError::NonFinite(*bad));
        }
        let last = m[3];
        if last[0].abs() > 1e-6 || last[1].abs() > 1e-6 || last[2].abs() > 1e-6 || (last[3] - 1.0).abs() > 1e-6 {
            return Err(RigidError::LastRow(last));
        }
        let rotation = Mat3 { rows: [[m[0][0], m[0][1], m[0][2]], [m[1][0], m[1][1], m[1][2]], [m[2][0], m[2][1], m[2][2]]] };
        let orthonormality = rotation.orthonormality_error();
        let determinant = rotation.determinant();
        if orthonormality > Self::ORTHONORMAL_TOLERANCE || determinant < 0.0 {
            return Err(RigidError::NotRotation { orthonormality, determinant });
        }
        Ok(Rigid3 { rotation: orthonormalize(&rotation), translation: Vec3::new(m[0][3], m[1][3], m[2][3]) })
    }

    /// The row-major 4×4 matrix.
    pub fn to_matrix(&self) -> [[f64; 4]; 4] {
        let r = &self.rotation.rows;
        let t = self.translation;
        [
            [r[0][0], r[0][1], r[0][2], t.x],
            [r[1][0], r[1][1], r[1][2], t.y],
            [r[2][0], r[2][1], r[2][2], t.z],
            [0.0, 0.0, 0.0, 1.0],
        ]
    }

    /// Applies the transform to a point.
    pub fn apply(&self, p: Vec3) -> Vec3 {
        self.rotation.apply(p) + self.translation
    }

    /// The inverse transform.
    pub fn inverse(&self) -> Rigid3 {
        let rt = self.rotation.transpose();
        Rigid3 { rotation: rt, translation: -rt.apply(self.translation) }
    }

    /// `self ∘ other`: first `other`, then `self`.
    pub fn compose(&self, other: &Rigid3) -> Rigid3 {
        Rigid3 { rotation: self.rotation.mul(&other.rotation), translation: self.apply(other.translation) }
    }
}

/// Gram–Schmidt on the rows, keeping the handedness.
fn orthonormalize(m: &Mat3) -> Mat3 {
    let r0 = Vec3::new(m.rows[0][0], m.rows[0][1], m.rows[0][2]);
    let r1 = Vec3::new(m.rows[1][0], m.rows[1][1], m.rows[1][2]);
    let x = r0.normalized().unwrap_or(Vec3::new(1.0, 0.0, 0.0));
    let y = (r1 - x * x.dot(r1)).normalized().unwrap_or(Vec3::new(0.0, 1.0, 0.0));
    let z = x.cross(y);
    Mat3 { rows: [x.to_array(), y.to_array(), z.to_array()] }
}

/// Pose of a camera: maps points from camera coordinates to world coordinates, metres.
///
/// Camera axes are OpenCV's: x right, y down, z forward (the optical axis).
/// `X_world = R · X_camera + t`; `t` is the camera centre in the world.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CameraToWorld(pub Rigid3);

impl CameraToWorld {
    /// The camera centre in world coordinates.
    pub fn centre(&self) -> Vec3 {
        self.0.translation
    }

    /// The inverse pose (world → camera).
    pub fn world_to_camera(&self) -> Rigid3 {
        self.0.inverse()
    }

    /// A camera at `eye` looking at `target`, with image-up roughly along `up` (world).
    /// Returns `None` when the view direction is parallel to `up` or `eye == target`.
    pub fn look_at(eye: Vec3, target: Vec3, up: Vec3) -> Option<CameraToWorld> {
        let z = (target - eye).normalized()?;
        let x = z.cross(up).normalized()?; // camera x is right: forward × up (world up points to −y_cam)
        let y = z.cross(x);
        let rotation = Mat3 { rows: [[x.x, y.x, z.x], [x.y, y.y, z.y], [x.z, y.z, z.z]] };
        Some(CameraToWorld(Rigid3 { rotation, translation: eye }))
    }
}
