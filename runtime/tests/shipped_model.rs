//! The shipped default model (`models/default`, made by `scripts/ship_model.sh`): it loads and
//! validates, and it completes the built-in demo room against the room's analytic geometry — the
//! floor that the camera loop never saw gets filled in, and what the model adds inside the room
//! lies on the scene's true surfaces.

use std::path::PathBuf;

use sgnn_runtime::bundle::{Bundle, CompletionRule, DEFAULT_RULE, blend_completion, complete_parts, complete_volume};
use sgnn_runtime::fusion::{FusionParams, Integrator, TsdfVolume};
use sgnn_runtime::geometry::{UpAlignment, Vec3};
use sgnn_runtime::mesh::marching_cubes;
use sgnn_runtime::scene::{AnalyticScene, demo_camera, demo_room, demo_trajectory};

fn default_model() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../models/default")
}

/// The demo room scanned along `frames` poses of the demo loop at `voxel_size` (z is up already).
fn scan_demo(params: FusionParams, frames: usize) -> TsdfVolume {
    let (scene, camera) = (demo_room(), demo_camera());
    let mut integrator = Integrator::new(params, UpAlignment::from_up(Vec3::Z).expect("up")).expect("fusion params");
    for pose in demo_trajectory(frames) {
        integrator.integrate(&scene.render_depth(&camera, &pose, 8.0), &camera, &pose);
    }
    integrator.into_volume()
}

/// A floor point of the demo room away from the walls and the furniture's footprints.
fn open_floor(x: f64, y: f64) -> bool {
    let inside = |x0: f64, x1: f64, y0: f64, y1: f64| x >= x0 && x <= x1 && y >= y0 && y <= y1;
    x.abs() < 1.8
        && y.abs() < 1.3
        && !inside(-2.0, -1.3, -1.2, 0.0) // cabinet
        && !inside(-0.95, -0.25, 0.65, 1.35) // box
        && [(0.05, -0.05), (1.15, -0.05), (0.05, 0.65), (1.15, 0.65)].iter().all(|&(lx, ly)| (x - lx).hypot(y - ly) > 0.15)
}

/// The share of the open floor (z = 0) on which `v` has a surface: a voxel within a voxel of the
/// floor with |distance| ≤ 1 voxel.
fn floor_coverage(v: &TsdfVolume) -> f64 {
    let s = v.grid().voxel_size as f64;
    let (mut covered, mut total) = (0usize, 0usize);
    for i in (-2.0 / s) as i32..=(2.0 / s) as i32 {
        for j in (-1.5 / s) as i32..=(1.5 / s) as i32 {
            if !open_floor(i as f64 * s, j as f64 * s) {
                continue;
            }
            total += 1;
            if (-1..=1).any(|k| v.sdf([i, j, k]).is_some_and(|d| d.abs() <= 1.0)) {
                covered += 1;
            }
        }
    }
    covered as f64 / total.max(1) as f64
}

/// Of the mesh vertices of `v` inside the room (2 voxels away from its walls and floor, below
/// 2 m), the share within 2 voxels of the scene's true surfaces. Above 2 m the demo loop, which
/// looks down, never sees the ceiling (at 2.6 m): its height is the model's guess (measured: the
/// model puts it near 2.3 m, the height of a typical training room), so it is not scored here.
fn precision_inside(v: &TsdfVolume, scene: &AnalyticScene) -> (f64, usize) {
    let s = v.grid().voxel_size as f64;
    let margin = 2.0 * s;
    let mesh = marching_cubes(v).expect("mesh");
    let (mut good, mut n) = (0usize, 0usize);
    for p in &mesh.positions {
        let c = Vec3::new(p[0] as f64, p[1] as f64, p[2] as f64);
        if c.x.abs() > 2.0 - margin || c.y.abs() > 1.5 - margin || c.z < margin || c.z > 2.0 {
            continue;
        }
        n += 1;
        if scene.signed_distance(c).abs() <= 2.0 * s {
            good += 1;
        }
    }
    (good as f64 / n.max(1) as f64, n)
}

/// The share of the mesh vertices of `v` outside the room: more than 2 voxels beyond its walls
/// or below its floor (the room is 4 × 3 m, its floor at z = 0).
fn outside_share(v: &TsdfVolume) -> f64 {
    let m = 2.0 * v.grid().voxel_size as f64;
    let mesh = marching_cubes(v).expect("mesh");
    let out = mesh
        .positions
        .iter()
        .filter(|p| (p[0] as f64).abs() > 2.0 + m || (p[1] as f64).abs() > 1.5 + m || (p[2] as f64) < -m)
        .count();
    out as f64 / mesh.positions.len().max(1) as f64
}

/// The share of `a`'s mesh vertices (inside the room, as in [`precision_inside`]) within 2
/// voxels of a vertex of `b`'s mesh: how much of the observed geometry the completion keeps.
fn kept(a: &TsdfVolume, b: &TsdfVolume) -> f64 {
    let s = a.grid().voxel_size as f64;
    let cell = |p: &[f32; 3]| p.map(|v| (v as f64 / (2.0 * s)).floor() as i64);
    let mut grid: std::collections::HashMap<[i64; 3], Vec<[f32; 3]>> = std::collections::HashMap::new();
    for p in &marching_cubes(b).expect("mesh").positions {
        grid.entry(cell(p)).or_default().push(*p);
    }
    let (mut hit, mut n) = (0usize, 0usize);
    for p in &marching_cubes(a).expect("mesh").positions {
        if (p[0] as f64).abs() > 2.0 - 2.0 * s || (p[1] as f64).abs() > 1.5 - 2.0 * s || (p[2] as f64) < 2.0 * s || p[2] > 2.0 {
            continue;
        }
        n += 1;
        let c = cell(p);
        let near = (-1..=1).any(|dx| {
            (-1..=1).any(|dy| {
                (-1..=1).any(|dz| {
                    grid.get(&[c[0] + dx, c[1] + dy, c[2] + dz]).is_some_and(|v| {
                        v.iter().any(|q| (0..3).map(|k| ((p[k] - q[k]) as f64).powi(2)).sum::<f64>() <= (2.0 * s).powi(2))
                    })
                })
            })
        });
        hit += near as usize;
    }
    hit as f64 / n.max(1) as f64
}

#[test]
fn the_shipped_model_completes_the_demo_room() {
    let bundle = Bundle::load(&default_model()).expect("models/default must load and validate (scripts/ship_model.sh makes it)");
    let m = &bundle.manifest;
    let params = FusionParams { voxel_size: m.voxel_size_m, truncation_voxels: m.truncation_voxels, ..FusionParams::default() };
    let input = scan_demo(params, 48);
    let done = complete_volume(&bundle, &input).expect("complete");
    let scene = demo_room();
    let (cov_in, cov_out) = (floor_coverage(&input), floor_coverage(&done.volume));
    let ((prec_in, n_in), (prec_out, n_out)) = (precision_inside(&input, &scene), precision_inside(&done.volume, &scene));
    let keep = kept(&input, &done.volume);
    println!(
        "demo room at {} m, 48 frames: open floor covered {cov_in:.3} → {cov_out:.3}; mesh vertices inside the room on the true surface {prec_in:.3} ({n_in}) → {prec_out:.3} ({n_out}); observed surface kept {keep:.3}",
        m.voxel_size_m
    );
    assert!(cov_in < 0.8, "the demo loop leaves a hole in the floor ({cov_in:.3} covered)");
    assert!(cov_out >= cov_in + 0.15 && cov_out > 0.85, "the model fills the floor: {cov_in:.3} → {cov_out:.3}");
    assert!(keep > 0.85, "the model keeps what the scan observed: {keep:.3} of its surface");
    assert!(prec_out > 0.85, "what the model predicts inside the room lies on true surfaces: {prec_out:.3}");
    // What `complete` writes by default (the default rule, then the scan's own values where it
    // observed): the floor hole stays filled, and nothing lies outside the room.
    let rule = CompletionRule::parse(DEFAULT_RULE).expect("rule").expect("a rule");
    let (kept_volume, stats) = rule.apply_to(&done, &input, &bundle.budget, None).expect("rule");
    let mut written = input.clone();
    blend_completion(&mut written, &kept_volume, &input).expect("blend");
    let (out_raw, out_kept) = (outside_share(&done.volume), outside_share(&written));
    let cov_kept = floor_coverage(&written);
    println!(
        "{DEFAULT_RULE} removed {} of {} predicted voxels in unobserved space; blended: open floor covered {cov_kept:.3}; mesh vertices outside the room {out_raw:.4} (raw) → {out_kept:.4}",
        stats.removed, stats.unobserved_predicted
    );
    assert!(cov_kept >= cov_out - 0.02, "the rule keeps the filled floor: {cov_out:.3} → {cov_kept:.3}");
    assert!(out_kept <= 0.002 && out_kept <= out_raw, "nothing outside the room: {out_raw:.4} → {out_kept:.4}");
    // What `complete` runs: every level pruned to the rule's region, then the rule. The same
    // floor and nothing outside, from fewer finest-level candidates.
    let pruned = complete_parts(&bundle, &input, None, Some(&rule)).expect("pruned");
    let mut written_pruned = input.clone();
    blend_completion(&mut written_pruned, &pruned.completion.volume, &input).expect("blend");
    let (cov_pruned, out_pruned) = (floor_coverage(&written_pruned), outside_share(&written_pruned));
    let candidates = |r: &sgnn_runtime::bundle::PlanResult| r.levels.last().map_or(0, |l| l.set.len());
    let (c_all, c_pruned) = (candidates(&done.result), candidates(&pruned.completion.result));
    println!(
        "pruned to the rule's region: finest-level candidates {c_all} → {c_pruned}; open floor covered {cov_pruned:.3}; outside {out_pruned:.4}"
    );
    // Pruning skips what lies outside the region; where the raw output hardly leaves it (this
    // room: 0.1 % of the raw vertices outside) the changed coarse context may add a few.
    assert!(c_pruned as f64 <= c_all as f64 * 1.01, "pruning adds no work: {c_all} → {c_pruned}");
    assert!((cov_pruned - cov_kept).abs() <= 0.02, "the same filled floor: {cov_kept:.3} vs {cov_pruned:.3}");
    assert!(out_pruned <= 0.002, "nothing outside the room: {out_pruned:.4}");
}

/// A procedural room (seed `seed`, the generator `sgnn data generate` uses) scanned along a noisy
/// handheld walk of 100 frames at the model's voxel size: the input (every other frame) and the
/// room's exact ground-truth TSDF.
fn synthetic_room(seed: u64, params: FusionParams) -> (TsdfVolume, TsdfVolume) {
    use sgnn_runtime::SplitMix64;
    use sgnn_runtime::scene::{RoomDescription, SensorModel, TrajectoryConfig};
    let room = RoomDescription::generate(seed, 1.0);
    let scene = room.scene();
    let k = demo_camera();
    let (lo, hi) = room.walkable();
    let poses = TrajectoryConfig::default().handheld(lo, hi, 100, &mut SplitMix64::new(seed ^ 0x5CA7));
    let [x, y, z] = room.size;
    let mut integrator = Integrator::new(params, UpAlignment::NONE).expect("fusion params");
    for (f, pose) in poses.iter().enumerate().filter(|(f, _)| f % 2 == 0) {
        let mut noise = SplitMix64::new(seed ^ (f as u64 + 1).wrapping_mul(0x9E37_79B9_7F4A_7C15));
        let image = SensorModel::default().apply(&scene.render_depth(&k, pose, 2.0 * (x + y + z)), &k, &mut noise);
        integrator.integrate(&image, &k, pose);
    }
    let input = integrator.into_volume();
    let pad = 4.0 * params.voxel_size as f64;
    let gt =
        scene.ground_truth_volume(*input.grid(), params.truncation_voxels, [-pad; 3], [x + pad, y + pad, z + pad]).expect("gt");
    (input, gt)
}

#[test]
fn min_precision_on_synthetic_rooms_meets_its_precision() {
    use sgnn_runtime::bundle::{CompletedVoxels, accept};
    let bundle = Bundle::load(&default_model()).expect("models/default");
    let model = bundle.manifest.acceptance.clone().expect("models/default ships a calibrated acceptance");
    let m = &bundle.manifest;
    let params = FusionParams { voxel_size: m.voxel_size_m, truncation_voxels: m.truncation_voxels, ..FusionParams::default() };
    // Rooms of seeds no dataset of the fit used (validation: seed 11, scenes 11·1000003 + i).
    let (mut real, mut kept, mut expected) = (0usize, 0usize, 0f64);
    for seed in [7_000_001u64, 7_000_002] {
        let (input, gt) = synthetic_room(seed, params);
        let done = complete_parts(&bundle, &input, None, None).expect("complete").completion;
        let completed = CompletedVoxels::of(&done, &input, &bundle.budget).expect("features");
        let p = completed.probabilities(&model);
        let (volume, stats) = accept(&done, &completed, &p, 0.9).expect("accept");
        let mut room_real = 0;
        for ((v, s), q) in completed.voxels.iter().zip(&completed.sdf).zip(&p) {
            if s.abs() <= 1.0 && *q >= stats.threshold {
                assert!(volume.sdf(*v).is_some(), "a kept voxel is in the output");
                room_real += usize::from(gt.sdf(*v).is_some_and(|g| g.abs() <= 2.0));
            }
        }
        println!(
            "room {seed}: kept {} of {} completed near-surface voxels at p ≥ {:.3}, expected precision {:.3}, reached {:.3}",
            stats.near_surface_kept,
            stats.near_surface_candidates,
            stats.threshold,
            stats.expected_precision,
            room_real as f64 / stats.near_surface_kept.max(1) as f64
        );
        assert!(stats.near_surface_kept * 2 > stats.near_surface_candidates, "it keeps most of the completion: {stats:?}");
        real += room_real;
        kept += stats.near_surface_kept;
        expected += f64::from(stats.expected_precision) * stats.near_surface_kept as f64;
    }
    let reached = real as f64 / kept as f64;
    println!("--min-precision 0.9 over both rooms: expected {:.3}, reached {reached:.3}", expected / kept as f64);
    assert!(reached >= 0.85, "the precision reached is within 5 points of the 0.9 asked for: {reached:.3}");
}
