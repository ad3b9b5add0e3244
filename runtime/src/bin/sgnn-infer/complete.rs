//! `sgnn-infer complete`: scan folder or `.tsdf` → completed TSDF → mesh.

use std::time::Instant;

use anyhow::Context;
use serde_json::json;
use sgnn_runtime::bundle::{
    AcceptStats, Bundle, CompletedVoxels, CompletionRule, DEFAULT_RULE, OBJECT_RULE, PART_GAP_M, SceneDomain, SceneKind,
    SiteFunnel, TurnEnsemble, accept, annotate_blended_with, annotate_mesh_with, blend_completion, complete_parts,
    complete_turned, input_surface_areas, occupancy_probabilities, surface_areas, voxel_ratio,
};
use sgnn_runtime::fusion::{FusionParams, TsdfVolume, fuse_scan_multi_within};
use sgnn_runtime::scan::{DepthProfile, FrameSelection, Scan, ScanOptions};
use sgnn_runtime::tsdf::{read_tsdf, write_tsdf};

use crate::args::{ColorArg, CompleteArgs, CompletedColorArg, DomainArg};
use crate::fuse::{UpChoice, choose_up, layout, parse_intrinsics};
use crate::mesh::{apply_budget, budget_row, extract, flatten_completed_colors, mesh_rows, write_mesh_with};
use crate::report::{check_output, mib, peak_rss_bytes, print_rows, progress, spinner, write_summary};

/// Output voxel size for scan folders when `--voxel-size` is not given, metres.
const DEFAULT_OUTPUT_VOXEL_SIZE: f32 = 0.02;

pub fn run(a: CompleteArgs, quiet: bool) -> anyhow::Result<()> {
    let started = Instant::now();
    let ext = check_output(&a.output, &["glb", "ply"])?;
    if let Some(p) = &a.save_tsdf {
        check_output(p, &["tsdf"])?;
    }
    let vote = match (a.turns, a.votes) {
        (1, None) => None,
        (n, None) => Some(TurnEnsemble::majority(n)),
        (n, Some(v)) => Some(TurnEnsemble::new(n, v)),
    }
    .transpose()
    .map_err(|e| anyhow::anyhow!("--turns {} / --votes: {e}", a.turns))?;
    let t = Instant::now();
    let mut bundle = Bundle::load(&a.model).with_context(|| format!("loading the model {}", a.model.display()))?;
    if let Some(t) = a.occupancy_threshold {
        bundle.set_occupancy_threshold(t).context("--occupancy-threshold")?;
    }
    if let Some(b) = a.max_memory {
        bundle.budget = b;
    }
    let seconds_load_model = t.elapsed().as_secs_f64();
    let m = &bundle.manifest;
    let t = Instant::now();
    let mut up_choice: Option<UpChoice> = None;
    let mut color_row: Option<String> = None;
    let (input, target, source, depth) = if a.input.is_dir() {
        let voxel_size = a.voxel_size.unwrap_or(DEFAULT_OUTPUT_VOXEL_SIZE);
        let k = voxel_ratio(m.voxel_size_m, voxel_size).ok_or_else(|| {
            anyhow::anyhow!(
                "--voxel-size {} m: the model runs at {} m, which must be a whole multiple of the output voxel size (e.g. {} or {})",
                voxel_size,
                m.voxel_size_m,
                m.voxel_size_m,
                m.voxel_size_m / 2.0
            )
        })?;
        // Colour is fused only into the volume that is meshed (unless --color says otherwise).
        let rgb = matches!(a.color, None | Some(ColorArg::Rgb));
        let params = FusionParams {
            voxel_size: m.voxel_size_m,
            truncation_voxels: m.truncation_voxels,
            color: rgb && k == 1,
            ..FusionParams::default()
        };
        let selection: FrameSelection = a.frames.parse()?;
        let options = ScanOptions {
            layout: a.layout.map(layout),
            intrinsics: a.intrinsics.as_deref().map(parse_intrinsics).transpose()?,
            depth_scale: a.depth_scale,
            keep_stray: a.keep_stray,
            ..ScanOptions::default()
        };
        let scan = Scan::open(&a.input, &options)?;
        let choice = choose_up(a.up.as_deref(), true, &scan, &selection)?;
        let up = choice.alignment;
        up_choice = Some(choice);
        let mut all = vec![params];
        if k > 1 {
            // The fine volume records the scan's distances; the free space it saw comes from the
            // model-size fusion (`blend_completion`), so it is not carved a second time.
            all.push(FusionParams { voxel_size, color: rgb, carve_free_space: false, ..params });
        }
        // How far the frames look (one of the signals of a room): a sample of the fused frames.
        let depth = DepthProfile::of_scan(&scan, &selection.select(scan.frames.len()), params.depth_min, params.depth_max)
            .context("reading the frames' depths")?;
        let bar = progress(quiet, "fusing");
        let mut fused = fuse_scan_multi_within(&scan, &selection, &all, up, &bundle.budget, &bar).context("fusion failed")?;
        bar.finish_and_clear();
        anyhow::ensure!(
            !(a.raw && k > 1),
            "--raw writes the network's output at its own voxel size: give --voxel-size {}",
            m.voxel_size_m
        );
        // The last volume is the one meshed (the fine one, or the only one): its colour report.
        if let Some((_, r)) = fused.last() {
            color_row = Some(crate::fuse::color_text(&scan, r, rgb));
        }
        let fine = if k > 1 { fused.pop().map(|(f, _)| f) } else { None };
        let (v, report) = fused.pop().context("fusion returned no volume")?;
        // At the model's voxel size the scan's own values are kept where it observed, as at a finer one.
        let target = match fine {
            Some(f) => BlendTarget::Fine(f),
            None if a.raw => BlendTarget::Nothing,
            None => BlendTarget::InputCopy,
        };
        let sizes = if k > 1 { format!("{voxel_size} m and {} m", m.voxel_size_m) } else { format!("{} m", m.voxel_size_m) };
        let stray = scan.skipped.iter().filter(|s| s.is_stray()).count();
        let stray = if stray > 0 { format!("; {stray} stray frames skipped (--keep-stray fuses them)") } else { String::new() };
        (v, target, format!("{} ({} frames fused at {sizes}{stray})", a.input.display(), report.frames_used), depth)
    } else {
        if a.up.is_some() {
            anyhow::bail!("--up applies to scan folders; {} was fused with its own up direction", a.input.display());
        }
        let volume = read_tsdf(&a.input)?.volume;
        let vs = volume.grid().voxel_size;
        if a.voxel_size.is_some_and(|v| (v - vs).abs() > 1e-6 * vs) || (vs - m.voxel_size_m).abs() > 1e-6 * vs {
            anyhow::bail!(
                "{} has {vs} m voxels; a .tsdf input is completed at its own voxel size, which must be the model's {} m \
                 (for a finer output, give the scan folder: it is fused at both sizes)",
                a.input.display(),
                m.voxel_size_m
            );
        }
        let target = if a.raw { BlendTarget::Nothing } else { BlendTarget::InputCopy };
        (volume, target, a.input.display().to_string(), None)
    };
    // Room or not: the models learnt rooms, so a scan of an object or a tabletop is completed
    // conservatively unless the user chose a rule.
    let domain = SceneDomain::assess(&input, depth);
    let kind = match a.domain {
        DomainArg::Auto => domain.kind,
        DomainArg::Room => SceneKind::Room,
        DomainArg::Object => SceneKind::ObjectScale,
    };
    let keep_given = a.keep.is_some();
    if a.min_precision.is_some() && m.acceptance.is_none() {
        anyhow::bail!(
            "--min-precision: {} has no calibrated acceptance (`sgnn calibrate --acceptance --apply` fits one); use a rule (--keep)",
            a.model.display()
        );
    }
    let keep = match (a.keep, a.min_precision) {
        (Some(k), _) => k.0,
        // The acceptance chooses from all the network predicts.
        (None, Some(_)) => None,
        (None, None) => CompletionRule::parse(if kind == SceneKind::Room { DEFAULT_RULE } else { OBJECT_RULE })?,
    };
    let seconds_input = t.elapsed().as_secs_f64();
    let spin = spinner(quiet, "completing");
    let t = Instant::now();
    // Surfaces far apart (≥ PART_GAP_M) are completed on grids of their own.
    let parts = match &vote {
        Some(e) => complete_turned(&bundle, &input, a.chunk, keep.as_ref(), e),
        None => complete_parts(&bundle, &input, a.chunk, keep.as_ref()),
    }
    .with_context(|| format!("completing {}", a.input.display()))?;
    let mut done = parts.completion;
    let rule = keep.zip(parts.rule);
    // The calibrated acceptance of the completed voxels: for --min-precision, and for the
    // confidence of completed surface.
    let mut accepted: Option<AcceptStats> = None;
    let mut calibrated = None;
    if let Some(model) = m.acceptance.as_ref().filter(|_| a.min_precision.is_some() || a.attributes) {
        spin.set_message("acceptance");
        let completed = CompletedVoxels::of(&done, &input, &bundle.budget).context("the acceptance's features")?;
        let probabilities = completed.probabilities(model);
        if let Some(p) = a.min_precision {
            let (kept, stats) = accept(&done, &completed, &probabilities, p)?;
            done.volume = kept;
            accepted = Some(stats);
        }
        calibrated = Some(completed.probability_map(&probabilities));
    }
    let votes = parts.vote;
    let seconds_complete = t.elapsed().as_secs_f64();
    anyhow::ensure!(
        done.volume.stats().fused_voxels > 0,
        "the model kept no voxel of {} at occupancy logit > {} (a lower --occupancy-threshold keeps more)",
        a.input.display(),
        m.occupancy_logit_threshold
    );
    // The copy of the input is made now: during the network it would only add to the peak.
    let mut fine = match target {
        BlendTarget::Fine(f) => Some(f),
        BlendTarget::InputCopy => Some(input.clone()),
        BlendTarget::Nothing => None,
    };
    let blend = match fine.as_mut() {
        Some(f) => {
            spin.set_message("blending");
            Some(blend_completion(f, &done.volume, &input).context("blending the completion into the scan")?)
        }
        None => None,
    };
    let seconds_blend = t.elapsed().as_secs_f64() - seconds_complete;
    spin.set_message("marching cubes");
    let t = Instant::now();
    let out_volume = fine.as_ref().unwrap_or(&done.volume);
    let mut mesh = extract(out_volume, a.color)?;
    let flat = a.completed_color == CompletedColorArg::Flat && mesh.colors.is_some();
    // The attributes also mark the observed/completed boundary that simplification keeps.
    if a.attributes || a.max_triangles.is_some() || flat {
        let network = occupancy_probabilities(&done);
        let prob = |v: [i32; 3]| match &calibrated {
            Some(c) => c.get(&v).copied().or_else(|| network(v)),
            None => network(v),
        };
        match (&fine, &blend) {
            (Some(f), Some(b)) => annotate_blended_with(&mut mesh, &done, f, b, &prob),
            _ => annotate_mesh_with(&mut mesh, &input, &prob),
        }
    }
    if flat {
        flatten_completed_colors(&mut mesh);
    }
    let voxel = out_volume.grid().voxel_size;
    let (mut mesh, simplified) = apply_budget(mesh, a.max_triangles, voxel)?;
    if !a.attributes {
        mesh.scalars.clear();
    }
    let areas = match (&fine, &blend) {
        (Some(f), Some(b)) => surface_areas(&mesh, f.grid().voxel_size, |v| b.from_scan(f, v)),
        _ => input_surface_areas(&mesh, &input),
    };
    let seconds_mesh = t.elapsed().as_secs_f64();
    spin.set_message("writing");
    write_mesh_with(&a.output, &ext, &mesh, a.compress, Some(voxel))?;
    if let Some(p) = &a.save_tsdf {
        let src = json!({ "input": source, "model": a.model.display().to_string(), "generator": crate::mesh::GENERATOR });
        write_tsdf(p, out_volume, src)?;
    }
    spin.finish_and_clear();
    let r = &done.result;
    let funnel = SiteFunnel::of_completion(&done);
    let mut per_level: Vec<String> = funnel
        .stages
        .iter()
        .map(|s| {
            let dead = s.dead_ends.map_or(String::new(), |d| format!(", {d} dead ends"));
            format!("{} (stride {}): {} → {} kept{dead}", s.stage, s.stride, s.candidates, s.kept)
        })
        .collect();
    per_level.push(format!("surface: {} sites, {} within a voxel of it", funnel.surface_sites, funnel.surface_near));
    let surface = funnel.surface_sites;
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
            match parts.parts.as_slice() {
                [(o, d, n)] => format!("{} × {} × {} voxels from {o:?}, {n} input sites", d[0], d[1], d[2]),
                many => format!(
                    "{} parts at least {PART_GAP_M} m apart, each on its own grid: {}",
                    many.len(),
                    many.iter()
                        .map(|(o, d, n)| format!("{} × {} × {} from {o:?} ({n} input sites)", d[0], d[1], d[2]))
                        .collect::<Vec<_>>()
                        .join("; ")
                ),
            },
        ),
        ("sites", per_level.join("; ")),
        (
            "domain",
            match (a.domain, kind) {
                (DomainArg::Auto, SceneKind::Room) => domain.text(),
                (DomainArg::Auto, SceneKind::ObjectScale) => format!(
                    "{}: outside the model's domain (rooms), {} (--domain room completes it as a room)",
                    domain.text(),
                    if keep_given { "completed under the --keep rule given" } else { "completed conservatively (gap:0.3)" }
                ),
                (_, SceneKind::Room) => format!("a room (--domain room; the scan looks like {})", domain.text()),
                (_, SceneKind::ObjectScale) => format!("object-scale (--domain object; the scan looks like {})", domain.text()),
            },
        ),
        ("up", up_choice.as_ref().map_or_else(|| "as fused in the .tsdf".into(), UpChoice::text)),
        (
            "colour",
            match (&color_row, mesh.colors.is_some()) {
                (Some(c), _) => c.clone(),
                (None, true) => "from the .tsdf".into(),
                (None, false) => "none".into(),
            },
        ),
        (
            "kernel maps",
            format!(
                "{} built in {:.3} s (part of the stage times), {} reuses; {} at most held at once ({} built)",
                r.kernel_maps.builds,
                r.kernel_maps.build_seconds,
                r.kernel_maps.hits,
                mib(Some(r.kernel_maps.peak_bytes as u64)),
                mib(Some(r.kernel_maps.built_bytes as u64))
            ),
        ),
        ("predicted", format!("{surface} voxels at full resolution")),
    ];
    rows.push((
        "kept",
        match &rule {
            Some((rule, g)) => format!(
                "completion under the rule {rule}: {} of {} predicted voxels in unobserved space removed",
                g.removed, g.unobserved_predicted
            ),
            None => match &accepted {
                Some(s) => format!(
                    "completion by the calibrated acceptance (--min-precision {}): {} of {} completed near-surface voxels, expected precision {:.3}, probability ≥ {:.3}; {} voxels removed",
                    s.min_precision, s.near_surface_kept, s.near_surface_candidates, s.expected_precision, s.threshold, s.removed
                ),
                None => "all the network predicts (--keep all)".into(),
            },
        },
    ));
    if let Some(v) = &votes {
        rows.push((
            "vote",
            format!(
                "{} quarter turns about +z, kept where at least {} predict: {} of {} voxels (sites, rule and confidence: the unturned pass)",
                v.turns, v.min_votes, v.kept, v.candidates
            ),
        ));
    }
    if let Some(b) = &blend {
        rows.push((
            "blend",
            format!(
                "{} m scan where it observed, the {} m completion elsewhere ({} voxels filled, {:.2} s)",
                out_volume.grid().voxel_size,
                m.voxel_size_m,
                b.completed_voxels,
                seconds_blend
            ),
        ));
    } else {
        rows.push(("blend", "off (--raw): the network's output everywhere".into()));
    }
    rows.extend(mesh_rows(&mesh));
    let total = (areas.observed_m2 + areas.completed_m2).max(f64::MIN_POSITIVE);
    rows.push((
        "surface",
        format!(
            "{:.2} m² where the input observed, {:.2} m² completed ({:.1} % of the surface)",
            areas.observed_m2,
            areas.completed_m2,
            100.0 * areas.completed_m2 / total
        ),
    ));
    let stages: Vec<String> = r.stages.iter().map(|(n, s)| format!("{n} {s:.3} s")).collect();
    rows.push((
        "time",
        format!(
            "{:.2} s total: model {seconds_load_model:.2} s, input {seconds_input:.2} s, network {seconds_complete:.2} s ({}), blend {seconds_blend:.2} s, mesh {seconds_mesh:.2} s",
            started.elapsed().as_secs_f64(),
            stages.join(", ")
        ),
    ));
    if let Some(r) = &simplified {
        let (k, v) = budget_row(r, voxel);
        rows.push((k, v));
    }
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
            "parts": parts.parts.iter().map(|(o, d, n)| json!({"origin": o, "dims": d, "input_sites": n})).collect::<Vec<_>>(),
            "up": up_choice.as_ref().map(UpChoice::json),
            "domain": json!({
                "kind": kind,
                "detected": domain.kind,
                "forced": a.domain != DomainArg::Auto,
                "signals": domain.signals,
                "extent_m": domain.extent_m,
                "largest_horizontal": domain.largest_horizontal,
                "depth": domain.depth,
            }),
            "occupancy_logit_threshold": m.occupancy_logit_threshold,
            "levels": funnel.stages.iter().filter_map(|s| s.level.map(|l| json!({"level": l, "candidates": s.candidates}))).collect::<Vec<_>>(),
            "sites": funnel,
            "predicted_voxels": surface,
            "keep": match (&rule, &accepted) {
                (Some((r, _)), _) => r.to_string(),
                (None, Some(s)) => format!("min-precision:{}", s.min_precision),
                (None, None) => "all".to_string(),
            },
            "acceptance": accepted,
            "confidence": if calibrated.is_some() { "calibrated acceptance" } else { "network occupancy probability" },
            "rule_removed_voxels": rule.as_ref().map(|(_, g)| g.removed),
            "vote": votes,
            "triangles": mesh.triangle_count(),
            "vertex_colors": mesh.colors.is_some(),
            "simplified": simplified,
            "observed_area_m2": areas.observed_m2,
            "completed_area_m2": areas.completed_m2,
            "stages": r.stages.iter().map(|(n, s)| json!({"stage": n, "seconds": s})).collect::<Vec<_>>(),
            "kernel_maps": json!({"built": r.kernel_maps.builds, "reused": r.kernel_maps.hits, "build_seconds": r.kernel_maps.build_seconds, "peak_bytes": r.kernel_maps.peak_bytes, "built_bytes": r.kernel_maps.built_bytes}),
            "seconds_load_model": seconds_load_model,
            "seconds_input": seconds_input,
            "seconds_network": seconds_complete,
            "seconds_blend": seconds_blend,
            "seconds_mesh": seconds_mesh,
            "voxel_size_m": out_volume.grid().voxel_size,
            "model_voxel_size_m": m.voxel_size_m,
            "blended_voxels": blend.as_ref().map(|b| b.completed_voxels),
            "seconds": started.elapsed().as_secs_f64(),
            "threads": rayon::current_num_threads(),
            "peak_rss_bytes": peak,
        });
        write_summary(p, &summary)?;
    }
    Ok(())
}

/// What the completion is blended into (the volume that is meshed, unless `--raw`).
enum BlendTarget {
    /// A fusion of the scan finer than the model's voxels.
    Fine(TsdfVolume),
    /// A copy of the input, taken after the network ran (held during it, it would only add to
    /// the peak memory).
    InputCopy,
    /// Nothing (`--raw`: the network's output is meshed).
    Nothing,
}
