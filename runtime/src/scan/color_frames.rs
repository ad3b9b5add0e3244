//! Colour frames of a scan: finding them beside the depth frames, and the colour calibration
//! each layout states (or not).

use std::path::{Path, PathBuf};

use super::ScanError;
use super::text_matrix::{read_camera_matrix, read_matrix4};
use crate::geometry::{ColorCamera, PinholeIntrinsics, Rigid3};

/// A colour calibration stated by the scan's files.
pub(super) struct ColorSpec {
    /// `fx fy cx cy`.
    k: [f64; 4],
    /// The image size, if stated.
    size: Option<(u32, u32)>,
    /// Depth camera → colour camera.
    depth_to_color: Rigid3,
    /// The file it came from.
    path: PathBuf,
}

impl ColorSpec {
    /// The camera, for colour images of `width × height` (the first frame's) unless the file
    /// states a size (frames of another size are then refused by `Scan::load_color`).
    pub(super) fn camera(self, width: u32, height: u32) -> Result<ColorCamera, ScanError> {
        let (w, h) = self.size.unwrap_or((width, height));
        let [fx, fy, cx, cy] = self.k;
        let intrinsics =
            PinholeIntrinsics::new(w, h, fx, fy, cx, cy).map_err(|source| ScanError::Intrinsics { path: self.path, source })?;
        Ok(ColorCamera { intrinsics, depth_to_color: self.depth_to_color })
    }
}

/// Colour images in `dir` by frame stem: `STEM{suffix}.png|.jpg|.jpeg` (PNG preferred).
pub(super) fn color_files(dir: &Path, suffix: &str) -> Result<rustc_hash::FxHashMap<String, PathBuf>, ScanError> {
    let mut map = rustc_hash::FxHashMap::default();
    if !dir.is_dir() {
        return Ok(map);
    }
    for p in super::scan::read_dir_sorted(dir)? {
        let Some(name) = p.file_name().map(|n| n.to_string_lossy().into_owned()) else { continue };
        let lower = name.to_ascii_lowercase();
        let Some((stem, ext)) = lower.rsplit_once('.') else { continue };
        let rank = match ext {
            "png" => 0,
            "jpg" | "jpeg" => 1,
            _ => continue,
        };
        let Some(stem) = name[..stem.len()].strip_suffix(suffix) else { continue };
        let better =
            map.get(stem).is_none_or(|q: &PathBuf| rank == 0 && q.extension().is_some_and(|e| !e.eq_ignore_ascii_case("png")));
        if better {
            map.insert(stem.to_string(), p);
        }
    }
    Ok(map)
}

/// ScanNet's colour calibration: `intrinsic/intrinsic_color.txt`, and the sensors' poses in the
/// device frame `intrinsic/extrinsic_color.txt`, `intrinsic/extrinsic_depth.txt` (identity if absent).
pub(super) fn scannet_color(root: &Path) -> Result<Option<ColorSpec>, ScanError> {
    let k_path = root.join("intrinsic/intrinsic_color.txt");
    if !k_path.exists() {
        return Ok(None);
    }
    let k = read_camera_matrix(&k_path)?;
    let extrinsic = |name: &str| -> Result<Rigid3, ScanError> {
        let p = root.join("intrinsic").join(name);
        if !p.exists() {
            return Ok(Rigid3::IDENTITY);
        }
        Rigid3::from_matrix(read_matrix4(&p)?).map_err(|source| ScanError::Pose { path: p, source })
    };
    let (color, depth) = (extrinsic("extrinsic_color.txt")?, extrinsic("extrinsic_depth.txt")?);
    Ok(Some(ColorSpec { k, size: None, depth_to_color: color.inverse().compose(&depth), path: k_path }))
}

/// The optional `"color"` object of `camera.json`: `fx fy cx cy` (required in it), `width height`,
/// and `depth_to_color` (row-major 4×4, depth camera → colour camera; identity if absent).
pub(super) fn read_camera_json_color(path: &Path) -> Result<Option<ColorSpec>, ScanError> {
    let bad = |message: String| ScanError::Parse { path: path.into(), message };
    let text = std::fs::read_to_string(path).map_err(|source| ScanError::Io { path: path.into(), source })?;
    let v: serde_json::Value = serde_json::from_str(&text).map_err(|e| bad(format!("not valid JSON: {e}")))?;
    let Some(c) = v.get("color") else { return Ok(None) };
    let num = |key: &str| c.get(key).and_then(|x| x.as_f64());
    let need = |key: &str| num(key).ok_or_else(|| bad(format!("\"color\": missing number {key:?}")));
    let k = [need("fx")?, need("fy")?, need("cx")?, need("cy")?];
    let size = match (num("width"), num("height")) {
        (Some(w), Some(h)) if w >= 1.0 && h >= 1.0 && w.fract() == 0.0 && h.fract() == 0.0 && w <= 65535.0 && h <= 65535.0 => {
            Some((w as u32, h as u32))
        }
        (None, None) => None,
        _ => return Err(bad("\"color\": width and height must both be positive integers".into())),
    };
    let depth_to_color = match c.get("depth_to_color") {
        None => Rigid3::IDENTITY,
        Some(m) => {
            let m: [[f64; 4]; 4] = serde_json::from_value(m.clone())
                .map_err(|e| bad(format!("\"color\".depth_to_color must be a 4×4 array of numbers: {e}")))?;
            Rigid3::from_matrix(m).map_err(|source| ScanError::Pose { path: path.into(), source })?
        }
    };
    Ok(Some(ColorSpec { k, size, depth_to_color, path: path.into() }))
}
