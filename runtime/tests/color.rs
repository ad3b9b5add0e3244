//! Colour end to end against exact ground truth: the demo room's per-primitive albedo rendered
//! into colour frames (by a colour camera with its own resolution and an offset from the depth
//! camera), written in every layout, read back, fused, meshed and compared with the albedo of the
//! surface each vertex lies on. Also the readers against Pillow's decoding, `.tsdf` version 2, and
//! the CLI.

use sgnn_runtime::fusion::{FusionParams, Integrator, fuse_scan};
use sgnn_runtime::geometry::{CameraToWorld, ColorCamera, PinholeIntrinsics, Rigid3, UpAlignment, Vec3};
use sgnn_runtime::mesh::marching_cubes;
use sgnn_runtime::scan::{ColorImage, FrameSelection, Scan, ScanError, ScanLayout, ScanOptions, ScanWriter, srgb_to_linear};
use sgnn_runtime::scene::{AnalyticScene, demo_camera, demo_room, demo_trajectory};
use sgnn_runtime::tsdf::{decode_tsdf, encode_tsdf};

use crate::cli::{fails, ok, s};
use crate::support::{Scratch, assert_valid_gltf, root, run_infer};

/// A colour camera like a Kinect's or ScanNet's: a different resolution and focal length from
/// the depth camera's, 2.5 cm to its side.
fn offset_color_camera() -> ColorCamera {
    let intrinsics = PinholeIntrinsics { width: 400, height: 300, fx: 330.0, fy: 331.0, cx: 201.0, cy: 148.5 };
    let depth_to_color = Rigid3 { translation: Vec3::new(-0.025, 0.0, 0.0), ..Rigid3::IDENTITY };
    ColorCamera { intrinsics, depth_to_color }
}

/// The colour camera's pose for a depth camera at `pose`: colour-to-world = depth-to-world · colour-to-depth.
fn color_pose(pose: &CameraToWorld, camera: &ColorCamera) -> CameraToWorld {
    CameraToWorld(pose.0.compose(&camera.depth_to_color.inverse()))
}

/// Frames of the demo room: depth from the depth camera, colour from `camera`.
fn rgbd_frames(
    scene: &AnalyticScene,
    camera: &ColorCamera,
    n: usize,
) -> Vec<(sgnn_runtime::scan::DepthImage, ColorImage, CameraToWorld)> {
    let k = demo_camera();
    demo_trajectory(n)
        .into_iter()
        .map(|p| (scene.render_depth(&k, &p, 8.0), scene.render_color(&camera.intrinsics, &color_pose(&p, camera), 8.0), p))
        .collect()
}

/// Mean absolute error (linear RGB, averaged over channels) between each vertex's colour and
/// the albedo of the shape nearest to it; and the share of vertices off by more than 0.1.
fn albedo_error(scene: &AnalyticScene, mesh: &sgnn_runtime::mesh::TriMesh) -> (f64, f64) {
    let colors = mesh.colors.as_ref().expect("the mesh has colours");
    let (mut sum, mut bad) = (0.0, 0usize);
    for (p, c) in mesh.positions.iter().zip(colors) {
        let i = scene.nearest_shape(Vec3::new(p[0] as f64, p[1] as f64, p[2] as f64)).expect("a shape");
        let truth = scene.albedo_of(i);
        let e: f64 = (0..3).map(|k| (f64::from(c[k]) / 255.0 - f64::from(truth[k])).abs()).sum::<f64>() / 3.0;
        sum += e;
        bad += usize::from(e > 0.1);
    }
    (sum / colors.len() as f64, bad as f64 / colors.len() as f64)
}

#[test]
fn fused_colour_matches_the_albedo_in_every_layout() {
    let scene = demo_room();
    let offset = offset_color_camera();
    let k = demo_camera();
    let registered = ColorCamera::registered(&k, 480, 360);
    let dir = Scratch::new("color-layouts");
    for layout in ScanLayout::ALL {
        // 7-Scenes stores no colour calibration: its colour camera is the depth camera, scaled.
        let camera = if layout == ScanLayout::SevenScenes { registered } else { offset };
        let frames = rgbd_frames(&scene, &camera, 16);
        let root = dir.path(layout.name());
        let mut w = ScanWriter::create_rgbd(&root, layout, k, Some(camera)).expect("create");
        for (depth, color, pose) in &frames {
            w.push_rgbd(depth, Some(color), pose).expect("push");
        }
        w.finish().expect("finish");

        let scan = Scan::open(&root, &ScanOptions::default()).expect("open");
        let got = scan.color.expect("the scan has a colour camera");
        let (a, b) = (got.intrinsics, camera.intrinsics);
        assert_eq!((a.width, a.height), (b.width, b.height), "{layout}");
        for (x, y) in [(a.fx, b.fx), (a.fy, b.fy), (a.cx, b.cx), (a.cy, b.cy)] {
            assert!((x - y).abs() < 1e-9, "{layout}: colour intrinsics {a:?} vs {b:?}");
        }
        let (ma, mb) = (got.depth_to_color.to_matrix(), camera.depth_to_color.to_matrix());
        assert!(ma.iter().flatten().zip(mb.iter().flatten()).all(|(x, y)| (x - y).abs() < 1e-8), "{layout}: extrinsic");
        assert!(scan.frames.iter().all(|f| f.color_path.is_some()), "{layout}: every frame has its colour image");
        let back = scan.load_color(&scan.frames[3]).expect("load").expect("colour");
        assert_eq!(back, frames[3].1, "{layout}: colour PNG round trip");

        let (volume, report) =
            fuse_scan(&scan, &FrameSelection::All, FusionParams::default(), UpAlignment::NONE, &indicatif::ProgressBar::hidden())
                .expect("fuse");
        assert_eq!(report.frames_with_color, frames.len(), "{layout}");
        let mesh = marching_cubes(&volume).expect("mesh");
        let (mean, bad) = albedo_error(&scene, &mesh);
        eprintln!("{layout}: mean colour error {mean:.4}, share off by > 0.1 {bad:.4}, {} vertices", mesh.positions.len());
        // The goal: mean colour error of observed vertices ≤ 3 % (linear RGB).
        assert!(mean <= 0.03, "{layout}: mean colour error {mean:.4} (share off by > 0.1: {bad:.4})");
        assert!(bad <= 0.05, "{layout}: {bad:.4} of the vertices off by more than 0.1");
    }
}

#[test]
fn ignoring_the_colour_cameras_offset_and_intrinsics_is_measurably_wrong() {
    // The same frames fused as if the colour camera were the depth camera scaled: the error the
    // calibration removes must be visible, or the test above could not fail.
    let scene = demo_room();
    let offset = offset_color_camera();
    let frames = rgbd_frames(&scene, &offset, 16);
    let k = demo_camera();
    let wrong = ColorCamera::registered(&k, offset.intrinsics.width, offset.intrinsics.height);
    let mut errors = Vec::new();
    for camera in [offset, wrong] {
        let mut integrator = Integrator::new(FusionParams::default(), UpAlignment::NONE).expect("params");
        for (depth, color, pose) in &frames {
            integrator.integrate_rgbd(depth, Some((color, &camera)), &k, pose);
        }
        let mesh = marching_cubes(integrator.volume()).expect("mesh");
        errors.push(albedo_error(&scene, &mesh));
    }
    eprintln!("calibrated colour camera {:?}, calibration ignored {:?} (mean error, share > 0.1)", errors[0], errors[1]);
    assert!(errors[1].1 > 2.0 * errors[0].1 + 0.01, "calibrated {:?} vs ignored {:?}", errors[0], errors[1]);
}

#[test]
fn completed_surface_takes_the_nearest_colour_along_the_surface() {
    // A floor (red) and, over it, a blue table top; the floor under the table is never seen, and
    // filled by the completion's distances without colour. The filled floor must be red, not blue.
    let mut volume = sgnn_runtime::fusion::TsdfVolume::new(
        sgnn_runtime::fusion::VoxelGrid { voxel_size: 0.05, alignment: UpAlignment::NONE },
        3.0,
    );
    let red = [0.8, 0.1, 0.1];
    for x in -20..20 {
        for y in -20..20 {
            let under = (-10..10).contains(&x) && (-10..10).contains(&y);
            for z in -2..=2 {
                volume.set_fused([x, y, z], z as f32 - 0.3, 1.0).expect("in range");
                if !under {
                    volume.set_color([x, y, z], red, 1.0).expect("in range");
                }
            }
            if under {
                // The table top, 8 voxels up: nearer in space to the middle of the hidden floor
                // than the floor's seen part (10 voxels away), but not along the surface.
                for z in 6..=10 {
                    volume.set_fused([x, y, z], z as f32 - 8.3, 1.0).expect("in range");
                    volume.set_color([x, y, z], [0.1, 0.1, 0.8], 1.0).expect("in range");
                }
            }
        }
    }
    let mesh = marching_cubes(&volume).expect("mesh");
    let colors = mesh.colors.as_ref().expect("colours");
    let mut floor_under_table = 0;
    for (p, c) in mesh.positions.iter().zip(colors) {
        let (x, y, z) = (p[0] / 0.05, p[1] / 0.05, p[2] / 0.05);
        if z < 2.0 && x.abs() < 8.0 && y.abs() < 8.0 {
            floor_under_table += 1;
            assert!(c[0] > 150 && c[2] < 60, "floor vertex under the table at {p:?} coloured {c:?}");
        }
    }
    assert!(floor_under_table > 50, "{floor_under_table} floor vertices under the table");
}

#[test]
fn tsdf_version_2_keeps_colour_and_version_1_stays_readable() {
    let scene = demo_room();
    let camera = ColorCamera::registered(&demo_camera(), 320, 240);
    let frames = rgbd_frames(&scene, &camera, 6);
    let mut integrator =
        Integrator::new(FusionParams { voxel_size: 0.04, ..FusionParams::default() }, UpAlignment::NONE).expect("params");
    for (depth, color, pose) in &frames {
        integrator.integrate_rgbd(depth, Some((color, &camera)), &demo_camera(), pose);
    }
    let volume = integrator.into_volume();
    assert!(volume.has_color());
    let bytes = encode_tsdf(&volume, serde_json::Value::Null);
    assert_eq!(u32::from_le_bytes(bytes[8..12].try_into().expect("4 bytes")), 2);
    let back = decode_tsdf(&bytes).expect("decode").volume;
    for v in volume.observed_voxels() {
        assert_eq!(back.color(v), volume.color(v), "voxel {v:?}");
        assert_eq!(back.get(v), volume.get(v));
    }
    let mut plain = volume.clone();
    plain.clear_colors();
    let bytes = encode_tsdf(&plain, serde_json::Value::Null);
    assert_eq!(u32::from_le_bytes(bytes[8..12].try_into().expect("4 bytes")), 1, "no colour: version 1");
    assert!(!decode_tsdf(&bytes).expect("decode").volume.has_color());
}

#[test]
fn jpeg_decoding_matches_pillow() {
    let dir = root().join("runtime/tests/golden/color");
    let expected: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.join("expected.json")).expect("expected.json")).expect("json");
    for (name, max_diff) in [("pattern444.jpg", 3), ("pattern420.jpg", 12)] {
        let im = ColorImage::read(&dir.join(name)).expect("decode");
        assert_eq!((im.width, im.height), (40, 24));
        let want = expected["files"][name].as_array().expect("pixels");
        let (mut worst, mut sum) = (0i32, 0i64);
        for (got, want) in im.rgb.iter().zip(want) {
            for k in 0..3 {
                let d = (i32::from(got[k]) - want[k].as_i64().expect("int") as i32).abs();
                worst = worst.max(d);
                sum += i64::from(d);
            }
        }
        let mean = sum as f64 / (3.0 * im.rgb.len() as f64);
        assert!(worst <= max_diff && mean <= 1.5, "{name}: worst {worst}, mean {mean:.2} levels from Pillow");
    }
}

#[test]
fn png_variants_decode_to_the_same_colours() {
    let dir = Scratch::new("color-png");
    let (w, h) = (5u32, 3u32);
    let rgb: Vec<[u8; 3]> = (0..w * h).map(|i| [(i * 17) as u8, (255 - i * 13) as u8, (i * 5 + 40) as u8]).collect();
    let write = |name: &str, color: png::ColorType, depth: png::BitDepth, data: Vec<u8>, palette: Option<Vec<u8>>| {
        let path = dir.path(name);
        let file = std::fs::File::create(&path).expect("create");
        let mut enc = png::Encoder::new(std::io::BufWriter::new(file), w, h);
        enc.set_color(color);
        enc.set_depth(depth);
        if let Some(p) = palette {
            enc.set_palette(p);
        }
        let mut writer = enc.write_header().expect("header");
        writer.write_image_data(&data).expect("data");
        writer.finish().expect("finish");
        path
    };
    let eight = write("rgb8.png", png::ColorType::Rgb, png::BitDepth::Eight, rgb.iter().flatten().copied().collect(), None);
    let rgba16: Vec<u8> = rgb
        .iter()
        .flat_map(|c| [c[0], c[1], c[2], 255].map(|v| u16::from(v) * 257).into_iter().flat_map(u16::to_be_bytes))
        .collect();
    let sixteen = write("rgba16.png", png::ColorType::Rgba, png::BitDepth::Sixteen, rgba16, None);
    let palette = write(
        "palette.png",
        png::ColorType::Indexed,
        png::BitDepth::Eight,
        (0..w * h).map(|i| i as u8).collect(),
        Some(rgb.iter().flatten().copied().collect()),
    );
    for p in [&eight, &sixteen, &palette] {
        let im = ColorImage::read(p).expect("decode");
        assert_eq!(im.rgb, rgb, "{}", p.display());
    }
    let gray =
        write("gray.png", png::ColorType::Grayscale, png::BitDepth::Eight, (0..w * h).map(|i| i as u8 * 10).collect(), None);
    let im = ColorImage::read(&gray).expect("gray");
    assert_eq!(im.rgb[4], [40, 40, 40]);
    assert!((im.linear(4, 0)[0] - srgb_to_linear(40.0 / 255.0)).abs() < 1e-7);
}

#[test]
fn bad_colour_files_are_named() {
    let scene = demo_room();
    let camera = ColorCamera::registered(&demo_camera(), 320, 240);
    let frames = rgbd_frames(&scene, &camera, 3);
    let dir = Scratch::new("color-bad");
    let root = dir.path("scan");
    let mut w = ScanWriter::create_rgbd(&root, ScanLayout::Sgnn, demo_camera(), Some(camera)).expect("create");
    for (depth, color, pose) in &frames {
        w.push_rgbd(depth, Some(color), pose).expect("push");
    }
    w.finish().expect("finish");
    // A truncated JPEG, a PNG of the wrong size, and a PNG whose header declares 2³⁰ × 2³⁰ pixels.
    std::fs::remove_file(root.join("color/000001.png")).expect("rm");
    std::fs::write(root.join("color/000001.jpg"), [0xFF, 0xD8, 0xFF, 0xE0, 0, 16]).expect("write");
    ColorImage::black(100, 80).write_png(&root.join("color/000002.png")).expect("write");
    let scan = Scan::open(&root, &ScanOptions::default()).expect("open");
    let e = scan.load_color(&scan.frames[1]).expect_err("truncated");
    assert!(matches!(e, ScanError::Color(_)) && e.to_string().contains("000001.jpg"), "{e}");
    let e = scan.load_color(&scan.frames[2]).expect_err("size");
    assert!(e.to_string().contains("000002.png") && e.to_string().contains("100×80"), "{e}");
    let mut huge = std::fs::read(root.join("color/000000.png")).expect("read");
    huge[16..20].copy_from_slice(&(1u32 << 30).to_be_bytes());
    huge[20..24].copy_from_slice(&(1u32 << 30).to_be_bytes());
    crate::support::fix_png_crcs(&mut huge);
    let p = dir.path("huge.png");
    std::fs::write(&p, &huge).expect("write");
    let e = ColorImage::read(&p).expect_err("huge");
    // Refused before the pixels are allocated (by our limit or the PNG decoder's own).
    assert!(e.to_string().contains("huge.png") && (e.to_string().contains("pixels") || e.to_string().contains("limits")), "{e}");
    let e = ColorImage::read(&dir.path("frame.bmp")).expect_err("extension");
    assert!(e.to_string().contains(".png, .jpg or .jpeg"), "{e}");
}

#[test]
fn the_cli_fuses_colour_by_default_and_says_so() {
    let dir = Scratch::new("color-cli");
    let (scan, tsdf, glb) = (dir.path("scan"), dir.path("room.tsdf"), dir.path("room.glb"));
    ok(&run_infer(&["demo", "-o", s(&dir.path("demo.glb")), "--frames", "12", "--scan-dir", s(&scan)]));
    assert!(scan.join("color/000000.png").exists());
    let o = run_infer(&["fuse", s(&scan), "-o", s(&tsdf), "--voxel-size", "0.04"]);
    ok(&o);
    let out = crate::support::stdout(&o);
    assert!(out.contains("12 of 12 frames fused"), "{out}");
    ok(&run_infer(&["mesh", s(&tsdf), "-o", s(&glb), "--compress", "meshopt"]));
    assert_valid_gltf(&glb);
    // The mean vertex colour as glTF-Transform decodes it equals the marching-cubes mesh's.
    let mesh = marching_cubes(&sgnn_runtime::tsdf::read_tsdf(&tsdf).expect("read").volume).expect("mesh");
    let colors = mesh.colors.as_ref().expect("colours");
    let mean: Vec<f64> =
        (0..3).map(|k| colors.iter().map(|c| f64::from(c[k]) / 255.0).sum::<f64>() / colors.len() as f64).collect();
    if let Ok(gltf) = crate::support::read_gltf_independently(&glb) {
        let got: Vec<f64> = gltf["colors"].as_array().expect("colors").iter().map(|v| v.as_f64().expect("number")).collect();
        assert_eq!(got.len(), 3 * colors.len(), "one COLOR_0 per vertex");
        for (k, want) in mean.iter().enumerate() {
            let m = got.iter().skip(k).step_by(3).sum::<f64>() / colors.len() as f64;
            assert!((m - want).abs() < 1e-3, "channel {k}: {m} vs {want}");
        }
    }
    // Without colour: `--no-color`, then `--color rgb` is refused with the reason.
    let plain = dir.path("plain.tsdf");
    ok(&run_infer(&["fuse", s(&scan), "-o", s(&plain), "--voxel-size", "0.04", "--no-color"]));
    fails(&run_infer(&["mesh", s(&plain), "-o", s(&dir.path("plain.glb")), "--color", "rgb"]), &["no colour", "--color height"]);
    assert!(!dir.path("plain.glb").exists());
}

/// The float `_NAME` attribute and the COLOR_0 of an uncompressed GLB's primitive.
fn glb_colors_and_scalar(path: &std::path::Path, name: &str) -> (Vec<[u8; 4]>, Vec<f32>) {
    let glb = gltf::Gltf::from_slice(&std::fs::read(path).expect("read")).expect("parse");
    let blob = glb.blob.clone().expect("binary chunk");
    let prim = glb.document.meshes().next().expect("mesh").primitives().next().expect("primitive");
    let colors: Vec<[u8; 4]> = prim.reader(|_| Some(&blob[..])).read_colors(0).expect("COLOR_0").into_rgba_u8().collect();
    let accessor =
        prim.attributes().find(|(s, _)| s.to_string() == format!("_{name}")).map(|(_, a)| a).unwrap_or_else(|| panic!("_{name}"));
    let view = accessor.view().expect("buffer view");
    let start = view.offset() + accessor.offset();
    let values =
        blob[start..start + 4 * accessor.count()].chunks_exact(4).map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]])).collect();
    (colors, values)
}

#[test]
fn flat_completed_colour_marks_exactly_the_completed_vertices() {
    let dir = Scratch::new("color-flat");
    let (scan, glb) = (dir.path("scan"), dir.path("done.glb"));
    ok(&run_infer(&["demo", "-o", s(&dir.path("demo.glb")), "--frames", "16", "--scan-dir", s(&scan)]));
    let model = root().join("models/default");
    ok(&run_infer(&[
        "complete",
        s(&scan),
        "-m",
        s(&model),
        "-o",
        s(&glb),
        "--attributes",
        "--completed-color",
        "flat",
        "--voxel-size",
        "0.04",
    ]));
    assert_valid_gltf(&glb);
    let (colors, observed) = glb_colors_and_scalar(&glb, "OBSERVED");
    assert_eq!(colors.len(), observed.len());
    let flat = sgnn_runtime::mesh::to_rgba8(sgnn_runtime::mesh::FLAT_COLOR);
    let completed = observed.iter().filter(|&&o| o < 1.0).count();
    assert!(completed > 100, "{completed} completed vertices");
    for (c, o) in colors.iter().zip(&observed) {
        if *o < 1.0 {
            assert_eq!(*c, flat);
        }
    }
    // Observed vertices keep the scan's colours: the demo room's walls, not the flat grey.
    let observed_flat = colors.iter().zip(&observed).filter(|(c, o)| **o >= 1.0 && **c == flat).count();
    assert!(observed_flat * 100 < observed.len(), "{observed_flat} observed vertices are flat grey");
}
