//! The classical baseline: screened Poisson reconstruction (Open3D, through
//! `scripts/poisson_baseline.py`) of the input scan's oriented points, cropped to the scene and
//! converted to a TSDF on our grid; untrimmed, and with its low-density surface trimmed (the
//! usual way to remove what Poisson closes far from the samples).

use std::path::{Path, PathBuf};
use std::process::Command;

use sgnn_runtime::fusion::{TsdfVolume, VoxelGrid};
use sgnn_runtime::mesh::{TriMesh, encode_ply, mesh_to_tsdf};

/// The density trims `sgnn eval --poisson` scores by default: the lowest-density 0.5 % and 2 % of
/// the vertices removed.
pub const DEFAULT_POISSON_TRIMS: [f64; 2] = [0.005, 0.02];

/// How to run the baseline.
#[derive(Clone, Debug)]
pub struct PoissonBaseline {
    /// A Python with open3d.
    pub python: PathBuf,
    /// `scripts/poisson_baseline.py`.
    pub script: PathBuf,
    /// Octree depth. Default 9.
    pub depth: u32,
    /// Density quantiles to trim at, each in `(0, 1)`: one variant per trim besides the untrimmed.
    pub trims: Vec<f64>,
}

/// One variant of the baseline on one scene.
#[derive(Clone, Debug)]
pub struct PoissonVariant {
    /// Method name: `poisson`, or `poisson-trim0.5%` for the trim at 0.005.
    pub name: String,
    /// The mesh, cropped to the scene.
    pub mesh: TriMesh,
    /// Its TSDF on the scene's grid.
    pub volume: TsdfVolume,
}

/// The method name of the trim at quantile `q`.
pub fn trim_name(q: f64) -> String {
    format!("poisson-trim{}%", (q * 1000.0).round() / 10.0)
}

/// A mesh and, when the file has them, its per-vertex densities.
fn parse_mesh(bytes: &[u8]) -> Result<(TriMesh, Option<Vec<f32>>), String> {
    let rd = |o: usize| -> Result<u64, String> {
        bytes
            .get(o..o + 8)
            .map(|b| u64::from_le_bytes(b.try_into().unwrap_or([0; 8])))
            .ok_or_else(|| "truncated header".to_string())
    };
    if bytes.get(..8) != Some(b"SGNNMESH") {
        return Err("not an SGNNMESH file".into());
    }
    let (nv, nt) = (rd(8)? as usize, rd(16)? as usize);
    let need = nv.checked_add(nt).and_then(|n| n.checked_mul(12)).and_then(|n| n.checked_add(24));
    let with_densities = need.and_then(|n| n.checked_add(nv.checked_mul(4)?));
    let has_densities = with_densities == Some(bytes.len());
    if need != Some(bytes.len()) && !has_densities {
        let expected = need.map_or_else(|| "more than any file holds".to_string(), |n| n.to_string());
        return Err(format!(
            "{} bytes, expected {expected} for {nv} vertices and {nt} triangles (or 4 bytes more per vertex with densities)",
            bytes.len()
        ));
    }
    let f = |o: usize| f32::from_le_bytes([bytes[o], bytes[o + 1], bytes[o + 2], bytes[o + 3]]);
    let u = |o: usize| u32::from_le_bytes([bytes[o], bytes[o + 1], bytes[o + 2], bytes[o + 3]]);
    let positions: Vec<[f32; 3]> = (0..nv).map(|i| [f(24 + i * 12), f(28 + i * 12), f(32 + i * 12)]).collect();
    let base = 24 + nv * 12;
    let triangles: Vec<[u32; 3]> = (0..nt).map(|i| [u(base + i * 12), u(base + i * 12 + 4), u(base + i * 12 + 8)]).collect();
    if let Some(t) = triangles.iter().find(|t| t.iter().any(|&i| i as usize >= nv)) {
        return Err(format!("triangle {t:?} indexes past {nv} vertices"));
    }
    let base = base + nt * 12;
    let densities = has_densities.then(|| (0..nv).map(|i| f(base + i * 4)).collect());
    let mesh = TriMesh { normals: vec![[0.0; 3]; positions.len()], positions, colors: None, triangles, scalars: Vec::new() };
    Ok((mesh, densities))
}

/// Keeps the triangles with every vertex inside `[lo, hi]` (metres), and only their vertices.
fn crop(mesh: TriMesh, lo: [f32; 3], hi: [f32; 3]) -> TriMesh {
    let inside = |p: &[f32; 3]| (0..3).all(|k| p[k] >= lo[k] && p[k] <= hi[k]);
    let triangles = mesh.triangles.iter().copied().filter(|t| t.iter().all(|&i| inside(&mesh.positions[i as usize]))).collect();
    referenced_only(TriMesh { triangles, ..mesh })
}

/// `mesh` without the vertices no triangle uses (the surface metrics sample vertices, so a
/// cropped or trimmed vertex left behind would count as surface).
fn referenced_only(mesh: TriMesh) -> TriMesh {
    let mut new_index = vec![u32::MAX; mesh.positions.len()];
    let (mut positions, mut normals) = (Vec::new(), Vec::new());
    let triangles = mesh
        .triangles
        .iter()
        .map(|t| {
            t.map(|i| {
                let slot = &mut new_index[i as usize];
                if *slot == u32::MAX {
                    *slot = positions.len() as u32;
                    positions.push(mesh.positions[i as usize]);
                    normals.push(mesh.normals.get(i as usize).copied().unwrap_or([0.0; 3]));
                }
                *slot
            })
        })
        .collect();
    TriMesh { positions, normals, colors: None, triangles, scalars: Vec::new() }
}

/// `mesh` without its vertices of the lowest density (those below the `q`-quantile of
/// `densities`, one per vertex) and every triangle touching one, as Open3D's
/// `remove_vertices_by_mask(densities < quantile(densities, q))` does (vertices are kept,
/// unreferenced).
pub fn trim_by_density(mesh: &TriMesh, densities: &[f32], q: f64) -> TriMesh {
    let mut sorted: Vec<f32> = densities.iter().copied().filter(|d| d.is_finite()).collect();
    if sorted.is_empty() || sorted.len() != mesh.positions.len() {
        return mesh.clone();
    }
    sorted.sort_unstable_by(f32::total_cmp);
    // numpy's default quantile: linear interpolation between the closest ranks.
    let at = q.clamp(0.0, 1.0) * (sorted.len() - 1) as f64;
    let (i, frac) = (at.floor() as usize, at - at.floor());
    let next = sorted[(i + 1).min(sorted.len() - 1)];
    let threshold = (f64::from(sorted[i]) * (1.0 - frac) + f64::from(next) * frac) as f32;
    let keep = |v: u32| densities[v as usize] >= threshold;
    let triangles = mesh.triangles.iter().copied().filter(|t| t.iter().all(|&v| keep(v))).collect();
    TriMesh { triangles, ..mesh.clone() }
}

impl PoissonBaseline {
    /// Reconstructs from `input` (a mesh with vertex normals, e.g. marching cubes of the input
    /// scan) once, and returns the untrimmed reconstruction (`poisson`) and each trim of
    /// [`PoissonBaseline::trims`], cropped to `[lo, hi]` voxels, with their TSDFs on `grid`.
    pub fn run(
        &self,
        input: &TriMesh,
        grid: VoxelGrid,
        tau: f32,
        lo: [i32; 3],
        hi: [i32; 3],
        work: &Path,
    ) -> Result<Vec<PoissonVariant>, String> {
        std::fs::create_dir_all(work).map_err(|e| format!("{}: {e}", work.display()))?;
        let (ply, out) = (work.join("poisson_input.ply"), work.join("poisson.mesh"));
        std::fs::write(&ply, encode_ply(input)).map_err(|e| format!("{}: {e}", ply.display()))?;
        let o = Command::new(&self.python)
            .arg(&self.script)
            .arg(&ply)
            .arg(&out)
            .arg("--depth")
            .arg(self.depth.to_string())
            .output()
            .map_err(|e| format!("running {}: {e}", self.python.display()))?;
        if !o.status.success() {
            return Err(format!("{} failed: {}", self.script.display(), String::from_utf8_lossy(&o.stderr).trim()));
        }
        let bytes = std::fs::read(&out).map_err(|e| format!("{}: {e}", out.display()))?;
        let (mesh, densities) = parse_mesh(&bytes).map_err(|e| format!("{}: {e}", out.display()))?;
        let _ = std::fs::remove_file(&ply);
        let _ = std::fs::remove_file(&out);
        if !self.trims.is_empty() && densities.is_none() {
            return Err(format!("{} wrote no densities, so the surface cannot be trimmed", self.script.display()));
        }
        let vs = grid.voxel_size;
        let finish = |name: String, m: TriMesh| {
            let m = crop(m, lo.map(|v| v as f32 * vs), hi.map(|v| v as f32 * vs));
            let volume = mesh_to_tsdf(&m, grid, tau);
            PoissonVariant { name, mesh: m, volume }
        };
        let mut variants = Vec::new();
        if let Some(d) = &densities {
            for &q in &self.trims {
                variants.push(finish(trim_name(q), trim_by_density(&mesh, d, q)));
            }
        }
        variants.insert(0, finish("poisson".into(), mesh));
        Ok(variants)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn file(nv: usize, tris: &[[u32; 3]], densities: Option<&[f32]>) -> Vec<u8> {
        let mut b = b"SGNNMESH".to_vec();
        b.extend((nv as u64).to_le_bytes());
        b.extend((tris.len() as u64).to_le_bytes());
        for i in 0..nv {
            for c in [i as f32, 0.0, 0.0] {
                b.extend(c.to_le_bytes());
            }
        }
        for t in tris {
            for v in t {
                b.extend(v.to_le_bytes());
            }
        }
        for d in densities.unwrap_or(&[]) {
            b.extend(d.to_le_bytes());
        }
        b
    }

    #[test]
    fn meshes_with_and_without_densities_parse_and_bad_sizes_are_named() {
        let tris = [[0, 1, 2], [1, 2, 3]];
        let (m, d) = parse_mesh(&file(4, &tris, None)).expect("plain");
        assert_eq!((m.positions.len(), m.triangles.len(), d), (4, 2, None));
        let (_, d) = parse_mesh(&file(4, &tris, Some(&[1.0, 2.0, 3.0, 4.0]))).expect("with densities");
        assert_eq!(d, Some(vec![1.0, 2.0, 3.0, 4.0]));
        let mut short = file(4, &tris, Some(&[1.0, 2.0, 3.0, 4.0]));
        short.pop();
        assert!(parse_mesh(&short).expect_err("truncated").contains("4 bytes more per vertex"));
        assert!(parse_mesh(&file(2, &tris, None)).expect_err("bad index").contains("past 2 vertices"));
    }

    #[test]
    fn trimming_drops_the_triangles_of_the_low_density_vertices() {
        // Ten vertices of densities 0..9 and a fan of triangles (0,i,i+1).
        let tris: Vec<[u32; 3]> = (1..9).map(|i| [9, i, i + 1]).collect();
        let (m, _) = parse_mesh(&file(10, &tris, None)).expect("mesh");
        let d: Vec<f32> = (0..10).map(|i| i as f32).collect();
        // numpy.quantile(0..9, 0.2) = 1.8: vertices 0 and 1 go, so triangle (9,1,2) goes.
        let t = trim_by_density(&m, &d, 0.2);
        assert_eq!(t.triangles.len(), 7);
        assert!(t.triangles.iter().all(|tri| !tri.contains(&1)));
        // Cropping keeps only the vertices its triangles use. Vertex i lies at x = i and every
        // triangle uses the hub 9: a crop to x ≤ 8 keeps nothing, one to x ≤ 9 the 7 triangles
        // and their 8 vertices (0 and 1 are no longer used), renumbered.
        let none = crop(t.clone(), [-1.0; 3], [8.0, 1.0, 1.0]);
        assert!(none.triangles.is_empty() && none.positions.is_empty());
        let all = crop(t.clone(), [-1.0; 3], [9.0, 1.0, 1.0]);
        assert_eq!((all.triangles.len(), all.positions.len()), (7, 8));
        let corners = |m: &TriMesh| m.triangles.iter().map(|tri| tri.map(|i| m.positions[i as usize][0])).collect::<Vec<_>>();
        assert_eq!(corners(&all), corners(&t), "the same triangles");
        assert_eq!(trim_by_density(&m, &d, 0.0).triangles.len(), 8);
        assert_eq!(trim_name(0.005), "poisson-trim0.5%");
        assert_eq!(trim_name(0.02), "poisson-trim2%");
    }
}
