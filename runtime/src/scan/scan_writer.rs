//! Writing scans in any of the layouts the readers load (test fixtures, synthetic scans,
//! conversions between datasets).

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use super::{DepthImage, DepthImageError, ScanLayout, TUM_DEPTH_SCALE};
use crate::geometry::{CameraToWorld, PinholeIntrinsics};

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
    frames: usize,
    tum_depth: String,
    tum_poses: String,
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
        let dirs: &[&str] = match layout {
            ScanLayout::Sgnn => &["depth", "pose"],
            ScanLayout::ScanNet => &["depth", "pose", "intrinsic"],
            ScanLayout::Tum => &["depth"],
            ScanLayout::SevenScenes => &["seq-01"],
        };
        for d in std::iter::once(root.to_path_buf()).chain(dirs.iter().map(|d| root.join(d))) {
            std::fs::create_dir_all(&d).map_err(io(&d))?;
        }
        let tum_header = "# depth maps\n# timestamp filename\n".to_string();
        let tum_poses = "# ground truth trajectory\n# timestamp tx ty tz qx qy qz qw\n".to_string();
        Ok(ScanWriter { root: root.into(), layout, intrinsics, frames: 0, tum_depth: tum_header, tum_poses })
    }

    /// Frames written so far.
    pub fn frames(&self) -> usize {
        self.frames
    }

    /// Appends one frame.
    pub fn push(&mut self, image: &DepthImage, pose: &CameraToWorld) -> Result<(), ScanWriteError> {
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
                let json = serde_json::json!({
                    "fx": k.fx, "fy": k.fy, "cx": k.cx, "cy": k.cy,
                    "width": k.width, "height": k.height,
                    "depth_scale": scale,
                    "depth_invalid": 0,
                });
                write("camera.json", format!("{json:#}\n"))?;
                if self.layout == ScanLayout::Tum {
                    write("depth.txt", self.tum_depth.clone())?;
                    write("groundtruth.txt", self.tum_poses.clone())?;
                }
            }
            ScanLayout::ScanNet => {
                let k4 = format!("{} 0 {} 0\n0 {} {} 0\n0 0 1 0\n0 0 0 1\n", k.fx, k.cx, k.fy, k.cy);
                write("intrinsic/intrinsic_depth.txt", k4)?;
            }
            ScanLayout::SevenScenes => write("camera-intrinsics.txt", k3)?,
        }
        Ok(self.root)
    }
}
