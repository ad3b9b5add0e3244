//! Camera trajectories like real capture, inside a room's free box: a handheld walk
//! (ScanNet-like) and tripod panoramas (Matterport-like).

use crate::SplitMix64;
use crate::geometry::{CameraToWorld, Vec3};

/// Where and how cameras move. Heights are metres above the floor (`lo.z`).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct TrajectoryConfig {
    /// Lowest camera height. Default 1.2.
    pub min_height: f64,
    /// Highest camera height. Default 1.7.
    pub max_height: f64,
    /// Distance kept from the walls, metres. Default 0.5.
    pub wall_margin: f64,
    /// Share of the handheld walk's frames that look up, at a point on the walls' side between
    /// 1.5 m above the floor and the top of the room's free box (the upper walls and the
    /// ceiling beside them), as a person scanning a room does now and then; the others look at
    /// 0.3–1.2 m. In [0, 1]; default 0 (no frame looks up: the walk of every dataset generated
    /// before it existed, frame for frame).
    #[serde(default)]
    pub look_up_share: f64,
}

impl Default for TrajectoryConfig {
    fn default() -> Self {
        TrajectoryConfig { min_height: 1.2, max_height: 1.7, wall_margin: 0.5, look_up_share: 0.0 }
    }
}

fn lerp(a: f64, b: f64, t: f64) -> f64 {
    a + (b - a) * t
}

impl TrajectoryConfig {
    /// The box camera centres stay in, for a room whose free interior is `lo..hi`.
    fn bounds(&self, lo: Vec3, hi: Vec3) -> (Vec3, Vec3) {
        let m = |a: f64, b: f64| {
            let c = (a + b) / 2.0;
            (a + self.wall_margin).min(c)..=(b - self.wall_margin).max(c)
        };
        let (x, y) = (m(lo.x, hi.x), m(lo.y, hi.y));
        let z0 = (lo.z + self.min_height).min(hi.z);
        let z1 = (lo.z + self.max_height).min(hi.z).max(z0);
        (Vec3::new(*x.start(), *y.start(), z0), Vec3::new(*x.end(), *y.end(), z1))
    }

    /// A handheld walk of `n` frames: a smooth closed loop around the room at a slowly varying
    /// height, looking outward at the walls and down at the furniture, with a little jitter;
    /// [`Self::look_up_share`] of the frames look up at the upper walls instead.
    pub fn handheld(&self, lo: Vec3, hi: Vec3, n: usize, rng: &mut SplitMix64) -> Vec<CameraToWorld> {
        let (blo, bhi) = self.bounds(lo, hi);
        let (cx, cy) = ((blo.x + bhi.x) / 2.0, (blo.y + bhi.y) / 2.0);
        let (rx, ry) = ((bhi.x - blo.x) / 2.0 * 0.8, (bhi.y - blo.y) / 2.0 * 0.8);
        let phase = rng.unit_f64() * std::f64::consts::TAU;
        let wobble = 1.0 + 2.0 * rng.unit_f64();
        (0..n)
            .filter_map(|i| {
                let a = phase + i as f64 / n.max(1) as f64 * std::f64::consts::TAU;
                let h = lerp(blo.z, bhi.z, 0.5 + 0.5 * (wobble * a).sin());
                let eye = Vec3::new(cx + rx * a.cos(), cy + ry * a.sin(), h);
                // Look ahead-and-outward at a point on the walls' side, 0.3–1.2 m above the floor
                // (or, for a frame that looks up, from 1.5 m to the top of the room). No draw
                // decides "up" at share 0, so such walks repeat the earlier ones exactly.
                let look_a = a + 0.5 + 0.3 * (rng.unit_f64() - 0.5);
                let up = self.look_up_share > 0.0 && rng.unit_f64() < self.look_up_share;
                let (z0, z1) = if up { (1.5f64.min(hi.z - lo.z), hi.z - lo.z) } else { (0.3, 1.2) };
                let target = Vec3::new(
                    lerp(cx, if look_a.cos() > 0.0 { hi.x } else { lo.x }, look_a.cos().abs()),
                    lerp(cy, if look_a.sin() > 0.0 { hi.y } else { lo.y }, look_a.sin().abs()),
                    lo.z + lerp(z0, z1, rng.unit_f64()),
                );
                CameraToWorld::look_at(eye, target, Vec3::Z)
            })
            .collect()
    }

    /// Tripod panoramas: `stations` positions spread over the room, each turning through
    /// `per_station` headings at three tilts (down, level, up), as a Matterport-style capture.
    pub fn panoramas(&self, lo: Vec3, hi: Vec3, stations: usize, per_station: usize, rng: &mut SplitMix64) -> Vec<CameraToWorld> {
        let (blo, bhi) = self.bounds(lo, hi);
        let mut poses = Vec::with_capacity(stations * per_station * 3);
        for _ in 0..stations {
            let eye = Vec3::new(
                lerp(blo.x, bhi.x, rng.unit_f64()),
                lerp(blo.y, bhi.y, rng.unit_f64()),
                lerp(blo.z, bhi.z, rng.unit_f64()),
            );
            for j in 0..per_station {
                let a = j as f64 / per_station.max(1) as f64 * std::f64::consts::TAU;
                for tilt in [-0.6f64, 0.0, 0.35] {
                    let dir = Vec3::new(a.cos() * tilt.cos(), a.sin() * tilt.cos(), tilt.sin());
                    if let Some(p) = CameraToWorld::look_at(eye, eye + dir, Vec3::Z) {
                        poses.push(p);
                    }
                }
            }
        }
        poses
    }
}
