//! The colour camera of an RGB-D sensor: its own intrinsics and its offset from the depth camera.

use super::{PinholeIntrinsics, Rigid3};

/// A colour camera rigidly mounted beside the depth camera.
///
/// A point `p_d` in the **depth** camera's frame (OpenCV axes: x right, y down, z forward;
/// metres) is `p_c = depth_to_color · p_d` in the colour camera's frame and projects through
/// `intrinsics` to a colour pixel. Datasets with depth registered to colour (TUM, 7-Scenes as
/// distributed, this project's layout by default) have `depth_to_color` = identity.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ColorCamera {
    /// Intrinsics of the colour images (their size may differ from the depth images').
    pub intrinsics: PinholeIntrinsics,
    /// Depth-camera frame → colour-camera frame, metres.
    pub depth_to_color: Rigid3,
}

impl ColorCamera {
    /// A colour camera at the depth camera's centre with the depth camera's intrinsics scaled to
    /// a `width × height` image (the assumption for datasets that state no colour calibration).
    pub fn registered(depth: &PinholeIntrinsics, width: u32, height: u32) -> ColorCamera {
        let (sx, sy) = (f64::from(width) / f64::from(depth.width), f64::from(height) / f64::from(depth.height));
        // Pixel centres at integers: a pixel edge at −½ scales to −½.
        let intrinsics = PinholeIntrinsics {
            width,
            height,
            fx: depth.fx * sx,
            fy: depth.fy * sy,
            cx: (depth.cx + 0.5) * sx - 0.5,
            cy: (depth.cy + 0.5) * sy - 0.5,
        };
        ColorCamera { intrinsics, depth_to_color: Rigid3::IDENTITY }
    }
}
