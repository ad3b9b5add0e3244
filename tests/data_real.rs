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
    // A preview for the test scene only.
    let png = std::fs::read(a.join("test/scene_0002/preview.png")).expect("test preview");
    assert_eq!(&png[1..4], b"PNG");
    assert!(!a.join("train/scene_0000/preview.png").exists());
    let summary: serde_json::Value =
        serde_json::from_slice(&std::fs::read(a.join("dataset.json")).expect("dataset.json")).expect("json");
    assert_eq!(summary["scenes"].as_array().map(Vec::len), Some(3));
}
