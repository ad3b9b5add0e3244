//! Marching cubes against the analytic sphere: closed, outward, area within 1 % of 4πr².

use sgnn_runtime::fusion::FusionParams;
use sgnn_runtime::geometry::Vec3;
use sgnn_runtime::mesh::{TriMesh, marching_cubes};
use sgnn_runtime::scene::{AnalyticScene, Shape};

use crate::support::{fuse_scene, orbit};

fn sphere_mesh(radius: f64, voxel: f32) -> (TriMesh, Vec3) {
    let centre = Vec3::new(0.013, -0.027, 0.031);
    let scene = AnalyticScene::new(vec![Shape::Sphere { centre, radius }]);
    let params = FusionParams { voxel_size: voxel, ..FusionParams::default() };
    let volume = fuse_scene(&scene, &orbit(centre.to_array(), (radius * 4.0).max(1.0)), params);
    (marching_cubes(&volume).expect("in range"), centre)
}

#[test]
fn sphere_mesh_is_closed_outward_and_has_the_right_area() {
    let radius = 0.3; // 15 voxels at 2 cm
    let (mesh, centre) = sphere_mesh(radius, 0.02);
    let edges = mesh.edge_report();
    assert!(edges.is_closed(), "{edges:?}");
    assert_eq!(mesh.component_sizes().len(), 1, "one connected surface");
    let exact_area = 4.0 * std::f64::consts::PI * radius * radius;
    let area_err = (mesh.area() - exact_area) / exact_area;
    let exact_volume = 4.0 / 3.0 * std::f64::consts::PI * radius.powi(3);
    let vol_err = (mesh.signed_volume() - exact_volume) / exact_volume;
    eprintln!(
        "sphere r=15 voxels: {} triangles, area error {:+.3} %, volume error {:+.3} %",
        mesh.triangle_count(),
        area_err * 100.0,
        vol_err * 100.0
    );
    assert!(area_err.abs() < 0.01, "area {} vs 4πr² = {exact_area}", mesh.area());
    // Positive signed volume ⇔ counter-clockwise seen from outside.
    assert!(vol_err.abs() < 0.02, "volume {} vs {exact_volume}", mesh.signed_volume());
    // Vertices on the sphere, unit normals pointing away from the centre.
    for (p, n) in mesh.positions.iter().zip(&mesh.normals) {
        let d = Vec3::new(p[0] as f64, p[1] as f64, p[2] as f64) - centre;
        assert!((d.norm() - radius).abs() < 0.2 * 0.02, "vertex {p:?} is {} from the centre", d.norm());
        let len = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
        assert!((len - 1.0).abs() < 1e-4, "normal {n:?} not unit");
        let cos = (n[0] as f64 * d.x + n[1] as f64 * d.y + n[2] as f64 * d.z) / d.norm();
        assert!(cos > 0.95, "normal {n:?} at {p:?} points {cos:.3} outward");
    }
    // Vertices are shared along edges: a closed genus-0 mesh has V − E + F = 2.
    let (v, f) = (mesh.positions.len() as i64, mesh.triangle_count() as i64);
    assert_eq!(v - 3 * f / 2 + f, 2, "Euler characteristic");
}

/// The area converges as the sphere grows relative to the voxel.
#[test]
fn sphere_area_error_shrinks_with_resolution() {
    let err = |r: f64| {
        let (mesh, _) = sphere_mesh(r, 0.02);
        let exact = 4.0 * std::f64::consts::PI * r * r;
        ((mesh.area() - exact) / exact).abs()
    };
    let (coarse, fine) = (err(0.12), err(0.4));
    eprintln!("area error: r = 6 voxels {:.3} %, r = 20 voxels {:.3} %", coarse * 100.0, fine * 100.0);
    assert!(fine < coarse, "finer sampling must not be worse");
    assert!(fine < 0.01);
}

#[test]
fn preview_renders_the_sphere_as_a_disk_of_the_right_size() {
    use sgnn_runtime::mesh::{Frame, View, render};
    let (mesh, _) = sphere_mesh(0.3, 0.02);
    let frame = Frame::of(&[&mesh]).expect("bounds");
    let (w, h) = (300, 200);
    let img = render(&mesh, &frame, View::TopDown, w, h, [200, 200, 200]);
    let covered = img.rgb.chunks_exact(3).filter(|p| p != &[255, 255, 255]).count() as f64;
    // Orthographic top-down: the silhouette is the equator, scaled to 95 % of the short side.
    let ext = (frame.hi[0] - frame.lo[0]).max(frame.hi[1] - frame.lo[1]) as f64;
    let scale = 0.95 * (w as f64 / (frame.hi[0] - frame.lo[0]) as f64).min(h as f64 / (frame.hi[1] - frame.lo[1]) as f64);
    let r_px = scale * ext / 2.0;
    let expected = std::f64::consts::PI * r_px * r_px;
    let err = (covered - expected) / expected;
    assert!(err.abs() < 0.03, "covered {covered} px, disk of radius {r_px:.1} px = {expected:.0} px ({:+.1} %)", err * 100.0);
    let oblique = render(&mesh, &frame, View::Oblique, w, h, [200, 200, 200]);
    assert!(oblique.rgb.chunks_exact(3).filter(|p| p != &[255, 255, 255]).count() > 1000);
    let png = img.to_png().expect("png");
    assert_eq!(&png[1..4], b"PNG");
}

#[test]
fn mesh_to_tsdf_matches_the_analytic_sphere() {
    use sgnn_runtime::fusion::VoxelGrid;
    use sgnn_runtime::geometry::UpAlignment;
    use sgnn_runtime::mesh::mesh_to_tsdf;
    let radius = 0.3;
    let (mesh, centre) = sphere_mesh(radius, 0.02);
    let grid = VoxelGrid { voxel_size: 0.02, alignment: UpAlignment::NONE };
    let tsdf = mesh_to_tsdf(&mesh, grid, 3.0);
    let (mut worst, mut n) = (0.0f64, 0usize);
    for v in tsdf.observed_voxels() {
        let s = tsdf.sdf(v).expect("fused") as f64;
        let p = Vec3::new(v[0] as f64 * 0.02, v[1] as f64 * 0.02, v[2] as f64 * 0.02);
        let exact = ((p - centre).norm() - radius) / 0.02;
        if exact.abs() < 2.5 {
            worst = worst.max((s - exact).abs());
            n += 1;
        }
    }
    // The mesh is within ≈ 0.1 voxel of the sphere; its exact distance field is as close.
    assert!(n > 10_000 && worst < 0.15, "{n} voxels, max |Δ| {worst} voxels");
}

/// The edge report against a naive count over every pair of directed edges, on random meshes
/// over few vertices (so that edges repeat, twin and stay open in every combination).
#[test]
fn the_edge_report_counts_what_a_naive_pairwise_count_does() {
    let mut rng = sgnn_runtime::SplitMix64::new(3);
    for case in 0..50 {
        let vertices = 3 + rng.below(6) as u32;
        let triangles: Vec<[u32; 3]> = (0..1 + rng.below(12))
            .map(|_| [0; 3].map(|_| rng.below(vertices as usize) as u32))
            .filter(|t| t[0] != t[1] && t[1] != t[2] && t[0] != t[2])
            .collect();
        let mesh = TriMesh { positions: vec![[0.0; 3]; vertices as usize], triangles, ..TriMesh::default() };
        let directed: Vec<(u32, u32)> = mesh.triangles.iter().flat_map(|t| (0..3).map(move |k| (t[k], t[(k + 1) % 3]))).collect();
        let mut distinct = directed.clone();
        distinct.sort_unstable();
        distinct.dedup();
        let count = |e: (u32, u32)| directed.iter().filter(|&&d| d == e).count();
        let boundary = distinct.iter().filter(|&&(a, b)| count((b, a)) == 0).count();
        let non_manifold = distinct.iter().filter(|&&e| count(e) > 1).count();
        let r = mesh.edge_report();
        assert_eq!((r.boundary, r.non_manifold), (boundary, non_manifold), "case {case}: {:?}", mesh.triangles);
    }
}
