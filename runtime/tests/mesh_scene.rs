//! Meshes as scenes: BVH ray casting against the analytic renderer on the same geometry, and the
//! OBJ / PLY readers on files written here.

use sgnn_runtime::geometry::Vec3;
use sgnn_runtime::mesh::{TriMesh, encode_ply};
use sgnn_runtime::scene::{AnalyticScene, MeshScene, Shape};

use crate::support::{Scratch, camera, look};

/// The 12 triangles of a box (outward winding).
fn box_mesh(m: &mut TriMesh, c: Vec3, h: Vec3) {
    let base = m.positions.len() as u32;
    for i in 0..8 {
        let s = |b: u32| if i & b != 0 { 1.0 } else { -1.0 };
        m.positions.push([(c.x + s(1) * h.x) as f32, (c.y + s(2) * h.y) as f32, (c.z + s(4) * h.z) as f32]);
        m.normals.push([0.0; 3]);
    }
    let quads = [[0, 2, 3, 1], [4, 5, 7, 6], [0, 1, 5, 4], [2, 6, 7, 3], [0, 4, 6, 2], [1, 3, 7, 5]];
    for q in quads {
        m.triangles.push([base + q[0], base + q[1], base + q[2]]);
        m.triangles.push([base + q[0], base + q[2], base + q[3]]);
    }
}

#[test]
fn bvh_ray_casting_matches_the_analytic_renderer() {
    let v = Vec3::new;
    // A room of six slabs with two boxes inside.
    let boxes = [
        (v(2.0, 1.5, -0.1), v(2.2, 1.7, 0.1)),
        (v(2.0, 1.5, 2.7), v(2.2, 1.7, 0.1)),
        (v(-0.1, 1.5, 1.3), v(0.1, 1.7, 1.5)),
        (v(4.1, 1.5, 1.3), v(0.1, 1.7, 1.5)),
        (v(2.0, -0.1, 1.3), v(2.2, 0.1, 1.5)),
        (v(2.0, 3.1, 1.3), v(2.2, 0.1, 1.5)),
        (v(1.2, 1.0, 0.4), v(0.3, 0.4, 0.4)),
        (v(3.0, 2.2, 0.8), v(0.2, 0.3, 0.8)),
    ];
    let scene = AnalyticScene::new(boxes.iter().map(|&(centre, half)| Shape::Cuboid { centre, half }).collect());
    let mut mesh = TriMesh::default();
    for &(c, h) in &boxes {
        box_mesh(&mut mesh, c, h);
    }
    let ms = MeshScene::new(mesh);
    let k = camera();
    let (mut compared, mut worst) = (0usize, 0.0f32);
    for (eye, target) in [([0.6, 0.5, 1.5], [3.0, 2.5, 0.8]), ([3.5, 2.6, 1.2], [1.0, 0.8, 0.5])] {
        let pose = look(eye, target);
        let a = scene.render_depth(&k, &pose, 20.0);
        let b = ms.render_depth(&k, &pose, 20.0);
        for (x, y) in a.depth.iter().zip(&b.depth) {
            assert_eq!(*x > 0.0, *y > 0.0, "one renderer hit, the other did not");
            worst = worst.max((x - y).abs());
            compared += 1;
        }
    }
    assert!(compared > 10_000 && worst < 1e-4, "max |Δdepth| {worst} m over {compared} pixels");
}

#[test]
fn obj_and_ply_meshes_load() {
    let dir = Scratch::new("meshes");
    let obj = dir.path("quad.obj");
    std::fs::write(&obj, "# a unit quad as one polygon, then a triangle by negative indices\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1 2 3 4\nf -4 -3 -1\n").unwrap();
    let m = MeshScene::load(&obj, false).expect("obj");
    assert_eq!((m.mesh.positions.len(), m.mesh.triangles.len()), (4, 3));
    let hit = m.intersect(Vec3::new(0.5, 0.5, 1.0), Vec3::new(0.0, 0.0, -1.0)).expect("hits the quad");
    assert!((hit - 1.0).abs() < 1e-9);
    // Y-up conversion: the quad lies in y = 0 after rotation → the ray along −z misses it.
    let y = MeshScene::load(&obj, true).expect("obj y-up");
    assert!(y.intersect(Vec3::new(0.5, 0.5, 1.0), Vec3::new(0.0, 0.0, -1.0)).is_none());
    // Binary PLY written by our own writer reads back.
    let mut tm = TriMesh::default();
    box_mesh(&mut tm, Vec3::new(0.0, 0.0, 0.0), Vec3::new(0.5, 0.5, 0.5));
    let ply = dir.path("box.ply");
    std::fs::write(&ply, encode_ply(&tm)).unwrap();
    let p = MeshScene::load(&ply, false).expect("ply");
    assert_eq!((p.mesh.positions.len(), p.mesh.triangles.len()), (8, 12));
    // ASCII PLY.
    let ascii = dir.path("tri.ply");
    std::fs::write(&ascii, "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n").unwrap();
    assert_eq!(MeshScene::load(&ascii, false).expect("ascii ply").mesh.triangles.len(), 1);
    // Bad input names the file.
    for (name, body) in [
        ("bad.obj", "v 0 0\nf 1 2 3\n"),
        ("far.obj", "v 0 0 0\nf 1 2 9\n"),
        ("x.ply", "ply\nformat binary_big_endian 1.0\nend_header\n"),
        ("m.stl", "solid"),
    ] {
        let p = dir.path(name);
        std::fs::write(&p, body).unwrap();
        let e = MeshScene::load(&p, false).expect_err(name).to_string();
        assert!(e.contains(name), "{e}");
    }
}

#[test]
fn a_ply_header_cannot_reserve_what_the_file_does_not_hold() {
    let dir = Scratch::new("ply-huge");
    for (name, format) in [("binary.ply", "binary_little_endian"), ("ascii.ply", "ascii")] {
        let p = dir.path(name);
        let header = format!(
            "ply\nformat {format} 1.0\nelement vertex 1099511627776\nproperty float x\nproperty float y\nproperty float z\n\
             element face 1099511627776\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n"
        );
        std::fs::write(&p, header).expect("write");
        let Err(e) = MeshScene::load(&p, false) else { panic!("a PLY promising 2^40 vertices in a few bytes loads") };
        let e = e.to_string();
        assert!(e.contains(name), "{e}");
    }
}
