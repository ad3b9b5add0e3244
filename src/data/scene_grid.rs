//! A training scene held densely over its bounding box: the input, target and (for synthetic
//! scenes) ground-truth distances of one grid, for fast random crops.

use std::path::{Path, PathBuf};

use sgnn_runtime::fusion::{BLOCK_SIZE, BLOCK_VOXELS, TsdfVolume, voxel_of};
use sgnn_runtime::tsdf::{TsdfFileError, read_tsdf};

/// Quantisation of stored distances: `value = q / SCALE` voxels (steps of 1/8192 voxel).
const SCALE: f32 = 8192.0;
/// Stored code of an unobserved voxel.
const UNOBSERVED: i16 = i16::MIN;
/// Most cells of a scene's bounding box (2 bytes each, per volume): 2^28 is a 40 × 40 × 10 m
/// building at 4 cm; a larger box is refused before any memory is taken.
pub const MAX_SCENE_CELLS: usize = 1 << 28;

/// Why a training scene could not be loaded.
#[derive(Debug, thiserror::Error)]
pub enum SceneGridError {
    /// A TSDF file could not be read.
    #[error(transparent)]
    Tsdf(#[from] TsdfFileError),
    /// The volumes of one scene disagree.
    #[error("{dir}: {what}")]
    Mismatch {
        /// The scene folder.
        dir: PathBuf,
        /// What disagrees.
        what: String,
    },
}

/// One scene, dense over the bounding box of its target's allocated blocks.
///
/// Distances are in voxel units: a fused distance, `+τ` where the voxel was seen as free
/// space, `None` where it was never observed.
#[derive(Clone, Debug)]
pub struct SceneGrid {
    /// Name (the folder name).
    pub name: String,
    /// Voxel index of the first cell.
    pub origin: [i32; 3],
    /// Cells per axis (x, y, z).
    pub dims: [usize; 3],
    /// Voxel edge, metres.
    pub voxel_size: f32,
    /// Truncation, voxels.
    pub truncation: f32,
    input: Vec<i16>,
    target: Vec<i16>,
    gt: Option<Vec<i16>>,
    /// The ground truth covers all of space (analytic scenes), not only a band (meshes).
    gt_complete: bool,
}

fn encode(v: Option<f32>) -> i16 {
    match v {
        Some(d) => (d * SCALE).round().clamp(-32767.0, 32767.0) as i16,
        None => UNOBSERVED,
    }
}

impl SceneGrid {
    /// A scene from volumes on one grid; the ground truth (complete, synthetic scenes) is optional.
    pub fn from_volumes(
        name: &str,
        input: &TsdfVolume,
        target: &TsdfVolume,
        gt: Option<&TsdfVolume>,
    ) -> Result<SceneGrid, String> {
        for (what, v) in [("input", Some(input)), ("ground truth", gt)] {
            if let Some(v) = v
                && (v.grid() != target.grid() || v.truncation() != target.truncation())
            {
                return Err(format!("the {what} volume is not on the target's grid (voxel size, up alignment, truncation)"));
            }
        }
        let tau = target.truncation();
        if tau * SCALE > 32767.0 {
            return Err(format!("truncation {tau} voxels is too large (at most 3.99)"));
        }
        let mut lo = [i32::MAX; 3];
        let mut hi = [i32::MIN; 3];
        for b in target.blocks() {
            for k in 0..3 {
                lo[k] = lo[k].min(b.coord[k] * BLOCK_SIZE);
                hi[k] = hi[k].max(b.coord[k] * BLOCK_SIZE + BLOCK_SIZE);
            }
        }
        if lo[0] > hi[0] {
            return Err("the target volume is empty".into());
        }
        let dims = [0, 1, 2].map(|k| (hi[k] - lo[k]) as usize);
        let Some(cells) = dims.iter().try_fold(1usize, |n, &d| n.checked_mul(d)).filter(|&n| n <= MAX_SCENE_CELLS) else {
            return Err(format!(
                "the target's blocks span {}×{}×{} voxels, more than the {MAX_SCENE_CELLS} cells a training scene may hold",
                dims[0], dims[1], dims[2]
            ));
        };
        let fill = |v: &TsdfVolume| {
            let mut out = vec![UNOBSERVED; cells];
            for b in v.blocks() {
                for i in 0..BLOCK_VOXELS {
                    let p = voxel_of(b.coord, i);
                    let Some(cell) = cell_of(p, lo, dims) else { continue };
                    out[cell] = encode(match b.sample(i) {
                        Some((sdf, _)) => Some(sdf),
                        None if b.is_free(i) => Some(tau),
                        None => None,
                    });
                }
            }
            out
        };
        Ok(SceneGrid {
            name: name.into(),
            origin: lo,
            dims,
            voxel_size: target.grid().voxel_size,
            truncation: tau,
            input: fill(input),
            target: fill(target),
            gt: gt.map(fill),
            gt_complete: true,
        })
    }

    /// Loads `dir/{input,target}.tsdf` and `dir/gt.tsdf` if present.
    pub fn load(dir: &Path) -> Result<SceneGrid, SceneGridError> {
        let input = read_tsdf(&dir.join("input.tsdf"))?.volume;
        let target = read_tsdf(&dir.join("target.tsdf"))?.volume;
        let gt_path = dir.join("gt.tsdf");
        let gt_file = if gt_path.exists() { Some(read_tsdf(&gt_path)?) } else { None };
        let complete = gt_file.as_ref().is_none_or(|f| f.source.get("complete").and_then(|c| c.as_bool()) != Some(false));
        let name = dir.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
        let mut s = SceneGrid::from_volumes(&name, &input, &target, gt_file.as_ref().map(|f| &f.volume))
            .map_err(|what| SceneGridError::Mismatch { dir: dir.into(), what })?;
        s.gt_complete = complete;
        Ok(s)
    }

    /// True if the scene has complete ground truth.
    pub fn has_ground_truth(&self) -> bool {
        self.gt.is_some()
    }

    fn read(&self, values: &[i16], v: [i32; 3]) -> Option<f32> {
        let q = values[cell_of(v, self.origin, self.dims)?];
        (q != UNOBSERVED).then(|| q as f32 / SCALE)
    }

    /// The input's distance at voxel `v` (`None`: unobserved or outside the scene).
    pub fn input(&self, v: [i32; 3]) -> Option<f32> {
        self.read(&self.input, v)
    }

    /// The target's distance at voxel `v`.
    pub fn target(&self, v: [i32; 3]) -> Option<f32> {
        self.read(&self.target, v)
    }

    /// The ground truth's distance at `v`: `None` outside its box; `−τ` deep inside solids for a
    /// complete (analytic) ground truth, `None` outside the band of a mesh's. `None` for every
    /// voxel of a real scene.
    pub fn ground_truth(&self, v: [i32; 3]) -> Option<f32> {
        let gt = self.gt.as_ref()?;
        let cell = cell_of(v, self.origin, self.dims)?;
        match gt[cell] {
            UNOBSERVED if self.gt_complete => Some(-self.truncation),
            UNOBSERVED => None,
            q => Some(q as f32 / SCALE),
        }
    }

    /// Memory held, bytes.
    pub fn bytes(&self) -> usize {
        2 * (self.input.len() + self.target.len() + self.gt.as_ref().map_or(0, Vec::len))
    }
}

fn cell_of(v: [i32; 3], origin: [i32; 3], dims: [usize; 3]) -> Option<usize> {
    let l = [0, 1, 2].map(|k| v[k] - origin[k]);
    if (0..3).any(|k| l[k] < 0 || l[k] as usize >= dims[k]) {
        return None;
    }
    Some((l[0] as usize * dims[1] + l[1] as usize) * dims[2] + l[2] as usize)
}
