//! The binaries end to end: happy paths, and every kind of bad input → exit code ≠ 0, an error
//! that names the file and the problem, no panic, no partial output.

use std::path::Path;
use std::process::Output;

use sgnn_runtime::scan::{DepthImage, ScanLayout};

use crate::readers::{demo_frames, write_fixture, write_raw_png};
use crate::support::{Scratch, assert_valid_gltf, run_infer, stderr, stdout};

pub fn ok(o: &Output) {
    assert!(o.status.success(), "exit {:?}\nstdout: {}\nstderr: {}", o.status.code(), stdout(o), stderr(o));
}

/// A failure: exit code ≠ 0, no panic, the error mentions every one of `needles`.
pub fn fails(o: &Output, needles: &[&str]) {
    let err = stderr(o);
    assert!(!o.status.success(), "succeeded but should fail; stdout: {}", stdout(o));
    assert_eq!(o.status.code(), Some(1), "exit code: {err}");
    assert!(!err.contains("panicked"), "panic: {err}");
    for n in needles {
        assert!(err.contains(n), "error does not mention {n:?}: {err}");
    }
}

pub fn s(p: &Path) -> &str {
    p.to_str().expect("utf-8 path")
}

#[test]
fn demo_fuse_mesh_info_round_trip() {
    let dir = Scratch::new("cli-demo");
    let (glb, scan, tsdf) = (dir.path("demo.glb"), dir.path("scan"), dir.path("demo.tsdf"));
    ok(&run_infer(&["demo", "-o", s(&glb), "--frames", "24", "--scan-dir", s(&scan), "--tsdf", s(&tsdf)]));
    assert_valid_gltf(&glb);
    assert_eq!(std::fs::read_dir(scan.join("depth")).expect("depth").count(), 24);

    // Fusing the written scan gives the volume the demo fused in memory (same frames, 1 mm depth
    // quantisation aside): compare voxel counts within 1 %.
    let fused = dir.path("fused.tsdf");
    let summary = dir.path("fuse.json");
    let o = run_infer(&["fuse", s(&scan), "-o", s(&fused), "--up", "0,0,1", "--summary-json", s(&summary)]);
    ok(&o);
    assert!(stdout(&o).contains("24 used"), "{}", stdout(&o));
    let j: serde_json::Value = serde_json::from_slice(&std::fs::read(&summary).expect("summary")).expect("json");
    assert_eq!(j["frames_used"], 24);
    assert_eq!(j["frames_skipped"], 0);
    let a = j["voxels"].as_f64().expect("voxels");
    let info = run_infer(&["info", s(&tsdf), "--json"]);
    ok(&info);
    let i: serde_json::Value = serde_json::from_slice(&info.stdout).expect("info json");
    let b = i["stats"]["fused_voxels"].as_f64().expect("fused voxels");
    assert!((a - b).abs() / b < 0.01, "{a} vs {b}");
    assert!((i["header"]["voxel_size_m"].as_f64().expect("voxel size") - 0.02).abs() < 1e-7);
    assert_eq!(i["header"]["up_vector_world"], serde_json::json!([0.0, 0.0, 1.0]));

    let text = run_infer(&["info", s(&fused)]);
    ok(&text);
    assert!(stdout(&text).contains("near surface"), "{}", stdout(&text));
    let scan_info = run_infer(&["info", s(&scan)]);
    ok(&scan_info);
    assert!(stdout(&scan_info).contains("sgnn"), "{}", stdout(&scan_info));

    // Subsets.
    let half = dir.path("half.tsdf");
    let o = run_infer(&["fuse", s(&scan), "-o", s(&half), "--frames", "every:2+1"]);
    ok(&o);
    assert!(stdout(&o).contains("12 used"), "{}", stdout(&o));

    // Mesh to GLB (validated) and PLY, with a summary.
    let (m_glb, m_ply, m_json) = (dir.path("m.glb"), dir.path("m.ply"), dir.path("mesh.json"));
    ok(&run_infer(&["mesh", s(&fused), "-o", s(&m_glb), "--color", "height", "--summary-json", s(&m_json)]));
    assert_valid_gltf(&m_glb);
    ok(&run_infer(&["mesh", s(&fused), "-o", s(&m_ply)]));
    let m: serde_json::Value = serde_json::from_slice(&std::fs::read(&m_json).expect("summary")).expect("json");
    assert!(m["triangles"].as_u64().expect("triangles") > 10_000, "{m}");
    assert!(std::fs::read(&m_ply).expect("ply").starts_with(b"ply\n"));
}

/// A scan fixture of 4 demo frames, in this project's layout.
fn fixture(dir: &Scratch, name: &str) -> std::path::PathBuf {
    let root = dir.path(name);
    write_fixture(&root, ScanLayout::Sgnn, &demo_frames(4));
    root
}

/// Runs `fuse` on `scan` into an output folder that must stay empty.
fn fuse_fails(dir: &Scratch, scan: &Path, extra: &[&str], needles: &[&str]) {
    let out = dir.path("out");
    std::fs::create_dir_all(&out).expect("out");
    let target = out.join("x.tsdf");
    let mut args = vec!["fuse", s(scan), "-o", s(&target)];
    args.extend_from_slice(extra);
    fails(&run_infer(&args), needles);
    let left: Vec<_> = std::fs::read_dir(&out).expect("out").flatten().map(|e| e.file_name()).collect();
    assert!(left.is_empty(), "output folder holds {left:?} after a failure");
}

#[test]
fn bad_scans_fail_cleanly_naming_the_file() {
    let dir = Scratch::new("cli-bad");

    let scan = fixture(&dir, "truncated-png");
    let png = scan.join("depth/000001.png");
    let bytes = std::fs::read(&png).expect("png");
    std::fs::write(&png, &bytes[..bytes.len() / 2]).expect("truncate");
    fuse_fails(&dir, &scan, &[], &["000001.png", "PNG"]);

    let scan = fixture(&dir, "nan-pose");
    std::fs::write(scan.join("pose/000002.txt"), "1 0 0 NaN\n0 1 0 0\n0 0 1 0\n0 0 0 1\n").expect("pose");
    fuse_fails(&dir, &scan, &[], &["000002.txt", "non-finite"]);

    let scan = fixture(&dir, "garbage-pose");
    std::fs::write(scan.join("pose/000000.txt"), "1 0 0 0\n0 1 0 zero\n").expect("pose");
    fuse_fails(&dir, &scan, &[], &["000000.txt", "not a number"]);

    let scan = fixture(&dir, "no-intrinsics");
    std::fs::remove_file(scan.join("camera.json")).expect("remove");
    fuse_fails(&dir, &scan, &["--layout", "sgnn"], &["camera.json", "intrinsics"]);

    let scan = dir.path("empty");
    std::fs::create_dir_all(&scan).expect("empty");
    fuse_fails(&dir, &scan, &[], &["empty", "not a scan folder"]);

    let scan = fixture(&dir, "tiny-depth");
    write_raw_png(&scan.join("depth/000000.png"), 1, 1, &[1000]);
    fuse_fails(&dir, &scan, &[], &["000000.png", "too small"]);

    let scan = fixture(&dir, "mismatched");
    DepthImage::empty(160, 120).write_png(&scan.join("depth/000003.png"), 1000.0).expect("png");
    fuse_fails(&dir, &scan, &[], &["000003.png", "160×120"]);

    let scan = fixture(&dir, "rgb-png");
    let file = std::fs::File::create(scan.join("depth/000001.png")).expect("png");
    let mut enc = png::Encoder::new(file, 4, 4);
    enc.set_color(png::ColorType::Rgb);
    enc.write_header().expect("hdr").write_image_data(&[0u8; 48]).expect("data");
    fuse_fails(&dir, &scan, &[], &["000001.png", "16-bit grayscale"]);

    let scan = fixture(&dir, "params");
    fuse_fails(&dir, &scan, &["--voxel-size", "0"], &["voxel size"]);
    fuse_fails(&dir, &scan, &["--voxel-size", "-0.02"], &["voxel size"]);
    fuse_fails(&dir, &scan, &["--trunc", "0"], &["truncation"]);
    fuse_fails(&dir, &scan, &["--frames", "every:0"], &["frame selection"]);
    fuse_fails(&dir, &scan, &["--up", "0,0,0"], &["up vector"]);
    let gravity = dir.path("gravity.txt");
    std::fs::write(&gravity, "0 1\n").expect("gravity");
    fuse_fails(&dir, &scan, &["--up", s(&gravity)], &["gravity.txt", "3 numbers"]);
    fuse_fails(&dir, &scan, &["--intrinsics", "1,2,3"], &["intrinsics"]);

    let missing = dir.path("no-such-scan");
    fuse_fails(&dir, &missing, &[], &["no-such-scan"]);
}

#[test]
fn bad_tsdf_and_outputs_fail_cleanly() {
    let dir = Scratch::new("cli-bad-tsdf");
    let scan = fixture(&dir, "scan");
    let good = dir.path("good.tsdf");
    ok(&run_infer(&["fuse", s(&scan), "-o", s(&good)]));
    let mut bytes = std::fs::read(&good).expect("tsdf");
    let n = bytes.len();
    bytes[n - 200] ^= 0x10;
    let bad = dir.path("corrupt.tsdf");
    std::fs::write(&bad, &bytes).expect("write");
    let out = dir.path("out");
    std::fs::create_dir_all(&out).expect("out");
    fails(&run_infer(&["mesh", s(&bad), "-o", s(&out.join("m.glb"))]), &["corrupt.tsdf", "checksum"]);
    fails(&run_infer(&["info", s(&bad)]), &["corrupt.tsdf", "checksum"]);
    std::fs::write(&bad, &bytes[..n / 2]).expect("write");
    fails(&run_infer(&["mesh", s(&bad), "-o", s(&out.join("m.glb"))]), &["corrupt.tsdf"]);
    std::fs::write(&bad, b"not a tsdf at all").expect("write");
    fails(&run_infer(&["mesh", s(&bad), "-o", s(&out.join("m.glb"))]), &["corrupt.tsdf", "magic"]);
    // Wrong output extension, missing output folder: refused before any work.
    fails(&run_infer(&["mesh", s(&good), "-o", s(&out.join("m.obj"))]), &["m.obj", ".glb"]);
    fails(&run_infer(&["fuse", s(&scan), "-o", s(&out.join("x.ply"))]), &["x.ply", ".tsdf"]);
    fails(&run_infer(&["mesh", s(&good), "-o", s(&dir.path("nowhere/m.glb"))]), &["nowhere"]);
    let left: Vec<_> = std::fs::read_dir(&out).expect("out").flatten().map(|e| e.file_name()).collect();
    assert!(left.is_empty(), "output folder holds {left:?}");
    // An existing output is not damaged by a failing run.
    let keep = out.join("keep.glb");
    std::fs::write(&keep, b"previous").expect("write");
    std::fs::write(&bad, &bytes).expect("write");
    fails(&run_infer(&["mesh", s(&bad), "-o", s(&keep)]), &["corrupt.tsdf"]);
    assert_eq!(std::fs::read(&keep).expect("keep"), b"previous");
}

#[test]
fn crafted_inputs_fail_before_taking_memory() {
    let dir = Scratch::new("cli-crafted");
    // A depth PNG whose header declares 60000×60000 pixels (its data is 2×2): refused from the
    // header, before a 7 GB buffer.
    let scan = fixture(&dir, "huge-png");
    let png = scan.join("depth/000001.png");
    write_raw_png(&png, 2, 2, &[1000; 4]);
    let mut bytes = std::fs::read(&png).expect("png");
    assert_eq!(&bytes[12..16], b"IHDR");
    bytes[16..20].copy_from_slice(&60000u32.to_be_bytes());
    bytes[20..24].copy_from_slice(&60000u32.to_be_bytes());
    let crc = crate::support::crc32(&bytes[12..29]);
    bytes[29..33].copy_from_slice(&crc.to_be_bytes());
    std::fs::write(&png, &bytes).expect("write");
    fuse_fails(&dir, &scan, &[], &["000001.png", "60000×60000", "pixels a depth frame may have"]);

    // A focal length of a hundredth of a pixel: every ray nearly parallel to the image plane.
    let scan = fixture(&dir, "tiny-focal");
    let cam = scan.join("camera.json");
    let mut k: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&cam).expect("camera")).expect("json");
    let key = ["fx", "fx_px", "focal_x"].into_iter().find(|f| k.get(*f).is_some()).expect("a focal-length field");
    k[key] = serde_json::json!(0.01);
    std::fs::write(&cam, k.to_string()).expect("write");
    fuse_fails(&dir, &scan, &[], &["camera.json", "off the optical axis"]);

    // A whole scan 3 km from its world origin: beyond the ±2¹⁷-voxel range at 2 cm (±2.6 km), an
    // error naming the frame rather than silently dropped blocks; inside it at 4 cm (±5.2 km).
    let mut frames = crate::readers::demo_frames(3);
    for (_, pose) in &mut frames {
        pose.0.translation.x += 3000.0;
    }
    let far_scan = dir.path("far-scan");
    write_fixture(&far_scan, ScanLayout::Sgnn, &frames);
    fuse_fails(&dir, &far_scan, &[], &["frame 000000", "coordinate range", "131072 voxels"]);
    ok(&run_infer(&["fuse", s(&far_scan), "-o", s(&dir.path("far4.tsdf")), "--voxel-size", "0.04"]));

    // A .tsdf whose surface is a chain of voxels 3 m apart (closer than the parts' gap, so one
    // part) over 100 000 voxels: the dense coarse grid over its box would take petabytes; refused
    // naming the box, and --max-memory bounds a normal scene too.
    let model = crate::support::root().join("models/default");
    let mut v = sgnn_runtime::fusion::TsdfVolume::new(
        sgnn_runtime::fusion::VoxelGrid { voxel_size: 0.04, alignment: sgnn_runtime::geometry::UpAlignment::NONE },
        3.0,
    );
    for k in 0..=1333 {
        v.set_fused([k * 75, k * 75, k * 75], if k % 2 == 0 { 0.5 } else { -0.5 }, 1.0).expect("in range");
    }
    let far = dir.path("far.tsdf");
    sgnn_runtime::tsdf::write_tsdf(&far, &v, serde_json::json!({})).expect("write");
    let out = dir.path("out");
    std::fs::create_dir_all(&out).expect("out");
    let glb = out.join("c.glb");
    fails(
        &run_infer(&["complete", s(&far), "-m", s(&model), "-o", s(&glb)]),
        &["dense coarse grid", "3999.0 × 3999.0", "memory budget", "--max-memory"],
    );
    let scan = fixture(&dir, "scan");
    fails(
        &run_infer(&["complete", s(&scan), "-m", s(&model), "-o", s(&glb), "--max-memory", "1K"]),
        &["memory budget of 1.0 KiB"],
    );
    // Fusion itself stays within the budget: the frame that would exceed it is named, nothing
    // is written (checked before its blocks are allocated).
    let tsdf = out.join("f.tsdf");
    fails(
        &run_infer(&["fuse", s(&scan), "-o", s(&tsdf), "--max-memory", "64K"]),
        &["frame", "memory budget of 64.0 KiB", "--frames"],
    );
    let o = run_infer(&["fuse", s(&scan), "-o", s(&tsdf), "--max-memory", "1G"]);
    assert!(o.status.success(), "{}", stderr(&o));
    std::fs::remove_file(&tsdf).expect("remove");
    // A malformed size is a usage error (clap's exit code 2), named.
    let o = run_infer(&["complete", s(&scan), "-m", s(&model), "-o", s(&glb), "--max-memory", "lots"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("--max-memory") && stderr(&o).contains("4G"), "{}", stderr(&o));
    let left: Vec<_> = std::fs::read_dir(&out).expect("out").flatten().map(|e| e.file_name()).collect();
    assert!(left.is_empty(), "output folder holds {left:?}");
}
