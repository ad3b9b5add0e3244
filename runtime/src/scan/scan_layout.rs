//! The folder layouts of RGB-D scans that the readers understand.

use std::fmt;
use std::path::Path;
use std::str::FromStr;

/// A scan folder layout. See the README's "Scan layouts" for each one in full.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ScanLayout {
    /// This project's layout (also the 7-Scenes kitchen in `shared/data`): `depth/NNNNNN.png`,
    /// `pose/NNNNNN.txt` (4×4 camera-to-world), `camera.json` or `intrinsics.txt` (3×3 K).
    Sgnn,
    /// 7-Scenes / 3DMatch originals: `frame-NNNNNN.depth.png` and `frame-NNNNNN.pose.txt`, in the
    /// folder or in `seq-*/` subfolders, `camera-intrinsics.txt`; 65535 = invalid depth.
    SevenScenes,
    /// TUM RGB-D: `depth.txt` and `groundtruth.txt` (timestamps, quaternions), depth scale 5000.
    Tum,
    /// ScanNet exported frames: `depth/N.png`, `pose/N.txt` (`-inf` = invalid),
    /// `intrinsic/intrinsic_depth.txt` (4×4).
    ScanNet,
}

impl ScanLayout {
    /// Every layout, in detection order.
    pub const ALL: [ScanLayout; 4] = [ScanLayout::Tum, ScanLayout::ScanNet, ScanLayout::Sgnn, ScanLayout::SevenScenes];

    /// The name used on the command line.
    pub fn name(self) -> &'static str {
        match self {
            ScanLayout::Sgnn => "sgnn",
            ScanLayout::SevenScenes => "7scenes",
            ScanLayout::Tum => "tum",
            ScanLayout::ScanNet => "scannet",
        }
    }

    /// Guesses the layout of `dir` from the files it holds.
    pub fn detect(dir: &Path) -> Option<ScanLayout> {
        let has = |p: &str| dir.join(p).exists();
        if has("depth.txt") && has("groundtruth.txt") {
            return Some(ScanLayout::Tum);
        }
        if has("intrinsic/intrinsic_depth.txt") {
            return Some(ScanLayout::ScanNet);
        }
        if has("depth") && has("pose") {
            // ScanNet names frames 0.png, 1.png, …; ours are zero-padded to six digits.
            let unpadded = std::fs::read_dir(dir.join("depth")).ok()?.flatten().any(|e| {
                let name = e.file_name().to_string_lossy().into_owned();
                name.strip_suffix(".png").is_some_and(|s| s.len() < 6 && s.bytes().all(|b| b.is_ascii_digit()))
            });
            return Some(if unpadded && !has("camera.json") && !has("intrinsics.txt") {
                ScanLayout::ScanNet
            } else {
                ScanLayout::Sgnn
            });
        }
        let frames_in = |d: &Path| {
            std::fs::read_dir(d)
                .map(|rd| rd.flatten().any(|e| e.file_name().to_string_lossy().ends_with(".depth.png")))
                .unwrap_or(false)
        };
        if frames_in(dir) {
            return Some(ScanLayout::SevenScenes);
        }
        let seq = std::fs::read_dir(dir)
            .ok()?
            .flatten()
            .any(|e| e.file_name().to_string_lossy().starts_with("seq-") && frames_in(&e.path()));
        seq.then_some(ScanLayout::SevenScenes)
    }
}

impl fmt::Display for ScanLayout {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for ScanLayout {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        ScanLayout::ALL
            .into_iter()
            .find(|l| l.name().eq_ignore_ascii_case(s))
            .ok_or_else(|| format!("unknown layout {s:?} (expected one of: sgnn, 7scenes, tum, scannet)"))
    }
}
