//! Estimating a scan's up direction without a gravity file.
//!
//! Two cues, in this order:
//! 1. **The cameras' x axes.** Handheld and tripod cameras are rarely rolled, so each camera's
//!    x axis (image right, OpenCV axes) is close to horizontal and together they span the
//!    horizontal plane: up is that plane's normal, the eigenvector of the x axes' scatter with
//!    the smallest eigenvalue, signed against the cameras' y axes (image down). When the x axes
//!    do not span a plane (one viewing direction only), the mean image-down direction is used.
//! 2. **The dominant horizontal planes.** Surface normals from a subset of the depth frames,
//!    in world coordinates; those within 20° (then 10°) of the current estimate — floor,
//!    table tops, ceiling (sign-corrected) — are averaged into the refined up.
//!
//! Vectors are in the scan's world frame (camera-to-world poses, metres).

use super::DepthImage;
use crate::geometry::{CameraToWorld, PinholeIntrinsics, Vec3};

/// An estimated up direction and how far to trust it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct UpEstimate {
    /// Unit up vector, world frame.
    pub up: Vec3,
    /// The estimate from the cameras alone (unit, world frame).
    pub from_cameras: Vec3,
    /// How well the cameras' x axes span a plane: `1 − λ_min / λ_mid` of their scatter (1 = all
    /// exactly horizontal; near 0 = no plane, up from the image-down directions instead).
    pub camera_confidence: f64,
    /// Surface normals that supported the plane refinement (0 = not refined).
    pub plane_support: usize,
    /// Angle between the camera estimate and the refined one, degrees.
    pub refinement_degrees: f64,
    /// Spread of the supporting normals about the refined up, degrees (RMS; `None` if not
    /// refined): a few degrees for a flat floor seen by a real sensor.
    pub plane_spread_degrees: Option<f64>,
}

/// Eigen-decomposition of a symmetric 3×3 matrix (Jacobi rotations): eigenvalues ascending,
/// with unit eigenvectors.
fn symmetric_eigen(mut a: [[f64; 3]; 3]) -> [(f64, Vec3); 3] {
    let mut v = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    for _ in 0..50 {
        let off = a[0][1].abs() + a[0][2].abs() + a[1][2].abs();
        if off < 1e-15 {
            break;
        }
        for (p, q) in [(0, 1), (0, 2), (1, 2)] {
            if a[p][q].abs() < 1e-300 {
                continue;
            }
            let theta = (a[q][q] - a[p][p]) / (2.0 * a[p][q]);
            let t = theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt());
            let t = if theta == 0.0 { 1.0 } else { t };
            let (c, s) = (1.0 / (t * t + 1.0).sqrt(), t / (t * t + 1.0).sqrt());
            for row in &mut a {
                let (akp, akq) = (row[p], row[q]);
                row[p] = c * akp - s * akq;
                row[q] = s * akp + c * akq;
            }
            let (rp, rq) = (a[p], a[q]);
            for k in 0..3 {
                a[p][k] = c * rp[k] - s * rq[k];
                a[q][k] = s * rp[k] + c * rq[k];
            }
            for row in &mut v {
                let (vp, vq) = (row[p], row[q]);
                row[p] = c * vp - s * vq;
                row[q] = s * vp + c * vq;
            }
        }
    }
    let mut out = [0, 1, 2].map(|i| (a[i][i], Vec3::new(v[0][i], v[1][i], v[2][i])));
    out.sort_by(|x, y| x.0.total_cmp(&y.0));
    out
}

fn column(pose: &CameraToWorld, j: usize) -> Vec3 {
    let r = &pose.0.rotation.rows;
    Vec3::new(r[0][j], r[1][j], r[2][j])
}

/// Up from the cameras alone: `(up, confidence)`, `None` without poses.
pub fn up_from_cameras(poses: &[CameraToWorld]) -> Option<(Vec3, f64)> {
    if poses.is_empty() {
        return None;
    }
    let mut m = [[0.0f64; 3]; 3];
    let mut down = Vec3::ZERO;
    for p in poses {
        let x = column(p, 0).to_array();
        for (i, row) in m.iter_mut().enumerate() {
            for (j, cell) in row.iter_mut().enumerate() {
                *cell += x[i] * x[j];
            }
        }
        down = down + column(p, 1);
    }
    let [(l0, n), (l1, _), _] = symmetric_eigen(m);
    let confidence = if l1 > 0.0 { (1.0 - l0 / l1).clamp(0.0, 1.0) } else { 0.0 };
    // The x axes must span a plane (a second direction carrying ≥ 5 % of the frames' weight).
    if l1 < 0.05 * poses.len() as f64 {
        return (-down).normalized().map(|u| (u, 0.0));
    }
    let up = if n.dot(down) > 0.0 { -n } else { n };
    up.normalized().map(|u| (u, confidence))
}

/// World-frame unit normals of `image` (seen from `pose`), one per `step`-pixel cell, oriented
/// towards the camera.
fn frame_normals(image: &DepthImage, k: &PinholeIntrinsics, pose: &CameraToWorld, step: u32, out: &mut Vec<Vec3>) {
    let point = |u: u32, v: u32| -> Option<Vec3> {
        let d = f64::from(image.at(u, v));
        (d > 0.0 && d.is_finite()).then(|| {
            let r = k.ray(f64::from(u), f64::from(v));
            Vec3::new(r[0] * d, r[1] * d, d)
        })
    };
    let (w, h) = (image.width, image.height);
    let mut v = step;
    while v + step < h {
        let mut u = step;
        while u + step < w {
            if let (Some(p), Some(px), Some(py)) = (point(u, v), point(u + step, v), point(u, v + step)) {
                let (a, b) = (px - p, py - p);
                // Neighbours on one surface: close in depth relative to their pixel distance.
                let near = a.norm() < 0.1 * p.z.max(0.5) && b.norm() < 0.1 * p.z.max(0.5);
                if near && let Some(n) = a.cross(b).normalized() {
                    let n = if n.dot(p) > 0.0 { -n } else { n };
                    out.push(pose.0.rotation.apply(n));
                }
            }
            u += step;
        }
        v += step;
    }
}

/// Refines `up` by the normals within `degrees` of it (either sign): their sign-corrected mean,
/// with how many there were and their RMS angle to the result.
fn refine(normals: &[Vec3], up: Vec3, degrees: f64) -> Option<(Vec3, usize, f64)> {
    let c = degrees.to_radians().cos();
    let mut sum = Vec3::ZERO;
    let mut n = 0;
    for &v in normals {
        let d = v.dot(up);
        if d.abs() >= c {
            sum = sum + if d < 0.0 { -v } else { v };
            n += 1;
        }
    }
    let refined = sum.normalized()?;
    let mut sq = 0.0;
    for &v in normals {
        let d = v.dot(refined);
        if d.abs() >= c {
            sq += d.abs().min(1.0).acos().powi(2);
        }
    }
    Some((refined, n, (sq / n.max(1) as f64).sqrt().to_degrees()))
}

/// Normals needed before the plane refinement is trusted.
const MIN_PLANE_SUPPORT: usize = 200;

/// Estimates up from the poses and some depth frames (`frames`: image and pose pairs; a few
/// dozen spread over the scan are plenty). `None` without poses.
pub fn estimate_up<'a>(
    poses: &[CameraToWorld],
    frames: impl IntoIterator<Item = (&'a DepthImage, &'a CameraToWorld)>,
    k: &PinholeIntrinsics,
) -> Option<UpEstimate> {
    let (from_cameras, camera_confidence) = up_from_cameras(poses)?;
    let step = (k.width / 40).max(2);
    let mut normals = Vec::new();
    for (image, pose) in frames {
        frame_normals(image, k, pose, step, &mut normals);
    }
    let mut est = UpEstimate {
        up: from_cameras,
        from_cameras,
        camera_confidence,
        plane_support: 0,
        refinement_degrees: 0.0,
        plane_spread_degrees: None,
    };
    let mut up = from_cameras;
    for degrees in [20.0, 10.0, 5.0] {
        match refine(&normals, up, degrees) {
            Some((r, n, spread)) if n >= MIN_PLANE_SUPPORT => {
                up = r;
                est.plane_support = n;
                est.plane_spread_degrees = Some(spread);
            }
            _ => break,
        }
    }
    est.up = up;
    est.refinement_degrees = from_cameras.dot(up).clamp(-1.0, 1.0).acos().to_degrees();
    Some(est)
}

/// Depth frames read for the plane refinement, spread evenly over the selection.
pub const UP_ESTIMATE_FRAMES: usize = 24;

/// [`estimate_up`] for the frames `selection` picks from `scan`: every selected pose, and the
/// depth of at most [`UP_ESTIMATE_FRAMES`] of them spread evenly.
pub fn estimate_scan_up(scan: &super::Scan, selection: &super::FrameSelection) -> Result<Option<UpEstimate>, super::ScanError> {
    let chosen = selection.select(scan.frames.len());
    let poses: Vec<CameraToWorld> = chosen.iter().map(|&i| scan.frames[i].pose).collect();
    let n = chosen.len().min(UP_ESTIMATE_FRAMES);
    let picked: Vec<usize> = (0..n).map(|j| chosen[j * chosen.len() / n.max(1)]).collect();
    let images = picked.iter().map(|&i| scan.load_depth(&scan.frames[i])).collect::<Result<Vec<_>, _>>()?;
    let frames = images.iter().zip(picked.iter().map(|&i| &scan.frames[i].pose));
    Ok(estimate_up(&poses, frames, &scan.intrinsics))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn eigen_decomposition_reconstructs_the_matrix() {
        let a = [[4.0, 1.0, -2.0], [1.0, 2.0, 0.5], [-2.0, 0.5, 3.0]];
        let e = symmetric_eigen(a);
        assert!(e[0].0 <= e[1].0 && e[1].0 <= e[2].0);
        for (l, v) in e {
            let av = Vec3::new(
                a[0][0] * v.x + a[0][1] * v.y + a[0][2] * v.z,
                a[1][0] * v.x + a[1][1] * v.y + a[1][2] * v.z,
                a[2][0] * v.x + a[2][1] * v.y + a[2][2] * v.z,
            );
            assert!((av - v * l).norm() < 1e-9, "A·v = λ·v for λ = {l}");
            assert!((v.norm() - 1.0).abs() < 1e-9);
        }
    }
}
