//! Synthetic depth against its definitions: rendered depth on the exact zero set (every shape),
//! and the depth-sensor model: σ(z) reproduced within 10 % at three
//! depths, reproducible from a seed, range limits, grazing-angle and discontinuity dropout.

use sgnn_runtime::SplitMix64;
use sgnn_runtime::geometry::{CameraToWorld, Vec3};
use sgnn_runtime::scene::{AnalyticScene, SensorModel, Shape};

use crate::support::{camera, look};

/// A large wall facing the camera at distance `z` (camera at the origin looking along +x).
fn wall(z: f64) -> AnalyticScene {
    AnalyticScene::new(vec![Shape::Cuboid { centre: Vec3::new(z + 0.5, 0.0, 0.0), half: Vec3::new(0.5, 20.0, 20.0) }])
}

#[test]
fn axial_noise_matches_sigma_at_three_depths() {
    let k = camera();
    let pose = look([0.0, 0.0, 0.0], [1.0, 0.0, 0.0]);
    let model = SensorModel { quantization: 0.0, max_incidence_deg: 90.0, edge_dropout: 0.0, ..SensorModel::default() };
    for z in [1.0, 2.0, 3.5] {
        let clean = wall(z).render_depth(&k, &pose, 10.0);
        let noisy = model.apply(&clean, &k, &mut SplitMix64::new(42));
        let diffs: Vec<f64> = clean
            .depth
            .iter()
            .zip(&noisy.depth)
            .filter(|(c, n)| **c > 0.0 && **n > 0.0)
            .map(|(c, n)| *n as f64 - *c as f64)
            .collect();
        assert!(diffs.len() > 70_000, "{} valid pixels", diffs.len());
        let mean = diffs.iter().sum::<f64>() / diffs.len() as f64;
        let std = (diffs.iter().map(|d| (d - mean).powi(2)).sum::<f64>() / diffs.len() as f64).sqrt();
        let expected = model.sigma(z);
        eprintln!("z = {z} m: measured σ {:.5} m, model σ {expected:.5} m, mean {mean:+.6}", std);
        assert!((std / expected - 1.0).abs() < 0.10, "σ at {z} m: {std} vs {expected}");
        assert!(mean.abs() < 0.1 * expected, "unbiased");
    }
}

#[test]
fn same_seed_same_image_and_ideal_is_identity() {
    let k = camera();
    let pose = look([0.0, 0.0, 0.3], [1.0, 0.2, 0.0]);
    let clean = wall(2.0).render_depth(&k, &pose, 10.0);
    let model = SensorModel::default();
    let a = model.apply(&clean, &k, &mut SplitMix64::new(7));
    let b = model.apply(&clean, &k, &mut SplitMix64::new(7));
    let c = model.apply(&clean, &k, &mut SplitMix64::new(8));
    assert_eq!(a, b);
    assert_ne!(a, c);
    assert_eq!(SensorModel::IDEAL.apply(&clean, &k, &mut SplitMix64::new(1)), clean);
    // Quantised to millimetres.
    assert!(a.depth.iter().filter(|d| **d > 0.0).all(|d| ((*d as f64 * 1000.0) - (*d as f64 * 1000.0).round()).abs() < 1e-3));
}

#[test]
fn range_limits_grazing_angles_and_edges_drop_out() {
    let k = camera();
    // Beyond the range: nothing.
    let pose = look([0.0, 0.0, 0.0], [1.0, 0.0, 0.0]);
    let far = wall(4.5).render_depth(&k, &pose, 10.0);
    let out = SensorModel::default().apply(&far, &k, &mut SplitMix64::new(1));
    assert!(out.depth.iter().all(|&d| d == 0.0), "beyond 4 m is invalid");
    // A floor seen at a shallow angle: the far part (grazing) drops out, the near part stays.
    let floor = AnalyticScene::new(vec![Shape::Cuboid { centre: Vec3::new(0.0, 0.0, -0.5), half: Vec3::new(20.0, 20.0, 0.5) }]);
    let pose = look([0.0, 0.0, 0.5], [3.0, 0.0, 0.0]);
    let clean = floor.render_depth(&k, &pose, 10.0);
    let model = SensorModel { edge_dropout: 0.0, ..SensorModel::default() };
    let out = model.apply(&clean, &k, &mut SplitMix64::new(1));
    let valid = |img: &sgnn_runtime::scan::DepthImage, rows: std::ops::Range<u32>| {
        rows.flat_map(|v| (0..img.width).map(move |u| (u, v))).filter(|&(u, v)| img.at(u, v) > 0.0).count()
    };
    // The camera is tilted 9.5° down: the bottom rows see the floor 30° below the horizontal
    // (kept); rows 109–111 see it 7.4°–7.9° below, i.e. at 82°+ incidence, 3.6–3.9 m away (in
    // range, but grazing: dropped).
    assert!(valid(&out, 230..240) > 9 * 320 * 9 / 10, "near floor kept");
    let horizon_rows = 109..112;
    assert!(valid(&clean, horizon_rows.clone()) > 0);
    assert_eq!(valid(&out, horizon_rows), 0, "grazing floor dropped");
    // A box in front of a wall: pixels on the box's silhouette drop out with probability ~0.5.
    let scene = AnalyticScene {
        albedo: Vec::new(),
        shapes: vec![
            Shape::Cuboid { centre: Vec3::new(3.5, 0.0, 0.0), half: Vec3::new(0.5, 20.0, 20.0) },
            Shape::Cuboid { centre: Vec3::new(1.5, 0.0, 0.0), half: Vec3::new(0.1, 0.3, 0.3) },
        ],
    };
    let pose = look([0.0, 0.0, 0.0], [1.0, 0.0, 0.0]);
    let clean = scene.render_depth(&k, &pose, 10.0);
    let model = SensorModel { max_incidence_deg: 90.0, ..SensorModel::default() };
    let out = model.apply(&clean, &k, &mut SplitMix64::new(3));
    let (mut edges, mut dropped) = (0, 0);
    for v in 1..clean.height - 1 {
        for u in 1..clean.width - 1 {
            let z = clean.at(u, v);
            let jump =
                [(u - 1, v), (u + 1, v), (u, v - 1), (u, v + 1)].iter().any(|&(a, b)| (clean.at(a, b) - z).abs() > 0.05 * z);
            if jump {
                edges += 1;
                dropped += usize::from(out.at(u, v) == 0.0);
            }
        }
    }
    let share = dropped as f64 / edges as f64;
    assert!(edges > 500 && (0.4..0.6).contains(&share), "{dropped} of {edges} edge pixels dropped");
}

/// Rendered depth lies on the zero set of the exact signed distance (noise off): every
/// back-projected pixel is within 1e-6 m of the surface, for every kind of shape.
#[test]
fn rendered_depth_lies_on_the_surface() {
    let k = camera();
    let v = Vec3::new;
    let scene = AnalyticScene {
        albedo: Vec::new(),
        shapes: vec![
            Shape::Room { centre: v(0.0, 0.0, 1.3), half: v(2.5, 2.0, 1.3) },
            Shape::Sphere { centre: v(1.0, 0.5, 0.4), radius: 0.4 },
            Shape::Cuboid { centre: v(-1.0, -0.8, 0.5), half: v(0.4, 0.3, 0.5) },
            Shape::Cylinder { centre: v(0.8, -1.0, 0.6), radius: 0.2, half_height: 0.6 },
            Shape::Cylinder { centre: v(-1.2, 1.1, 0.35), radius: 0.03, half_height: 0.35 },
        ],
    };
    let mut checked = 0;
    for (eye, target) in
        [([0.0, 0.0, 1.5], [1.0, 0.5, 0.4]), ([0.0, 0.0, 1.4], [0.8, -1.0, 0.6]), ([0.5, 0.5, 1.6], [-1.2, 1.1, 0.3])]
    {
        let pose = look(eye, target);
        let depth = scene.render_depth(&k, &pose, 10.0);
        for row in 0..k.height {
            for col in 0..k.width {
                let z = depth.at(col, row) as f64;
                if z <= 0.0 {
                    continue;
                }
                let ray = k.ray(col as f64, row as f64);
                let p_cam = v(ray[0] * z, ray[1] * z, z);
                let p = pose.0.apply(p_cam);
                // Depth is stored as f32: allow its rounding (≈ 2.4e-7 relative) on top of 1e-6.
                let d = scene.signed_distance(p).abs();
                assert!(d < 1e-6 + 3e-7 * z, "pixel ({col}, {row}) at {p:?}: {d} m off the surface");
                checked += 1;
            }
        }
    }
    assert!(checked > 200_000);
    // The cylinder's distance at known points.
    let c = Shape::Cylinder { centre: v(0.0, 0.0, 0.0), radius: 1.0, half_height: 2.0 };
    assert!((c.signed_distance(v(3.0, 0.0, 0.0)) - 2.0).abs() < 1e-12);
    assert!((c.signed_distance(v(0.0, 0.0, 5.0)) - 3.0).abs() < 1e-12);
    assert!((c.signed_distance(v(0.0, 0.5, 0.0)) + 0.5).abs() < 1e-12);
    assert!((c.signed_distance(v(4.0, 0.0, 6.0)) - 5.0).abs() < 1e-12, "corner: √(3² + 4²)");
}

/// Trajectories stay inside the room at camera height, are reproducible from a seed, and see
/// the room: most pixels of every frame hit a surface within the sensor's range.
#[test]
fn trajectories_stay_in_the_room_and_see_it() {
    use sgnn_runtime::scene::TrajectoryConfig;
    let (lo, hi) = (Vec3::new(-2.0, -1.5, 0.0), Vec3::new(2.5, 1.5, 2.6));
    let scene = AnalyticScene::new(vec![Shape::Room { centre: (lo + hi) * 0.5, half: (hi - lo) * 0.5 }]);
    let cfg = TrajectoryConfig::default();
    let k = camera();
    let walk = cfg.handheld(lo, hi, 60, &mut SplitMix64::new(4));
    let pano = cfg.panoramas(lo, hi, 3, 8, &mut SplitMix64::new(4));
    assert_eq!(walk.len(), 60);
    assert_eq!(pano.len(), 3 * 8 * 3);
    assert_eq!(walk, cfg.handheld(lo, hi, 60, &mut SplitMix64::new(4)), "same seed, same path");
    for p in walk.iter().chain(&pano) {
        let c = p.centre();
        assert!(c.x > lo.x + 0.49 && c.x < hi.x - 0.49 && c.y > lo.y + 0.49 && c.y < hi.y - 0.49, "{c:?} near a wall");
        assert!((1.2 - 1e-9..=1.7 + 1e-9).contains(&(c.z - lo.z)), "height {}", c.z);
        assert!(p.0.rotation.orthonormality_error() < 1e-9);
        let depth = scene.render_depth(&k, p, 10.0);
        let seen = depth.depth.iter().filter(|&&d| d > 0.4 && d < 4.0).count();
        assert!(seen as f64 > 0.8 * depth.depth.len() as f64, "{c:?}: only {seen} pixels in range");
    }
}

/// A walk with a share of its frames looking up walks the same path (the same camera centres),
/// and only that share of its frames look above the eye: the plain walk never does (its targets
/// are 0.3–1.2 m above the floor, below every eye), so no plain frame sees the ceiling.
#[test]
fn a_share_of_the_walk_looks_up_at_the_upper_walls() {
    use sgnn_runtime::scene::TrajectoryConfig;
    let (lo, hi) = (Vec3::new(-2.0, -1.5, 0.0), Vec3::new(2.5, 1.5, 2.6));
    // The viewing direction: the camera's optical axis (+z of the camera) in the world.
    let up_tilt = |p: &CameraToWorld| (p.0.apply(Vec3::new(0.0, 0.0, 1.0)) - p.centre()).z;
    let plain = TrajectoryConfig::default().handheld(lo, hi, 400, &mut SplitMix64::new(9));
    assert!(plain.iter().all(|p| up_tilt(p) < 0.0), "the plain walk looks down");
    for share in [0.25, 1.0] {
        let walk = TrajectoryConfig { look_up_share: share, ..Default::default() }.handheld(lo, hi, 400, &mut SplitMix64::new(9));
        assert_eq!(walk.len(), plain.len());
        for (a, b) in walk.iter().zip(&plain) {
            assert!((a.centre() - b.centre()).norm() < 1e-12, "the same path at share {share}");
        }
        // Targets from 1.5 m to the 2.6 m top, eyes at 1.2–1.7 m: most look-up frames look above the eye.
        let above = walk.iter().filter(|p| up_tilt(p) > 0.0).count() as f64 / walk.len() as f64;
        assert!(above > 0.6 * share && above <= share + 0.06, "share {share}: {above} of the frames look up");
    }
}
