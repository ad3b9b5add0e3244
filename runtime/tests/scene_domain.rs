//! Choosing what `complete` keeps, through the real binary. Room or not: an analytic tabletop (a bin and a box on a shelf
//! against a wall, scanned from arm's length) is reported as outside the model's domain and
//! completed without a floor laid under it; the demo room is reported as a room and completed
//! under the room rule. And `--min-precision` with the shipped calibrated acceptance.

use sgnn_runtime::geometry::Vec3;
use sgnn_runtime::scan::{ScanLayout, ScanWriter};
use sgnn_runtime::scene::{AnalyticScene, Shape};

use crate::cli::{ok, s};
use crate::support::{Scratch, camera, look, root, run_infer, stdout};

/// A shelf top 1.0 × 0.6 m at 0.8 m (z up), a back wall behind it up to 1.6 m, a bin and a box
/// on it; nothing below the shelf is ever seen (the cameras look down at it from 0.5–0.9 m).
fn tabletop() -> AnalyticScene {
    let v = Vec3::new;
    AnalyticScene::new(vec![
        Shape::Cuboid { centre: v(0.0, 0.0, 0.78), half: v(0.5, 0.3, 0.02) },
        Shape::Cuboid { centre: v(0.0, 0.32, 1.2), half: v(0.5, 0.02, 0.4) },
        Shape::Cylinder { centre: v(0.1, 0.0, 0.92), radius: 0.12, half_height: 0.12 },
        Shape::Cuboid { centre: v(-0.25, 0.05, 0.88), half: v(0.08, 0.1, 0.08) },
    ])
}

/// 50 frames on an arc in front of the shelf, 0.5–0.9 m from the bin, looking at it.
fn write_tabletop_scan(dir: &std::path::Path) {
    let (scene, k) = (tabletop(), camera());
    let mut w = ScanWriter::create(dir, ScanLayout::Sgnn, k).expect("scan writer");
    for i in 0..50 {
        let t = i as f64 / 49.0;
        let a = -2.4 + 1.7 * t; // from the left front to the right front (y < 0 is the front)
        let r = 0.5 + 0.4 * (std::f64::consts::PI * t).sin();
        let eye = [0.1 + r * a.cos(), r * a.sin(), 1.15 + 0.1 * (3.0 * a).sin()];
        let pose = look(eye, [0.0, 0.05, 0.9]);
        w.push(&scene.render_depth(&k, &pose, 4.0), &pose).expect("frame");
    }
    w.finish().expect("finish scan");
}

fn summary(path: &std::path::Path) -> serde_json::Value {
    serde_json::from_slice(&std::fs::read(path).expect("summary")).expect("summary json")
}

#[test]
fn a_tabletop_is_not_a_room_and_gets_no_floor() {
    let dir = Scratch::new("domain-tabletop");
    let scan = dir.path("scan");
    write_tabletop_scan(&scan);
    let model = root().join("models/default");
    let run = |name: &str, extra: &[&str]| {
        let (glb, json) = (dir.path(&format!("{name}.glb")), dir.path(&format!("{name}.json")));
        let mut args = vec!["complete", s(&scan), "-m", s(&model), "-o", s(&glb), "--up", "0,0,1", "--summary-json", s(&json)];
        args.extend_from_slice(extra);
        let o = run_infer(&args);
        ok(&o);
        (summary(&json), stdout(&o))
    };
    let (auto, text) = run("auto", &[]);
    let d = &auto["domain"];
    assert_eq!(d["kind"], "object-scale", "{d:#}");
    assert_eq!(d["detected"], "object-scale");
    let signals: Vec<&str> =
        d["signals"].as_array().expect("signals").iter().map(|s| s["signal"].as_str().expect("signal")).collect();
    assert_eq!(signals, ["close-depth", "small-extent", "no-floor"], "{d:#}");
    assert!(d["depth"]["median_m"].as_f64().expect("median") < 1.0, "{d:#}");
    assert!(text.contains("not a room") && text.contains("outside the model's domain"), "{text}");
    assert_eq!(auto["keep"], sgnn_runtime::bundle::OBJECT_RULE);
    let (observed, completed) =
        (auto["observed_area_m2"].as_f64().expect("area"), auto["completed_area_m2"].as_f64().expect("area"));
    // Forced to be a room: the room rule, and whatever the model lays under the shelf.
    let (room, _) = run("room", &["--domain", "room"]);
    assert_eq!(
        (&room["domain"]["kind"], &room["domain"]["detected"], &room["domain"]["forced"]),
        (&"room".into(), &"object-scale".into(), &true.into())
    );
    assert_eq!(room["keep"], sgnn_runtime::bundle::DEFAULT_RULE);
    let room_completed = room["completed_area_m2"].as_f64().expect("area");
    println!(
        "tabletop: observed {observed:.3} m²; completed {completed:.3} m² as an object ({}), {room_completed:.3} m² as a room",
        auto["keep"]
    );
    assert!(observed > 0.5, "the scan sees the shelf, the wall and the objects: {observed:.3} m²");
    assert!(completed <= 0.5 * observed, "no floor sheet: {completed:.3} m² completed of {observed:.3} m² observed");
    // A rule the user gives is applied, and the note says so.
    let (given, text) = run("given", &["--keep", "all"]);
    assert_eq!((&given["keep"], &given["domain"]["kind"]), (&"all".into(), &"object-scale".into()));
    assert!(text.contains("completed under the --keep rule given"), "{text}");
}

#[test]
fn the_demo_room_is_a_room() {
    let dir = Scratch::new("domain-room");
    let (scan, glb, json) = (dir.path("scan"), dir.path("done.glb"), dir.path("done.json"));
    ok(&run_infer(&["demo", "-o", s(&dir.path("demo.glb")), "--frames", "24", "--scan-dir", s(&scan)]));
    let model = root().join("models/default");
    let o =
        run_infer(&["complete", s(&scan), "-m", s(&model), "-o", s(&glb), "--voxel-size", "0.04", "--summary-json", s(&json)]);
    ok(&o);
    let j = summary(&json);
    let d = &j["domain"];
    println!("demo room: {d:#}");
    assert_eq!(d["kind"], "room", "{d:#}");
    assert!(d["signals"].as_array().expect("signals").len() <= 1, "{d:#}");
    assert!(d["extent_m"][0].as_f64().expect("extent") > 3.5, "{d:#}");
    assert!(d["depth"]["median_m"].as_f64().expect("median") > 1.0, "{d:#}");
    assert_eq!(j["keep"], sgnn_runtime::bundle::DEFAULT_RULE);
    assert!(stdout(&o).contains("a room ("), "{}", stdout(&o));
}

/// A copy of the bundle `model` at `dir` with `manifest` as its manifest.json.
fn bundle_with(model: &std::path::Path, manifest: &serde_json::Value, dir: &std::path::Path) -> std::path::PathBuf {
    std::fs::create_dir_all(dir).expect("mkdir");
    for f in ["dense.onnx", "sparse.safetensors"] {
        std::fs::copy(model.join(f), dir.join(f)).expect("copy");
    }
    std::fs::write(dir.join("manifest.json"), serde_json::to_vec(manifest).expect("json")).expect("write");
    dir.to_path_buf()
}

#[test]
fn min_precision_through_the_binary() {
    let dir = Scratch::new("min-precision");
    let (scan, glb, json) = (dir.path("scan"), dir.path("done.glb"), dir.path("done.json"));
    ok(&run_infer(&["demo", "-o", s(&dir.path("demo.glb")), "--frames", "24", "--scan-dir", s(&scan)]));
    let model = root().join("models/default");
    let args = [
        "complete",
        s(&scan),
        "-m",
        s(&model),
        "-o",
        s(&glb),
        "--voxel-size",
        "0.04",
        "--attributes",
        "--summary-json",
        s(&json),
    ];
    let o = run_infer(&[&args[..], &["--min-precision", "0.9"]].concat());
    ok(&o);
    crate::support::assert_valid_gltf(&glb);
    let j = summary(&json);
    assert_eq!(j["keep"], "min-precision:0.9");
    assert_eq!(j["confidence"], "calibrated acceptance");
    let a = &j["acceptance"];
    let (kept, candidates) =
        (a["near_surface_kept"].as_u64().expect("kept"), a["near_surface_candidates"].as_u64().expect("all"));
    assert!(kept > 0 && kept <= candidates, "{a:#}");
    assert!(a["expected_precision"].as_f64().expect("expected") >= 0.9 - 1e-6, "{a:#}");
    assert!(stdout(&o).contains("calibrated acceptance (--min-precision 0.9)"), "{}", stdout(&o));
    // A stricter precision keeps no more.
    let o = run_infer(&[&args[..], &["--min-precision", "0.97"]].concat());
    ok(&o);
    let strict = summary(&json);
    assert!(strict["acceptance"]["near_surface_kept"].as_u64().expect("kept") <= kept);
    // Bad values and a bundle without an acceptance are clear errors; --keep and it exclude each other.
    crate::cli::fails(&run_infer(&[&args[..], &["--min-precision", "1.5"]].concat()), &["--min-precision must lie in (0, 1)"]);
    // The shipped bundle without its acceptance (as bundles made before it are).
    let mut manifest: serde_json::Value = summary(&model.join("manifest.json"));
    manifest.as_object_mut().expect("object").remove("acceptance");
    let plain = bundle_with(&model, &manifest, &dir.path("plain"));
    crate::cli::fails(
        &run_infer(&["complete", s(&scan), "-m", s(&plain), "-o", s(&glb), "--min-precision", "0.9"]),
        &["--min-precision", "no calibrated acceptance", "sgnn calibrate --acceptance --apply"],
    );
    let info = |b: &std::path::Path| stdout(&run_infer(&["info", s(b)]));
    assert!(info(&model).contains("calibrated, 13 features, fitted on 12 val scenes"), "{}", info(&model));
    assert!(info(&plain).contains("none (_CONFIDENCE is the network's probability"), "{}", info(&plain));
    // An acceptance this runtime cannot use is refused when the bundle loads, naming the field.
    let mut bad = summary(&model.join("manifest.json"));
    bad["acceptance"]["features"][0] = "tilt".into();
    let broken = bundle_with(&model, &bad, &dir.path("broken"));
    crate::cli::fails(&run_infer(&["info", s(&broken)]), &["manifest.json", "acceptance model", "features"]);
    // Without one, _CONFIDENCE is the network's probability, as before.
    ok(&run_infer(&[
        "complete",
        s(&scan),
        "-m",
        s(&plain),
        "-o",
        s(&glb),
        "--voxel-size",
        "0.04",
        "--attributes",
        "--summary-json",
        s(&json),
    ]));
    assert_eq!(summary(&json)["confidence"], "network occupancy probability");
    let o = run_infer(&[&args[..], &["--min-precision", "0.9", "--keep", "all"]].concat());
    assert_eq!(o.status.code(), Some(2), "{}", crate::support::stderr(&o));
}
