//! The up direction estimated without a gravity file, on rooms rendered with a known up and
//! turned by random world rotations, and `fuse --up auto` through the binary.

use sgnn_runtime::SplitMix64;
use sgnn_runtime::geometry::{CameraToWorld, Mat3, Rigid3, Vec3};
use sgnn_runtime::scan::{estimate_up, up_from_cameras};
use sgnn_runtime::scene::{RoomDescription, TrajectoryConfig};

use crate::support::{Scratch, camera, run_infer, stderr};

fn degrees(a: Vec3, b: Vec3) -> f64 {
    a.dot(b).clamp(-1.0, 1.0).acos().to_degrees()
}

fn about_z(angle: f64) -> Mat3 {
    let (c, s) = (angle.cos(), angle.sin());
    Mat3 { rows: [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]] }
}

/// A random rotation: a random heading about z, then z tilted onto a random direction.
fn random_rotation(rng: &mut SplitMix64) -> Mat3 {
    let dir = Vec3::new(rng.normal(), rng.normal(), rng.normal()).normalized().expect("non-zero");
    Mat3::rotation_between(Vec3::Z, dir).mul(&about_z(rng.unit_f64() * std::f64::consts::TAU))
}

#[test]
fn up_is_recovered_under_random_world_rotations() {
    let k = camera();
    for seed in 0..4u64 {
        let mut rng = SplitMix64::new(100 + seed);
        let room = RoomDescription::generate(seed, 1.0);
        let scene = room.scene();
        let (lo, hi) = room.walkable();
        let cfg = TrajectoryConfig::default();
        let poses = if seed % 2 == 0 { cfg.handheld(lo, hi, 60, &mut rng) } else { cfg.panoramas(lo, hi, 3, 6, &mut rng) };
        // Real cameras are rolled a little: up to ±4° about the optical axis.
        let rolled: Vec<CameraToWorld> = poses
            .iter()
            .map(|p| {
                let roll = (rng.unit_f64() - 0.5) * 8f64.to_radians();
                CameraToWorld(Rigid3 { rotation: p.0.rotation.mul(&about_z(roll)), translation: p.0.translation })
            })
            .collect();
        let images: Vec<_> = rolled.iter().step_by(3).map(|p| scene.render_depth(&k, p, 8.0)).collect();
        let q = random_rotation(&mut rng);
        let turned: Vec<CameraToWorld> = rolled
            .iter()
            .map(|p| CameraToWorld(Rigid3 { rotation: q.mul(&p.0.rotation), translation: q.apply(p.0.translation) }))
            .collect();
        let truth = q.apply(Vec3::Z);
        let frames = images.iter().zip(turned.iter().step_by(3));
        let e = estimate_up(&turned, frames, &k).expect("poses");
        let (err, cam_err) = (degrees(e.up, truth), degrees(e.from_cameras, truth));
        assert!(cam_err < 4.0, "seed {seed}: the cameras alone are off by {cam_err:.2}°");
        assert!(err < 0.5, "seed {seed}: refined up is off by {err:.2}° (cameras {cam_err:.2}°, {e:?})");
        assert!(e.plane_support >= 200 && e.camera_confidence > 0.9, "{e:?}");
    }
    // One viewing direction only: the x axes span no plane; the image-down direction is used.
    let one = CameraToWorld::look_at(Vec3::new(0.0, 0.0, 1.5), Vec3::new(3.0, 0.0, 1.0), Vec3::Z).expect("pose");
    let (up, confidence) = up_from_cameras(&[one, one]).expect("a pose");
    assert!(confidence == 0.0 && degrees(up, Vec3::Z) < 15.0, "{up:?} {confidence}");
    assert!(up_from_cameras(&[]).is_none());
}

#[test]
fn fuse_up_auto_estimates_and_reports_it() {
    let scratch = Scratch::new("up-auto");
    let scan = scratch.path("scan");
    let o = run_infer(&[
        "demo",
        "--frames",
        "24",
        "--scan-dir",
        scan.to_str().unwrap(),
        "-o",
        scratch.path("d.glb").to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let json = scratch.path("s.json");
    let o = run_infer(&[
        "fuse",
        scan.to_str().unwrap(),
        "--voxel-size",
        "0.08",
        "--up",
        "auto",
        "-o",
        scratch.path("f.tsdf").to_str().unwrap(),
        "--summary-json",
        json.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&std::fs::read(&json).expect("summary")).expect("json");
    assert_eq!(v["up"]["source"], "estimated", "{v}");
    let up: Vec<f64> = v["up"]["up"].as_array().expect("up").iter().map(|c| c.as_f64().expect("number")).collect();
    let err = degrees(Vec3::new(up[0], up[1], up[2]), Vec3::Z);
    assert!(err < 1.0, "the demo room is z-up; estimated {up:?} ({err:.2}°)");
    let o = run_infer(&["fuse", scan.to_str().unwrap(), "--up", "sideways", "-o", scratch.path("g.tsdf").to_str().unwrap()]);
    assert!(!o.status.success() && stderr(&o).contains("auto or none"), "{}", stderr(&o));
}
