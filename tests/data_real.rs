//! `sgnn data real` through the real binary: an input/target pair on one grid, the input's
//! observed voxels a subset of the target's.

use std::path::PathBuf;
use std::process::Command;

use sgnn::runtime::scan::{ScanLayout, ScanWriter};
use sgnn::runtime::scene::{demo_camera, demo_room, demo_trajectory};
use sgnn::runtime::tsdf::read_tsdf;

/// A scratch folder removed when dropped.
struct Scratch(PathBuf);

impl Drop for Scratch {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

#[test]
fn sgnn_data_real_makes_a_pair_on_one_grid() {
    let dir = Scratch(std::env::temp_dir().join(format!("sgnn-test-{}-pair", std::process::id())));
    let scan = dir.0.join("scan");
    let (scene, k) = (demo_room(), demo_camera());
    let mut w = ScanWriter::create(&scan, ScanLayout::Sgnn, k).expect("create scan");
    for p in demo_trajectory(16) {
        w.push(&scene.render_depth(&k, &p, 8.0), &p).expect("frame");
    }
    w.finish().expect("finish");
    let out = dir.0.join("pair");
    let o = Command::new(env!("CARGO_BIN_EXE_sgnn"))
        .args([
            "data",
            "real",
            scan.to_str().expect("utf-8"),
            "-o",
            out.to_str().expect("utf-8"),
            "--input-frames",
            "random:0.5@3",
        ])
        .output()
        .expect("run sgnn");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let input = read_tsdf(&out.join("input.tsdf")).expect("input");
    let target = read_tsdf(&out.join("target.tsdf")).expect("target");
    assert_eq!(input.volume.grid(), target.volume.grid());
    let (i, t) = (input.volume.observed_voxels(), target.volume.observed_voxels());
    assert!(i.len() < t.len());
    let set: std::collections::HashSet<_> = t.into_iter().collect();
    assert!(i.iter().all(|v| set.contains(v)), "input observes voxels the target does not");
    assert_eq!(input.source["frames_used"], 8);
    assert_eq!(target.source["frames_used"], 16);

    // Bad input: a missing scan folder is an error naming it, exit code 1.
    let o = Command::new(env!("CARGO_BIN_EXE_sgnn"))
        .args(["data", "real", "/nonexistent/scan", "-o", out.to_str().expect("utf-8")])
        .output()
        .expect("run");
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("/nonexistent/scan"));
}

#[test]
fn sgnn_data_generate_is_seeded_and_consistent() {
    let dir = Scratch(std::env::temp_dir().join(format!("sgnn-test-{}-generate", std::process::id())));
    let run = |out: &std::path::Path| {
        let o = Command::new(env!("CARGO_BIN_EXE_sgnn"))
            .args(["data", "generate", "--scenes", "3", "--seed", "5", "--frames", "12", "-o", out.to_str().expect("utf-8")])
            .output()
            .expect("run sgnn");
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    };
    let (a, b) = (dir.0.join("a"), dir.0.join("b"));
    run(&a);
    run(&b);
    for (split, name) in [("train", "scene_0000"), ("val", "scene_0001"), ("test", "scene_0002")] {
        for f in [
            "scene.json",
            "gt.tsdf",
            "target.tsdf",
            "input.tsdf",
            "scan/depth/000011.png",
            "scan/pose/000000.txt",
            "scan/camera.json",
        ] {
            let (pa, pb) = (a.join(split).join(name).join(f), b.join(split).join(name).join(f));
            let (x, y) = (std::fs::read(&pa).expect("file"), std::fs::read(&pb).expect("file"));
            assert!(x == y, "{} differs between two runs with the same seed", pa.display());
        }
        let scene = a.join(split).join(name);
        let input = read_tsdf(&scene.join("input.tsdf")).expect("input").volume;
        let target = read_tsdf(&scene.join("target.tsdf")).expect("target").volume;
        let gt = read_tsdf(&scene.join("gt.tsdf")).expect("gt").volume;
        // Input ⊆ target (observed), and the target's surface lies on the ground truth's band.
        let t: std::collections::HashSet<_> = target.observed_voxels().into_iter().collect();
        assert!(input.observed_voxels().iter().all(|v| t.contains(v)), "{split}: input observes more than the target");
        let near: Vec<_> =
            target.observed_voxels().into_iter().filter(|&v| target.sdf(v).is_some_and(|s| s.abs() <= 1.0)).collect();
        let on_gt = near.iter().filter(|&&v| gt.sdf(v).is_some_and(|s| s.abs() <= 2.0)).count();
        assert!(
            on_gt as f64 >= 0.95 * near.len() as f64,
            "{split}: {on_gt} of {} near-surface target voxels on the GT surface",
            near.len()
        );
    }
    // --no-scan keeps the TSDFs and drops the rendered frames.
    let c = dir.0.join("c");
    let o = Command::new(env!("CARGO_BIN_EXE_sgnn"))
        .args([
            "data",
            "generate",
            "--scenes",
            "1",
            "--seed",
            "5",
            "--frames",
            "6",
            "--no-scan",
            "-o",
            c.to_str().expect("utf-8"),
        ])
        .output()
        .expect("run sgnn");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(c.join("test/scene_0000/target.tsdf").is_file() || c.join("train/scene_0000/target.tsdf").is_file());
    assert!(!c.join("train/scene_0000/scan").exists() && !c.join("test/scene_0000/scan").exists());
    // Tripod panoramas at 640×480 with an ideal sensor; a non-4:3 resolution is refused.
    let d = dir.0.join("d");
    let o = Command::new(env!("CARGO_BIN_EXE_sgnn"))
        .args(["data", "generate", "--scenes", "1", "--frames", "9", "--voxel-size", "0.1", "--trajectory", "panoramas"])
        .args(["--resolution", "640x480", "--ideal-sensor", "--no-scan", "-o", d.to_str().expect("utf-8")])
        .output()
        .expect("run sgnn");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let summary: serde_json::Value = serde_json::from_slice(&std::fs::read(d.join("dataset.json")).expect("json")).expect("json");
    assert_eq!(summary["options"]["resolution"], serde_json::json!([640, 480]));
    assert_eq!(summary["scenes"][0]["frames"], serde_json::json!(9), "3 stations × 1 heading × 3 tilts");
    let o = Command::new(env!("CARGO_BIN_EXE_sgnn"))
        .args(["data", "generate", "--resolution", "640x400", "-o", "/tmp/unused"])
        .output()
        .expect("run");
    assert!(!o.status.success() && String::from_utf8_lossy(&o.stderr).contains("4:3"));
    // --coverage: the camera path stays in the first share of the walkable area's longer side
    // (recomputed here from the scene's recorded seed); the whole room's path goes past it.
    let eyes_past_bound = |coverage: &str| {
        let e = dir.0.join(format!("e-{coverage}"));
        let o = Command::new(env!("CARGO_BIN_EXE_sgnn"))
            .args(["data", "generate", "--scenes", "1", "--seed", "5", "--frames", "12", "--voxel-size", "0.1"])
            .args(["--split", "train", "--coverage", coverage, "-o", e.to_str().expect("utf-8")])
            .output()
            .expect("run sgnn");
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let scene = e.join("train/scene_0000");
        let meta: serde_json::Value =
            serde_json::from_slice(&std::fs::read(scene.join("scene.json")).expect("scene.json")).expect("json");
        let room = sgnn::runtime::scene::RoomDescription::generate(meta["seed"].as_u64().expect("seed"), 1.0);
        let size = meta["size"].as_array().expect("size");
        assert!((size[0].as_f64().expect("x") - room.size[0]).abs() < 1e-3, "the room is the one the seed makes");
        let (lo, hi) = room.walkable();
        let (axis, lo, hi) = if hi.x - lo.x >= hi.y - lo.y { (0, lo.x, hi.x) } else { (1, lo.y, hi.y) };
        let bound = lo + 0.4 * (hi - lo);
        let mut past = 0;
        for entry in std::fs::read_dir(scene.join("scan/pose")).expect("poses") {
            let text = std::fs::read_to_string(entry.expect("entry").path()).expect("pose");
            let row: Vec<f64> =
                text.lines().nth(axis).expect("row").split_whitespace().map(|v| v.parse().expect("number")).collect();
            past += usize::from(row[3] > bound + 1e-9);
        }
        past
    };
    assert_eq!(eyes_past_bound("0.4"), 0, "every camera in the first 40 % of the room");
    assert!(eyes_past_bound("1") > 0, "the whole room's walk goes past it");
    let o = Command::new(env!("CARGO_BIN_EXE_sgnn"))
        .args(["data", "generate", "--coverage", "0", "-o", "/tmp/unused"])
        .output()
        .expect("run");
    assert!(!o.status.success() && String::from_utf8_lossy(&o.stderr).contains("--coverage"));
    // A preview for the test scene only.
    let png = std::fs::read(a.join("test/scene_0002/preview.png")).expect("test preview");
    assert_eq!(&png[1..4], b"PNG");
    assert!(!a.join("train/scene_0000/preview.png").exists());
    let summary: serde_json::Value =
        serde_json::from_slice(&std::fs::read(a.join("dataset.json")).expect("dataset.json")).expect("json");
    assert_eq!(summary["scenes"].as_array().map(Vec::len), Some(3));
}

#[test]
fn sgnn_data_mesh_scans_an_obj_room() {
    let dir = Scratch(std::env::temp_dir().join(format!("sgnn-test-{}-mesh", std::process::id())));
    std::fs::create_dir_all(&dir.0).expect("dir");
    // A 4 × 3 × 2.6 m room of six slabs and a box, as an OBJ (boxes with outward quads).
    let boxes: [([f64; 3], [f64; 3]); 7] = [
        ([-0.2, -0.2, -0.2], [4.2, 3.2, 0.0]),
        ([-0.2, -0.2, 2.6], [4.2, 3.2, 2.8]),
        ([-0.2, -0.2, 0.0], [0.0, 3.2, 2.6]),
        ([4.0, -0.2, 0.0], [4.2, 3.2, 2.6]),
        ([0.0, -0.2, 0.0], [4.0, 0.0, 2.6]),
        ([0.0, 3.0, 0.0], [4.0, 3.2, 2.6]),
        ([1.5, 1.0, 0.0], [2.3, 1.6, 0.7]),
    ];
    let mut obj = String::new();
    for (b, (lo, hi)) in boxes.iter().enumerate() {
        for i in 0..8 {
            let p = |k: usize, bit: usize| if i & bit != 0 { hi[k] } else { lo[k] };
            obj.push_str(&format!("v {} {} {}\n", p(0, 1), p(1, 2), p(2, 4)));
        }
        for q in [[0, 2, 3, 1], [4, 5, 7, 6], [0, 1, 5, 4], [2, 6, 7, 3], [0, 4, 6, 2], [1, 3, 7, 5]] {
            obj.push_str(&format!("f {} {} {} {}\n", b * 8 + q[0] + 1, b * 8 + q[1] + 1, b * 8 + q[2] + 1, b * 8 + q[3] + 1));
        }
    }
    let mesh = dir.0.join("room.obj");
    std::fs::write(&mesh, obj).expect("obj");
    let out = dir.0.join("scanned");
    let o = Command::new(env!("CARGO_BIN_EXE_sgnn"))
        .args(["data", "mesh"])
        .arg(&mesh)
        .args(["--frames", "16", "--voxel-size", "0.05", "-o"])
        .arg(&out)
        .output()
        .expect("run sgnn");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    for f in ["scene.json", "gt.tsdf", "target.tsdf", "input.tsdf", "preview.png", "scan/camera.json"] {
        assert!(out.join(f).is_file(), "{f} missing");
    }
    let gt = read_tsdf(&out.join("gt.tsdf")).expect("gt");
    assert_eq!(gt.source["complete"], serde_json::json!(false));
    let target = read_tsdf(&out.join("target.tsdf")).expect("target").volume;
    let near: Vec<_> = target.observed_voxels().into_iter().filter(|&v| target.sdf(v).is_some_and(|s| s.abs() <= 1.0)).collect();
    let on = near.iter().filter(|&&v| gt.volume.sdf(v).is_some_and(|s| s.abs() <= 2.0)).count();
    assert!(
        near.len() > 1000 && on as f64 >= 0.95 * near.len() as f64,
        "{on} of {} near-surface target voxels on the mesh",
        near.len()
    );
    let scene = sgnn::data::SceneGrid::load(&out).expect("loads for training");
    // Far from every surface the band-only ground truth says nothing.
    assert_eq!(scene.ground_truth([40, 30, 26]), None);
    let o = Command::new(env!("CARGO_BIN_EXE_sgnn"))
        .args(["data", "mesh", "/nonexistent.obj", "-o"])
        .arg(dir.0.join("x"))
        .output()
        .expect("run");
    assert!(!o.status.success() && String::from_utf8_lossy(&o.stderr).contains("/nonexistent.obj"));
}
