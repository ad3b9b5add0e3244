//! Fusing a whole scan: frame selection, parallel PNG decoding, integration, a report.

use std::time::Instant;

use indicatif::ProgressBar;
use rayon::prelude::*;

use super::{FusionError, FusionParams, Integrator, TsdfVolume};
use crate::geometry::UpAlignment;
use crate::scan::{FrameSelection, Scan, ScanError};

/// Why fusing a scan failed.
#[derive(Debug, thiserror::Error)]
pub enum FuseScanError {
    /// The parameters are invalid.
    #[error(transparent)]
    Params(#[from] FusionError),
    /// A frame could not be loaded.
    #[error(transparent)]
    Scan(#[from] ScanError),
    /// A frame's surface lies beyond the coordinate range.
    #[error(
        "frame {frame}: its surface reaches beyond the coordinate range (±{range} voxels per axis, ±{metres:.0} m at {voxel_size} m \
         voxels); the scan lies too far from its world origin (a stray pose? see --keep-stray), or fuse it with larger voxels"
    )]
    OutOfRange {
        /// The frame's name.
        frame: String,
        /// The range, voxels.
        range: i32,
        /// The range, metres.
        metres: f64,
        /// The voxel size, metres.
        voxel_size: f32,
    },
    /// The volumes would exceed the memory budget.
    #[error("frame {frame}: {source}")]
    Budget {
        /// The frame that would have exceeded it.
        frame: String,
        /// The budget's verdict.
        source: crate::BudgetError,
    },
    /// The selection chose no frame.
    #[error("frame selection {selection} keeps none of the {available} frames with valid poses")]
    NoFrames {
        /// The selection.
        selection: FrameSelection,
        /// Frames with valid poses.
        available: usize,
    },
}

/// What fusing a scan did.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct FusionReport {
    /// Frames integrated.
    pub frames_used: usize,
    /// Frames with valid poses left out by the selection.
    pub frames_unselected: usize,
    /// Frames skipped for invalid or missing poses.
    pub frames_skipped: usize,
    /// Seconds spent decoding depth (and colour) images (wall, overlapped across threads).
    pub seconds_load: f64,
    /// Frames whose colour image was fused (0 when the scan has no colour or colour is off).
    #[serde(default)]
    pub frames_with_color: usize,
    /// Seconds spent integrating.
    pub seconds_integrate: f64,
    /// Integration seconds by phase.
    pub phases: super::IntegrationTimings,
}

/// Frames decoded ahead of integration at a time.
const DECODE_BATCH: usize = 16;

/// Fuses the `selection` of `scan`'s valid frames into a new volume.
/// `progress` advances by one per integrated frame (pass `ProgressBar::hidden()` for none).
pub fn fuse_scan(
    scan: &Scan,
    selection: &FrameSelection,
    params: FusionParams,
    alignment: UpAlignment,
    progress: &ProgressBar,
) -> Result<(TsdfVolume, FusionReport), FuseScanError> {
    let mut out = fuse_scan_multi(scan, selection, &[params], alignment, progress)?;
    out.pop().ok_or(FuseScanError::NoFrames { selection: *selection, available: scan.frames.len() })
}

/// Fuses the same frames into one volume per entry of `params` (e.g. two voxel sizes), decoding
/// each depth image once. Each volume is what [`fuse_scan`] with its parameters gives; the
/// reports share the decoding time. The volumes together stay within the machine's default
/// memory budget ([`fuse_scan_multi_within`] takes another).
pub fn fuse_scan_multi(
    scan: &Scan,
    selection: &FrameSelection,
    params: &[FusionParams],
    alignment: UpAlignment,
    progress: &ProgressBar,
) -> Result<Vec<(TsdfVolume, FusionReport)>, FuseScanError> {
    fuse_scan_multi_within(scan, selection, params, alignment, &crate::MemoryBudget::default(), progress)
}

/// [`fuse_scan_multi`] with the volumes together held within `budget`: a frame whose new blocks
/// would exceed it ends the fusion with [`FuseScanError::Budget`] before they are allocated.
pub fn fuse_scan_multi_within(
    scan: &Scan,
    selection: &FrameSelection,
    params: &[FusionParams],
    alignment: UpAlignment,
    budget: &crate::MemoryBudget,
    progress: &ProgressBar,
) -> Result<Vec<(TsdfVolume, FusionReport)>, FuseScanError> {
    let mut integrators = params.iter().map(|&p| Integrator::new(p, alignment)).collect::<Result<Vec<_>, _>>()?;
    let chosen = selection.select(scan.frames.len());
    if chosen.is_empty() {
        return Err(FuseScanError::NoFrames { selection: *selection, available: scan.frames.len() });
    }
    progress.set_length(chosen.len() as u64);
    let shared = integrators.len() > 1 && integrators.windows(2).all(|w| w[0].shares_preparation(&w[1]));
    // Colour is decoded if any volume fuses it; the preparation is done by one that does.
    let color_camera = scan.color.as_ref().filter(|_| params.iter().any(|p| p.color));
    let preparer = integrators.iter().position(|i| i.params().color).unwrap_or(0);
    let mut frames_with_color = 0;
    let mut seconds_load = 0.0;
    let mut seconds_integrate = vec![0.0; integrators.len()];
    for batch in chosen.chunks(DECODE_BATCH) {
        let t = Instant::now();
        let images = batch
            .par_iter()
            .map(|&i| {
                let frame = &scan.frames[i];
                let color = if color_camera.is_some() { scan.load_color(frame)? } else { None };
                Ok((scan.load_depth(frame)?, color))
            })
            .collect::<Result<Vec<_>, ScanError>>()?;
        seconds_load += t.elapsed().as_secs_f64();
        for (&i, (image, color)) in batch.iter().zip(&images) {
            let color = color.as_ref().zip(color_camera);
            frames_with_color += usize::from(color.is_some());
            // Volumes that differ only in voxel size or truncation share one preparation of the
            // frame (depth filtering, point-to-plane factors): the same integration, done once.
            let prepared = shared.then(|| {
                let t = Instant::now();
                let f = integrators[preparer].prepare_rgbd(image, color, &scan.intrinsics);
                let dt = t.elapsed().as_secs_f64();
                integrators[preparer].count_preparation(dt);
                seconds_integrate[preparer] += dt;
                f
            });
            let used: Vec<u64> = integrators.iter().map(Integrator::memory_bytes).collect();
            let total: u64 = used.iter().sum();
            for (j, (integrator, seconds)) in integrators.iter_mut().zip(&mut seconds_integrate).enumerate() {
                integrator.set_memory_limit(budget.bytes().saturating_sub(total - used[j]));
                let t = Instant::now();
                match &prepared {
                    Some(frame) => integrator.integrate_prepared(frame, &scan.frames[i].pose),
                    None => integrator.integrate_rgbd(image, color, &scan.intrinsics, &scan.frames[i].pose),
                }
                *seconds += t.elapsed().as_secs_f64();
                if let Some(needed) = integrator.over_limit() {
                    let what = format!("the TSDF volume{} fused so far", if used.len() > 1 { "s" } else { "" });
                    let hint = "fuse fewer frames (--frames), use larger voxels, check for stray poses (sgnn-infer info), or raise --max-memory";
                    let source = crate::BudgetError {
                        what,
                        needed: needed + (total - used[j]),
                        budget: budget.bytes(),
                        hint: hint.into(),
                    };
                    return Err(FuseScanError::Budget { frame: scan.frames[i].name.clone(), source });
                }
                if integrator.out_of_range_blocks() > 0 {
                    let voxel_size = integrator.params().voxel_size;
                    return Err(FuseScanError::OutOfRange {
                        frame: scan.frames[i].name.clone(),
                        range: super::VOXEL_RANGE,
                        metres: f64::from(super::VOXEL_RANGE) * f64::from(voxel_size),
                        voxel_size,
                    });
                }
            }
            progress.inc(1);
        }
    }
    Ok(integrators
        .into_iter()
        .zip(seconds_integrate)
        .map(|(integrator, seconds_integrate)| {
            let report = FusionReport {
                frames_used: chosen.len(),
                frames_unselected: scan.frames.len() - chosen.len(),
                frames_skipped: scan.skipped.len(),
                seconds_load,
                frames_with_color: if integrator.params().color { frames_with_color } else { 0 },
                seconds_integrate,
                phases: integrator.timings(),
            };
            (integrator.into_volume(), report)
        })
        .collect())
}
