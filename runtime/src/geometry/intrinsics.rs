//! Pinhole camera intrinsics.

/// Pinhole intrinsics of a depth camera, in pixels; no distortion model.
///
/// A camera-space point `(x, y, z)` (OpenCV axes, z forward, metres) projects to pixel
/// `u = fx·x/z + cx`, `v = fy·y/z + cy`, where pixel `(0, 0)` is the *centre* of the top-left pixel.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct PinholeIntrinsics {
    /// Image width in pixels.
    pub width: u32,
    /// Image height in pixels.
    pub height: u32,
    /// Focal length along x, pixels.
    pub fx: f64,
    /// Focal length along y, pixels.
    pub fy: f64,
    /// Principal point x, pixels.
    pub cx: f64,
    /// Principal point y, pixels.
    pub cy: f64,
}

/// The widest angle between a pixel's ray and the optical axis, per image axis, that intrinsics
/// may give (a 170° field of view; depth cameras have 60–120°).
pub const MAX_RAY_ANGLE_DEG: f64 = 85.0;

/// Why intrinsics are unusable.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum IntrinsicsError {
    /// A focal length or principal point is not finite, or a focal length is not positive.
    #[error("intrinsics must have finite fx, fy > 0 and finite cx, cy (got fx={fx}, fy={fy}, cx={cx}, cy={cy})")]
    Invalid {
        /// fx as given.
        fx: f64,
        /// fy as given.
        fy: f64,
        /// cx as given.
        cx: f64,
        /// cy as given.
        cy: f64,
    },
    /// The image is smaller than 2×2 pixels.
    #[error("image size {0}×{1} is too small (at least 2×2 pixels)")]
    TooSmall(u32, u32),
    /// Some pixel's ray is more than [`MAX_RAY_ANGLE_DEG`] from the optical axis: a focal length
    /// far too short or a principal point far outside the image.
    #[error(
        "a {width}×{height} image with fx={fx}, fy={fy}, cx={cx}, cy={cy} sees rays {angle:.2}° off the optical axis, \
         more than the {max}° of any pinhole depth camera (is the focal length in pixels?)",
        max = MAX_RAY_ANGLE_DEG
    )]
    FieldOfView {
        /// Width, pixels.
        width: u32,
        /// Height, pixels.
        height: u32,
        /// fx as given.
        fx: f64,
        /// fy as given.
        fy: f64,
        /// cx as given.
        cx: f64,
        /// cy as given.
        cy: f64,
        /// The widest ray's angle per axis, degrees.
        angle: f64,
    },
}

impl PinholeIntrinsics {
    /// Validated intrinsics.
    pub fn new(width: u32, height: u32, fx: f64, fy: f64, cx: f64, cy: f64) -> Result<Self, IntrinsicsError> {
        let k = PinholeIntrinsics { width, height, fx, fy, cx, cy };
        k.validate()?;
        Ok(k)
    }

    /// Checks the values (see [`IntrinsicsError`]).
    pub fn validate(&self) -> Result<(), IntrinsicsError> {
        let ok = self.fx.is_finite() && self.fy.is_finite() && self.fx > 0.0 && self.fy > 0.0;
        if !ok || !self.cx.is_finite() || !self.cy.is_finite() {
            return Err(IntrinsicsError::Invalid { fx: self.fx, fy: self.fy, cx: self.cx, cy: self.cy });
        }
        if self.width < 2 || self.height < 2 {
            return Err(IntrinsicsError::TooSmall(self.width, self.height));
        }
        // The widest ray per axis, at the image's edge pixels: fusion's frustum boxes grow with
        // its tangent.
        let edge = |c: f64, n: u32, f: f64| c.abs().max((f64::from(n) - 1.0 - c).abs()) / f;
        let tan = edge(self.cx, self.width, self.fx).max(edge(self.cy, self.height, self.fy));
        let angle = tan.atan().to_degrees();
        if angle > MAX_RAY_ANGLE_DEG {
            let PinholeIntrinsics { width, height, fx, fy, cx, cy } = *self;
            return Err(IntrinsicsError::FieldOfView { width, height, fx, fy, cx, cy, angle });
        }
        Ok(())
    }

    /// The same camera with another image size (when a file gives only K, the size comes from the images).
    pub fn with_size(self, width: u32, height: u32) -> Self {
        PinholeIntrinsics { width, height, ..self }
    }

    /// The unit-depth ray direction `(x/z, y/z, 1)` through pixel centre `(u, v)`.
    pub fn ray(&self, u: f64, v: f64) -> [f64; 3] {
        [(u - self.cx) / self.fx, (v - self.cy) / self.fy, 1.0]
    }
}
