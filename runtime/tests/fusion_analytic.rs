//! Fusion of depth rendered from analytic shapes, against the exact signed distance.

use sgnn_runtime::fusion::{FusionParams, KnownState, TsdfVolume, VoxelValue};
use sgnn_runtime::geometry::Vec3;
use sgnn_runtime::scene::{AnalyticScene, Shape};

use crate::support::{fuse_scene, orbit};

/// Largest |fused − exact| (voxels) over fused voxels whose exact distance is within
/// `band` voxels of the surface, and how many such voxels there were.
fn near_surface_error(volume: &TsdfVolume, scene: &AnalyticScene, band: f64) -> (f64, f64, usize) {
    let vs = volume.grid().voxel_size as f64;
    let (mut max, mut sum, mut n) = (0.0f64, 0.0f64, 0usize);
    for v in volume.observed_voxels() {
        if let VoxelValue::Fused { sdf, .. } = volume.get(v) {
            let p = Vec3::new(v[0] as f64 * vs, v[1] as f64 * vs, v[2] as f64 * vs);
            let exact = scene.signed_distance(p) / vs;
            if exact.abs() <= band {
                let e = (sdf as f64 - exact).abs();
                max = max.max(e);
                sum += e;
                n += 1;
            }
        }
    }
    (max, sum / n.max(1) as f64, n)
}

fn sphere_scene() -> (AnalyticScene, Vec3, f64) {
    // Off the voxel lattice on purpose; radius 15 voxels at 2 cm.
    let centre = Vec3::new(0.013, -0.027, 0.031);
    let radius = 0.3;
    (AnalyticScene::new(vec![Shape::Sphere { centre, radius }]), centre, radius)
}

/// Noise-free depth from 46 views all around: within 1 voxel of the surface the point-to-plane
/// fused distance is within 0.15 voxels of the exact one (mean ≤ 0.05). The plain projective
/// distance, for comparison, is off by up to ≈ 1.1 voxels (mean ≈ 0.57): oblique rays overestimate.
#[test]
fn sphere_fusion_matches_exact_distance() {
    let (scene, centre, _) = sphere_scene();
    let params = FusionParams::default();
    let volume = fuse_scene(&scene, &orbit(centre.to_array(), 1.2), params);
    let (max, mean, n) = near_surface_error(&volume, &scene, 1.0);
    eprintln!("sphere: {n} voxels within 1 voxel of the surface, |fused − exact| max {max:.3}, mean {mean:.3} voxels");
    // 4πr² / voxel² ≈ 2827 voxels per voxel-thick shell; the 2-voxel-thick band holds ~5600.
    assert!(n > 4500, "only {n} near-surface voxels fused");
    assert!(max <= 0.15, "max error {max} voxels");
    assert!(mean <= 0.05, "mean error {mean} voxels");
    let projective = FusionParams { point_to_plane: false, ..params };
    let volume = fuse_scene(&scene, &orbit(centre.to_array(), 1.2), projective);
    let (p_max, p_mean, _) = near_surface_error(&volume, &scene, 1.0);
    eprintln!("sphere, projective distances: max {p_max:.3}, mean {p_mean:.3} voxels");
    assert!(p_mean > 3.0 * mean, "point-to-plane must be clearly more accurate");
}

/// Known state: deep inside is unobserved, free space between the cameras and the sphere is known
/// empty, the surface band is near-surface, and space no camera saw is unobserved.
#[test]
fn sphere_known_state() {
    let (scene, centre, radius) = sphere_scene();
    let params = FusionParams::default();
    let volume = fuse_scene(&scene, &orbit(centre.to_array(), 1.2), params);
    let vs = params.voxel_size as f64;
    let voxel = |p: Vec3| [(p.x / vs).round() as i32, (p.y / vs).round() as i32, (p.z / vs).round() as i32];
    let state = |p: Vec3| volume.get(voxel(p)).known_state();
    assert_eq!(state(centre), KnownState::Unobserved, "centre of the sphere");
    assert_eq!(state(centre + Vec3::new(0.0, 0.0, radius * 0.6)), KnownState::Unobserved, "inside, 0.12 m deep");
    for d in [Vec3::new(1.0, 0.0, 0.0), Vec3::new(0.0, -1.0, 0.0), Vec3::new(0.0, 0.0, 1.0)] {
        assert_eq!(state(centre + d * (radius + 0.3)), KnownState::KnownEmpty, "free space {d:?}");
        assert_eq!(state(centre + d * radius), KnownState::NearSurface, "surface {d:?}");
    }
    assert_eq!(state(Vec3::new(5.0, 5.0, 5.0)), KnownState::Unobserved, "far away");
    // Every fused voxel with exact distance > 1.5 voxels outside is known empty and positive;
    // every one more than 1.5 voxels inside is negative.
    for v in volume.observed_voxels() {
        if let VoxelValue::Fused { sdf, .. } = volume.get(v) {
            let p = Vec3::new(v[0] as f64 * vs, v[1] as f64 * vs, v[2] as f64 * vs);
            let exact = scene.signed_distance(p) / vs;
            if exact > 1.5 {
                assert!(sdf > 1.0, "{v:?}: exact {exact:.2}, fused {sdf:.2}");
            } else if exact < -1.5 {
                assert!(sdf < -1.0, "{v:?}: exact {exact:.2}, fused {sdf:.2}");
            }
        }
    }
}

/// A box seen from all around: near its faces (away from edges, where the projective distance of
/// an oblique ray measures to the wrong face) the fused distance is within 0.05 voxels of exact.
#[test]
fn box_fusion_matches_exact_distance() {
    let centre = Vec3::new(0.011, 0.007, -0.013);
    let half = Vec3::new(0.25, 0.15, 0.1);
    let scene = AnalyticScene::new(vec![Shape::Cuboid { centre, half }]);
    let params = FusionParams::default();
    let volume = fuse_scene(&scene, &orbit(centre.to_array(), 1.1), params);
    let vs = params.voxel_size as f64;
    let (mut max, mut n) = (0.0f64, 0usize);
    for v in volume.observed_voxels() {
        if let VoxelValue::Fused { sdf, .. } = volume.get(v) {
            let p = Vec3::new(v[0] as f64 * vs, v[1] as f64 * vs, v[2] as f64 * vs) - centre;
            let exact = scene.signed_distance(p + centre) / vs;
            // Distance (voxels) from the edges: the second-smallest face distance.
            let mut face = [half.x - p.x.abs(), half.y - p.y.abs(), half.z - p.z.abs()].map(|d| d.abs() / vs);
            face.sort_by(f64::total_cmp);
            if exact.abs() <= 1.0 && face[1] >= 3.0 {
                max = max.max((sdf as f64 - exact).abs());
                n += 1;
            }
        }
    }
    eprintln!("box: {n} voxels near faces, max |fused − exact| {max:.3} voxels");
    assert!(n > 600, "only {n} voxels tested");
    assert!(max <= 0.05, "max error {max} voxels");
}

/// The AVX2 band kernel (where the CPU has it) fuses the same volume, bit for bit, as the
/// voxel-by-voxel loop: the demo room from its handheld loop, with point-to-plane distances and
/// carving (the default) and with projective distances alone, at two voxel sizes.
#[test]
fn band_kernel_fuses_the_scalar_loops_volume_bit_for_bit() {
    use sgnn_runtime::fusion::Integrator;
    use sgnn_runtime::geometry::UpAlignment;
    use sgnn_runtime::scene::{demo_camera, demo_room, demo_trajectory};
    let (scene, k) = (demo_room(), demo_camera());
    let poses = demo_trajectory(120);
    let images: Vec<_> = poses.iter().step_by(6).map(|p| (scene.render_depth(&k, p, 4.0), *p)).collect();
    let base = FusionParams::default();
    for params in
        [base, FusionParams { point_to_plane: false, carve_free_space: false, ..base }, FusionParams { voxel_size: 0.04, ..base }]
    {
        let fuse = |scalar: bool| {
            let mut integrator = Integrator::new(params, UpAlignment::NONE).expect("params");
            integrator.force_scalar_band(scalar);
            for (image, pose) in &images {
                integrator.integrate(image, &k, pose);
            }
            integrator.into_volume()
        };
        let (reference, kernel) = (fuse(true), fuse(false));
        let bits = |v: &TsdfVolume| {
            let mut blocks: Vec<_> = v
                .blocks()
                .iter()
                .map(|b| {
                    let band = b.band.as_ref().map(|d| {
                        (
                            d.sdf.iter().map(|x| x.to_bits()).collect::<Vec<_>>(),
                            d.weight.iter().map(|x| x.to_bits()).collect::<Vec<_>>(),
                        )
                    });
                    (b.coord, b.free, band)
                })
                .collect();
            blocks.sort_by_key(|b| b.0);
            blocks
        };
        let (a, b) = (bits(&reference), bits(&kernel));
        let fused = a.iter().filter(|x| x.2.is_some()).count();
        eprintln!(
            "{} m, point-to-plane {}: {} blocks, {fused} with distances",
            params.voxel_size,
            params.point_to_plane,
            a.len()
        );
        assert!(fused > 100, "the scene fuses ({fused} band blocks)");
        assert!(a == b, "the band kernel's volume differs from the scalar loop's");
    }
}
