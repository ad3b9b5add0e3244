//! Shared test helpers: scratch folders, the binaries, the glTF validator, analytic scans.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use sgnn_runtime::fusion::{FusionParams, Integrator, TsdfVolume};
use sgnn_runtime::geometry::{CameraToWorld, PinholeIntrinsics, UpAlignment, Vec3};
use sgnn_runtime::scene::AnalyticScene;

/// The workspace root.
pub fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).parent().map(Path::to_path_buf).unwrap_or_default()
}

/// A scratch folder removed when dropped.
pub struct Scratch(pub PathBuf);

impl Scratch {
    pub fn new(name: &str) -> Scratch {
        let dir = std::env::temp_dir().join(format!("sgnn-test-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).expect("create scratch folder");
        Scratch(dir)
    }

    pub fn path(&self, p: &str) -> PathBuf {
        self.0.join(p)
    }

    /// Names of the files in the folder (not recursive), sorted.
    pub fn files(&self) -> Vec<String> {
        let mut v: Vec<String> =
            std::fs::read_dir(&self.0).expect("list").flatten().map(|e| e.file_name().to_string_lossy().into_owned()).collect();
        v.sort();
        v
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        if std::env::var_os("SGNN_KEEP_TEST_FILES").is_none() {
            let _ = std::fs::remove_dir_all(&self.0);
        }
    }
}

/// The `sgnn-infer` binary of this build (cargo builds it for this package's integration tests).
pub fn sgnn_infer() -> &'static Path {
    Path::new(env!("CARGO_BIN_EXE_sgnn-infer"))
}

/// Runs `sgnn-infer` with `args`.
pub fn run_infer(args: &[&str]) -> Output {
    Command::new(sgnn_infer()).args(args).env("RUST_LOG", "warn").output().expect("run sgnn-infer")
}

pub fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

pub fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// The glTF validator's verdict on a file: `Ok(report line)` when it ran, `Err(reason)` when it
/// is not installed. Missing is a failure when `SGNN_REQUIRE_VALIDATOR=1` (the test command sets it).
pub fn validate_gltf(path: &Path) -> Result<serde_json::Value, String> {
    let script = root().join("scripts/validate-gltf.cjs");
    let out = Command::new("node").arg(&script).arg(path).output();
    let required = std::env::var("SGNN_REQUIRE_VALIDATOR").is_ok_and(|v| v == "1");
    let missing = |why: String| {
        assert!(!required, "glTF validator required (SGNN_REQUIRE_VALIDATOR=1) but unavailable: {why}");
        eprintln!("skipping glTF validation: {why} (install with scripts/test.sh)");
        Err(why)
    };
    let out = match out {
        Ok(o) => o,
        Err(e) => return missing(format!("node not runnable: {e}")),
    };
    if out.status.code() == Some(2) {
        return missing(String::from_utf8_lossy(&out.stderr).trim().to_string());
    }
    let text = String::from_utf8_lossy(&out.stdout);
    let line = text.lines().next().unwrap_or_default();
    let report: serde_json::Value = serde_json::from_str(line).unwrap_or_else(|e| panic!("validator output {text:?}: {e}"));
    Ok(report)
}

/// A GLB read back by glTF-Transform (`scripts/read-gltf.mjs`, an independent decoder with
/// KHR_mesh_quantization and EXT_meshopt_compression): `Ok(json)` when it ran, `Err(reason)`
/// when it is not installed (a failure under `SGNN_REQUIRE_VALIDATOR=1`, as for the validator).
pub fn read_gltf_independently(path: &Path) -> Result<serde_json::Value, String> {
    let script = root().join("scripts/read-gltf.mjs");
    let required = std::env::var("SGNN_REQUIRE_VALIDATOR").is_ok_and(|v| v == "1");
    let missing = |why: String| {
        assert!(!required, "glTF-Transform required (SGNN_REQUIRE_VALIDATOR=1) but unavailable: {why}");
        eprintln!("skipping the independent glTF read-back: {why} (install with scripts/test.sh)");
        Err(why)
    };
    let out = match Command::new("node").arg(&script).arg(path).output() {
        Ok(o) => o,
        Err(e) => return missing(format!("node not runnable: {e}")),
    };
    if out.status.code() == Some(2) {
        return missing(String::from_utf8_lossy(&out.stderr).trim().to_string());
    }
    assert!(out.status.success(), "{}: {}", path.display(), String::from_utf8_lossy(&out.stderr));
    serde_json::from_slice(&out.stdout).map_err(|e| panic!("read-gltf output: {e}"))
}

/// Asserts that the validator (if available) finds zero errors and zero warnings.
pub fn assert_valid_gltf(path: &Path) {
    if let Ok(r) = validate_gltf(path) {
        assert_eq!(r["errors"], 0, "{}: {r:#}", path.display());
        assert_eq!(r["warnings"], 0, "{}: {r:#}", path.display());
    }
}

/// A camera looking at `target` from `eye` with world up +z.
pub fn look(eye: [f64; 3], target: [f64; 3]) -> CameraToWorld {
    let up =
        if (eye[0] - target[0]).abs() < 1e-9 && (eye[1] - target[1]).abs() < 1e-9 { Vec3::new(0.0, 1.0, 0.0) } else { Vec3::Z };
    CameraToWorld::look_at(Vec3::new(eye[0], eye[1], eye[2]), Vec3::new(target[0], target[1], target[2]), up).expect("pose")
}

/// Cameras all around `centre` at `distance`: rings at several elevations plus both poles.
pub fn orbit(centre: [f64; 3], distance: f64) -> Vec<CameraToWorld> {
    let mut poses = Vec::new();
    for (elev, n) in [(-60.0f64, 6), (-25.0, 10), (0.0, 12), (25.0, 10), (60.0, 6)] {
        for i in 0..n {
            let a = (i as f64 / n as f64) * std::f64::consts::TAU + elev.to_radians();
            let (e, r) = (elev.to_radians(), distance);
            let eye = [centre[0] + r * e.cos() * a.cos(), centre[1] + r * e.cos() * a.sin(), centre[2] + r * e.sin()];
            poses.push(look(eye, centre));
        }
    }
    poses.push(look([centre[0], centre[1], centre[2] + distance], centre));
    poses.push(look([centre[0], centre[1], centre[2] - distance], centre));
    poses
}

/// A 320×240 camera with a ~58° horizontal field of view.
pub fn camera() -> PinholeIntrinsics {
    PinholeIntrinsics::new(320, 240, 290.0, 290.0, 159.5, 119.5).expect("camera")
}

/// Renders `scene` from `poses` and fuses the frames.
pub fn fuse_scene(scene: &AnalyticScene, poses: &[CameraToWorld], params: FusionParams) -> TsdfVolume {
    let k = camera();
    let mut integrator = Integrator::new(params, UpAlignment::NONE).expect("params");
    for p in poses {
        let image = scene.render_depth(&k, p, params.depth_max as f64);
        integrator.integrate(&image, &k, p);
    }
    integrator.into_volume()
}

/// CRC-32 (ISO-HDLC), as PNG chunks use it.
pub fn crc32(bytes: &[u8]) -> u32 {
    let mut c = 0xFFFF_FFFFu32;
    for &b in bytes {
        c ^= u32::from(b);
        for _ in 0..8 {
            c = if c & 1 == 1 { 0xEDB8_8320 ^ (c >> 1) } else { c >> 1 };
        }
    }
    !c
}

/// Rewrites the CRC of every whole chunk of a PNG (after the 8-byte signature), so that a
/// mutated file reaches the decoder's parsing instead of failing its checksum.
pub fn fix_png_crcs(v: &mut [u8]) {
    let mut at = 8;
    while at + 12 <= v.len() {
        let len = u32::from_be_bytes([v[at], v[at + 1], v[at + 2], v[at + 3]]) as usize;
        let Some(end) = (at + 8).checked_add(len).filter(|&e| e + 4 <= v.len()) else { return };
        let crc = crc32(&v[at + 4..end]);
        v[end..end + 4].copy_from_slice(&crc.to_be_bytes());
        at = end + 4;
    }
}
