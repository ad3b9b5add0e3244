//! Analytic scenes: exact ray casting and exact signed distances, for tests and the demo.

use crate::geometry::{CameraToWorld, PinholeIntrinsics, Vec3};
use crate::scan::{ColorImage, DepthImage, linear_to_srgb};

/// The albedo of shapes without one in [`AnalyticScene::albedo`] (linear RGB, a light grey).
pub const DEFAULT_ALBEDO: [f32; 3] = [0.6, 0.6, 0.6];

/// A solid with an exact signed distance and ray intersection (world metres).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Shape {
    /// A ball.
    Sphere {
        /// Centre.
        centre: Vec3,
        /// Radius, > 0.
        radius: f64,
    },
    /// An axis-aligned box.
    Cuboid {
        /// Centre.
        centre: Vec3,
        /// Half the edge lengths, each > 0.
        half: Vec3,
    },
    /// A vertical (z-axis) cylinder: lamps, bins, plant pots, table legs.
    Cylinder {
        /// Centre (half-way up the axis).
        centre: Vec3,
        /// Radius, > 0.
        radius: f64,
        /// Half the height, > 0.
        half_height: f64,
    },
    /// Everything *outside* an axis-aligned box: the floor, walls and ceiling of a room seen from inside.
    Room {
        /// Centre of the free interior.
        centre: Vec3,
        /// Half the interior's edge lengths.
        half: Vec3,
    },
}

fn box_sdf(p: Vec3, c: Vec3, h: Vec3) -> f64 {
    let q = Vec3::new((p.x - c.x).abs() - h.x, (p.y - c.y).abs() - h.y, (p.z - c.z).abs() - h.z);
    let outside = Vec3::new(q.x.max(0.0), q.y.max(0.0), q.z.max(0.0)).norm();
    outside + q.x.max(q.y).max(q.z).min(0.0)
}

/// Slab test: the parameter interval where the ray is inside the box.
fn box_interval(o: Vec3, d: Vec3, c: Vec3, h: Vec3) -> Option<(f64, f64)> {
    let (mut t0, mut t1) = (f64::NEG_INFINITY, f64::INFINITY);
    for (oo, dd, cc, hh) in [(o.x, d.x, c.x, h.x), (o.y, d.y, c.y, h.y), (o.z, d.z, c.z, h.z)] {
        if dd.abs() < 1e-15 {
            if (oo - cc).abs() > hh {
                return None;
            }
            continue;
        }
        let (a, b) = ((cc - hh - oo) / dd, (cc + hh - oo) / dd);
        t0 = t0.max(a.min(b));
        t1 = t1.min(a.max(b));
    }
    (t0 <= t1).then_some((t0, t1))
}

impl Shape {
    /// Signed distance from `p` to the surface: negative inside the solid.
    pub fn signed_distance(&self, p: Vec3) -> f64 {
        match *self {
            Shape::Sphere { centre, radius } => (p - centre).norm() - radius,
            Shape::Cuboid { centre, half } => box_sdf(p, centre, half),
            Shape::Cylinder { centre, radius, half_height } => {
                let dr = ((p.x - centre.x).powi(2) + (p.y - centre.y).powi(2)).sqrt() - radius;
                let dz = (p.z - centre.z).abs() - half_height;
                dr.max(dz).min(0.0) + (dr.max(0.0).powi(2) + dz.max(0.0).powi(2)).sqrt()
            }
            Shape::Room { centre, half } => -box_sdf(p, centre, half),
        }
    }

    /// The smallest `t > 0` where `o + t·d` enters the solid.
    pub fn intersect(&self, o: Vec3, d: Vec3) -> Option<f64> {
        match *self {
            Shape::Sphere { centre, radius } => {
                let oc = o - centre;
                let (a, b, c) = (d.dot(d), oc.dot(d), oc.dot(oc) - radius * radius);
                let disc = b * b - a * c;
                if disc < 0.0 {
                    return None;
                }
                let s = disc.sqrt();
                [(-b - s) / a, (-b + s) / a].into_iter().find(|&t| t > 0.0)
            }
            Shape::Cuboid { centre, half } => {
                let (t0, _) = box_interval(o, d, centre, half)?;
                (t0 > 0.0).then_some(t0)
            }
            Shape::Cylinder { centre, radius, half_height } => {
                // Inside the infinite cylinder: a·t² + 2b·t + c ≤ 0 in the xy plane.
                let (ox, oy) = (o.x - centre.x, o.y - centre.y);
                let (a, b, c) = (d.x * d.x + d.y * d.y, ox * d.x + oy * d.y, ox * ox + oy * oy - radius * radius);
                let (r0, r1) = if a < 1e-15 {
                    if c > 0.0 {
                        return None;
                    }
                    (f64::NEG_INFINITY, f64::INFINITY)
                } else {
                    let disc = b * b - a * c;
                    if disc < 0.0 {
                        return None;
                    }
                    let s = disc.sqrt();
                    ((-b - s) / a, (-b + s) / a)
                };
                let (z0, z1) = if d.z.abs() < 1e-15 {
                    if (o.z - centre.z).abs() > half_height {
                        return None;
                    }
                    (f64::NEG_INFINITY, f64::INFINITY)
                } else {
                    let (p, q) = ((centre.z - half_height - o.z) / d.z, (centre.z + half_height - o.z) / d.z);
                    (p.min(q), p.max(q))
                };
                let (t0, t1) = (r0.max(z0), r1.min(z1));
                (t0 <= t1 && t0 > 0.0).then_some(t0)
            }
            Shape::Room { centre, half } => {
                let (t0, t1) = box_interval(o, d, centre, half)?;
                (t0 <= 0.0 && t1 > 0.0).then_some(t1)
            }
        }
    }
}

/// A union of solids, each with a uniform colour.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct AnalyticScene {
    /// The solids.
    pub shapes: Vec<Shape>,
    /// Linear RGB albedo of `shapes[i]` (in `[0, 1]`); shapes past its end have [`DEFAULT_ALBEDO`].
    pub albedo: Vec<[f32; 3]>,
}

impl AnalyticScene {
    /// A scene of `shapes`, all with [`DEFAULT_ALBEDO`].
    pub fn new(shapes: Vec<Shape>) -> AnalyticScene {
        AnalyticScene { shapes, albedo: Vec::new() }
    }

    /// Exact signed distance of the union (metres; negative inside any solid).
    pub fn signed_distance(&self, p: Vec3) -> f64 {
        self.shapes.iter().map(|s| s.signed_distance(p)).fold(f64::INFINITY, f64::min)
    }

    /// Ray-cast depth image (camera z, metres; 0 where nothing is hit within `max_depth`).
    pub fn render_depth(&self, k: &PinholeIntrinsics, pose: &CameraToWorld, max_depth: f64) -> DepthImage {
        cast_depth(k, pose, max_depth, |o, d| self.hit(o, d).map(|(t, _)| t))
    }

    /// The albedo of shape `i` (linear RGB).
    pub fn albedo_of(&self, i: usize) -> [f32; 3] {
        self.albedo.get(i).copied().unwrap_or(DEFAULT_ALBEDO)
    }

    /// The nearest hit along `o + t·d`: its parameter and the shape's index.
    pub fn hit(&self, o: Vec3, d: Vec3) -> Option<(f64, usize)> {
        self.shapes
            .iter()
            .enumerate()
            .filter_map(|(i, s)| s.intersect(o, d).map(|t| (t, i)))
            .min_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)))
    }

    /// The index of the shape whose surface is nearest to `p` (the one with the smallest |signed distance|).
    pub fn nearest_shape(&self, p: Vec3) -> Option<usize> {
        self.shapes
            .iter()
            .enumerate()
            .map(|(i, s)| (s.signed_distance(p).abs(), i))
            .min_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)))
            .map(|(_, i)| i)
    }

    /// Ray-cast colour image: the albedo of the surface each pixel sees (no shading, so the
    /// colour ground truth is exact), sRGB-encoded; black where nothing is hit within `max_depth`.
    pub fn render_color(&self, k: &PinholeIntrinsics, pose: &CameraToWorld, max_depth: f64) -> ColorImage {
        let mut image = ColorImage::black(k.width, k.height);
        let r = pose.0.rotation;
        let o = pose.centre();
        let encode = |c: [f32; 3]| c.map(|x| (linear_to_srgb(x) * 255.0).round() as u8);
        for v in 0..k.height {
            for u in 0..k.width {
                let ray = k.ray(u as f64, v as f64);
                let d = r.apply(Vec3::new(ray[0], ray[1], ray[2]));
                if let Some((_, i)) = self.hit(o, d).filter(|&(t, _)| t <= max_depth) {
                    image.rgb[(v * k.width + u) as usize] = encode(self.albedo_of(i));
                }
            }
        }
        image
    }
}

/// A depth image by casting one ray per pixel: `hit(o, d)` is the nearest ray parameter; with
/// `d = R·(x, y, 1)` that parameter is the camera-z depth itself (0 where nothing is hit within
/// `max_depth`). Shared by the analytic and the mesh renderers.
pub(crate) fn cast_depth(
    k: &PinholeIntrinsics,
    pose: &CameraToWorld,
    max_depth: f64,
    hit: impl Fn(Vec3, Vec3) -> Option<f64>,
) -> DepthImage {
    let mut image = DepthImage::empty(k.width, k.height);
    let r = pose.0.rotation;
    let o = pose.centre();
    for v in 0..k.height {
        for u in 0..k.width {
            let ray = k.ray(u as f64, v as f64);
            let d = r.apply(Vec3::new(ray[0], ray[1], ray[2]));
            if let Some(t) = hit(o, d).filter(|&t| t <= max_depth) {
                image.depth[(v * k.width + u) as usize] = t as f32;
            }
        }
    }
    image
}
