//! The built-in default input: a small furnished room, scanned along a handheld-like loop.

use super::{AnalyticScene, Shape};
use crate::geometry::{CameraToWorld, PinholeIntrinsics, Vec3};

/// The demo room (z up, metres): 4 × 3 m, 2.6 m high, with a table, a cabinet, a box and a ball.
pub fn demo_room() -> AnalyticScene {
    let v = Vec3::new;
    let mut shapes = vec![Shape::Room { centre: v(0.0, 0.0, 1.3), half: v(2.0, 1.5, 1.3) }];
    // Table: top and four legs.
    shapes.push(Shape::Cuboid { centre: v(0.6, 0.3, 0.74), half: v(0.6, 0.4, 0.02) });
    for (x, y) in [(0.05, -0.05), (1.15, -0.05), (0.05, 0.65), (1.15, 0.65)] {
        shapes.push(Shape::Cuboid { centre: v(x, y, 0.36), half: v(0.03, 0.03, 0.36) });
    }
    // Cabinet against a wall, a box on the floor, a ball on the table.
    shapes.push(Shape::Cuboid { centre: v(-1.7, -0.6, 0.5), half: v(0.3, 0.5, 0.5) });
    shapes.push(Shape::Cuboid { centre: v(-0.6, 1.0, 0.2), half: v(0.25, 0.25, 0.2) });
    shapes.push(Shape::Sphere { centre: v(0.5, 0.3, 0.91), radius: 0.15 });
    // Linear albedos: pale walls, a wooden table, a blue cabinet, a red box, a yellow ball.
    let wood = [0.40, 0.22, 0.09];
    let mut albedo = vec![[0.70, 0.68, 0.62], wood];
    albedo.extend([wood; 4]);
    albedo.extend([[0.08, 0.16, 0.45], [0.55, 0.06, 0.04], [0.85, 0.65, 0.05]]);
    AnalyticScene { shapes, albedo }
}

/// The demo camera: 320 × 240, fx = fy = 290 (about a Kinect's field of view).
pub fn demo_camera() -> PinholeIntrinsics {
    PinholeIntrinsics { width: 320, height: 240, fx: 290.0, fy: 290.0, cx: 159.5, cy: 119.5 }
}

/// `n` poses on a loop around the room centre at 1.2–1.7 m height, looking outward and down at
/// the walls and furniture, as a person walking around with a depth camera would.
pub fn demo_trajectory(n: usize) -> Vec<CameraToWorld> {
    (0..n)
        .filter_map(|i| {
            let a = i as f64 / n as f64 * std::f64::consts::TAU;
            let eye = Vec3::new(0.5 * a.cos(), 0.4 * a.sin(), 1.45 + 0.25 * (3.0 * a).sin());
            let look = Vec3::new(2.0 * (a + 0.6).cos(), 1.5 * (a + 0.6).sin(), 0.5 + 0.3 * (2.0 * a).cos());
            CameraToWorld::look_at(eye, look, Vec3::Z)
        })
        .collect()
}
