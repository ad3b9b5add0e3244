//! A self-supervised training pair from one scan: input = a subset of the frames, target = all.

use std::path::{Path, PathBuf};

use indicatif::ProgressBar;
use sgnn_runtime::fusion::{FuseScanError, FusionParams, FusionReport, TsdfVolume, fuse_scan};
use sgnn_runtime::geometry::UpAlignment;
use sgnn_runtime::scan::{FrameSelection, Scan, ScanError, ScanOptions};
use sgnn_runtime::tsdf::{TsdfFileError, write_tsdf};

/// Why a pair could not be made.
#[derive(Debug, thiserror::Error)]
pub enum PairError {
    /// The scan could not be opened.
    #[error(transparent)]
    Scan(#[from] ScanError),
    /// Fusion failed.
    #[error(transparent)]
    Fuse(#[from] FuseScanError),
    /// A TSDF could not be written.
    #[error(transparent)]
    Write(#[from] TsdfFileError),
    /// The output folder could not be created.
    #[error("{path}: {source}")]
    Io {
        /// The folder.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
}

/// How to make a pair.
#[derive(Clone, Debug)]
pub struct PairOptions {
    /// Fusion parameters shared by input and target (one grid).
    pub fusion: FusionParams,
    /// The input's frames. Default: a seeded random half (the paper removes ≈50 % of frames).
    pub input_frames: FrameSelection,
    /// The up alignment of the grid.
    pub alignment: UpAlignment,
    /// Reader overrides.
    pub scan: ScanOptions,
}

impl Default for PairOptions {
    fn default() -> Self {
        PairOptions {
            fusion: FusionParams::default(),
            input_frames: FrameSelection::Random { fraction: 0.5, seed: 0 },
            alignment: UpAlignment::NONE,
            scan: ScanOptions::default(),
        }
    }
}

/// An input/target pair in memory.
#[derive(Debug)]
pub struct ScanPair {
    /// Fused from the selected subset.
    pub input: TsdfVolume,
    /// Fused from every frame.
    pub target: TsdfVolume,
}

/// What making a pair did.
#[derive(Clone, Debug, serde::Serialize)]
pub struct PairReport {
    /// Fusion of the input.
    pub input: FusionReport,
    /// Fusion of the target.
    pub target: FusionReport,
    /// The input's frame selection.
    pub input_frames: String,
}

/// Fuses `scan_dir` twice — the input subset and all frames — and, if `output` is given, writes
/// `input.tsdf` and `target.tsdf` there.
pub fn make_scan_pair(
    scan_dir: &Path,
    options: &PairOptions,
    output: Option<&Path>,
    progress: &ProgressBar,
) -> Result<(ScanPair, PairReport), PairError> {
    let scan = Scan::open(scan_dir, &options.scan)?;
    let (input, input_report) = fuse_scan(&scan, &options.input_frames, options.fusion, options.alignment, progress)?;
    progress.reset();
    let (target, target_report) = fuse_scan(&scan, &FrameSelection::All, options.fusion, options.alignment, progress)?;
    let report = PairReport { input: input_report, target: target_report, input_frames: options.input_frames.to_string() };
    if let Some(dir) = output {
        std::fs::create_dir_all(dir).map_err(|source| PairError::Io { path: dir.into(), source })?;
        let source = |role: &str, r: &FusionReport, frames: String| {
            serde_json::json!({
                "scan": scan.root.display().to_string(),
                "layout": scan.layout.name(),
                "role": role,
                "frames": frames,
                "frames_used": r.frames_used,
                "fusion": options.fusion,
            })
        };
        write_tsdf(&dir.join("input.tsdf"), &input, source("input", &report.input, report.input_frames.clone()))?;
        write_tsdf(&dir.join("target.tsdf"), &target, source("target", &report.target, "all".into()))?;
    }
    Ok((ScanPair { input, target }, report))
}
