//! `sgnn-infer complete`: scan folder or `.tsdf` → completed TSDF → mesh.

use std::time::Instant;

use anyhow::Context;
use serde_json::json;
use sgnn_runtime::bundle::{Bundle, annotate_mesh, complete_volume, complete_volume_chunked};
use sgnn_runtime::fusion::{FusionParams, fuse_scan};
use sgnn_runtime::scan::{FrameSelection, Scan, ScanOptions};
use sgnn_runtime::tsdf::{read_tsdf, write_tsdf};

use crate::args::CompleteArgs;
use crate::fuse::{layout, parse_intrinsics, parse_up};
use crate::mesh::{extract, mesh_rows, write_mesh};
use crate::report::{check_output, mib, peak_rss_bytes, print_rows, progress, spinner, write_summary};

pub fn run(a: CompleteArgs, quiet: bool) -> anyhow::Result<()> {
    let started = Instant::now();
    let ext = check_output(&a.output, &["glb", "ply"])?;
    if let Some(p) = &a.save_tsdf {
        check_output(p, &["tsdf"])?;
    }
    let t = Instant::now();
    let mut bundle = Bundle::load(&a.model).with_context(|| format!("loading the model {}", a.model.display()))?;
    if let Some(t) = a.occupancy_threshold {
        bundle.set_occupancy_threshold(t).context("--occupancy-threshold")?;
    }
    let seconds_load_model = t.elapsed().as_secs_f64();
    let m = &bundle.manifest;
    let t = Instant::now();
    let (input, source) = if a.input.is_dir() {
        let params =
            FusionParams { voxel_size: m.voxel_size_m, truncation_voxels: m.truncation_voxels, ..FusionParams::default() };
        let selection: FrameSelection = a.frames.parse()?;
        let options = ScanOptions {
            layout: a.layout.map(layout),
            intrinsics: a.intrinsics.as_deref().map(parse_intrinsics).transpose()?,
            depth_scale: a.depth_scale,
            ..ScanOptions::default()
        };
        let scan = Scan::open(&a.input, &options)?;
        let bar = progress(quiet, "fusing");
        let (v, report) = fuse_scan(&scan, &selection, params, parse_up(a.up.as_deref())?, &bar).context("fusion failed")?;
        bar.finish_and_clear();
        (v, format!("{} ({} frames fused at {} m)", a.input.display(), report.frames_used, m.voxel_size_m))
    } else {
        (read_tsdf(&a.input)?.volume, a.input.display().to_string())
    };
    let seconds_input = t.elapsed().as_secs_f64();
    let spin = spinner(quiet, "completing");
    let t = Instant::now();
    let done = match a.chunk {
        Some(c) => complete_volume_chunked(&bundle, &input, c),
        None => complete_volume(&bundle, &input),
    }
    .with_context(|| format!("completing {}", a.input.display()))?;
    let seconds_complete = t.elapsed().as_secs_f64();
    anyhow::ensure!(
        done.volume.stats().fused_voxels > 0,
        "the model kept no voxel of {} at occupancy logit > {} (a lower --occupancy-threshold keeps more)",
        a.input.display(),
        m.occupancy_logit_threshold
    );
    spin.set_message("marching cubes");
    let t = Instant::now();
    let mut mesh = extract(&done.volume, a.color)?;
    if a.attributes {
        annotate_mesh(&mut mesh, &done, &input);
    }
    let seconds_mesh = t.elapsed().as_secs_f64();
    spin.set_message("writing");
    write_mesh(&a.output, &ext, &mesh)?;
    if let Some(p) = &a.save_tsdf {
        let src = json!({ "input": source, "model": a.model.display().to_string(), "generator": crate::mesh::GENERATOR });
        write_tsdf(p, &done.volume, src)?;
    }
    spin.finish_and_clear();
    let r = &done.result;
    let per_level: Vec<String> = r.levels.iter().map(|l| format!("{}: {} candidates", l.level, l.set.len())).collect();
    let surface = r.surface.as_ref().map_or(0, |(s, _)| s.len());
    let mut rows = vec![
        ("input", source.clone()),
        (
            "model",
            format!(
                "{} ({} levels, {} m voxels, occupancy logit > {})",
                a.model.display(),
                m.levels,
                m.voxel_size_m,
                m.occupancy_logit_threshold
            ),
        ),
        (
            "grid",
            format!(
                "{} × {} × {} voxels from {:?}, {} input sites",
                done.dims[0], done.dims[1], done.dims[2], done.origin, done.input_sites
            ),
        ),
        ("levels", per_level.join(", ")),
        (
            "kernel maps",
            format!(
                "{} built in {:.3} s (part of the stage times), {} reuses",
                r.kernel_maps.builds, r.kernel_maps.build_seconds, r.kernel_maps.hits
            ),
        ),
        ("predicted", format!("{surface} voxels at full resolution")),
    ];
    rows.extend(mesh_rows(&mesh));
    let stages: Vec<String> = r.stages.iter().map(|(n, s)| format!("{n} {s:.3} s")).collect();
    rows.push((
        "time",
        format!(
            "{:.2} s total: model {seconds_load_model:.2} s, input {seconds_input:.2} s, network {seconds_complete:.2} s ({}), mesh {seconds_mesh:.2} s",
            started.elapsed().as_secs_f64(),
            stages.join(", ")
        ),
    ));
    let peak = peak_rss_bytes();
    rows.push(("peak memory", mib(peak)));
    rows.push(("output", a.output.display().to_string()));
    print_rows(quiet, "completed", &rows);
    if let Some(p) = &a.summary_json {
        let summary = json!({
            "command": "complete",
            "input": source,
            "model": a.model.display().to_string(),
            "output": a.output.display().to_string(),
            "dims": done.dims,
            "origin": done.origin,
            "input_sites": done.input_sites,
            "occupancy_logit_threshold": m.occupancy_logit_threshold,
            "levels": r.levels.iter().map(|l| json!({"level": l.level, "candidates": l.set.len()})).collect::<Vec<_>>(),
            "predicted_voxels": surface,
            "triangles": mesh.triangle_count(),
            "stages": r.stages.iter().map(|(n, s)| json!({"stage": n, "seconds": s})).collect::<Vec<_>>(),
            "kernel_maps": json!({"built": r.kernel_maps.builds, "reused": r.kernel_maps.hits, "build_seconds": r.kernel_maps.build_seconds}),
            "seconds_load_model": seconds_load_model,
            "seconds_input": seconds_input,
            "seconds_network": seconds_complete,
            "seconds_mesh": seconds_mesh,
            "seconds": started.elapsed().as_secs_f64(),
            "threads": rayon::current_num_threads(),
            "peak_rss_bytes": peak,
        });
        write_summary(p, &summary)?;
    }
    Ok(())
}
