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
