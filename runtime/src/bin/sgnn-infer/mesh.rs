//! `sgnn-infer mesh`: `.tsdf` → `.glb` / `.ply`.

use std::path::Path;
use std::time::Instant;

use anyhow::Context;
use serde_json::json;
use sgnn_runtime::fusion::TsdfVolume;
use sgnn_runtime::mesh::{GlbOptions, SimplifyReport, TriMesh, marching_cubes, simplify_mesh, write_glb_with, write_ply};
use sgnn_runtime::tsdf::read_tsdf;

use crate::args::{ColorArg, CompressArg, MeshArgs};
use crate::report::{check_output, mib, peak_rss_bytes, print_rows, spinner, write_summary};

pub const GENERATOR: &str = concat!("sgnn-infer ", env!("CARGO_PKG_VERSION"));

/// Extracts the mesh of `volume`, coloured as asked (`None`: the fused colour if the volume has
/// any, else none).
pub fn extract(volume: &TsdfVolume, color: Option<ColorArg>) -> anyhow::Result<TriMesh> {
    if color == Some(ColorArg::Rgb) && !volume.has_color() {
        anyhow::bail!(
            "--color rgb: the volume has no colour (the scan has no colour frames, it was fused with --no-color, or \
             --raw writes the network's own output, which has none); use --color height or none"
        );
    }
    let mut mesh = marching_cubes(volume).context("marching cubes failed")?;
    match color {
        Some(ColorArg::Height) => mesh.color_by_height(),
        Some(ColorArg::None) => mesh.colors = None,
        Some(ColorArg::Rgb) | None => {}
    }
    Ok(mesh)
}

/// Gives every completed vertex (`_OBSERVED` < 1) the flat colour, if the mesh has colours.
pub fn flatten_completed_colors(mesh: &mut TriMesh) {
    let Some((_, observed)) = mesh.scalars.iter().find(|(n, _)| n == "OBSERVED") else { return };
    if let Some(colors) = mesh.colors.as_mut() {
        for (c, &o) in colors.iter_mut().zip(observed) {
            if o < 1.0 {
                *c = sgnn_runtime::mesh::to_rgba8(sgnn_runtime::mesh::FLAT_COLOR);
            }
        }
    }
}

/// Writes `mesh` as `.glb` or `.ply` by the extension `ext` of `path`.
/// Applies `--max-triangles` (if given) to `mesh`, with `voxel` metres for the error's units.
pub fn apply_budget(
    mesh: TriMesh,
    max_triangles: Option<usize>,
    voxel: f32,
) -> anyhow::Result<(TriMesh, Option<SimplifyReport>)> {
    match max_triangles {
        None => Ok((mesh, None)),
        Some(n) => {
            let (m, r) = simplify_mesh(&mesh, n, voxel)?;
            Ok((m, Some(r)))
        }
    }
}

/// The summary row of a simplification.
pub fn budget_row(r: &SimplifyReport, voxel: f32) -> (&'static str, String) {
    let v = f64::from(voxel);
    (
        "simplified",
        format!(
            "{} → {} triangles (budget {}); error vs the full mesh: mean {:.3} voxels, max {:.2} voxels; {}",
            r.triangles_before,
            r.triangles_after,
            r.max_triangles,
            r.mean_error_m / v,
            r.max_error_m / v,
            match r.relaxed {
                0 => format!("{} observed/completed boundary vertices and the open borders kept", r.locked_vertices),
                1 => "open borders kept; the observed/completed boundary released to meet the budget".into(),
                _ => "borders released to meet the budget".into(),
            }
        ),
    )
}

pub fn write_mesh(path: &Path, ext: &str, mesh: &TriMesh) -> anyhow::Result<()> {
    write_mesh_with(path, ext, mesh, CompressArg::None, None)
}

/// [`write_mesh`] with `--compress` (GLB only); `voxel_size`: the grid the mesh was extracted
/// from (quantisation aligned to it).
pub fn write_mesh_with(
    path: &Path,
    ext: &str,
    mesh: &TriMesh,
    compress: CompressArg,
    voxel_size: Option<f32>,
) -> anyhow::Result<()> {
    match ext {
        "ply" if compress != CompressArg::None => {
            anyhow::bail!("{}: --compress applies to .glb output", path.display())
        }
        "ply" => write_ply(path, mesh)?,
        _ => write_glb_with(
            path,
            mesh,
            GENERATOR,
            GlbOptions {
                quantize: compress == CompressArg::Quantize,
                meshopt: compress == CompressArg::Meshopt,
                lattice: voxel_size,
            },
        )?,
    }
    Ok(())
}

/// Mesh summary rows.
pub fn mesh_rows(mesh: &TriMesh) -> Vec<(&'static str, String)> {
    let edges = mesh.edge_report();
    let components = mesh.component_sizes();
    let mut rows = vec![
        ("triangles", format!("{} ({} vertices, {:.2} m² area)", mesh.triangle_count(), mesh.positions.len(), mesh.area())),
        ("components", format!("{} (largest {} triangles)", components.len(), components.first().copied().unwrap_or(0))),
        ("open edges", format!("{} (at the edge of what was observed)", edges.boundary)),
    ];
    if mesh.colors.is_some() {
        rows.push(("colour", "per vertex (COLOR_0, linear RGB)".into()));
    }
    if let Some((lo, hi)) = mesh.bounds() {
        rows.push(("extent", format!("{:.2} × {:.2} × {:.2} m (grid frame, z up)", hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2])));
    }
    rows
}

pub fn run(a: MeshArgs, quiet: bool) -> anyhow::Result<()> {
    let started = Instant::now();
    let ext = check_output(&a.output, &["glb", "ply"])?;
    let spin = spinner(quiet, "reading TSDF");
    let file = read_tsdf(&a.input)?;
    spin.set_message("marching cubes");
    let t = Instant::now();
    let mesh = extract(&file.volume, a.color).with_context(|| a.input.display().to_string())?;
    let voxel = file.volume.grid().voxel_size;
    let (mesh, simplified) = apply_budget(mesh, a.max_triangles, voxel)?;
    let seconds_mesh = t.elapsed().as_secs_f64();
    spin.set_message("writing");
    write_mesh_with(&a.output, &ext, &mesh, a.compress, Some(voxel))?;
    spin.finish_and_clear();
    let seconds = started.elapsed().as_secs_f64();
    let peak = peak_rss_bytes();
    let mut rows = vec![("input", a.input.display().to_string())];
    rows.extend(mesh_rows(&mesh));
    if let Some(r) = &simplified {
        let (k, v) = budget_row(r, voxel);
        rows.push((k, v));
    }
    rows.push(("time", format!("{seconds:.2} s total, marching cubes {seconds_mesh:.3} s")));
    rows.push(("peak memory", mib(peak)));
    rows.push(("output", a.output.display().to_string()));
    print_rows(quiet, "meshed", &rows);
    if let Some(p) = &a.summary_json {
        let summary = json!({
            "command": "mesh",
            "input": a.input.display().to_string(),
            "output": a.output.display().to_string(),
            "triangles": mesh.triangle_count(),
            "vertices": mesh.positions.len(),
            "area_m2": mesh.area(),
            "boundary_edges": mesh.edge_report().boundary,
            "simplified": simplified,
            "threads": rayon::current_num_threads(),
            "seconds_mesh": seconds_mesh,
            "seconds": seconds,
            "peak_rss_bytes": peak,
        });
        write_summary(p, &summary)?;
    }
    Ok(())
}
