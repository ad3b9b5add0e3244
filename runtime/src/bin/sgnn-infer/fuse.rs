//! `sgnn-infer fuse`: scan folder → `.tsdf`.

use std::path::Path;
use std::time::Instant;

use anyhow::{Context, anyhow, bail};
use serde_json::json;
use sgnn_runtime::fusion::{FusionParams, TsdfVolume, fuse_scan_multi_within};
use sgnn_runtime::geometry::{UpAlignment, Vec3};
use sgnn_runtime::scan::{
    FrameSelection, Scan, ScanLayout, ScanOptions, UpEstimate, estimate_scan_up, freiburg_camera, read_camera_matrix,
    read_gravity,
};
use sgnn_runtime::tsdf::write_tsdf;

use crate::args::{FuseArgs, FusionArgs, LayoutArg};
use crate::report::{check_output, mib, peak_rss_bytes, print_rows, progress, write_summary};

/// The validated fusion parameters of the flags.
pub fn fusion_params(a: &FusionArgs) -> anyhow::Result<FusionParams> {
    let params = FusionParams {
        voxel_size: a.voxel_size,
        truncation_voxels: a.trunc,
        depth_min: a.depth_min,
        depth_max: a.depth_max,
        carve_free_space: !a.no_carve,
        point_to_plane: !a.projective,
        color: !a.no_color,
        ..FusionParams::default()
    };
    params.validate()?;
    Ok(params)
}

fn parse_vector(s: &str) -> Option<Vec3> {
    let v: Vec<f64> = s.split(',').map(|t| t.trim().parse::<f64>()).collect::<Result<_, _>>().ok()?;
    (v.len() == 3).then(|| Vec3::new(v[0], v[1], v[2]))
}

/// `--up`: a gravity file (pointing down) or an up vector `x,y,z`.
pub fn parse_up(up: Option<&str>) -> anyhow::Result<UpAlignment> {
    let Some(s) = up else { return Ok(UpAlignment::NONE) };
    let path = Path::new(s);
    if path.is_file() {
        return Ok(read_gravity(path)?);
    }
    let v = parse_vector(s).ok_or_else(|| anyhow!("--up {s:?}: not a file, an up vector x,y,z, auto or none"))?;
    UpAlignment::from_up(v).ok_or_else(|| anyhow!("--up {s:?}: the up vector is zero or not finite"))
}

/// How the up direction was chosen, for the summary.
pub struct UpChoice {
    pub alignment: UpAlignment,
    pub estimate: Option<UpEstimate>,
}

impl UpChoice {
    pub fn text(&self) -> String {
        match &self.estimate {
            Some(e) => format!(
                "{} (estimated: cameras' x axes, confidence {:.3}, refined by {:.1}° on {} horizontal-surface normals)",
                up_text(&self.alignment),
                e.camera_confidence,
                e.refinement_degrees,
                e.plane_support
            ),
            None => up_text(&self.alignment),
        }
    }

    pub fn json(&self) -> serde_json::Value {
        json!({
            "up": self.alignment.up.map(|u| [u.x, u.y, u.z]),
            "source": if self.estimate.is_some() { "estimated" } else if self.alignment.up.is_some() { "given" } else { "world axes" },
            "estimate": self.estimate.map(|e| json!({
                "from_cameras": [e.from_cameras.x, e.from_cameras.y, e.from_cameras.z],
                "camera_confidence": e.camera_confidence,
                "plane_support": e.plane_support,
                "refinement_degrees": e.refinement_degrees,
                "plane_spread_degrees": e.plane_spread_degrees,
            })),
        })
    }
}

/// `--up` for a scan: `auto` estimates it from the selected frames (also when `up` is absent
/// and `auto_by_default`), `none` keeps the world axes, anything else is [`parse_up`].
pub fn choose_up(up: Option<&str>, auto_by_default: bool, scan: &Scan, selection: &FrameSelection) -> anyhow::Result<UpChoice> {
    match up {
        Some("none") => Ok(UpChoice { alignment: UpAlignment::NONE, estimate: None }),
        Some("auto") => estimated_up(scan, selection),
        None if auto_by_default => estimated_up(scan, selection),
        other => Ok(UpChoice { alignment: parse_up(other)?, estimate: None }),
    }
}

fn estimated_up(scan: &Scan, selection: &FrameSelection) -> anyhow::Result<UpChoice> {
    let e = estimate_scan_up(scan, selection)?
        .ok_or_else(|| anyhow!("{}: no selected frame to estimate the up direction from", scan.root.display()))?;
    let alignment = UpAlignment::from_up(e.up).context("estimated up vector")?;
    Ok(UpChoice { alignment, estimate: Some(e) })
}

/// `--intrinsics`: `fx,fy,cx,cy`, `fr1|fr2|fr3`, or a matrix file.
pub fn parse_intrinsics(s: &str) -> anyhow::Result<[f64; 4]> {
    let path = Path::new(s);
    if path.is_file() {
        return Ok(read_camera_matrix(path)?);
    }
    if let Some(k) = freiburg_camera(s) {
        return Ok(k);
    }
    let v: Vec<f64> = s
        .split(',')
        .map(|t| t.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .map_err(|_| anyhow!("--intrinsics {s:?}: expected fx,fy,cx,cy, fr1|fr2|fr3 or a camera matrix file"))?;
    match v.as_slice() {
        &[fx, fy, cx, cy] => Ok([fx, fy, cx, cy]),
        _ => bail!("--intrinsics {s:?}: expected 4 numbers fx,fy,cx,cy, found {}", v.len()),
    }
}

pub fn layout(l: LayoutArg) -> ScanLayout {
    match l {
        LayoutArg::Sgnn => ScanLayout::Sgnn,
        LayoutArg::SevenScenes => ScanLayout::SevenScenes,
        LayoutArg::Tum => ScanLayout::Tum,
        LayoutArg::Scannet => ScanLayout::ScanNet,
    }
}

/// Voxel counts of a volume as summary rows and JSON.
pub fn volume_summary(volume: &TsdfVolume) -> (Vec<(&'static str, String)>, serde_json::Value) {
    let s = volume.stats();
    let rows = vec![
        ("blocks (8³)", format!("{} allocated, {} with distances", s.blocks, s.band_blocks)),
        ("voxels", format!("{} with a fused distance", s.fused_voxels)),
        ("  near surface", format!("{} (|sdf| ≤ 1 voxel)", s.near_surface)),
        ("  known empty", format!("{} (fused > 1 voxel, or carved free space)", s.known_empty)),
        ("  behind surface", format!("{} (unobserved for training)", s.behind_surface)),
    ];
    (rows, serde_json::to_value(s).unwrap_or_default())
}

pub fn run(a: FuseArgs, quiet: bool) -> anyhow::Result<()> {
    let started = Instant::now();
    check_output(&a.output, &["tsdf"])?;
    let params = fusion_params(&a.fusion)?;
    let selection: FrameSelection = a.frames.parse()?;
    let options = ScanOptions {
        layout: a.layout.map(layout),
        intrinsics: a.intrinsics.as_deref().map(parse_intrinsics).transpose()?,
        depth_scale: a.depth_scale,
        keep_stray: a.keep_stray,
        ..ScanOptions::default()
    };
    let scan = Scan::open(&a.scan, &options)?;
    for s in &scan.skipped {
        log::info!("{}: frame {} skipped: {}", scan.root.display(), s.name, s.reason);
    }
    let up = choose_up(a.up.as_deref(), false, &scan, &selection)?;
    let alignment = up.alignment;
    let bar = progress(quiet, "fusing");
    let budget = a.max_memory.unwrap_or_default();
    let (volume, report) = fuse_scan_multi_within(&scan, &selection, &[params], alignment, &budget, &bar)
        .context("fusion failed")?
        .pop()
        .context("fusion returned no volume")?;
    bar.finish_and_clear();
    let k = &scan.intrinsics;
    let source = json!({
        "scan": scan.root.display().to_string(),
        "layout": scan.layout.name(),
        "frames": selection.to_string(),
        "frames_used": report.frames_used,
        "frames_skipped": report.frames_skipped,
        "frames_stray": scan.skipped.iter().filter(|s| s.is_stray()).count(),
        "intrinsics": { "width": k.width, "height": k.height, "fx": k.fx, "fy": k.fy, "cx": k.cx, "cy": k.cy },
        "depth_scale": scan.encoding.scale,
        "fusion": params,
        "generator": concat!("sgnn-infer ", env!("CARGO_PKG_VERSION")),
    });
    let t = Instant::now();
    write_tsdf(&a.output, &volume, source)?;
    let seconds_write = t.elapsed().as_secs_f64();
    let seconds = started.elapsed().as_secs_f64();
    let peak = peak_rss_bytes();
    let (mut rows, stats) = volume_summary(&volume);
    let stray = scan.skipped.iter().filter(|s| s.is_stray()).count();
    let fps = report.frames_used as f64 / report.seconds_integrate.max(1e-9);
    let mut head = vec![
        ("scan", format!("{} ({} layout, {}×{})", scan.root.display(), scan.layout.name(), k.width, k.height)),
        (
            "frames",
            format!(
                "{} used, {} skipped ({stray} stray, the rest invalid poses), {} not selected ({selection})",
                report.frames_used, report.frames_skipped, report.frames_unselected
            ),
        ),
        ("grid", format!("{} m voxels, truncation {} voxels, {}", params.voxel_size, params.truncation_voxels, up.text())),
        ("colour", color_text(&scan, &report, params.color)),
    ];
    head.append(&mut rows);
    head.push((
        "time",
        format!(
            "{seconds:.2} s total: load {:.2} s, integrate {:.2} s ({fps:.1} frames/s), write {seconds_write:.2} s",
            report.seconds_load, report.seconds_integrate
        ),
    ));
    head.push(("peak memory", mib(peak)));
    head.push(("output", a.output.display().to_string()));
    print_rows(quiet, "fused", &head);
    if let Some(p) = &a.summary_json {
        let summary = json!({
            "command": "fuse",
            "scan": scan.root.display().to_string(),
            "layout": scan.layout.name(),
            "output": a.output.display().to_string(),
            "frames_used": report.frames_used,
            "frames_skipped": report.frames_skipped,
            "frames_stray": stray,
            "frames_with_color": report.frames_with_color,
            "frames_unselected": report.frames_unselected,
            "voxel_size": params.voxel_size,
            "truncation_voxels": params.truncation_voxels,
            "up": up.json(),
            "depth_min": params.depth_min,
            "depth_max": params.depth_max,
            "threads": rayon::current_num_threads(),
            "voxels": volume.stats().fused_voxels,
            "stats": stats,
            "seconds_load": report.seconds_load,
            "seconds_integrate": report.seconds_integrate,
            "phases": report.phases,
            "seconds_write": seconds_write,
            "seconds": seconds,
            "frames_per_second": fps,
            "peak_rss_bytes": peak,
        });
        write_summary(p, &summary)?;
    }
    Ok(())
}

/// What was done with the scan's colour frames, for the summary.
pub fn color_text(scan: &Scan, report: &sgnn_runtime::fusion::FusionReport, fused: bool) -> String {
    match (&scan.color, fused) {
        (None, _) => "none (the scan has no colour frames)".into(),
        (Some(_), false) => "not fused (--no-color / --color none)".into(),
        (Some(c), true) => format!(
            "{} of {} frames fused ({}×{} colour camera{})",
            report.frames_with_color,
            report.frames_used,
            c.intrinsics.width,
            c.intrinsics.height,
            if c.depth_to_color == sgnn_runtime::geometry::Rigid3::IDENTITY { "" } else { ", offset from the depth camera" }
        ),
    }
}

pub fn up_text(a: &UpAlignment) -> String {
    match a.up {
        Some(u) => format!("world up ({:.3}, {:.3}, {:.3}) rotated to +z", u.x, u.y, u.z),
        None => "world axes kept".into(),
    }
}
