//! Scans of any triangle mesh (OBJ or PLY): the same handheld capture, sensor model, fusion and
//! files as the procedural rooms, with the mesh's truncation band as the ground truth.

use std::path::Path;

use indicatif::ProgressBar;
use sgnn_runtime::SplitMix64;
use sgnn_runtime::fusion::FusionParams;
use sgnn_runtime::geometry::Vec3;
use sgnn_runtime::mesh::mesh_to_tsdf;
use sgnn_runtime::scan::FrameSelection;
use sgnn_runtime::scene::{MeshScene, SensorModel, TrajectoryConfig, demo_camera};
use sgnn_runtime::tsdf::write_tsdf;

use super::GenerateError;
use super::synthetic::{scan_and_fuse, write_preview};

/// How to scan a mesh.
#[derive(Clone, Debug, serde::Serialize)]
pub struct MeshScanOptions {
    /// Frames of the handheld walk. Default 100.
    pub frames: usize,
    /// Seed of the trajectory and the sensor noise.
    pub seed: u64,
    /// The input's frames. Default `random:0.5`.
    pub input_frames: String,
    /// Fusion parameters.
    pub fusion: FusionParams,
    /// The sensor model.
    pub sensor: SensorModel,
    /// The mesh is Y-up (rotated to our z-up frame).
    pub y_up: bool,
}

impl Default for MeshScanOptions {
    fn default() -> Self {
        MeshScanOptions {
            frames: 100,
            seed: 0,
            input_frames: "random:0.5".into(),
            fusion: FusionParams::default(),
            sensor: SensorModel::default(),
            y_up: false,
        }
    }
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> GenerateError + '_ {
    move |source| GenerateError::Io { path: path.into(), source }
}

/// Scans `mesh` (metres) into `out/` (`scene.json`, `scan/`, `gt.tsdf` — the mesh's band only,
/// marked incomplete —, `target.tsdf`, `input.tsdf`, `preview.png`).
pub fn scan_mesh(
    mesh: &Path,
    out: &Path,
    options: &MeshScanOptions,
    progress: &ProgressBar,
) -> Result<serde_json::Value, GenerateError> {
    let invalid = |what: String| GenerateError::Io {
        path: mesh.into(),
        source: std::io::Error::new(std::io::ErrorKind::InvalidData, what),
    };
    let selection: FrameSelection = options.input_frames.parse().map_err(|e| invalid(format!("{e}")))?;
    let scene = MeshScene::load(mesh, options.y_up).map_err(|e| invalid(e.to_string()))?;
    let (lo, hi) = scene.mesh.bounds().ok_or_else(|| invalid("empty mesh".into()))?;
    let (lo, hi) = (Vec3::new(lo[0] as f64, lo[1] as f64, lo[2] as f64), Vec3::new(hi[0] as f64, hi[1] as f64, hi[2] as f64));
    std::fs::create_dir_all(out).map_err(io(out))?;
    let k = demo_camera();
    let mut rng = SplitMix64::new(options.seed ^ 0x5CA7);
    let poses = TrajectoryConfig::default().handheld(lo, hi, options.frames, &mut rng);
    progress.set_length(poses.len() as u64);
    let reach = 2.0 * (hi - lo).norm();
    let ((target, t_rep), (input, i_rep)) = scan_and_fuse(
        &out.join("scan"),
        &poses,
        k,
        &options.sensor,
        options.seed,
        options.fusion,
        &selection,
        &|pose| scene.render_depth(&k, pose, reach),
        progress,
    )?;
    let gt = mesh_to_tsdf(&scene.mesh, *target.grid(), options.fusion.truncation_voxels);
    let source = |role: &str, frames: usize| serde_json::json!({ "mesh": mesh.display().to_string(), "role": role, "frames_used": frames, "fusion": options.fusion });
    write_tsdf(&out.join("target.tsdf"), &target, source("target", t_rep.frames_used))?;
    write_tsdf(&out.join("input.tsdf"), &input, source("input", i_rep.frames_used))?;
    let mut g = source("ground truth", 0);
    g["complete"] = serde_json::json!(false);
    write_tsdf(&out.join("gt.tsdf"), &gt, g)?;
    write_preview(&out.join("preview.png"), &[&input, &target, &gt])?;
    let summary = serde_json::json!({
        "mesh": mesh.display().to_string(), "triangles": scene.mesh.triangles.len(), "bounds_m": [[lo.x, lo.y, lo.z], [hi.x, hi.y, hi.z]],
        "options": options, "frames": poses.len(), "input_frames": i_rep.frames_used,
        "target_voxels": target.stats().fused_voxels, "input_voxels": input.stats().fused_voxels, "gt_voxels": gt.stats().fused_voxels,
    });
    let p = out.join("scene.json");
    sgnn_runtime::atomic_write_bytes(&p, format!("{summary:#}\n").as_bytes()).map_err(io(&p))?;
    Ok(summary)
}
