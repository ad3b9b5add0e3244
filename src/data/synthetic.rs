//! Synthetic training data: procedural rooms scanned along a handheld path with a depth-sensor
//! model, written in the readers' layout, with the ground-truth, target (all frames) and input
//! (a subset) TSDFs of every scene on one grid.

use std::path::{Path, PathBuf};

use indicatif::ProgressBar;
use rayon::prelude::*;
use sgnn_runtime::SplitMix64;
use sgnn_runtime::fusion::{FuseScanError, FusionParams, FusionReport, TsdfVolume, fuse_scan};
use sgnn_runtime::geometry::{CameraToWorld, PinholeIntrinsics, UpAlignment};
use sgnn_runtime::scan::{DepthImage, FrameSelection, Scan, ScanError, ScanLayout, ScanOptions, ScanWriteError, ScanWriter};
use sgnn_runtime::scene::{GroundTruthError, RoomDescription, SensorModel, TrajectoryConfig, demo_camera};
use sgnn_runtime::tsdf::{TsdfFileError, write_tsdf};

/// Why generating the dataset failed.
#[derive(Debug, thiserror::Error)]
pub enum GenerateError {
    /// A folder or file could not be written.
    #[error("{path}: {source}")]
    Io {
        /// The path.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// A scan could not be written.
    #[error(transparent)]
    Write(#[from] ScanWriteError),
    /// A written scan could not be read back.
    #[error(transparent)]
    Scan(#[from] ScanError),
    /// Fusion failed.
    #[error(transparent)]
    Fuse(#[from] FuseScanError),
    /// The ground truth failed.
    #[error(transparent)]
    GroundTruth(#[from] GroundTruthError),
    /// A TSDF could not be written.
    #[error(transparent)]
    Tsdf(#[from] TsdfFileError),
}

/// How to generate a dataset.
#[derive(Clone, Debug, serde::Serialize)]
pub struct GenerateOptions {
    /// Number of scenes (split 80 / 10 / 10 into train, val, test, at least one each for ≥ 3).
    pub scenes: usize,
    /// Seed of the whole dataset; scene `i` uses seed `seed·1_000_003 + i`.
    pub seed: u64,
    /// Frames per scan. Default 100.
    pub frames: usize,
    /// Furniture per 4 m² of floor. Default 1.
    pub density: f64,
    /// The input's frames. Default `random:0.5` (the paper removes about half).
    pub input_frames: String,
    /// Fusion parameters (2 cm, τ = 3 voxels).
    pub fusion: FusionParams,
    /// The sensor model.
    pub sensor: SensorModel,
    /// Put every scene in this split (`train`, `val` or `test`) instead of 80/10/10, e.g. for a
    /// held-out test set from its own seed.
    pub split: Option<String>,
    /// Camera path: `handheld` (a ScanNet-like walk, default) or `panoramas` (tripod turns at
    /// three stations, Matterport-like).
    pub trajectory: String,
    /// Depth image width and height (320×240 default; 640×480 doubles the focal length).
    pub resolution: [u32; 2],
    /// Keep the rendered scan (`scan/`, about half of a scene's disk space at 4 cm: 30 MB with,
    /// 14–19 MB without) after fusing it. Default true.
    pub keep_scan: bool,
    /// Share of the walkable area's longer horizontal side, from its low end, that the camera
    /// path stays in (and looks towards). Below 1 the scan covers part of the room: its far
    /// end is seen only within the fusion's depth range (4 m) or not at all, as in a real scan
    /// of part of a larger space, where the floor runs on past what any frame saw. In (0, 1];
    /// default 1 (the whole room).
    pub coverage: f64,
    /// Share of a handheld walk's frames that look up at the upper walls and the ceiling's edge
    /// (`TrajectoryConfig::look_up_share`); the rest look at 0.3–1.2 m above the floor. In
    /// [0, 1]; default 0 (every frame looks down: the test rooms' walk, which never sees a
    /// ceiling).
    pub look_up: f64,
}

impl Default for GenerateOptions {
    fn default() -> Self {
        GenerateOptions {
            scenes: 10,
            seed: 0,
            frames: 100,
            density: 1.0,
            input_frames: "random:0.5".into(),
            fusion: FusionParams::default(),
            sensor: SensorModel::default(),
            split: None,
            keep_scan: true,
            trajectory: "handheld".into(),
            resolution: [320, 240],
            coverage: 1.0,
            look_up: 0.0,
        }
    }
}

/// A fused volume and its report.
pub(crate) type Fused = (TsdfVolume, FusionReport);

/// Renders `poses` with `render`, applies `sensor` (frame `f`'s noise seeded from `seed` and
/// `f`, so the files do not depend on the thread count), writes the scan to `scan_dir` in this
/// project's layout, and fuses the target (all frames) and the input (`selection`) on one grid.
/// `progress` advances per rendered frame.
#[allow(clippy::too_many_arguments)]
pub(crate) fn scan_and_fuse(
    scan_dir: &Path,
    poses: &[CameraToWorld],
    k: PinholeIntrinsics,
    sensor: &SensorModel,
    seed: u64,
    fusion: FusionParams,
    selection: &FrameSelection,
    render: &(dyn Fn(&CameraToWorld) -> DepthImage + Sync),
    progress: &ProgressBar,
) -> Result<(Fused, Fused), GenerateError> {
    let images: Vec<_> = poses
        .par_iter()
        .enumerate()
        .map(|(f, pose)| {
            let mut noise = SplitMix64::new(seed ^ (f as u64 + 1).wrapping_mul(0x9E37_79B9_7F4A_7C15));
            let image = sensor.apply(&render(pose), &k, &mut noise);
            progress.inc(1);
            image
        })
        .collect();
    let mut writer = ScanWriter::create(scan_dir, ScanLayout::Sgnn, k)?;
    for (image, pose) in images.iter().zip(poses) {
        writer.push(image, pose)?;
    }
    writer.finish()?;
    let scan = Scan::open(scan_dir, &ScanOptions::default())?;
    let hidden = ProgressBar::hidden();
    let target = fuse_scan(&scan, &FrameSelection::All, fusion, UpAlignment::NONE, &hidden)?;
    let input = fuse_scan(&scan, selection, fusion, UpAlignment::NONE, &hidden)?;
    Ok((target, input))
}

/// Writes `path`: the surfaces of `volumes` side by side (top-down and oblique, shaded).
pub fn write_preview(path: &Path, volumes: &[&sgnn_runtime::fusion::TsdfVolume]) -> Result<(), GenerateError> {
    use sgnn_runtime::mesh::{View, marching_cubes, render_panels};
    let meshes: Vec<_> = volumes.iter().filter_map(|v| marching_cubes(v).ok()).collect();
    let refs: Vec<_> = meshes.iter().collect();
    let tints = [[170, 190, 220], [170, 215, 170], [230, 175, 180], [225, 205, 160]];
    let Some(img) = render_panels(&refs, &tints, &[View::TopDown, View::Oblique], (400, 300)) else { return Ok(()) };
    let bytes =
        img.to_png().map_err(|e| GenerateError::Io { path: path.into(), source: std::io::Error::other(e.to_string()) })?;
    sgnn_runtime::atomic_write_bytes(path, &bytes).map_err(io(path))
}

/// The split of scene `i` of `n`.
pub fn split_of(i: usize, n: usize) -> &'static str {
    let (val, test) = ((n / 10).max(usize::from(n >= 3)), (n / 10).max(usize::from(n >= 3)));
    if i < n - val - test {
        "train"
    } else if i < n - test {
        "val"
    } else {
        "test"
    }
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> GenerateError + '_ {
    move |source| GenerateError::Io { path: path.into(), source }
}

/// Generates the dataset into `out/<split>/scene_NNNN/` (`scene.json`, `scan/`, `gt.tsdf`,
/// `target.tsdf`, `input.tsdf`, and for test scenes `preview.png`: input, target and ground
/// truth side by side) and `out/dataset.json`. `progress` advances per scene.
pub fn generate_dataset(
    out: &Path,
    options: &GenerateOptions,
    progress: &ProgressBar,
) -> Result<serde_json::Value, GenerateError> {
    if !(options.coverage > 0.0 && options.coverage <= 1.0) {
        return Err(GenerateError::Io {
            path: out.into(),
            source: std::io::Error::new(
                std::io::ErrorKind::InvalidInput,
                format!("coverage must be in (0, 1] (got {})", options.coverage),
            ),
        });
    }
    if !(0.0..=1.0).contains(&options.look_up) {
        return Err(GenerateError::Io {
            path: out.into(),
            source: std::io::Error::new(
                std::io::ErrorKind::InvalidInput,
                format!("the share of frames looking up must be in [0, 1] (got {})", options.look_up),
            ),
        });
    }
    let selection: FrameSelection = options.input_frames.parse().map_err(|e| GenerateError::Io {
        path: out.into(),
        source: std::io::Error::new(std::io::ErrorKind::InvalidInput, format!("{e}")),
    })?;
    std::fs::create_dir_all(out).map_err(io(out))?;
    progress.set_length(options.scenes as u64);
    let mut scenes = Vec::new();
    for i in 0..options.scenes {
        let seed = options.seed.wrapping_mul(1_000_003).wrapping_add(i as u64);
        let split = options.split.as_deref().unwrap_or_else(|| split_of(i, options.scenes));
        let dir = out.join(split).join(format!("scene_{i:04}"));
        std::fs::create_dir_all(&dir).map_err(io(&dir))?;
        let room = RoomDescription::generate(seed, options.density);
        let json = serde_json::to_string_pretty(&room).unwrap_or_default();
        let p = dir.join("scene.json");
        sgnn_runtime::atomic_write_bytes(&p, json.as_bytes()).map_err(io(&p))?;
        // Scan: render, apply the sensor, write in this project's layout.
        let scene = room.scene();
        let base = demo_camera();
        let f = options.resolution[0] as f64 / base.width as f64;
        let k = PinholeIntrinsics {
            width: options.resolution[0],
            height: options.resolution[1],
            fx: base.fx * f,
            fy: base.fy * f,
            cx: (options.resolution[0] as f64 - 1.0) / 2.0,
            cy: (options.resolution[1] as f64 - 1.0) / 2.0,
        };
        let [x, y, z] = room.size;
        let (lo, mut hi) = room.walkable();
        if options.coverage < 1.0 {
            if hi.x - lo.x >= hi.y - lo.y {
                hi.x = lo.x + options.coverage * (hi.x - lo.x);
            } else {
                hi.y = lo.y + options.coverage * (hi.y - lo.y);
            }
        }
        let mut rng = SplitMix64::new(seed ^ 0x5CA7);
        let poses = if options.trajectory == "panoramas" {
            let per_station = options.frames.div_ceil(9).max(1);
            TrajectoryConfig::default().panoramas(lo, hi, 3, per_station, &mut rng)
        } else {
            TrajectoryConfig { look_up_share: options.look_up, ..Default::default() }.handheld(lo, hi, options.frames, &mut rng)
        };
        let scan_dir = dir.join("scan");
        let reach = 2.0 * (x + y + z);
        let ((target, t_rep), (input, i_rep)) = scan_and_fuse(
            &scan_dir,
            &poses,
            k,
            &options.sensor,
            seed,
            options.fusion,
            &selection,
            &|pose| scene.render_depth(&k, pose, reach),
            &ProgressBar::hidden(),
        )?;
        let grid = *target.grid();
        let pad = 4.0 * options.fusion.voxel_size as f64;
        let gt = scene.ground_truth_volume(grid, options.fusion.truncation_voxels, [-pad; 3], [x + pad, y + pad, z + pad])?;
        let source = |role: &str, frames: usize| serde_json::json!({ "scene": i, "seed": seed, "role": role, "frames_used": frames, "fusion": options.fusion });
        write_tsdf(&dir.join("target.tsdf"), &target, source("target", t_rep.frames_used))?;
        write_tsdf(&dir.join("input.tsdf"), &input, source("input", i_rep.frames_used))?;
        write_tsdf(&dir.join("gt.tsdf"), &gt, source("ground truth", 0))?;
        if split == "test" {
            write_preview(&dir.join("preview.png"), &[&input, &target, &gt])?;
        }
        if !options.keep_scan {
            std::fs::remove_dir_all(&scan_dir).map_err(io(&scan_dir))?;
        }
        scenes.push(serde_json::json!({
            "name": format!("scene_{i:04}"), "split": split, "seed": seed, "size_m": room.size,
            "furniture": room.furniture.len(), "openings": room.openings.len(), "l_shaped": room.corner.is_some(),
            "ceiling": room.ceiling, "frames": poses.len(), "coverage": options.coverage, "look_up": options.look_up,
            "input_frames": i_rep.frames_used, "target_voxels": target.stats().fused_voxels,
            "input_voxels": input.stats().fused_voxels, "gt_voxels": gt.stats().fused_voxels,
        }));
        progress.inc(1);
    }
    let summary = serde_json::json!({
        "format": "sgnn-synthetic",
        "version": 1,
        "room_generator_version": sgnn_runtime::scene::ROOM_GENERATOR_VERSION,
        "options": options,
        "scenes": scenes
    });
    let p = out.join("dataset.json");
    sgnn_runtime::atomic_write_bytes(&p, format!("{summary:#}\n").as_bytes()).map_err(io(&p))?;
    Ok(summary)
}
