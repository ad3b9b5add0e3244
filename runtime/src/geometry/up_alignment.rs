//! Rotating the world so that up is +z before voxelising.

use super::{Mat3, Rigid3, Vec3};

/// The rotation from the input world frame to the z-up *aligned* frame in which the grid lives.
///
/// With no up vector, the world axes are kept (identity). With up vector `u` (unit, in world
/// coordinates), `R·u = +z` by the smallest such rotation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct UpAlignment {
    /// The up direction in the input world frame, if one was given.
    pub up: Option<Vec3>,
    /// Aligned-from-world rotation.
    pub rotation: Mat3,
}

impl UpAlignment {
    /// Keep the world axes.
    pub const NONE: UpAlignment = UpAlignment { up: None, rotation: Mat3::IDENTITY };

    /// Align `up` (world coordinates, any length) with +z. `None` if `up` is zero or not finite.
    pub fn from_up(up: Vec3) -> Option<UpAlignment> {
        let u = up.normalized()?;
        Some(UpAlignment { up: Some(u), rotation: Mat3::rotation_between(u, Vec3::Z) })
    }

    /// Align from a gravity direction (pointing *down*, as in 7-Scenes' `gravity-direction.txt`).
    pub fn from_gravity(gravity: Vec3) -> Option<UpAlignment> {
        UpAlignment::from_up(-gravity)
    }

    /// The aligned-from-world transform as a rigid transform.
    pub fn as_rigid(&self) -> Rigid3 {
        Rigid3 { rotation: self.rotation, translation: Vec3::ZERO }
    }
}
