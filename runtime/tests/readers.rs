//! Every scan layout on fixtures written by the test: detection, frames, poses, depth, intrinsics.

use sgnn_runtime::fusion::{FusionParams, fuse_scan};
use sgnn_runtime::geometry::{CameraToWorld, UpAlignment};
use sgnn_runtime::scan::{DepthImage, FrameSelection, Scan, ScanLayout, ScanOptions, ScanWriter};
use sgnn_runtime::scene::{demo_camera, demo_room, demo_trajectory};

use crate::support::Scratch;

/// A few frames of the demo room.
pub fn demo_frames(n: usize) -> Vec<(DepthImage, CameraToWorld)> {
    let scene = demo_room();
    let k = demo_camera();
    demo_trajectory(n).into_iter().map(|p| (scene.render_depth(&k, &p, 8.0), p)).collect()
}

/// Writes `frames` as a scan of `layout` under `dir`.
pub fn write_fixture(dir: &std::path::Path, layout: ScanLayout, frames: &[(DepthImage, CameraToWorld)]) {
    let mut w = ScanWriter::create(dir, layout, demo_camera()).expect("create scan");
    for (image, pose) in frames {
        w.push(image, pose).expect("push frame");
    }
    w.finish().expect("finish scan");
}

fn max_pose_difference(a: &CameraToWorld, b: &CameraToWorld) -> f64 {
    let (ma, mb) = (a.0.to_matrix(), b.0.to_matrix());
    ma.iter().flatten().zip(mb.iter().flatten()).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max)
}

#[test]
fn every_layout_reads_back_what_was_written() {
    let frames = demo_frames(6);
    let k = demo_camera();
    let dir = Scratch::new("readers");
    let mut volumes = Vec::new();
    for layout in ScanLayout::ALL {
        let root = dir.path(layout.name());
        write_fixture(&root, layout, &frames);
        assert_eq!(ScanLayout::detect(&root), Some(layout), "{layout} detected");
        let scan = Scan::open(&root, &ScanOptions::default()).expect("open");
        assert_eq!(scan.layout, layout);
        assert_eq!(scan.frames.len(), frames.len(), "{layout}");
        assert!(scan.skipped.is_empty(), "{layout}: {:?}", scan.skipped);
        assert_eq!((scan.intrinsics.width, scan.intrinsics.height), (k.width, k.height), "{layout}");
        assert_eq!([scan.intrinsics.fx, scan.intrinsics.fy, scan.intrinsics.cx, scan.intrinsics.cy], [k.fx, k.fy, k.cx, k.cy]);
        // Depth quantisation: 1 mm, TUM 0.2 mm.
        let step = if layout == ScanLayout::Tum { 1.0 / 5000.0 } else { 1.0 / 1000.0 };
        for (f, (image, pose)) in scan.frames.iter().zip(&frames) {
            // TUM stores quaternions with 9 digits and positions with 6.
            assert!(max_pose_difference(&f.pose, pose) < 2e-6, "{layout} {}: pose", f.name);
            let back = scan.load_depth(f).expect("depth");
            for (a, b) in back.depth.iter().zip(&image.depth) {
                assert!((a - b).abs() <= step * 0.5 + 1e-6 || (*b >= 65.535 && *a == 0.0), "{layout}: {a} vs {b}");
            }
        }
        let (volume, report) =
            fuse_scan(&scan, &FrameSelection::All, FusionParams::default(), UpAlignment::NONE, &indicatif::ProgressBar::hidden())
                .expect("fuse");
        assert_eq!(report.frames_used, frames.len());
        volumes.push((layout, volume));
    }
    // Same frames, same millimetre depth → the same fused volume (TUM's depth is finer).
    let reference = volumes.iter().find(|(l, _)| *l == ScanLayout::Sgnn).map(|(_, v)| v.stats()).expect("sgnn");
    for (layout, v) in &volumes {
        if *layout != ScanLayout::Tum {
            assert_eq!(v.stats(), reference, "{layout}");
        }
    }
}

/// ScanNet marks lost tracking with `-inf` poses: those frames are skipped and counted.
#[test]
fn scannet_invalid_poses_are_skipped() {
    let frames = demo_frames(4);
    let dir = Scratch::new("scannet-inf");
    let root = dir.path("scan");
    write_fixture(&root, ScanLayout::ScanNet, &frames);
    std::fs::write(
        root.join("pose/2.txt"),
        "-inf -inf -inf -inf\n-inf -inf -inf -inf\n-inf -inf -inf -inf\n-inf -inf -inf -inf\n",
    )
    .expect("write");
    std::fs::remove_file(root.join("pose/3.txt")).expect("remove");
    let scan = Scan::open(&root, &ScanOptions::default()).expect("open");
    assert_eq!(scan.frames.iter().map(|f| f.name.as_str()).collect::<Vec<_>>(), ["0", "1"]);
    assert_eq!(scan.skipped.len(), 2);
    let (_, report) =
        fuse_scan(&scan, &FrameSelection::All, FusionParams::default(), UpAlignment::NONE, &indicatif::ProgressBar::hidden())
            .expect("fuse");
    assert_eq!((report.frames_used, report.frames_skipped), (2, 2));
}

/// ScanNet numbers frames 0, 1, …, 10: numeric order, not text order.
#[test]
fn scannet_frames_in_numeric_order() {
    let frames = demo_frames(12);
    let dir = Scratch::new("scannet-order");
    let root = dir.path("scan");
    write_fixture(&root, ScanLayout::ScanNet, &frames);
    let scan = Scan::open(&root, &ScanOptions::default()).expect("open");
    let names: Vec<String> = scan.frames.iter().map(|f| f.name.clone()).collect();
    assert_eq!(names, (0..12).map(|i| i.to_string()).collect::<Vec<_>>());
}

/// TUM: depth frames without a ground-truth pose within 20 ms are skipped; the Freiburg camera
/// comes from the folder name when no intrinsics file exists; depth scale 5000.
#[test]
fn tum_association_and_freiburg_intrinsics() {
    let frames = demo_frames(5);
    let dir = Scratch::new("tum");
    let root = dir.path("rgbd_dataset_freiburg1_demo");
    write_fixture(&root, ScanLayout::Tum, &frames);
    // Drop the pose of the third frame: it must be skipped, not paired with a neighbour 33 ms away.
    let gt = std::fs::read_to_string(root.join("groundtruth.txt")).expect("gt");
    let kept: Vec<&str> = gt.lines().enumerate().filter(|(i, _)| *i != 4).map(|(_, l)| l).collect();
    std::fs::write(root.join("groundtruth.txt"), kept.join("\n") + "\n").expect("write");
    std::fs::remove_file(root.join("camera.json")).expect("remove");
    // Freiburg 1 is 640×480; our frames are 320×240, so give the size-independent check only.
    let scan = Scan::open(&root, &ScanOptions::default());
    match scan {
        Ok(scan) => {
            assert_eq!(scan.encoding.scale, 5000.0);
            assert_eq!([scan.intrinsics.fx, scan.intrinsics.fy], [517.3, 516.5], "fr1 from the folder name");
            assert_eq!(scan.frames.len(), 4);
            assert_eq!(scan.skipped.len(), 1);
            assert!(scan.skipped[0].reason.contains("20 ms"), "{}", scan.skipped[0].reason);
        }
        Err(e) => panic!("{e}"),
    }
}

/// 7-Scenes marks invalid depth with 65535.
#[test]
fn seven_scenes_65535_is_invalid() {
    let (image, pose) = demo_frames(1).remove(0);
    let dir = Scratch::new("7scenes");
    let root = dir.path("scan");
    write_fixture(&root, ScanLayout::SevenScenes, &[(image, pose)]);
    // Write the raw 65535 explicitly, as the dataset does.
    let png = root.join("seq-01/frame-000000.depth.png");
    let raw = DepthImage::read_png(&png, sgnn_runtime::scan::DepthEncoding { scale: 1.0, invalid: None }).expect("read");
    let mut values: Vec<u16> = raw.depth.iter().map(|&d| d as u16).collect();
    values[0] = 65535;
    write_raw_png(&png, raw.width, raw.height, &values);
    let scan = Scan::open(&root, &ScanOptions::default()).expect("open");
    let back = scan.load_depth(&scan.frames[0]).expect("depth");
    assert_eq!(back.depth[0], 0.0);
    assert!(back.depth[1] > 0.0);
}

/// Writes raw 16-bit values as a grayscale PNG (what a dataset's files hold).
pub fn write_raw_png(path: &std::path::Path, width: u32, height: u32, values: &[u16]) {
    let file = std::fs::File::create(path).expect("create png");
    let mut enc = png::Encoder::new(std::io::BufWriter::new(file), width, height);
    enc.set_color(png::ColorType::Grayscale);
    enc.set_depth(png::BitDepth::Sixteen);
    let data: Vec<u8> = values.iter().flat_map(|v| v.to_be_bytes()).collect();
    let mut w = enc.write_header().expect("png header");
    w.write_image_data(&data).expect("png data");
}

#[test]
fn stray_poses_are_skipped_and_counted() {
    use sgnn_runtime::geometry::Vec3;
    use sgnn_runtime::scan::split_stray_frames;
    let dir = crate::support::Scratch::new("stray");
    // Twelve frames of the demo orbit; frames 5..8 jump 300 m along x (a tracking jump that the
    // trajectory then continues from), frame 10 jumps 40 m up.
    let mut frames = demo_frames(12);
    for (i, (_, pose)) in frames.iter_mut().enumerate() {
        let shift = match i {
            5..8 => Vec3 { x: 300.0, y: 0.0, z: 0.0 },
            10 => Vec3 { x: 0.0, y: 0.0, z: 40.0 },
            _ => continue,
        };
        pose.0.translation = pose.0.translation + shift;
    }
    let root = dir.path("scan");
    write_fixture(&root, ScanLayout::Sgnn, &frames);
    let scan = Scan::open(&root, &ScanOptions::default()).expect("open");
    let names: Vec<&str> = scan.frames.iter().map(|f| f.name.as_str()).collect();
    assert_eq!(names, ["000000", "000001", "000002", "000003", "000004", "000008", "000009", "000011"]);
    let stray: Vec<(&str, bool)> = scan.skipped.iter().map(|s| (s.name.as_str(), s.is_stray())).collect();
    assert_eq!(stray, [("000005", true), ("000006", true), ("000007", true), ("000010", true)]);
    assert!(scan.skipped[0].reason.contains(" m from the rest of the scan"), "{}", scan.skipped[0].reason);
    // Kept on request.
    let all = Scan::open(&root, &ScanOptions { keep_stray: true, ..ScanOptions::default() }).expect("open");
    assert_eq!((all.frames.len(), all.skipped.len()), (12, 0));
    // The unshifted orbit has no stray frame; one frame alone is the scan.
    let (kept, stray) = split_stray_frames(Scan::open(&root, &ScanOptions::default()).expect("open").frames);
    assert_eq!((kept.len(), stray.len()), (8, 0));
    assert_eq!(split_stray_frames(kept[..1].to_vec()).1.len(), 0);
    // Through the real binary: fused without them, and the summary counts them.
    let summary = dir.path("summary.json");
    let out = dir.path("x.tsdf");
    let o = crate::support::run_infer(&[
        "fuse",
        root.to_str().expect("utf-8"),
        "-o",
        out.to_str().expect("utf-8"),
        "--summary-json",
        summary.to_str().expect("utf-8"),
    ]);
    assert!(o.status.success(), "{}", crate::support::stderr(&o));
    let j: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&summary).expect("summary")).expect("json");
    assert_eq!((j["frames_used"].as_u64(), j["frames_stray"].as_u64()), (Some(8), Some(4)), "{j}");
    assert!(crate::support::stdout(&o).contains("4 stray"), "{}", crate::support::stdout(&o));
}
