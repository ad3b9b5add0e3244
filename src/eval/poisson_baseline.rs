//! The classical baseline: screened Poisson reconstruction (Open3D, through
//! `scripts/poisson_baseline.py`) of the input scan's oriented points, cropped to the scene and
//! converted to a TSDF on our grid.

use std::path::{Path, PathBuf};
use std::process::Command;

use sgnn_runtime::fusion::{TsdfVolume, VoxelGrid};
use sgnn_runtime::mesh::{TriMesh, encode_ply, mesh_to_tsdf};

/// How to run the baseline.
#[derive(Clone, Debug)]
pub struct PoissonBaseline {
    /// A Python with open3d.
    pub python: PathBuf,
    /// `scripts/poisson_baseline.py`.
    pub script: PathBuf,
    /// Octree depth. Default 9.
    pub depth: u32,
}

fn parse_mesh(bytes: &[u8]) -> Result<TriMesh, String> {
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
    if need != Some(bytes.len()) {
        let expected = need.map_or_else(|| "more than any file holds".to_string(), |n| n.to_string());
        return Err(format!("{} bytes, expected {expected} for {nv} vertices and {nt} triangles", bytes.len()));
    }
    let f = |o: usize| f32::from_le_bytes([bytes[o], bytes[o + 1], bytes[o + 2], bytes[o + 3]]);
    let u = |o: usize| u32::from_le_bytes([bytes[o], bytes[o + 1], bytes[o + 2], bytes[o + 3]]);
    let positions: Vec<[f32; 3]> = (0..nv).map(|i| [f(24 + i * 12), f(28 + i * 12), f(32 + i * 12)]).collect();
    let base = 24 + nv * 12;
    let triangles: Vec<[u32; 3]> = (0..nt).map(|i| [u(base + i * 12), u(base + i * 12 + 4), u(base + i * 12 + 8)]).collect();
    if let Some(t) = triangles.iter().find(|t| t.iter().any(|&i| i as usize >= nv)) {
        return Err(format!("triangle {t:?} indexes past {nv} vertices"));
    }
    Ok(TriMesh { normals: vec![[0.0; 3]; positions.len()], positions, colors: None, triangles, scalars: Vec::new() })
}

/// Keeps the triangles with every vertex inside `[lo, hi]` (metres).
fn crop(mesh: TriMesh, lo: [f32; 3], hi: [f32; 3]) -> TriMesh {
    let inside = |p: &[f32; 3]| (0..3).all(|k| p[k] >= lo[k] && p[k] <= hi[k]);
    let triangles = mesh.triangles.iter().copied().filter(|t| t.iter().all(|&i| inside(&mesh.positions[i as usize]))).collect();
    TriMesh { triangles, ..mesh }
}

impl PoissonBaseline {
    /// Reconstructs from `input` (a mesh with vertex normals, e.g. marching cubes of the input
    /// scan), crops to `[lo, hi]` voxels, and returns the mesh and its TSDF on `grid`.
    pub fn run(
        &self,
        input: &TriMesh,
        grid: VoxelGrid,
        tau: f32,
        lo: [i32; 3],
        hi: [i32; 3],
        work: &Path,
    ) -> Result<(TriMesh, TsdfVolume), String> {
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
        let mesh = parse_mesh(&bytes).map_err(|e| format!("{}: {e}", out.display()))?;
        let _ = std::fs::remove_file(&ply);
        let _ = std::fs::remove_file(&out);
        let vs = grid.voxel_size;
        let mesh = crop(mesh, lo.map(|v| v as f32 * vs), hi.map(|v| v as f32 * vs));
        let tsdf = mesh_to_tsdf(&mesh, grid, tau);
        Ok((mesh, tsdf))
    }
}
