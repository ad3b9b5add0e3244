//! How far from the camera a scan's surfaces lie: the distribution of its valid depths, read
//! from a sample of its frames.

use super::{Scan, ScanError};

/// Frames read by [`DepthProfile::of_scan`] at most (evenly spaced over the selection).
pub const DEPTH_PROFILE_FRAMES: usize = 16;

/// Pixels read per frame at most (a regular sub-grid of the image).
const PIXELS_PER_FRAME: usize = 4096;

/// Quantiles of the valid depths (metres, along the optical axis) of a scan's frames.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct DepthProfile {
    /// Frames read.
    pub frames: usize,
    /// Valid pixels counted (depth within the fusion's range).
    pub pixels: usize,
    /// 10th percentile, metres.
    pub p10_m: f32,
    /// Median, metres.
    pub median_m: f32,
    /// 90th percentile, metres.
    pub p90_m: f32,
}

impl DepthProfile {
    /// The profile of the frames at positions `selected` (into `scan.frames`): up to
    /// [`DEPTH_PROFILE_FRAMES`] of them, evenly spaced, each read on a sub-grid of about 4096
    /// pixels; depths outside `[depth_min, depth_max]` (those fusion ignores) are not counted.
    /// `None` when no frame has a valid depth.
    pub fn of_scan(scan: &Scan, selected: &[usize], depth_min: f32, depth_max: f32) -> Result<Option<DepthProfile>, ScanError> {
        let n = selected.len();
        let take = n.min(DEPTH_PROFILE_FRAMES);
        let mut depths = Vec::new();
        for j in 0..take {
            // Evenly spaced positions, the first and (for take > 1) the last included.
            let at = if take == 1 { 0 } else { j * (n - 1) / (take - 1) };
            let Some(frame) = selected.get(at).and_then(|&i| scan.frames.get(i)) else { continue };
            let image = scan.load_depth(frame)?;
            let pixels = image.depth.len();
            let step = (pixels / PIXELS_PER_FRAME).max(1);
            depths.extend(
                image.depth.iter().step_by(step).copied().filter(|d| d.is_finite() && *d >= depth_min && *d <= depth_max),
            );
        }
        Ok(DepthProfile::of_depths(take, depths))
    }

    /// The profile of a list of depths (metres) from `frames` frames; `None` if it is empty.
    pub fn of_depths(frames: usize, mut depths: Vec<f32>) -> Option<DepthProfile> {
        if depths.is_empty() {
            return None;
        }
        depths.sort_unstable_by(f32::total_cmp);
        let q = |p: f64| depths[((depths.len() - 1) as f64 * p).round() as usize];
        Some(DepthProfile { frames, pixels: depths.len(), p10_m: q(0.1), median_m: q(0.5), p90_m: q(0.9) })
    }
}

#[cfg(test)]
mod tests {
    use super::DepthProfile;

    #[test]
    fn quantiles_of_a_uniform_ramp() {
        let depths: Vec<f32> = (0..=100).map(|i| 1.0 + i as f32 / 100.0).collect();
        let p = DepthProfile::of_depths(3, depths).expect("profile");
        assert_eq!((p.frames, p.pixels), (3, 101));
        assert!((p.p10_m - 1.1).abs() < 1e-6 && (p.median_m - 1.5).abs() < 1e-6 && (p.p90_m - 1.9).abs() < 1e-6);
        assert!(DepthProfile::of_depths(1, Vec::new()).is_none());
    }
}
