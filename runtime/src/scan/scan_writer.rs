//! Writing scans in any of the layouts the readers load (test fixtures, synthetic scans,
//! conversions between datasets).

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use super::{ColorImage, ColorImageError, DepthImage, DepthImageError, ScanLayout, TUM_DEPTH_SCALE};
use crate::geometry::{CameraToWorld, ColorCamera, PinholeIntrinsics};

/// Why a scan could not be written.
#[derive(Debug, thiserror::Error)]
pub enum ScanWriteError {
    /// A file or folder could not be written.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// A depth PNG could not be written.
    #[error(transparent)]
    Depth(#[from] DepthImageError),
    /// A colour PNG could not be written.
    #[error(transparent)]
    Color(#[from] ColorImageError),
    /// The layout cannot state this colour calibration.
    #[error("{layout} scans store no colour calibration: their colour camera must be the depth camera's, scaled")]
    ColorCalibration {
        /// The layout.
        layout: ScanLayout,
    },
    /// A frame's colour image does not fit the colour camera (or the scan has none).
    #[error("frame {index}: {problem}")]
    ColorFrame {
        /// Frame position.
        index: usize,
        /// What is wrong.
        problem: String,
    },
    /// A frame's size differs from the camera's.
    #[error("frame {index}: depth image is {found_w}×{found_h}, the camera is {width}×{height}")]
    SizeMismatch {
        /// Frame position.
        index: usize,
        /// Camera width.
        width: u32,
        /// Camera height.
        height: u32,
        /// Image width.
        found_w: u32,
        /// Image height.
        found_h: u32,
    },
}

/// Writes the frames of a scan, one at a time, into a folder of the chosen layout.
///
/// Depth is stored as millimetres (TUM: 1/5000 m), 0 = invalid; poses are camera-to-world in
/// metres. Every file is written atomically; the index files of TUM and the intrinsics are
/// written by [`ScanWriter::finish`].
#[derive(Debug)]
pub struct ScanWriter {
    root: PathBuf,
    layout: ScanLayout,
    intrinsics: PinholeIntrinsics,
    color: Option<ColorCamera>,
    frames: usize,
    tum_depth: String,
    tum_poses: String,
    tum_rgb: String,
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> ScanWriteError + '_ {
    move |source| ScanWriteError::Io { path: path.into(), source }
}

/// Row-major 4×4 text, one row per line.
pub(crate) fn matrix_text(m: &[[f64; 4]; 4]) -> String {
    let mut s = String::new();
    for row in m {
        let cells: Vec<String> = row.iter().map(|v| format!("{v:.9}")).collect();
        let _ = writeln!(s, "{}", cells.join(" "));
    }
    s
}

impl ScanWriter {
    /// Creates `root` (and the layout's subfolders) for a scan taken with `intrinsics`.
    pub fn create(root: &Path, layout: ScanLayout, intrinsics: PinholeIntrinsics) -> Result<ScanWriter, ScanWriteError> {
        Self::create_rgbd(root, layout, intrinsics, None)
    }

    /// [`ScanWriter::create`] for an RGB-D scan whose colour frames come from `color`'s camera
    /// (written as 8-bit sRGB PNGs: `color/` in this project's and ScanNet's layouts, with the
    /// calibration in `camera.json` or `intrinsic/`; `frame-N.color.png` in 7-Scenes, which
    /// must then be registered; `rgb/` and `rgb.txt` in TUM).
    pub fn create_rgbd(
        root: &Path,
        layout: ScanLayout,
        intrinsics: PinholeIntrinsics,
        color: Option<ColorCamera>,
    ) -> Result<ScanWriter, ScanWriteError> {
        if let Some(c) = &color {
            let registered = ColorCamera::registered(&intrinsics, c.intrinsics.width, c.intrinsics.height);
            let close = |a: f64, b: f64| (a - b).abs() <= 1e-9 * a.abs().max(1.0);
            let k = (&c.intrinsics, &registered.intrinsics);
            let same = close(k.0.fx, k.1.fx) && close(k.0.fy, k.1.fy) && close(k.0.cx, k.1.cx) && close(k.0.cy, k.1.cy);
            if layout == ScanLayout::SevenScenes && !(same && c.depth_to_color == registered.depth_to_color) {
                return Err(ScanWriteError::ColorCalibration { layout });
            }
        }
        let dirs: &[&str] = match layout {
            ScanLayout::Sgnn => &["depth", "pose"],
            ScanLayout::ScanNet => &["depth", "pose", "intrinsic"],
            ScanLayout::Tum => &["depth"],
            ScanLayout::SevenScenes => &["seq-01"],
        };
        let color_dir: &[&str] = match (layout, color.is_some()) {
            (ScanLayout::Sgnn | ScanLayout::ScanNet, true) => &["color"],
            (ScanLayout::Tum, true) => &["rgb"],
            _ => &[],
        };
        for d in std::iter::once(root.to_path_buf()).chain(dirs.iter().chain(color_dir).map(|d| root.join(d))) {
            std::fs::create_dir_all(&d).map_err(io(&d))?;
        }
        let tum_header = "# depth maps\n# timestamp filename\n".to_string();
        let tum_poses = "# ground truth trajectory\n# timestamp tx ty tz qx qy qz qw\n".to_string();
        let tum_rgb = "# color images\n# timestamp filename\n".to_string();
        Ok(ScanWriter { root: root.into(), layout, intrinsics, color, frames: 0, tum_depth: tum_header, tum_poses, tum_rgb })
    }

    /// Frames written so far.
    pub fn frames(&self) -> usize {
        self.frames
    }

    /// Appends one depth frame (without colour).
    pub fn push(&mut self, image: &DepthImage, pose: &CameraToWorld) -> Result<(), ScanWriteError> {
        self.push_rgbd(image, None, pose)
    }

    /// Appends one frame with its colour image (which must match the colour camera given to
    /// [`ScanWriter::create_rgbd`]).
    pub fn push_rgbd(
        &mut self,
        image: &DepthImage,
        color: Option<&ColorImage>,
        pose: &CameraToWorld,
    ) -> Result<(), ScanWriteError> {
        if let Some(c) = color {
            let problem = match &self.color {
                None => Some("a colour image, but the scan was created without a colour camera".to_string()),
                Some(cam) if (c.width, c.height) != (cam.intrinsics.width, cam.intrinsics.height) => Some(format!(
                    "colour image is {}×{}, the colour camera is {}×{}",
                    c.width, c.height, cam.intrinsics.width, cam.intrinsics.height
                )),
                Some(_) => None,
            };
            if let Some(problem) = problem {
                return Err(ScanWriteError::ColorFrame { index: self.frames, problem });
            }
        }
        let k = &self.intrinsics;
        if image.width != k.width || image.height != k.height {
            return Err(ScanWriteError::SizeMismatch {
                index: self.frames,
                width: k.width,
                height: k.height,
                found_w: image.width,
                found_h: image.height,
            });
        }
        let i = self.frames;
        let pose_text = matrix_text(&pose.0.to_matrix());
        let (png, pose_file) = match self.layout {
            ScanLayout::Sgnn => (self.root.join(format!("depth/{i:06}.png")), Some(self.root.join(format!("pose/{i:06}.txt")))),
            ScanLayout::ScanNet => (self.root.join(format!("depth/{i}.png")), Some(self.root.join(format!("pose/{i}.txt")))),
            ScanLayout::SevenScenes => (
                self.root.join(format!("seq-01/frame-{i:06}.depth.png")),
                Some(self.root.join(format!("seq-01/frame-{i:06}.pose.txt"))),
            ),
            ScanLayout::Tum => {
                let t = 1_305_031_102.0 + i as f64 / 30.0;
                let name = format!("depth/{t:.6}.png");
                let q = pose.0.rotation.to_quaternion();
                let c = pose.0.translation;
                let _ = writeln!(self.tum_depth, "{t:.6} {name}");
                if color.is_some() {
                    // Colour 5 ms before depth, as TUM's cameras are not synchronised.
                    let _ = writeln!(self.tum_rgb, "{:.6} rgb/{:.6}.png", t - 0.005, t - 0.005);
                }
                // Ground truth at 100 Hz in TUM; one pose 3 ms after each frame exercises the association.
                let _ = writeln!(
                    self.tum_poses,
                    "{:.4} {:.6} {:.6} {:.6} {:.9} {:.9} {:.9} {:.9}",
                    t + 0.003,
                    c.x,
                    c.y,
                    c.z,
                    q[0],
                    q[1],
                    q[2],
                    q[3]
                );
                (self.root.join(name), None)
            }
        };
        let scale = if self.layout == ScanLayout::Tum { TUM_DEPTH_SCALE } else { 1000.0 };
        image.write_png(&png, scale)?;
        if let Some(c) = color {
            let path = match self.layout {
                ScanLayout::Sgnn => self.root.join(format!("color/{i:06}.png")),
                ScanLayout::ScanNet => self.root.join(format!("color/{i}.png")),
                ScanLayout::SevenScenes => self.root.join(format!("seq-01/frame-{i:06}.color.png")),
                ScanLayout::Tum => {
                    let t = 1_305_031_102.0 + i as f64 / 30.0 - 0.005;
                    self.root.join(format!("rgb/{t:.6}.png"))
                }
            };
            c.write_png(&path)?;
        }
        if let Some(p) = pose_file {
            crate::atomic_write_bytes(&p, pose_text.as_bytes()).map_err(io(&p))?;
        }
        self.frames += 1;
        Ok(())
    }

    /// Writes the intrinsics (and TUM's lists) and returns the scan folder.
    pub fn finish(self) -> Result<PathBuf, ScanWriteError> {
        let k = &self.intrinsics;
        let write = |name: &str, text: String| -> Result<(), ScanWriteError> {
            let p = self.root.join(name);
            crate::atomic_write_bytes(&p, text.as_bytes()).map_err(io(&p))
        };
        let k3 = format!("{} 0 {}\n0 {} {}\n0 0 1\n", k.fx, k.cx, k.fy, k.cy);
        match self.layout {
            ScanLayout::Sgnn | ScanLayout::Tum => {
                let scale = if self.layout == ScanLayout::Tum { TUM_DEPTH_SCALE } else { 1000.0 };
                let mut json = serde_json::json!({
                    "fx": k.fx, "fy": k.fy, "cx": k.cx, "cy": k.cy,
                    "width": k.width, "height": k.height,
                    "depth_scale": scale,
                    "depth_invalid": 0,
                });
                if let Some(c) = &self.color {
                    let ck = &c.intrinsics;
                    json["color"] = serde_json::json!({
                        "fx": ck.fx, "fy": ck.fy, "cx": ck.cx, "cy": ck.cy,
                        "width": ck.width, "height": ck.height,
                        "depth_to_color": c.depth_to_color.to_matrix(),
                    });
                }
                write("camera.json", format!("{json:#}\n"))?;
                if self.layout == ScanLayout::Tum {
                    write("depth.txt", self.tum_depth.clone())?;
                    write("groundtruth.txt", self.tum_poses.clone())?;
                    if self.color.is_some() {
                        write("rgb.txt", self.tum_rgb.clone())?;
                    }
                }
            }
            ScanLayout::ScanNet => {
                let k4 = format!("{} 0 {} 0\n0 {} {} 0\n0 0 1 0\n0 0 0 1\n", k.fx, k.cx, k.fy, k.cy);
                write("intrinsic/intrinsic_depth.txt", k4)?;
                if let Some(c) = &self.color {
                    let ck = &c.intrinsics;
                    let k4 = format!("{} 0 {} 0\n0 {} {} 0\n0 0 1 0\n0 0 0 1\n", ck.fx, ck.cx, ck.fy, ck.cy);
                    write("intrinsic/intrinsic_color.txt", k4)?;
                    // Sensor poses in the device frame: depth at the origin, colour at depth_to_color⁻¹.
                    write("intrinsic/extrinsic_depth.txt", matrix_text(&crate::geometry::Rigid3::IDENTITY.to_matrix()))?;
                    write("intrinsic/extrinsic_color.txt", matrix_text(&c.depth_to_color.inverse().to_matrix()))?;
                }
            }
            ScanLayout::SevenScenes => write("camera-intrinsics.txt", k3)?,
        }
        Ok(self.root)
    }
}
