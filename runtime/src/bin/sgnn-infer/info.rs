//! `sgnn-infer info`: what a `.tsdf` file, a scan folder or a model bundle holds.

use anyhow::bail;
use serde_json::json;
use sgnn_runtime::scan::{Scan, ScanOptions};
use sgnn_runtime::tsdf::{read_tsdf, read_tsdf_header};

use crate::args::InfoArgs;
use crate::fuse::volume_summary;
use crate::report::print_rows;

/// A model bundle: manifest summary, files, plan, parameters (after validating it).
fn bundle_info(a: &InfoArgs) -> anyhow::Result<()> {
    let b = sgnn_runtime::bundle::Bundle::load(&a.path)?;
    let m = &b.manifest;
    let mut ops: std::collections::BTreeMap<&str, usize> = std::collections::BTreeMap::new();
    for op in &m.plan {
        let v = serde_json::to_value(op).unwrap_or_default();
        let name = match v.get("op").and_then(|o| o.as_str()) {
            Some("conv") => "conv",
            Some("affine") => "affine",
            Some("linear") => "linear",
            Some("stage") => "stage",
            _ => "other",
        };
        *ops.entry(name).or_default() += 1;
    }
    if a.json {
        let v = json!({ "path": a.path.display().to_string(), "manifest": m, "sparse_parameters": b.weights.parameters() });
        println!("{v:#}");
        return Ok(());
    }
    let files: Vec<String> = m.files.iter().map(|f| format!("{} ({} bytes, fnv1a64 {})", f.name, f.bytes, f.fnv1a64)).collect();
    let rows = vec![
        ("format", format!("{} version {} (validated: checksums, shapes, plan)", m.format, m.version)),
        ("voxel size", format!("{} m, truncation {} voxels, axes {}", m.voxel_size_m, m.truncation_voxels, m.axis_order)),
        ("network", format!("{} levels, encoder widths {:?}, refinement width {}", m.levels, m.encoder_widths, m.refine_dim)),
        (
            "pruning",
            format!(
                "occupancy logit > {}{}",
                m.occupancy_logit_threshold,
                if m.source.contains_key("occupancy_calibration") { " (calibrated: sgnn calibrate)" } else { "" }
            ),
        ),
        (
            "plan",
            format!(
                "{} ops ({} convolutions, {} affines, {} linear heads)",
                m.plan.len(),
                ops.get("conv").unwrap_or(&0),
                ops.get("affine").unwrap_or(&0),
                ops.get("linear").unwrap_or(&0)
            ),
        ),
        ("sparse weights", format!("{} tensors, {} values", b.weights.len(), b.weights.parameters())),
        ("dense stage", format!("{} [{} ch] → {:?}", m.dense.input, m.dense.input_channels, m.dense.outputs)),
        (
            "free-space input",
            if b.uses_free_space() {
                format!("yes: known-empty and unobserved shares per {}³-voxel dense cell", b.dense_stride())
            } else {
                "no (the TSDF band only)".into()
            },
        ),
        (
            "acceptance",
            match &m.acceptance {
                Some(acc) => {
                    let on = acc.source.get("fitted_on");
                    let field = |k: &str| on.and_then(|o| o.get(k)).map_or("?".to_string(), |v| v.to_string().replace('"', ""));
                    format!(
                        "calibrated, {} features, fitted on {} {} scenes: _CONFIDENCE and --min-precision",
                        acc.features.len(),
                        field("scenes"),
                        field("split")
                    )
                }
                None => "none (_CONFIDENCE is the network's probability; no --min-precision)".into(),
            },
        ),
        ("grid multiple", format!("{} voxels", b.size_multiple())),
        ("files", files.join(", ")),
    ];
    print_rows(false, "bundle", &rows);
    Ok(())
}

pub fn run(a: InfoArgs) -> anyhow::Result<()> {
    if a.path.is_dir() && a.path.join("manifest.json").is_file() {
        return bundle_info(&a);
    }
    if a.path.is_dir() {
        return scan_info(a);
    }
    if !a.path.is_file() {
        bail!("{}: no such file or folder", a.path.display());
    }
    let header = read_tsdf_header(&a.path)?;
    let file = read_tsdf(&a.path)?;
    let (rows, stats) = volume_summary(&file.volume);
    if a.json {
        let v = json!({ "path": a.path.display().to_string(), "header": header, "stats": stats });
        println!("{v:#}");
        return Ok(());
    }
    let m = header.grid_to_world;
    let mut head = vec![
        ("format", format!("{} version {}", header.format, header.version)),
        ("voxel size", format!("{} m", header.voxel_size_m)),
        ("truncation", format!("{} voxels ({:.3} m)", header.truncation_voxels, header.truncation_voxels * header.voxel_size_m)),
        ("distances", format!("{} units, axis order {}", header.sdf_unit, header.axis_order)),
        (
            "up",
            match header.up_vector_world {
                Some(u) => format!("world ({:.4}, {:.4}, {:.4}) is grid +z", u[0], u[1], u[2]),
                None => "world axes kept".into(),
            },
        ),
        ("grid to world", format!("{:?} {:?} {:?} {:?}", m[0], m[1], m[2], m[3])),
        ("free blocks", header.free_blocks.to_string()),
        (
            "colour",
            if header.color {
                let coloured = file
                    .volume
                    .blocks()
                    .iter()
                    .filter_map(|b| b.color.as_deref())
                    .map(|c| c.weight.iter().filter(|&&w| w > 0.0).count())
                    .sum::<usize>();
                format!("linear RGB at {coloured} voxels")
            } else {
                "none".into()
            },
        ),
    ];
    head.extend(rows);
    if let Some((lo, hi)) = bounds(&file.volume) {
        head.push(("index bounds", format!("{lo:?} ..= {hi:?}")));
    }
    if !header.source.is_null() {
        head.push(("source", header.source.to_string()));
    }
    print_rows(false, &a.path.display().to_string(), &head);
    Ok(())
}

fn bounds(volume: &sgnn_runtime::fusion::TsdfVolume) -> Option<([i32; 3], [i32; 3])> {
    let b = volume.blocks();
    let first = b.first()?.coord;
    let (lo, hi) = b.iter().fold((first, first), |(lo, hi), blk| {
        (std::array::from_fn(|k| lo[k].min(blk.coord[k])), std::array::from_fn(|k| hi[k].max(blk.coord[k])))
    });
    Some((lo.map(|c| c * 8), hi.map(|c| c * 8 + 7)))
}

fn scan_info(a: InfoArgs) -> anyhow::Result<()> {
    let scan = Scan::open(&a.path, &ScanOptions::default())?;
    let k = &scan.intrinsics;
    let with_color = scan.frames.iter().filter(|f| f.color_path.is_some()).count();
    if a.json {
        let v = json!({
            "path": scan.root.display().to_string(),
            "layout": scan.layout.name(),
            "frames": scan.frames.len(),
            "skipped": scan.skipped.len(),
            "intrinsics": { "width": k.width, "height": k.height, "fx": k.fx, "fy": k.fy, "cx": k.cx, "cy": k.cy },
            "depth_scale": scan.encoding.scale,
            "depth_invalid": scan.encoding.invalid,
            "color": scan.color.map(|c| {
                let ck = c.intrinsics;
                json!({
                    "frames": with_color,
                    "intrinsics": { "width": ck.width, "height": ck.height, "fx": ck.fx, "fy": ck.fy, "cx": ck.cx, "cy": ck.cy },
                    "depth_to_color": c.depth_to_color.to_matrix(),
                })
            }),
        });
        println!("{v:#}");
        return Ok(());
    }
    let mut rows = vec![
        ("layout", scan.layout.name().to_string()),
        ("frames", format!("{} with valid poses, {} skipped", scan.frames.len(), scan.skipped.len())),
        ("camera", format!("{}×{}, fx {} fy {} cx {} cy {}", k.width, k.height, k.fx, k.fy, k.cx, k.cy)),
        (
            "depth",
            format!(
                "{} units per metre, 0{} = invalid",
                scan.encoding.scale,
                scan.encoding.invalid.map(|v| format!(" and {v}")).unwrap_or_default()
            ),
        ),
    ];
    rows.push((
        "colour",
        match &scan.color {
            None => "none".into(),
            Some(c) => {
                let ck = &c.intrinsics;
                let t = c.depth_to_color.translation;
                format!(
                    "{with_color} frames; {}×{}, fx {} fy {} cx {} cy {}; depth → colour offset ({:.4}, {:.4}, {:.4}) m",
                    ck.width, ck.height, ck.fx, ck.fy, ck.cx, ck.cy, t.x, t.y, t.z
                )
            }
        },
    ));
    if let (Some(f), Some(l)) = (scan.frames.first(), scan.frames.last()) {
        rows.push(("first/last", format!("{} … {}", f.name, l.name)));
    }
    for s in scan.skipped.iter().take(5) {
        rows.push(("skipped", format!("{}: {}", s.name, s.reason)));
    }
    print_rows(false, &a.path.display().to_string(), &rows);
    Ok(())
}
