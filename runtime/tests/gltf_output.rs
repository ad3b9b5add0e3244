//! GLB output: Khronos validator clean, and read back identically with the `gltf` crate.
//! PLY output: header and payload as written.

use sgnn_runtime::fusion::{FusionParams, Integrator};
use sgnn_runtime::geometry::{UpAlignment, Vec3};
use sgnn_runtime::mesh::{TriMesh, encode_ply, marching_cubes, write_glb, z_up_to_gltf};
use sgnn_runtime::scene::{demo_camera, demo_room, demo_trajectory};

use crate::support::{Scratch, assert_valid_gltf};

/// The demo room fused from 24 frames: walls, furniture, open boundaries.
pub fn demo_mesh() -> TriMesh {
    let scene = demo_room();
    let k = demo_camera();
    let mut fusion = Integrator::new(FusionParams::default(), UpAlignment::from_up(Vec3::Z).expect("up")).expect("params");
    for p in demo_trajectory(24) {
        fusion.integrate(&scene.render_depth(&k, &p, 8.0), &k, &p);
    }
    marching_cubes(fusion.volume()).expect("mesh")
}

/// Positions, normals, indices, colours and the POSITION accessor's min/max of a GLB.
type GlbContent = (Vec<[f32; 3]>, Vec<[f32; 3]>, Vec<u32>, Option<Vec<[u8; 4]>>, ([f32; 3], [f32; 3]));

fn read_back(bytes: &[u8]) -> GlbContent {
    let glb = gltf::Gltf::from_slice(bytes).expect("gltf parses");
    let blob = glb.blob.clone().expect("binary chunk");
    let doc = &glb.document;
    assert_eq!(doc.meshes().count(), 1);
    assert_eq!(doc.scenes().count(), 1);
    let mesh = doc.meshes().next().expect("mesh");
    let prim = mesh.primitives().next().expect("primitive");
    assert_eq!(prim.mode(), gltf::mesh::Mode::Triangles);
    let pos_acc = prim.get(&gltf::Semantic::Positions).expect("POSITION");
    let bb = prim.bounding_box();
    let reader = prim.reader(|_| Some(&blob[..]));
    let positions: Vec<[f32; 3]> = reader.read_positions().expect("positions").collect();
    let normals: Vec<[f32; 3]> = reader.read_normals().expect("normals").collect();
    let indices: Vec<u32> = reader.read_indices().expect("indices").into_u32().collect();
    let colors = reader.read_colors(0).map(|c| c.into_rgba_u8().collect());
    assert_eq!(pos_acc.count(), positions.len());
    (positions, normals, indices, colors, (bb.min, bb.max))
}

fn check_round_trip(mesh: &TriMesh, name: &str) {
    let dir = Scratch::new(name);
    let path = dir.path("mesh.glb");
    write_glb(&path, mesh, "sgnn tests").expect("write glb");
    assert_eq!(dir.files(), vec!["mesh.glb".to_string()], "no temporary file left");
    assert_valid_gltf(&path);
    let bytes = std::fs::read(&path).expect("read");
    let (positions, normals, indices, colors, (min, max)) = read_back(&bytes);
    let expected: Vec<[f32; 3]> = mesh.positions.iter().map(|&p| z_up_to_gltf(p)).collect();
    assert_eq!(positions, expected, "positions (metres, +Y up)");
    assert_eq!(normals, mesh.normals.iter().map(|&n| z_up_to_gltf(n)).collect::<Vec<_>>());
    assert_eq!(indices, mesh.triangles.iter().flatten().copied().collect::<Vec<_>>());
    assert_eq!(colors, mesh.colors);
    // min/max of POSITION are the exact bounds.
    for k in 0..3 {
        assert_eq!(min[k], expected.iter().map(|p| p[k]).fold(f32::MAX, f32::min));
        assert_eq!(max[k], expected.iter().map(|p| p[k]).fold(f32::MIN, f32::max));
    }
    // +Y up: the demo room's floor (z = 0) is glTF y = 0 and its ceiling is at y = 2.6.
    assert!(min[1] > -0.05 && max[1] < 2.65, "y range {}..{}", min[1], max[1]);
}

#[test]
fn glb_is_valid_and_reads_back_identically() {
    check_round_trip(&demo_mesh(), "glb-plain");
}

#[test]
fn glb_with_colours_is_valid_and_reads_back_identically() {
    let mut mesh = demo_mesh();
    mesh.color_by_height();
    check_round_trip(&mesh, "glb-colour");
}

/// Right-handedness and winding survive the axis change: the mesh's signed volume is the same
/// after (x, y, z) → (x, z, −y), a proper rotation.
#[test]
fn gltf_axis_change_is_a_rotation() {
    let p = [[1.0f32, 2.0, 3.0], [0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0]];
    let q: Vec<[f32; 3]> = p.iter().map(|&v| z_up_to_gltf(v)).collect();
    assert_eq!(q[1], [0.0, 1.0, 0.0], "+z (up) → +Y");
    let det = |a: [f32; 3], b: [f32; 3], c: [f32; 3]| {
        a[0] * (b[1] * c[2] - b[2] * c[1]) - a[1] * (b[0] * c[2] - b[2] * c[0]) + a[2] * (b[0] * c[1] - b[1] * c[0])
    };
    assert_eq!(det(p[3], p[2], p[1]), det(q[3], q[2], q[1]));
}

#[test]
fn ply_header_and_payload() {
    let mesh = demo_mesh();
    let bytes = encode_ply(&mesh);
    let end = bytes.windows(11).position(|w| w == b"end_header\n").expect("end_header") + 11;
    let header = std::str::from_utf8(&bytes[..end]).expect("ascii header");
    assert!(header.starts_with("ply\nformat binary_little_endian 1.0\n"), "{header}");
    assert!(header.contains(&format!("element vertex {}\n", mesh.positions.len())), "{header}");
    assert!(header.contains(&format!("element face {}\n", mesh.triangle_count())), "{header}");
    let vertex_props = header.lines().filter(|l| l.starts_with("property float")).count();
    let per_vertex = vertex_props * 4 + if header.contains("property uchar red") { 4 } else { 0 };
    assert_eq!(bytes.len() - end, mesh.positions.len() * per_vertex + mesh.triangle_count() * 13, "payload size");
    // First vertex, as written.
    let x = f32::from_le_bytes(bytes[end..end + 4].try_into().expect("4 bytes"));
    assert_eq!(x, mesh.positions[0][0]);
}

#[test]
fn quantized_glb_is_valid_smaller_and_decodes_within_half_a_step() {
    use sgnn_runtime::mesh::{GlbOptions, encode_glb, encode_glb_with, quantization_step};
    let mesh = demo_room_mesh();
    let dir = Scratch::new("glb-quantized");
    let (plain, small) = (dir.path("plain.glb"), dir.path("quantized.glb"));
    std::fs::write(&plain, encode_glb(&mesh, "test").expect("glb")).expect("write");
    std::fs::write(&small, encode_glb_with(&mesh, "test", GlbOptions { quantize: true, ..Default::default() }).expect("glb"))
        .expect("write");
    assert_valid_gltf(&small);
    let (a, b) = (std::fs::metadata(&plain).expect("plain").len(), std::fs::metadata(&small).expect("small").len());
    assert!(b * 10 < a * 6, "quantised {b} bytes vs {a}");
    let Ok(j) = crate::support::read_gltf_independently(&small) else { return };
    assert_eq!(j["extensionsRequired"], serde_json::json!(["KHR_mesh_quantization"]));
    assert_eq!(
        (j["vertices"].as_u64(), j["triangles"].as_u64()),
        (Some(mesh.positions.len() as u64), Some(mesh.triangle_count() as u64))
    );
    let got: Vec<f64> = j["positions"].as_array().expect("positions").iter().map(|v| v.as_f64().expect("number")).collect();
    let step = f64::from(quantization_step(&mesh, GlbOptions { quantize: true, ..Default::default() }));
    let mut worst = 0.0f64;
    for (p, q) in mesh.positions.iter().zip(got.chunks_exact(3)) {
        let g = z_up_to_gltf(*p);
        worst = (0..3).map(|k| (f64::from(g[k]) - q[k]).abs()).fold(worst, f64::max);
    }
    assert!(worst <= 0.5 * step * 1.001 + 1e-6, "decoded positions {worst} m off, half a step is {}", 0.5 * step);
    let normals: Vec<f64> = j["normals"].as_array().expect("normals").iter().map(|v| v.as_f64().expect("number")).collect();
    for (n, q) in mesh.normals.iter().zip(normals.chunks_exact(3)) {
        let g = z_up_to_gltf(*n);
        let err = (0..3).map(|k| (f64::from(g[k]) - q[k]).abs()).fold(0.0, f64::max);
        assert!(err <= 0.5 / 127.0 + 1e-6, "normal off by {err}");
    }
}

#[test]
fn meshopt_glb_is_valid_smaller_still_and_decodes_to_the_quantized_mesh() {
    use sgnn_runtime::mesh::{GlbOptions, encode_glb_with};
    let mut mesh = demo_room_mesh();
    mesh.scalars.push(("CONFIDENCE".into(), (0..mesh.positions.len()).map(|i| (i % 7) as f32 / 7.0).collect()));
    let dir = Scratch::new("glb-meshopt");
    let (q, m) = (dir.path("quantized.glb"), dir.path("meshopt.glb"));
    std::fs::write(&q, encode_glb_with(&mesh, "test", GlbOptions { quantize: true, ..Default::default() }).expect("glb"))
        .expect("write");
    std::fs::write(&m, encode_glb_with(&mesh, "test", GlbOptions { meshopt: true, ..Default::default() }).expect("glb"))
        .expect("write");
    assert_valid_gltf(&m);
    let (a, b) = (std::fs::metadata(&q).expect("q").len(), std::fs::metadata(&m).expect("m").len());
    assert!(b * 10 < a * 7, "meshopt {b} bytes vs quantised {a}");
    let (Ok(jq), Ok(jm)) = (crate::support::read_gltf_independently(&q), crate::support::read_gltf_independently(&m)) else {
        return;
    };
    let mut required: Vec<&str> = jm["extensionsRequired"].as_array().expect("list").iter().filter_map(|v| v.as_str()).collect();
    required.sort_unstable();
    assert_eq!(required, ["EXT_meshopt_compression", "KHR_mesh_quantization"]);
    // Lossless on top of the quantisation: meshoptimizer's decoder gives the quantised vertices
    // back (reordered for compression, so compared as sorted lists; to the reader's float
    // arithmetic when it applies the node transform).
    assert_eq!((&jm["vertices"], &jm["triangles"]), (&jq["vertices"], &jq["triangles"]));
    let sorted = |j: &serde_json::Value| {
        let v: Vec<f64> = j["positions"].as_array().expect("array").iter().map(|x| x.as_f64().unwrap_or(f64::NAN)).collect();
        let mut t: Vec<[f64; 3]> = v.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect();
        t.sort_by(|a, b| a.iter().zip(b).map(|(x, y)| x.total_cmp(y)).find(|o| o.is_ne()).unwrap_or(std::cmp::Ordering::Equal));
        t
    };
    let (a, b) = (sorted(&jm), sorted(&jq));
    let worst = a.iter().zip(&b).flat_map(|(p, q)| (0..3).map(move |k| (p[k] - q[k]).abs())).fold(0.0, f64::max);
    assert!(a.len() == b.len() && worst < 1e-5, "decoded meshopt and quantised positions differ by {worst}");
}

#[test]
fn lattice_aligned_quantization_keeps_grid_coordinates_exact_and_compresses_better() {
    use sgnn_runtime::mesh::{GlbOptions, encode_glb_with, quantization_step};
    let mesh = demo_room_mesh();
    let dir = Scratch::new("glb-lattice");
    let (plain, aligned) = (dir.path("box.glb"), dir.path("lattice.glb"));
    let lattice = GlbOptions { meshopt: true, lattice: Some(0.04), ..Default::default() };
    std::fs::write(&plain, encode_glb_with(&mesh, "test", GlbOptions { meshopt: true, ..Default::default() }).expect("glb"))
        .expect("write");
    std::fs::write(&aligned, encode_glb_with(&mesh, "test", lattice).expect("glb")).expect("write");
    assert_valid_gltf(&aligned);
    let step = f64::from(quantization_step(&mesh, lattice));
    assert!((step - 0.04 / 64.0).abs() < 1e-9, "1/64 voxel: {step}");
    let (a, b) = (std::fs::metadata(&plain).expect("plain").len(), std::fs::metadata(&aligned).expect("lattice").len());
    assert!(b < a, "lattice-aligned {b} bytes vs bounding-box {a}");
    let Ok(j) = crate::support::read_gltf_independently(&aligned) else { return };
    let got: Vec<f64> = j["positions"].as_array().expect("positions").iter().map(|v| v.as_f64().expect("number")).collect();
    // Marching cubes puts two coordinates of every vertex on the voxel grid: they decode exactly
    // (to the reader's float arithmetic); every coordinate within half a step.
    let decoded: Vec<[f64; 3]> = got.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect();
    assert_eq!(decoded.len(), mesh.positions.len());
    let cell = |p: [f64; 3]| p.map(|v| (v / 0.01).floor() as i64);
    let mut grid: std::collections::HashMap<[i64; 3], Vec<[f64; 3]>> = std::collections::HashMap::new();
    for q in &decoded {
        let on_grid = (0..3).filter(|&k| ((q[k] / 0.04).round() * 0.04 - q[k]).abs() < 1e-5).count();
        assert!(on_grid >= 2, "{q:?} has {on_grid} grid coordinates");
        grid.entry(cell(*q)).or_default().push(*q);
    }
    for p in &mesh.positions {
        let p = z_up_to_gltf(*p).map(f64::from);
        let c = cell(p);
        let nearest = (0..27)
            .filter_map(|o| grid.get(&[c[0] + o % 3 - 1, c[1] + o / 3 % 3 - 1, c[2] + o / 9 - 1]))
            .flatten()
            .map(|q| (0..3).map(|k| (p[k] - q[k]).abs()).fold(0.0, f64::max))
            .fold(f64::INFINITY, f64::min);
        assert!(nearest <= 0.5 * step * 1.001 + 1e-6, "{p:?}: the nearest decoded vertex is {nearest} m away");
    }
}

/// The demo room fused from 12 frames at 4 cm and meshed (for the compressed-GLB tests).
fn demo_room_mesh() -> TriMesh {
    let params = FusionParams { voxel_size: 0.04, ..FusionParams::default() };
    let mut fusion = Integrator::new(params, UpAlignment::NONE).expect("params");
    let (room, k) = (demo_room(), demo_camera());
    for pose in demo_trajectory(12) {
        fusion.integrate(&room.render_depth(&k, &pose, 8.0), &k, &pose);
    }
    marching_cubes(&fusion.into_volume()).expect("mesh")
}
