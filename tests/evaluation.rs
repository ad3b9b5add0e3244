//! The evaluation metrics against cases with known answers, and `sgnn eval` end to end through
//! the real binary with the committed tiny bundle.

use std::path::PathBuf;

use sgnn::eval::{Reference, distance_metrics, invention_metrics, scan_agreement, surface_metrics};
use sgnn::runtime::fusion::{TsdfVolume, VoxelGrid};
use sgnn::runtime::geometry::UpAlignment;
use sgnn::runtime::mesh::TriMesh;
use sgnn::runtime::mesh::point_triangle_distance;

struct Scratch(PathBuf);

impl Drop for Scratch {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// A plane z = 4.3 voxels observed over 16×16×12 voxels (distances within the band, free above).
fn plane_volume() -> TsdfVolume {
    let mut v = TsdfVolume::new(VoxelGrid { voxel_size: 0.05, alignment: UpAlignment::NONE }, 3.0);
    for x in 0..16 {
        for y in 0..16 {
            for z in 0..12 {
                let d = z as f32 - 4.3;
                if d.abs() < 3.0 {
                    v.set_fused([x, y, z], d, 1.0).expect("in range");
                }
            }
        }
    }
    v
}

#[test]
fn distance_metrics_have_the_known_values() {
    let target = plane_volume();
    let empty = TsdfVolume::new(*target.grid(), 3.0);
    let (lo, hi) = ([0, 0, 0], [16, 16, 12]);
    // The target against itself: zero everywhere.
    let same = |p: [i32; 3]| target.sdf(p);
    let m = distance_metrics(Reference::Scan(&target), &empty, &same, lo, hi, 3.0);
    assert_eq!((m.entire, m.near_reference), (Some(0.0), Some(0.0)));
    // Known voxels: z in 2..=7 (sdf ≥ −1 … < 3: unobserved below −1). Predicting nothing (τ
    // everywhere) costs 3 − |d| at each.
    let nothing = |_: [i32; 3]| None;
    let m = distance_metrics(Reference::Scan(&target), &empty, &nothing, lo, hi, 3.0);
    let known: Vec<f64> = (0..12).map(|z| z as f64 - 4.3).filter(|d| *d >= -1.0 && d.abs() < 3.0).collect();
    let expect = known.iter().map(|d| 3.0 - d.abs()).sum::<f64>() / known.len() as f64;
    assert!((m.entire.expect("voxels") - expect).abs() < 1e-5, "{m:?} vs {expect}");
    assert_eq!(m.voxels, known.len() * 256);
    assert_eq!(m.unobserved, m.entire, "an empty input leaves everything unobserved");
    assert_eq!(m.near_predicted, None, "nothing predicted near a surface");
    assert_eq!(m.near_input, None, "an empty input has no surface");
    // With the target as input: "near input" is its near-surface band (|d| ≤ 1: z = 4, 5), where
    // predicting nothing costs 3 − |d|; the input itself as prediction costs 0 there.
    let with_input = distance_metrics(Reference::Scan(&target), &target, &nothing, lo, hi, 3.0);
    let near: Vec<f64> = (0..12).map(|z| z as f64 - 4.3).filter(|d| d.abs() <= 1.0).collect();
    let expect_near = near.iter().map(|d| 3.0 - d.abs()).sum::<f64>() / near.len() as f64;
    assert!((with_input.near_input.expect("voxels") - expect_near).abs() < 1e-5, "{with_input:?} vs {expect_near}");
    let itself = distance_metrics(Reference::Scan(&target), &target, &same, lo, hi, 3.0);
    assert_eq!(itself.near_input, Some(0.0));
    // Ground truth: the whole box counts (τ where the GT has no voxel), or only where the target
    // observed — the same voxels as against the scan.
    let all = distance_metrics(Reference::GroundTruth(&target), &empty, &nothing, lo, hi, 3.0);
    assert_eq!(all.voxels, 16 * 16 * 12);
    let masked = distance_metrics(Reference::GroundTruthWhereObserved(&target, &target), &empty, &nothing, lo, hi, 3.0);
    assert_eq!((masked.voxels, masked.entire), (m.voxels, m.entire));
}

fn grid_mesh(offset: f32) -> TriMesh {
    // A 20×20 vertex grid at 0.05 m spacing in the plane z = offset.
    let mut m = TriMesh::default();
    for i in 0..20 {
        for j in 0..20 {
            m.positions.push([i as f32 * 0.05, j as f32 * 0.05, offset]);
            m.normals.push([0.0, 0.0, 1.0]);
        }
    }
    for i in 0..19u32 {
        for j in 0..19u32 {
            let a = i * 20 + j;
            m.triangles.push([a, a + 20, a + 1]);
        }
    }
    m
}

#[test]
fn surface_metrics_have_the_known_values() {
    let gt = grid_mesh(0.0);
    let s = surface_metrics(&gt, &gt, 0.05).expect("non-empty");
    assert_eq!((s.chamfer_l1, s.f_score_1, s.recall_1), (0.0, 1.0, 1.0));
    // Shifted by half a voxel: every distance is 0.5 voxels.
    let s = surface_metrics(&grid_mesh(0.025), &gt, 0.05).expect("non-empty");
    assert!((s.accuracy - 0.5).abs() < 1e-5 && (s.completeness - 0.5).abs() < 1e-5, "{s:?}");
    // Shifted by 1.5 voxels: outside F@1, inside F@2.
    let s = surface_metrics(&grid_mesh(0.075), &gt, 0.05).expect("non-empty");
    assert_eq!((s.f_score_1, s.f_score_2), (0.0, 1.0));
    assert!(surface_metrics(&TriMesh::default(), &gt, 0.05).is_none());
}

/// A square of `n`×`n` voxels (0.05 m) in the plane z = `z` metres, two triangles per voxel.
fn square(z: f32, n: u32) -> TriMesh {
    let mut m = TriMesh::default();
    for i in 0..=n {
        for j in 0..=n {
            m.positions.push([i as f32 * 0.05, j as f32 * 0.05, z]);
            m.normals.push([0.0, 0.0, 1.0]);
        }
    }
    for i in 0..n {
        for j in 0..n {
            let a = i * (n + 1) + j;
            m.triangles.push([a, a + n + 1, a + 1]);
            m.triangles.push([a + 1, a + n + 1, a + n + 2]);
        }
    }
    m
}

fn merged(parts: &[TriMesh]) -> TriMesh {
    let mut m = TriMesh::default();
    for p in parts {
        let base = m.positions.len() as u32;
        m.positions.extend(&p.positions);
        m.normals.extend(&p.normals);
        m.triangles.extend(p.triangles.iter().map(|t| t.map(|i| i + base)));
    }
    m
}

/// The naive reference: the nearest of a dense barycentric sampling of the triangle.
fn sampled_distance(p: [f32; 3], t: [[f32; 3]; 3]) -> f64 {
    let n = 200;
    let mut best = f64::INFINITY;
    for i in 0..=n {
        for j in 0..=(n - i) {
            let (u, v) = (i as f64 / n as f64, j as f64 / n as f64);
            let q: Vec<f64> = (0..3).map(|k| (1.0 - u - v) * t[0][k] as f64 + u * t[1][k] as f64 + v * t[2][k] as f64).collect();
            let d = (0..3).map(|k| (p[k] as f64 - q[k]).powi(2)).sum::<f64>().sqrt();
            best = best.min(d);
        }
    }
    best
}

#[test]
fn point_triangle_distance_matches_a_dense_sampling() {
    let mut rng = sgnn::runtime::SplitMix64::new(7);
    let mut r = || (rng.unit_f64() * 2.0 - 1.0) as f32;
    for _ in 0..300 {
        let t = [[r(), r(), r()], [r(), r(), r()], [r(), r(), r()]];
        let p = [2.0 * r(), 2.0 * r(), 2.0 * r()];
        let (exact, naive) = (point_triangle_distance(p, t), sampled_distance(p, t));
        // The sampling can only be farther, by at most its spacing (edges ≤ 2√3 / 200).
        assert!(exact <= naive + 1e-6 && naive - exact < 0.02, "{p:?} {t:?}: exact {exact} vs sampled {naive}");
    }
    // Degenerate triangles: a point and a segment.
    let z = [0.0f32; 3];
    assert!((point_triangle_distance([0.0, 3.0, 4.0], [z, z, z]) - 5.0).abs() < 1e-9);
    assert!((point_triangle_distance([0.5, 1.0, 0.0], [z, [1.0, 0.0, 0.0], [1.0, 0.0, 0.0]]) - 1.0).abs() < 1e-9);
}

/// Scans of the floor z = 0 over 24×24 voxels (0.05 m): the input observes z ≤ 3 voxels, the
/// target z ≤ 12 voxels (free space above the floor, distances in voxels).
fn floor_scans() -> (TsdfVolume, TsdfVolume) {
    let grid = VoxelGrid { voxel_size: 0.05, alignment: UpAlignment::NONE };
    let (mut input, mut target) = (TsdfVolume::new(grid, 3.0), TsdfVolume::new(grid, 3.0));
    for x in -2..26 {
        for y in -2..26 {
            for z in -1..=12 {
                target.set_fused([x, y, z], z as f32, 1.0).expect("in range");
                if z <= 3 {
                    input.set_fused([x, y, z], z as f32, 1.0).expect("in range");
                }
            }
        }
    }
    (input, target)
}

#[test]
fn invention_metrics_have_the_known_values() {
    let (input, target) = floor_scans();
    let floor = square(0.0, 20);
    // The floor itself: nothing invented, everything recovered, all of it where the input looked.
    let m = invention_metrics(&floor, &floor, &floor, &input, &target).expect("non-empty");
    assert_eq!((m.invented_1, m.invented_2, m.recall_1, m.f_score_1), (0.0, 0.0, 1.0, 1.0), "{m:?}");
    assert_eq!((m.completed_share, m.completion_precision), (0.0, None));
    assert!((m.area_m2 - 1.0).abs() < 1e-6 && (m.regions[0].area_share - 1.0).abs() < 1e-9);
    // A second layer 1.5 voxels above: invented at 1 voxel, not at 2.
    let double = merged(&[floor.clone(), square(0.075, 20)]);
    let m = invention_metrics(&double, &floor, &floor, &input, &target).expect("non-empty");
    assert!((m.invented_1 - 0.5).abs() < 1e-9 && m.invented_2 == 0.0, "{m:?}");
    assert!((m.f_score_1 - 2.0 / 3.0).abs() < 1e-9, "precision 1/2, recall 1: {m:?}");
    // Planes 10 voxels up (only the target looked there) and 20 up (nobody looked): each a third of
    // the surface, all invented, all added beyond the input's surface.
    let far = merged(&[floor.clone(), square(0.5, 20), square(1.0, 20)]);
    let m = invention_metrics(&far, &floor, &floor, &input, &target).expect("non-empty");
    let third = 1.0 / 3.0;
    assert!((m.invented_2 - 2.0 * third).abs() < 1e-9 && (m.completed_share - 2.0 * third).abs() < 1e-9, "{m:?}");
    assert_eq!(m.completion_precision, Some(0.0));
    for (r, precision) in [(0, 1.0), (1, 0.0), (2, 0.0)] {
        assert!((m.regions[r].area_share - third).abs() < 1e-9, "region {r}: {m:?}");
        assert_eq!(m.regions[r].precision_2, Some(precision), "region {r}");
    }
    // Recall by where the GT lies: with the three planes as the GT, a prediction of the floor and
    // the unseen top plane recovers the input-observed and neither thirds, not the target's.
    let m = invention_metrics(&merged(&[floor.clone(), square(1.0, 20)]), &far, &floor, &input, &target).expect("non-empty");
    for (r, recall) in [(0, 1.0), (1, 0.0), (2, 1.0)] {
        assert!((m.truth_regions[r].area_share - third).abs() < 1e-9, "GT region {r}: {m:?}");
        assert_eq!(m.truth_regions[r].recall_1, Some(recall), "GT region {r}");
    }
    assert!((m.recall_1 - 2.0 * third).abs() < 1e-9, "{m:?}");
    // The unseen GT by which way it faces: the plane at 20 voxels facing up, and one facing down
    // (a ceiling) 3 voxels above it, against a prediction of the floor and the up-facing plane.
    let mut ceiling = square(1.15, 20);
    ceiling.triangles.iter_mut().for_each(|t| t.swap(1, 2));
    let gt = merged(&[floor.clone(), square(1.0, 20), ceiling]);
    let m = invention_metrics(&merged(&[floor.clone(), square(1.0, 20)]), &gt, &floor, &input, &target).expect("non-empty");
    let facing = m.unseen_truth_facing;
    assert!((facing[0].area_share - 0.5).abs() < 1e-9 && (facing[1].area_share - 0.5).abs() < 1e-9, "{facing:?}");
    assert_eq!((facing[0].recall_1, facing[1].recall_1), (Some(1.0), Some(0.0)), "up recovered, down not: {facing:?}");
    assert_eq!((facing[2].area_share, facing[2].recall_1), (0.0, None), "no unseen wall: {facing:?}");
    assert_eq!(
        [[0.0, 0.0, 2.0], [0.0, 0.0, -2.0], [1.0, 0.0, 0.9], [0.0, 0.0, 0.0]].map(sgnn::eval::Facing::of),
        [sgnn::eval::Facing::Up, sgnn::eval::Facing::Down, sgnn::eval::Facing::Side, sgnn::eval::Facing::Side]
    );
    // The same surface has no ground truth to check against on a real pair: the target saw the
    // plane at 10 voxels as free (contradicted) and never saw the one at 20 (unverifiable).
    let a = scan_agreement(&far, &floor, &floor, &target).expect("non-empty");
    assert!((a.contradicted - third).abs() < 1e-9 && (a.unverifiable - third).abs() < 1e-9, "{a:?}");
    assert!(a.kept == 1.0 && (a.area_ratio.expect("target surface") - 3.0).abs() < 1e-6, "{a:?}");
    // The target is the floor, which the input covers: all of it recovered, nothing beyond the input.
    assert_eq!((a.target_recovered, a.target_recovered_beyond_input), (1.0, None), "{a:?}");
    // A target that also saw the plane at 10 voxels: the input's own surface recovers half of it
    // and none of what lies beyond the input; the three planes recover all of it.
    let seen = merged(&[floor.clone(), square(0.5, 20)]);
    let a = scan_agreement(&floor, &floor, &seen, &target).expect("non-empty");
    assert!((a.target_recovered - 0.5).abs() < 1e-9 && a.target_recovered_beyond_input == Some(0.0), "{a:?}");
    let a = scan_agreement(&far, &floor, &seen, &target).expect("non-empty");
    assert_eq!((a.target_recovered, a.target_recovered_beyond_input), (1.0, Some(1.0)), "{a:?}");
    // An output that lost half of the input's floor keeps half of it.
    let half = square(0.0, 10);
    let a = scan_agreement(&half, &floor, &floor, &target).expect("non-empty");
    assert!(a.kept > 0.24 && a.kept < 0.32, "a quarter of the area, plus the 1-voxel margin (0.55²): {a:?}");
    assert!(invention_metrics(&TriMesh::default(), &floor, &floor, &input, &target).is_none());
}

#[test]
fn sgnn_eval_writes_tables_and_renders() {
    let dir = Scratch(std::env::temp_dir().join(format!("sgnn-test-{}-eval", std::process::id())));
    let sgnn = env!("CARGO_BIN_EXE_sgnn");
    let data = dir.0.join("data");
    let o = std::process::Command::new(sgnn)
        .args(["data", "generate", "--scenes", "3", "--seed", "2", "--frames", "16", "--voxel-size", "0.1", "-o"])
        .arg(&data)
        .output()
        .expect("run sgnn");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let bundle = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("runtime/tests/golden/tiny/bundle");
    let out = dir.0.join("eval");
    let o = std::process::Command::new(sgnn)
        .arg("eval")
        .arg("-m")
        .arg(&bundle)
        .arg("--data")
        .arg(&data)
        .arg("-o")
        .arg(&out)
        .output()
        .expect("run");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let summary: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("summary.json")).expect("summary.json")).expect("json");
    assert_eq!((summary["data"].as_str(), summary["split"].as_str()), (data.to_str(), Some("test")), "the settings are recorded");
    let md = std::fs::read_to_string(out.join("summary.md")).expect("summary.md");
    for needle in [
        "| input |",
        "| sgnn |",
        "| target |",
        "ground truth",
        "unobserved",
        "Invented surface",
        "completion precision",
        "unverifiable",
        "target recovered",
        "| blended |",
    ] {
        assert!(md.contains(needle), "summary.md lacks {needle:?}:\n{md}");
    }
    assert!(out.join("scenes/scene_0002.json").is_file());
    let scene: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("scenes/scene_0002.json")).expect("scene json")).expect("json");
    let (input_invented, input_kept) =
        (scene["invention"]["input"]["invented_2"].as_f64(), scene["agreement"]["input"]["kept"].as_f64());
    assert!(input_invented.is_some_and(|v| v < 0.3), "the input scan is mostly true surface: {}", scene["invention"]);
    assert_eq!(input_kept, Some(1.0), "the input keeps all of itself");
    assert_eq!(scene["agreement"]["target"]["target_recovered"].as_f64(), Some(1.0), "the target recovers all of itself");
    assert!(scene["agreement"]["sgnn"]["unverifiable"].as_f64().is_some_and(|v| (0.0..=1.0).contains(&v)));
    assert!(out.join("renders/scene_0002.png").is_file());
    let o = std::process::Command::new(sgnn).arg("eval").arg("-m").arg(&bundle).arg("-o").arg(&out).output().expect("run");
    assert!(!o.status.success() && String::from_utf8_lossy(&o.stderr).contains("nothing to evaluate"));

    // The occupancy threshold sweep: the threshold reaches every pruning step (a huge one keeps
    // nothing, a very low one more than the default), the best is stored with --apply, and the
    // test split is refused.
    let copy = dir.0.join("calibrated");
    std::fs::create_dir_all(&copy).expect("mkdir");
    for f in ["manifest.json", "dense.onnx", "sparse.safetensors"] {
        std::fs::copy(bundle.join(f), copy.join(f)).expect("copy bundle");
    }
    let calibrate_with = |how: &[&str], split: &str, out: &std::path::Path| {
        std::process::Command::new(sgnn)
            .arg("calibrate")
            .args(how)
            .args(["--apply", "--split", split, "-m"])
            .arg(&copy)
            .arg("--data")
            .arg(&data)
            .arg("-o")
            .arg(out)
            .output()
            .expect("calibrate")
    };
    let calibrate =
        |split: &str, out: &std::path::Path| calibrate_with(&["--thresholds=-100,0,100", "--objective", "target-l1"], split, out);
    let o = calibrate("test", &dir.0.join("cal-test"));
    assert!(!o.status.success() && String::from_utf8_lossy(&o.stderr).contains("test split"));
    assert!(!dir.0.join("cal-test").exists());
    let o = calibrate("val", &dir.0.join("cal"));
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let cal: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.0.join("cal/calibration.json")).expect("calibration.json")).expect("json");
    let voxels: Vec<f64> =
        cal["results"].as_array().expect("results").iter().map(|r| r["predicted_voxels"].as_f64().unwrap_or(-1.0)).collect();
    assert_eq!(voxels.len(), 3);
    assert!(voxels[0] >= voxels[1] && voxels[1] >= voxels[2] && voxels[0] > 0.0 && voxels[2] == 0.0, "{voxels:?}");
    // Nothing kept: no surface means, so a surface objective cannot pick it.
    assert!(!cal["results"][0]["surface"].is_null() && cal["results"][2]["surface"].is_null(), "{}", cal["results"]);
    let best = cal["best"].as_f64().expect("best");
    let manifest: serde_json::Value =
        serde_json::from_slice(&std::fs::read(copy.join("manifest.json")).expect("manifest")).expect("json");
    assert_eq!(manifest["occupancy_logit_threshold"].as_f64(), Some(best));
    assert_eq!(manifest["source"]["occupancy_calibration"]["split"], "val");
    assert!(std::fs::read_to_string(dir.0.join("cal/calibration.md")).expect("md").contains(&format!("**{best}**")));
    let o = std::process::Command::new(sgnn)
        .args(["eval", "--occupancy-threshold", "100", "--renders", "0", "-m"])
        .arg(&copy)
        .arg("--data")
        .arg(&data)
        .arg("-o")
        .arg(dir.0.join("eval-100"))
        .output()
        .expect("eval");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let md = std::fs::read_to_string(dir.0.join("eval-100/summary.md")).expect("summary.md");
    assert!(md.contains("occupancy logit > 100"), "{md}");

    // The calibrated acceptance: fitted on the validation split (the test split refused), stored
    // with --apply, then scored by eval with the completion --min-precision keeps.
    let fit = |split: &str, out: &std::path::Path| calibrate_with(&["--acceptance"], split, out);
    let o = fit("test", &dir.0.join("acc-test"));
    assert!(!o.status.success() && String::from_utf8_lossy(&o.stderr).contains("test split"));
    let o = fit("val", &dir.0.join("acc"));
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let acc: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.0.join("acc/acceptance.json")).expect("acceptance.json")).expect("json");
    let manifest: serde_json::Value =
        serde_json::from_slice(&std::fs::read(copy.join("manifest.json")).expect("manifest")).expect("json");
    assert_eq!(manifest["acceptance"]["weights"], acc["model"]["weights"], "--apply stores the fitted model");
    assert_eq!(manifest["acceptance"]["source"]["fitted_on"]["split"], "val");
    let samples = acc["calibrated"]["samples"].as_u64().expect("samples");
    assert!(samples > 0 && acc["calibrated"]["ece"].as_f64().is_some_and(|e| (0.0..=1.0).contains(&e)), "{acc:#}");
    let o = std::process::Command::new(sgnn)
        .args(["eval", "--min-precision", "0.8", "--renders", "0", "-m"])
        .arg(&copy)
        .arg("--data")
        .arg(&data)
        .arg("-o")
        .arg(dir.0.join("eval-acc"))
        .output()
        .expect("eval");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let md = std::fs::read_to_string(dir.0.join("eval-acc/summary.md")).expect("summary.md");
    assert!(md.contains("Confidence of the completed voxels") && md.contains("| sgnn-minprec0.8 |"), "{md}");
    let scene: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.0.join("eval-acc/scenes/scene_0002.json")).expect("scene")).expect("json");
    let c = &scene["confidence"];
    assert!(c["sgnn"]["calibrated"]["samples"].as_u64().is_some(), "{c:#}");
    let kept = &c["sgnn-minprec0.8"];
    assert!(kept["accepted"]["expected_precision"].as_f64().is_some_and(|e| e == 0.0 || e >= 0.8 - 1e-6), "{kept:#}");
    assert!(scene["invention"]["blended-minprec0.8"]["area_m2"].as_f64().is_some(), "{}", scene["invention"]);

    // A checkpoint through burn and its exported bundle through the runtime give the same metrics.
    let cfg = dir.0.join("tiny.json");
    std::fs::write(
        &cfg,
        r#"{"seed": 1, "voxel_size": 0.1, "model": {"levels": 3, "encoder_dim": 4, "dense": {"enc": [6, 8], "dec": [8, 6], "c_out": 6}, "refine_dim": 4, "fcn_scales": 2},
            "crop": {"dims": [16, 16, 32], "levels": 3, "min_input_voxels": 20}, "schedule": {"level_iterations": 2, "fade": 0},
            "batch_size": 2, "iterations": 8, "checkpoint_every": 8, "validate_every": 0}"#,
    )
    .expect("config");
    let run = dir.0.join("run");
    let o = std::process::Command::new(sgnn)
        .args(["train", "--config"])
        .arg(&cfg)
        .arg("--data")
        .arg(&data)
        .arg("-o")
        .arg(&run)
        .output()
        .expect("train");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let exported = dir.0.join("bundle");
    let o = std::process::Command::new(sgnn).arg("export").arg(&run).arg("-o").arg(&exported).output().expect("export");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    // The run's configuration, log and curves travel with the bundle.
    let log = std::fs::read_to_string(exported.join("training/metrics.jsonl")).expect("training log in the bundle");
    assert_eq!(log.lines().filter(|l| l.contains("\"train\"")).count(), 8, "one line per iteration");
    assert!(exported.join("training/config.json").is_file() && exported.join("training/curves.png").is_file());
    // So does what it was trained on: the synthetic source, its generator, a fingerprint.
    let sources: serde_json::Value =
        serde_json::from_slice(&std::fs::read(exported.join("training/data.json")).expect("training data in the bundle"))
            .expect("json");
    let source = &sources[0];
    assert_eq!(
        (source["kind"].as_str(), source["train_scenes"].as_u64(), source["val_scenes"].as_u64()),
        (Some("synthetic"), Some(1), Some(1))
    );
    assert_eq!(source["room_generator_version"].as_u64(), Some(u64::from(sgnn_runtime::scene::ROOM_GENERATOR_VERSION)));
    assert_eq!(source["fingerprint"].as_str().map(str::len), Some(16), "{source}");
    let eval = |args: &[&std::ffi::OsStr], out: &std::path::Path| -> serde_json::Value {
        let o = std::process::Command::new(sgnn)
            .arg("eval")
            .args(args)
            .arg("--data")
            .arg(&data)
            .arg("--renders")
            .arg("0")
            .arg("-o")
            .arg(out)
            .output()
            .expect("eval");
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        serde_json::from_slice(&std::fs::read(out.join("scenes/scene_0002.json")).expect("scene json")).expect("json")
    };
    let burn = eval(&["--checkpoint".as_ref(), run.as_os_str()], &dir.0.join("eval-burn"));
    let rt = eval(&["-m".as_ref(), exported.as_os_str()], &dir.0.join("eval-runtime"));
    for region in ["entire", "unobserved", "near_reference", "near_predicted", "near_input"] {
        let (a, b) = (&burn["vs_target"]["sgnn"][region], &rt["vs_target"]["sgnn"][region]);
        match (a.as_f64(), b.as_f64()) {
            (Some(x), Some(y)) => assert!((x - y).abs() < 1e-4, "{region}: burn {x} vs runtime {y}"),
            _ => assert_eq!(a, b, "{region}"),
        }
    }
}
