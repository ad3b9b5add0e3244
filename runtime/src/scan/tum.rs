//! TUM RGB-D: timestamped lists, ground-truth association, Freiburg intrinsics.

use std::path::Path;

use super::{ScanError, ScanOptions};
use crate::geometry::{CameraToWorld, Mat3, Rigid3, Vec3};

/// Depth scale of TUM RGB-D depth PNGs: 5000 raw units per metre.
pub const TUM_DEPTH_SCALE: f64 = 5000.0;

/// Largest timestamp difference accepted when pairing a depth frame with a ground-truth pose
/// (seconds; the default of TUM's own `associate.py`).
pub const TUM_MAX_TIME_DIFFERENCE: f64 = 0.02;

/// The calibrated intrinsics of the three Freiburg Kinects (TUM's "camera calibration" page),
/// `(name, fx, fy, cx, cy)`. Depth is registered to colour, so these are the colour intrinsics.
pub const FREIBURG_INTRINSICS: [(&str, f64, f64, f64, f64); 3] =
    [("fr1", 517.3, 516.5, 318.6, 255.3), ("fr2", 520.9, 521.0, 325.1, 249.7), ("fr3", 535.4, 539.2, 320.1, 247.6)];

/// The Freiburg camera named `fr1`/`freiburg1` etc. in `s`, if any.
pub fn freiburg_camera(s: &str) -> Option<[f64; 4]> {
    let s = s.to_ascii_lowercase();
    FREIBURG_INTRINSICS.iter().find_map(|&(name, fx, fy, cx, cy)| {
        let digit = &name[2..];
        (s == name || s.contains(&format!("freiburg{digit}"))).then_some([fx, fy, cx, cy])
    })
}

/// A line-oriented TUM list: `timestamp field…`, `#` comments.
fn read_list(path: &Path, fields: usize) -> Result<Vec<(f64, Vec<String>)>, ScanError> {
    let text = std::fs::read_to_string(path).map_err(|source| ScanError::Io { path: path.into(), source })?;
    let mut rows = Vec::new();
    for (n, line) in text.lines().enumerate() {
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let toks: Vec<&str> = line.split_whitespace().collect();
        let bad = |message: String| ScanError::Parse { path: path.into(), message: format!("line {}: {message}", n + 1) };
        if toks.len() != fields + 1 {
            return Err(bad(format!("expected {} fields, found {}", fields + 1, toks.len())));
        }
        let t = toks[0]
            .parse::<f64>()
            .ok()
            .filter(|t| t.is_finite())
            .ok_or_else(|| bad(format!("timestamp {:?} is not a number", toks[0])))?;
        rows.push((t, toks[1..].iter().map(|s| s.to_string()).collect()));
    }
    Ok(rows)
}

/// One depth frame of a TUM sequence with its associated pose (or why there is none).
pub(crate) struct TumFrame {
    pub(crate) timestamp: f64,
    pub(crate) depth_file: String,
    /// The colour image of `rgb.txt` nearest in time (within the same limit), if the list exists.
    pub(crate) color_file: Option<String>,
    pub(crate) pose: Result<CameraToWorld, String>,
}

/// Reads `depth.txt` and `groundtruth.txt` and pairs every depth frame with the nearest
/// ground-truth pose within `options.tum_max_time_difference` seconds.
pub(crate) fn read_tum(dir: &Path, options: &ScanOptions) -> Result<Vec<TumFrame>, ScanError> {
    let depth = read_list(&dir.join("depth.txt"), 1)?;
    let gt_path = dir.join("groundtruth.txt");
    let gt_rows = read_list(&gt_path, 7)?;
    let mut gt = Vec::with_capacity(gt_rows.len());
    for (t, f) in gt_rows {
        let mut v = [0.0; 7];
        for (slot, s) in v.iter_mut().zip(&f) {
            *slot = s.parse::<f64>().map_err(|_| ScanError::Parse {
                path: gt_path.clone(),
                message: format!("pose at t={t}: {s:?} is not a number"),
            })?;
        }
        if v.iter().any(|x| x.is_nan()) {
            return Err(ScanError::Parse { path: gt_path.clone(), message: format!("pose at t={t} contains NaN") });
        }
        gt.push((t, v));
    }
    gt.sort_by(|a, b| a.0.total_cmp(&b.0));
    let max_dt = options.tum_max_time_difference;
    let rgb_path = dir.join("rgb.txt");
    let mut rgb = if rgb_path.exists() { read_list(&rgb_path, 1)? } else { Vec::new() };
    rgb.sort_by(|a, b| a.0.total_cmp(&b.0));
    let nearest_rgb = |t: f64| -> Option<String> {
        let i = rgb.partition_point(|r| r.0 < t);
        [i.checked_sub(1), (i < rgb.len()).then_some(i)]
            .into_iter()
            .flatten()
            .min_by(|&a, &b| (rgb[a].0 - t).abs().total_cmp(&(rgb[b].0 - t).abs()))
            .filter(|&j| (rgb[j].0 - t).abs() <= max_dt)
            .map(|j| rgb[j].1[0].clone())
    };
    let frames = depth
        .into_iter()
        .map(|(t, f)| {
            let i = gt.partition_point(|g| g.0 < t);
            let nearest = [i.checked_sub(1), (i < gt.len()).then_some(i)]
                .into_iter()
                .flatten()
                .min_by(|&a, &b| (gt[a].0 - t).abs().total_cmp(&(gt[b].0 - t).abs()));
            let pose = match nearest {
                Some(j) if (gt[j].0 - t).abs() <= max_dt => tum_pose(&gt[j].1),
                _ => Err(format!("no ground-truth pose within {:.0} ms", max_dt * 1000.0)),
            };
            TumFrame { timestamp: t, depth_file: f[0].clone(), color_file: nearest_rgb(t), pose }
        })
        .collect();
    Ok(frames)
}

/// `tx ty tz qx qy qz qw` → camera-to-world (TUM gives the optical centre's pose in the world).
fn tum_pose(v: &[f64; 7]) -> Result<CameraToWorld, String> {
    let [tx, ty, tz, qx, qy, qz, qw] = *v;
    if v.iter().any(|x| !x.is_finite()) {
        return Err("pose is not finite".into());
    }
    let n = (qx * qx + qy * qy + qz * qz + qw * qw).sqrt();
    if !(0.5..=1.5).contains(&n) {
        return Err(format!("quaternion norm {n:.3} is far from 1"));
    }
    let rotation = Mat3::from_quaternion(qx / n, qy / n, qz / n, qw / n);
    Ok(CameraToWorld(Rigid3 { rotation, translation: Vec3::new(tx, ty, tz) }))
}
