//! `sgnn-infer demo`: the built-in default input — a furnished room rendered along a handheld
//! loop, fused, completed with a model bundle when one is given, and meshed.

use std::time::Instant;

use anyhow::{Context, bail};
use rayon::prelude::*;
use sgnn_runtime::bundle::{Bundle, annotate_blended, annotate_mesh, blend_completion, complete_parts};
use sgnn_runtime::fusion::Integrator;
use sgnn_runtime::geometry::{ColorCamera, UpAlignment, Vec3};
use sgnn_runtime::scan::{ScanLayout, ScanWriter};
use sgnn_runtime::scene::{demo_camera, demo_room, demo_trajectory};
use sgnn_runtime::tsdf::write_tsdf;

use crate::args::{ColorArg, CompletedColorArg, DemoArgs};
use crate::fuse::{fusion_params, volume_summary};
use crate::mesh::{extract, flatten_completed_colors, mesh_rows, write_mesh};
use crate::report::{check_output, mib, peak_rss_bytes, print_rows, progress, spinner};

pub fn run(a: DemoArgs, quiet: bool) -> anyhow::Result<()> {
    let started = Instant::now();
    let ext = check_output(&a.output, &["glb", "ply"])?;
    if let Some(t) = &a.tsdf {
        check_output(t, &["tsdf"])?;
    }
    if a.frames == 0 {
        bail!("--frames must be at least 1");
    }
    if let Some(p) = &a.input_mesh {
        check_output(p, &["glb", "ply"])?;
    }
    let mut params = fusion_params(&a.fusion)?;
    // `--color rgb` needs the colour fused; `--no-color` with it falls back to none.
    let color = if a.color == ColorArg::Rgb && !params.color { ColorArg::None } else { a.color };
    let bundle = match &a.model {
        Some(m) => {
            let mut b = Bundle::load(m).with_context(|| format!("loading the model {}", m.display()))?;
            if let Some(t) = a.occupancy_threshold {
                b.set_occupancy_threshold(t).context("--occupancy-threshold")?;
            }
            params.voxel_size = b.manifest.voxel_size_m;
            params.truncation_voxels = b.manifest.truncation_voxels;
            params.validate()?;
            Some(b)
        }
        None => None,
    };
    let scene = demo_room();
    let camera = demo_camera();
    let poses = demo_trajectory(a.frames);
    // Colour frames from the room's albedo, taken by a camera registered with the depth camera.
    let rgb = a.color == ColorArg::Rgb && params.color;
    let color_camera = rgb.then(|| ColorCamera::registered(&camera, camera.width, camera.height));
    let mut writer = match &a.scan_dir {
        Some(d) => Some(ScanWriter::create_rgbd(d, ScanLayout::Sgnn, camera, color_camera)?),
        None => None,
    };
    // The room is z-up already; the up vector is stated so that the TSDF records it.
    let alignment = UpAlignment::from_up(Vec3::Z).context("up vector")?;
    let mut integrator = Integrator::new(params, alignment)?;
    let bar = progress(quiet, "scanning");
    bar.set_length(poses.len() as u64);
    for chunk in poses.chunks(16) {
        let images: Vec<_> = chunk
            .par_iter()
            .map(|p| (scene.render_depth(&camera, p, 8.0), rgb.then(|| scene.render_color(&camera, p, 8.0))))
            .collect();
        for ((image, color), pose) in images.iter().zip(chunk) {
            if let Some(w) = writer.as_mut() {
                w.push_rgbd(image, color.as_ref(), pose)?;
            }
            integrator.integrate_rgbd(image, color.as_ref().zip(color_camera.as_ref()), &camera, pose);
            bar.inc(1);
        }
    }
    bar.finish_and_clear();
    if let Some(w) = writer {
        w.finish()?;
    }
    let volume = integrator.into_volume();
    if let Some(t) = &a.tsdf {
        let source = serde_json::json!({ "scan": "built-in demo room", "frames_used": poses.len(), "fusion": params });
        write_tsdf(t, &volume, source)?;
    }
    let (vrows, _) = volume_summary(&volume);
    let mut rows = vec![("scene", format!("built-in demo room, {} frames {}×{}", poses.len(), camera.width, camera.height))];
    rows.extend(vrows);
    let mesh = match (&bundle, &a.model) {
        (Some(bundle), Some(model)) => {
            let spin = spinner(quiet, "completing");
            let t = Instant::now();
            // As `complete` runs it: pruned to the rule's region, then the rule.
            let done = complete_parts(bundle, &volume, None, a.keep.0.as_ref()).context("completing the demo scan")?.completion;
            let seconds = t.elapsed().as_secs_f64();
            spin.finish_and_clear();
            if let Some(p) = &a.input_mesh {
                let input_mesh = extract(&volume, Some(color))?;
                write_mesh(p, &check_output(p, &["glb", "ply"])?, &input_mesh)?;
                rows.push(("input mesh", format!("{} triangles → {}", input_mesh.triangle_count(), p.display())));
            }
            let mesh = if a.raw {
                let mut mesh = extract(&done.volume, Some(color).filter(|&c| c != ColorArg::Rgb))?;
                if a.attributes {
                    annotate_mesh(&mut mesh, &done, &volume);
                }
                mesh
            } else {
                // The scan's own values where it observed, the completion elsewhere.
                let mut blended = volume.clone();
                let stats =
                    blend_completion(&mut blended, &done.volume, &volume).context("blending the completion into the scan")?;
                let mut mesh = extract(&blended, Some(color))?;
                let flat = a.completed_color == CompletedColorArg::Flat && mesh.colors.is_some();
                if a.attributes || flat {
                    annotate_blended(&mut mesh, &done, &blended, &stats);
                }
                if flat {
                    flatten_completed_colors(&mut mesh);
                }
                if !a.attributes {
                    mesh.scalars.clear();
                }
                mesh
            };
            let surface = done.result.surface.as_ref().map_or(0, |(s, _)| s.len());
            rows.push((
                "model",
                format!("{} ({} levels, {} m voxels)", model.display(), bundle.manifest.levels, bundle.manifest.voxel_size_m),
            ));
            rows.push((
                "completed",
                format!("{surface} voxels predicted from {} input sites in {seconds:.2} s", done.input_sites),
            ));
            mesh
        }
        _ => extract(&volume, Some(color))?,
    };
    write_mesh(&a.output, &ext, &mesh)?;
    rows.extend(mesh_rows(&mesh));
    rows.push(("time", format!("{:.2} s", started.elapsed().as_secs_f64())));
    rows.push(("peak memory", mib(peak_rss_bytes())));
    rows.push(("output", a.output.display().to_string()));
    print_rows(quiet, "demo", &rows);
    Ok(())
}
