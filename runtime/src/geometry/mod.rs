//! Coordinate conventions: vectors, rigid transforms, camera poses, intrinsics, up alignment.

mod color_camera;
mod intrinsics;
mod rigid;
mod up_alignment;
mod vec3;

pub use color_camera::ColorCamera;
pub use intrinsics::{IntrinsicsError, MAX_RAY_ANGLE_DEG, PinholeIntrinsics};
pub use rigid::{CameraToWorld, Rigid3, RigidError};
pub use up_alignment::UpAlignment;
pub use vec3::{Mat3, Vec3};
