//! Triangle budgets: the simplified analytic sphere stays on the sphere and within the budget,
//! an open sheet keeps its border and its observed/completed boundary, and the GLB is clean.

use sgnn_runtime::fusion::FusionParams;
use sgnn_runtime::geometry::Vec3;
use sgnn_runtime::mesh::{TriMesh, marching_cubes, simplify_mesh, write_glb};
use sgnn_runtime::scene::{AnalyticScene, Shape};

use crate::support::{Scratch, assert_valid_gltf, fuse_scene, orbit};

#[test]
fn a_sphere_simplified_to_a_tenth_stays_on_the_sphere() {
    let (radius, voxel) = (0.3, 0.02);
    let centre = Vec3::new(0.013, -0.027, 0.031);
    let scene = AnalyticScene::new(vec![Shape::Sphere { centre, radius }]);
    let volume =
        fuse_scene(&scene, &orbit(centre.to_array(), 1.2), FusionParams { voxel_size: voxel, ..FusionParams::default() });
    let mesh = marching_cubes(&volume).expect("in range");
    let budget = mesh.triangle_count() / 10;
    let (small, r) = simplify_mesh(&mesh, budget, voxel).expect("simplify");
    eprintln!("{r:?}");
    assert!(
        small.triangle_count() <= budget && small.triangle_count() > budget / 2,
        "{} triangles for {budget}",
        small.triangle_count()
    );
    assert_eq!((r.triangles_before, r.triangles_after, r.relaxed), (mesh.triangle_count(), small.triangle_count(), 0));
    // Still one closed, outward surface, and on the sphere: the measured error is the distance
    // of the full mesh's vertices to it, small against a voxel.
    assert!(small.edge_report().is_closed() && small.signed_volume() > 0.0);
    assert!(r.mean_error_m < 0.25 * f64::from(voxel) && r.max_error_m < f64::from(voxel), "{r:?}");
    let on_sphere = |p: &[f32; 3]| ((Vec3::new(p[0] as f64, p[1] as f64, p[2] as f64) - centre).norm() - radius).abs();
    let worst = small.positions.iter().map(on_sphere).fold(0.0, f64::max);
    assert!(worst < 0.2 * f64::from(voxel), "a kept vertex {worst} m off the sphere");
    // Normals recomputed from the faces: unit and outward.
    for (p, n) in small.positions.iter().zip(&small.normals) {
        let d = Vec3::new(p[0] as f64, p[1] as f64, p[2] as f64) - centre;
        let dot = (d.x * n[0] as f64 + d.y * n[1] as f64 + d.z * n[2] as f64) / d.norm();
        assert!(dot > 0.8, "normal {n:?} at {p:?}");
    }
    // Within the budget already: unchanged.
    assert_eq!(simplify_mesh(&small, budget, voxel).expect("simplify").0, small);
    assert!(simplify_mesh(&small, 0, voxel).is_err());
    let dir = Scratch::new("simplify");
    let glb = dir.path("sphere.glb");
    write_glb(&glb, &small, "test").expect("glb");
    assert_valid_gltf(&glb);
}

#[test]
fn an_open_sheet_keeps_its_border_and_the_observed_boundary() {
    // A 40×40 grid of unit-ish squares on z = 0 with a little relief, observed for x < 20.
    let n = 40usize;
    let mut m = TriMesh::default();
    for y in 0..=n {
        for x in 0..=n {
            let z = 0.02 * ((x as f32 * 0.3).sin() + (y as f32 * 0.2).cos());
            m.positions.push([x as f32 * 0.1, y as f32 * 0.1, z]);
            m.normals.push([0.0, 0.0, 1.0]);
        }
    }
    let id = |x: usize, y: usize| (y * (n + 1) + x) as u32;
    for y in 0..n {
        for x in 0..n {
            m.triangles.push([id(x, y), id(x + 1, y), id(x + 1, y + 1)]);
            m.triangles.push([id(x, y), id(x + 1, y + 1), id(x, y + 1)]);
        }
    }
    let observed: Vec<f32> = m.positions.iter().map(|p| if p[0] < 1.95 { 1.0 } else { 0.0 }).collect();
    m.scalars.push(("OBSERVED".into(), observed));
    let (small, r) = simplify_mesh(&m, 800, 0.1).expect("simplify");
    assert_eq!(r.relaxed, 0, "{r:?}");
    assert!(small.triangle_count() <= 800 && r.locked_vertices > 0, "{r:?}");
    let has = |p: [f32; 3]| small.positions.contains(&p);
    for (i, p) in m.positions.iter().enumerate() {
        let (x, y) = (i % (n + 1), i / (n + 1));
        let border = x == 0 || y == 0 || x == n || y == n;
        let seam = x == 19 || x == 20;
        assert!(!(border || seam) || has(*p), "vertex ({x}, {y}) on the border or the seam was removed");
    }
    // The scalars follow their vertices.
    let (_, obs) = small.scalars.iter().find(|(k, _)| k == "OBSERVED").expect("OBSERVED kept");
    for (p, o) in small.positions.iter().zip(obs) {
        assert_eq!(*o, if p[0] < 1.95 { 1.0 } else { 0.0 });
    }
    // A budget below what the locks allow: met, with the boundary released (and said so).
    let (tiny, r) = simplify_mesh(&m, 60, 0.1).expect("simplify");
    assert!(tiny.triangle_count() <= 60 && r.relaxed >= 1, "{r:?}");
}
