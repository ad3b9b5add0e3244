//! The ground-truth TSDF of an analytic scene against the exact signed distance, and against
//! fusion of the same scene (the fused surface lies on the ground-truth surface).

use sgnn_runtime::fusion::{FusionParams, KnownState, VoxelGrid, VoxelValue};
use sgnn_runtime::geometry::{UpAlignment, Vec3};
use sgnn_runtime::mesh::marching_cubes;
use sgnn_runtime::scene::{AnalyticScene, GroundTruthError, Shape};

use crate::support::{fuse_scene, orbit};

#[test]
fn ground_truth_is_the_exact_distance_with_known_state() {
    let centre = Vec3::new(0.013, -0.027, 0.031);
    let scene = AnalyticScene::new(vec![Shape::Sphere { centre, radius: 0.3 }]);
    let grid = VoxelGrid { voxel_size: 0.02, alignment: UpAlignment::NONE };
    let gt = scene.ground_truth_volume(grid, 3.0, [-0.6, -0.6, -0.6], [0.6, 0.6, 0.6]).expect("gt");
    let vs = 0.02f64;
    let pos = |v: [i32; 3]| Vec3::new(v[0] as f64 * vs, v[1] as f64 * vs, v[2] as f64 * vs);
    // Every voxel centre of the box: band voxels carry the exact distance, the rest is free
    // outside and unobserved inside.
    let (mut band, mut free) = (0, 0);
    for x in -30..=30 {
        for y in -30..=30 {
            for z in -30..=30 {
                let v = [x, y, z];
                let exact = scene.signed_distance(pos(v)) / vs;
                match gt.get(v) {
                    VoxelValue::Fused { sdf, .. } => {
                        assert!((sdf as f64 - exact).abs() < 1e-5, "{v:?}: {sdf} vs {exact}");
                        assert!(exact.abs() <= 3.0);
                        band += 1;
                    }
                    VoxelValue::Free => {
                        assert!(exact > 3.0, "{v:?} free at {exact}");
                        free += 1;
                    }
                    VoxelValue::Unobserved => assert!(exact < -3.0, "{v:?} unobserved at {exact}"),
                }
            }
        }
    }
    assert!(band > 10_000 && free > 100_000, "band {band}, free {free}");
    // Its mesh is the sphere.
    let mesh = marching_cubes(&gt).expect("mesh");
    assert!(mesh.edge_report().is_closed());
    let area = 4.0 * std::f64::consts::PI * 0.09;
    assert!((mesh.area() / area - 1.0).abs() < 0.01, "area {}", mesh.area());
    // The fused scan's surface lies on the ground truth's: every fused near-surface voxel is
    // within the ground truth's band with a distance within 0.2 voxels.
    let fused = fuse_scene(&scene, &orbit(centre.to_array(), 1.2), FusionParams::default());
    for v in fused.observed_voxels() {
        if fused.get(v).known_state() == KnownState::NearSurface {
            let g = gt.sdf(v).expect("ground truth observes every near-surface voxel");
            let f = fused.sdf(v).expect("fused");
            assert!((g - f).abs() < 0.2, "{v:?}: fused {f}, ground truth {g}");
        }
    }
    // Bad arguments are errors.
    assert!(matches!(scene.ground_truth_volume(grid, 3.0, [0.0; 3], [0.0; 3]), Err(GroundTruthError::Bounds(..))));
    assert!(matches!(scene.ground_truth_volume(grid, 0.0, [-1.0; 3], [1.0; 3]), Err(GroundTruthError::Truncation(_))));
}
