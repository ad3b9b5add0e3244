//! A depth-sensor model for synthetic scans: axial noise, quantisation, range limits, dropout at
//! grazing angles and at depth discontinuities. Every part can be switched off (tests).

use crate::SplitMix64;
use crate::geometry::PinholeIntrinsics;
use crate::scan::DepthImage;

/// A Kinect-class depth sensor.
///
/// * Axial noise: Gaussian with `σ(z) = axial_a + axial_b·(z − axial_z0)²` metres (Nguyen,
///   Izadi, Lovell 2012, for Kinect v1: 0.0012 + 0.0019·(z − 0.4)²).
/// * Quantisation: depth rounded to `quantization` metres (1 mm, as 16-bit millimetre PNGs).
/// * Range: depths outside `[min_depth, max_depth]` are invalid (0).
/// * Dropout: pixels whose surface is seen at more than `max_incidence_deg` from the normal
///   (estimated from the clean depth's neighbours), and pixels next to a depth discontinuity of
///   more than `edge_jump` (relative) with probability `edge_dropout`.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SensorModel {
    /// Constant part of σ(z), metres. Default 0.0012.
    pub axial_a: f64,
    /// Quadratic part of σ(z), per metre. Default 0.0019.
    pub axial_b: f64,
    /// Depth of the minimum of σ(z), metres. Default 0.4.
    pub axial_z0: f64,
    /// Quantisation step, metres (0 = none). Default 0.001.
    pub quantization: f64,
    /// Nearest valid depth, metres. Default 0.4.
    pub min_depth: f64,
    /// Farthest valid depth, metres. Default 4.0.
    pub max_depth: f64,
    /// Largest angle between the viewing ray and the surface normal that still returns depth,
    /// degrees (90 = no grazing dropout). Default 80.
    pub max_incidence_deg: f64,
    /// Relative depth jump to a neighbour that marks a discontinuity. Default 0.05.
    pub edge_jump: f64,
    /// Probability that a pixel at a discontinuity drops out. Default 0.5.
    pub edge_dropout: f64,
}

impl Default for SensorModel {
    fn default() -> Self {
        SensorModel {
            axial_a: 0.0012,
            axial_b: 0.0019,
            axial_z0: 0.4,
            quantization: 0.001,
            min_depth: 0.4,
            max_depth: 4.0,
            max_incidence_deg: 80.0,
            edge_jump: 0.05,
            edge_dropout: 0.5,
        }
    }
}

impl SensorModel {
    /// No noise, no quantisation, no dropout, unlimited range: the clean rendering.
    pub const IDEAL: SensorModel = SensorModel {
        axial_a: 0.0,
        axial_b: 0.0,
        axial_z0: 0.0,
        quantization: 0.0,
        min_depth: 0.0,
        max_depth: f64::INFINITY,
        max_incidence_deg: 90.0,
        edge_jump: f64::INFINITY,
        edge_dropout: 0.0,
    };

    /// The axial standard deviation at depth `z`, metres.
    pub fn sigma(&self, z: f64) -> f64 {
        self.axial_a + self.axial_b * (z - self.axial_z0).powi(2)
    }

    /// Applies the model to a clean depth image (metres, 0 = no surface), drawing noise from `rng`.
    pub fn apply(&self, clean: &DepthImage, k: &PinholeIntrinsics, rng: &mut SplitMix64) -> DepthImage {
        let (w, h) = (clean.width as usize, clean.height as usize);
        let d = |u: usize, v: usize| clean.depth[v * w + u] as f64;
        let cos_min = self.max_incidence_deg.to_radians().cos();
        let mut out = DepthImage::empty(clean.width, clean.height);
        for v in 0..h {
            for u in 0..w {
                let z = d(u, v);
                // Draw the noise for every pixel, valid or not, so that the random stream does
                // not depend on the scene (reproducible under edits elsewhere in the image).
                let n = gaussian(rng);
                let drop_draw = rng.unit_f64();
                if z <= 0.0 {
                    continue;
                }
                let neighbours = [(u.wrapping_sub(1), v), (u + 1, v), (u, v.wrapping_sub(1)), (u, v + 1)];
                let mut edge = false;
                for &(uu, vv) in &neighbours {
                    if uu < w && vv < h {
                        let e = d(uu, vv);
                        edge |= e <= 0.0 || (e - z).abs() > self.edge_jump * z;
                    }
                }
                if edge && drop_draw < self.edge_dropout {
                    continue;
                }
                if cos_min > 0.0 && !edge && w > 1 && h > 1 {
                    let p = |uu: usize, vv: usize| {
                        let z = d(uu, vv);
                        [(uu as f64 - k.cx) / k.fx * z, (vv as f64 - k.cy) / k.fy * z, z]
                    };
                    // Central differences, one-sided at the image border.
                    let (l, r) = (p(u.saturating_sub(1), v), p((u + 1).min(w - 1), v));
                    let (t, b) = (p(u, v.saturating_sub(1)), p(u, (v + 1).min(h - 1)));
                    let tx = [r[0] - l[0], r[1] - l[1], r[2] - l[2]];
                    let ty = [b[0] - t[0], b[1] - t[1], b[2] - t[2]];
                    let nrm = [tx[1] * ty[2] - tx[2] * ty[1], tx[2] * ty[0] - tx[0] * ty[2], tx[0] * ty[1] - tx[1] * ty[0]];
                    let ray = [(u as f64 - k.cx) / k.fx, (v as f64 - k.cy) / k.fy, 1.0];
                    let dot = nrm[0] * ray[0] + nrm[1] * ray[1] + nrm[2] * ray[2];
                    let norms = (nrm.iter().map(|c| c * c).sum::<f64>() * ray.iter().map(|c| c * c).sum::<f64>()).sqrt();
                    if norms > 0.0 && dot.abs() / norms < cos_min {
                        continue;
                    }
                }
                let mut z_noisy = z + self.sigma(z) * n;
                if self.quantization > 0.0 {
                    z_noisy = (z_noisy / self.quantization).round() * self.quantization;
                }
                if z_noisy >= self.min_depth && z_noisy <= self.max_depth && z_noisy > 0.0 {
                    out.depth[v * w + u] = z_noisy as f32;
                }
            }
        }
        out
    }
}

/// A standard normal sample (Box–Muller).
fn gaussian(rng: &mut SplitMix64) -> f64 {
    let u1 = rng.unit_f64().max(f64::MIN_POSITIVE);
    let u2 = rng.unit_f64();
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}
