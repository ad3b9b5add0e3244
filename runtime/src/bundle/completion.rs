//! Scene completion of a whole fused volume with a bundle: input sites from the volume, the
//! layer plan, and the predicted TSDF as a volume on the same grid.

use super::streamed_tail::TailSink;
use super::{Bundle, ExecuteError, FreeSpaceGrid, PlanResult, StreamedTail};
use crate::fusion::{BLOCK_VOXELS, TsdfVolume, voxel_of};
use crate::sparse::Coord;

/// Why completing a volume failed.
#[derive(Debug, thiserror::Error)]
pub enum CompleteError {
    /// The volume does not match the bundle.
    #[error("{0}")]
    Mismatch(String),
    /// Running the plan failed.
    #[error(transparent)]
    Execute(#[from] ExecuteError),
    /// The scene does not fit the memory budget.
    #[error(transparent)]
    Budget(#[from] crate::BudgetError),
    /// The completion rule's region for pruning could not be computed.
    #[error(transparent)]
    Rule(#[from] super::CompletionRuleError),
}

/// Bytes the dense stage takes per cell of its grid (its input, activations and outputs,
/// rounded up from the default network's ≈ 100 floats per cell).
pub const DENSE_BYTES_PER_CELL: u64 = 1024;

/// A completed scene.
#[derive(Clone, Debug)]
pub struct Completion {
    /// The predicted TSDF (voxel units, clamped to ±τ) at every voxel the network kept, on the
    /// input's grid; every other voxel is unobserved.
    pub volume: TsdfVolume,
    /// Voxel index of local cell (0, 0, 0).
    pub origin: [i32; 3],
    /// The padded grid the network ran on.
    pub dims: [usize; 3],
    /// Input sites (voxels with `|tsdf| < τ`).
    pub input_sites: usize,
    /// The raw plan outputs (local coordinates). A chunked completion streams its finest level
    /// and surface stage into `volume` and `streamed` instead: then `result` holds the coarser
    /// levels only.
    pub result: PlanResult,
    /// The streamed stages of a chunked completion (see [`StreamedTail`]).
    pub streamed: Option<StreamedTail>,
}

/// A whole scene prepared for the network: input sites in local coordinates on a padded grid.
#[derive(Clone, Debug, PartialEq)]
pub struct SceneInput {
    /// Voxel index of local cell (0, 0, 0).
    pub origin: [i32; 3],
    /// The padded grid (multiples of the network's size multiple).
    pub dims: [usize; 3],
    /// Sites (batch 0) with `|tsdf| < τ`, sorted by voxel.
    pub sites: Vec<Coord>,
    /// Their TSDF values, voxel units.
    pub tsdf: Vec<f32>,
    /// What the input saw as empty or never observed, per cell of the dense grid (used by
    /// bundles trained with free-space input).
    pub free_space: FreeSpaceGrid,
    /// If set, every level keeps only the sites this mask allows (a completion rule's region).
    pub keep: Option<std::sync::Arc<super::KeepMask>>,
}

/// The network input of a whole volume fused at `voxel_size` with truncation `tau` voxels: every
/// voxel with `|tsdf| < τ`, on the bounding box padded up to multiples of `multiple` voxels, and
/// the free-space shares on the dense grid of `dense_stride` voxels per cell (`multiple` must be
/// a multiple of it; [`Bundle::scene_input`] passes the bundle's values).
pub fn scene_input(
    input: &TsdfVolume,
    voxel_size: f32,
    tau: f32,
    multiple: usize,
    dense_stride: usize,
    budget: &crate::MemoryBudget,
) -> Result<SceneInput, CompleteError> {
    scene_input_anchored(input, voxel_size, tau, multiple, dense_stride, budget, None)
}

/// [`scene_input`] with the grid's origin moved down (by less than `multiple` voxels per axis) to
/// `anchor` plus a multiple of `multiple`, so that several grids anchored alike share the
/// network's coarse lattices (see [`super::complete_parts`]).
pub(super) fn scene_input_anchored(
    input: &TsdfVolume,
    voxel_size: f32,
    tau: f32,
    multiple: usize,
    dense_stride: usize,
    budget: &crate::MemoryBudget,
    anchor: Option<[i32; 3]>,
) -> Result<SceneInput, CompleteError> {
    if dense_stride == 0 || !multiple.is_multiple_of(dense_stride) {
        return Err(CompleteError::Mismatch(format!(
            "the grid multiple {multiple} is not a multiple of the dense stride {dense_stride}"
        )));
    }
    let vs = input.grid().voxel_size;
    if (vs - voxel_size).abs() > 1e-6 * voxel_size.max(1e-6) {
        return Err(CompleteError::Mismatch(format!(
            "the volume has {vs} m voxels but the model was trained at {voxel_size} m; fuse the scan at --voxel-size {voxel_size}"
        )));
    }
    if (input.truncation() - tau).abs() > 1e-6 {
        return Err(CompleteError::Mismatch(format!(
            "the volume's truncation is {} voxels, the model's {tau}",
            input.truncation()
        )));
    }
    let mut voxels = Vec::new();
    for b in input.blocks() {
        for i in 0..BLOCK_VOXELS {
            if let Some((sdf, _)) = b.sample(i)
                && sdf.abs() < tau
            {
                voxels.push((voxel_of(b.coord, i), sdf));
            }
        }
    }
    if voxels.is_empty() {
        return Err(CompleteError::Mismatch("the volume has no voxel within the truncation band: nothing to complete".into()));
    }
    voxels.sort_by_key(|(v, _)| *v);
    let mut lo = [i32::MAX; 3];
    let mut hi = [i32::MIN; 3];
    for (v, _) in &voxels {
        for k in 0..3 {
            lo[k] = lo[k].min(v[k]);
            hi[k] = hi[k].max(v[k]);
        }
    }
    if let Some(a) = anchor {
        let m = multiple as i32;
        lo = [0, 1, 2].map(|k| a[k] + (lo[k] - a[k]).div_euclid(m) * m);
    }
    let dims = [0, 1, 2].map(|k| ((hi[k] - lo[k] + 1) as usize).div_ceil(multiple) * multiple);
    if dims.iter().any(|&d| d > crate::sparse::COORD_MAX as usize) {
        return Err(CompleteError::Mismatch(format!("the scene spans {dims:?} voxels, more than the coordinate range")));
    }
    let sites: Vec<Coord> = voxels.iter().map(|(v, _)| Coord::new(0, v[0] - lo[0], v[1] - lo[1], v[2] - lo[2])).collect();
    let tsdf: Vec<f32> = voxels.iter().map(|(_, s)| *s).collect();
    let cells = dims.iter().map(|&d| (d / dense_stride) as u64).product::<u64>();
    let extent = [0, 1, 2].map(|k| f64::from(hi[k] - lo[k] + 1) * f64::from(vs));
    budget.check(
        format!(
            "the dense coarse grid over the scene's {:.1} × {:.1} × {:.1} m bounding box ({} cells)",
            extent[0], extent[1], extent[2], cells
        ),
        crate::MemoryBudget::bytes_of(cells, DENSE_BYTES_PER_CELL),
        "a stray camera pose or a far-away voxel usually causes this: check the scan's extent \
         (sgnn-infer info), drop the frames that jump, crop the volume, or raise --max-memory",
    )?;
    let free_space = FreeSpaceGrid::from_volume(input, lo, dims, dense_stride);
    Ok(SceneInput { origin: lo, dims, sites, tsdf, free_space, keep: None })
}

impl Bundle {
    /// [`scene_input`] with this bundle's voxel size, truncation, size multiple and dense stride.
    pub fn scene_input(&self, input: &TsdfVolume) -> Result<SceneInput, CompleteError> {
        self.scene_input_anchored(input, None)
    }

    /// [`Bundle::scene_input`] with the origin anchored (see [`scene_input_anchored`]).
    pub(super) fn scene_input_anchored(&self, input: &TsdfVolume, anchor: Option<[i32; 3]>) -> Result<SceneInput, CompleteError> {
        let m = &self.manifest;
        let (multiple, stride) = (self.size_multiple(), self.dense_stride());
        scene_input_anchored(input, m.voxel_size_m, m.truncation_voxels, multiple, stride, &self.budget, anchor)
    }
}

/// The name of the completion rule's stage in [`PlanResult::stages`]: its region before the
/// network (with the pruning pyramid) and its application after it.
pub const RULE_STAGE: &str = "rule";

/// Completes `input` (fused at the bundle's voxel size and truncation) on one grid over its
/// whole extent ([`super::complete_parts`] completes parts far apart on grids of their own).
pub fn complete_volume(bundle: &Bundle, input: &TsdfVolume) -> Result<Completion, CompleteError> {
    complete_anchored(bundle, input, None, None, None).map(|(done, _)| done)
}

/// [`complete_volume`] (or, with `chunk`, [`super::complete_volume_chunked`]) with the grid's
/// origin anchored; with a pruning rule, the network skips what the rule cannot keep, and the
/// rule's sweeps over the network's grid are returned for its application afterwards.
pub(super) fn complete_anchored(
    bundle: &Bundle,
    input: &TsdfVolume,
    chunk: Option<usize>,
    anchor: Option<[i32; 3]>,
    prune: Option<&super::CompletionRule>,
) -> Result<(Completion, Option<super::RuleRegion>), CompleteError> {
    let m = &bundle.manifest;
    let tau = m.truncation_voxels;
    let mut scene = bundle.scene_input_anchored(input, anchor)?;
    let (mut rule_seconds, mut region) = (None, None);
    if let Some(r) = prune.filter(|r| r.prunes()) {
        let t = std::time::Instant::now();
        if let Some(swept) = r.swept(input, scene.origin, scene.dims, &bundle.budget)? {
            scene.keep = Some(std::sync::Arc::new(super::KeepMask::new(&swept.kept(), scene.dims, bundle.dense_stride() as u32)));
            region = Some(swept);
        }
        rule_seconds = Some(t.elapsed().as_secs_f64());
    }
    let (lo, dims) = (scene.origin, scene.dims);
    let input_sites = scene.sites.len();
    // The rule's sweeps (the most of its time; `apply` adds its test of the predicted voxels) as a stage.
    let with_rule = |mut result: PlanResult| {
        result.add_stages(rule_seconds.map(|s| (RULE_STAGE.to_string(), s)));
        result
    };
    let Some(c) = chunk else {
        let result = with_rule(bundle.execute(scene)?);
        let volume = predicted_volume(input, tau, m.occupancy_logit_threshold, lo, &result)?;
        return Ok((Completion { volume, origin: lo, dims, input_sites, result, streamed: None }, region));
    };
    // Chunked: the finest stages go straight into the volume (memory of a chunk, not the scene).
    let mut sink = TailSink::new(*input.grid(), tau, m.occupancy_logit_threshold, lo);
    let result = with_rule(bundle.execute_chunked_streamed(scene, c, &mut sink)?);
    // A hierarchy that ended before the chunked stages streamed nothing.
    let streamed = (sink.tail.counts.level != 0).then_some(sink.tail);
    Ok((Completion { volume: sink.volume, origin: lo, dims, input_sites, result, streamed }, region))
}

/// The predicted TSDF as a volume on `input`'s grid: the final distances (or, without a surface
/// stage, the last level's sites with an occupancy logit above `threshold` and their distances),
/// clamped to ±τ.
pub fn predicted_volume(
    input: &TsdfVolume,
    tau: f32,
    threshold: f32,
    lo: [i32; 3],
    result: &PlanResult,
) -> Result<TsdfVolume, CompleteError> {
    let mut volume = TsdfVolume::new(*input.grid(), tau);
    let (set, sdf) = match (&result.surface, result.levels.last()) {
        (Some((set, sdf)), _) => (set.clone(), sdf.clone()),
        (None, Some(level)) => {
            let rows = super::keep_rows(&level.occ, threshold, 0);
            (std::sync::Arc::new(level.set.select(&rows)), rows.iter().map(|&r| level.sdf[r as usize]).collect())
        }
        (None, None) => (std::sync::Arc::new(crate::sparse::CoordSet::new(vec![], 1).map_err(ExecuteError::from)?), vec![]),
    };
    for (c, s) in set.coords().iter().zip(&sdf) {
        let v = [c.x + lo[0], c.y + lo[1], c.z + lo[2]];
        volume.set_fused(v, s.clamp(-tau, tau), 1.0).map_err(|e| CompleteError::Mismatch(e.to_string()))?;
    }
    Ok(volume)
}

/// The occupancy probability (sigmoid of the logit) at every candidate voxel of the finest level
/// that ran, by voxel index on the input's grid: a lookup in the level's own site set, not a
/// copy of it.
pub fn occupancy_probabilities(done: &Completion) -> impl Fn([i32; 3]) -> Option<f32> + '_ {
    let lo = done.origin;
    let level = done.result.levels.last();
    let streamed = done.streamed.as_ref().map(|t| &t.probabilities);
    move |v: [i32; 3]| {
        if let Some(p) = streamed {
            return p.get(v);
        }
        let level = level?;
        let row = level.set.find(Coord::new(0, v[0] - lo[0], v[1] - lo[1], v[2] - lo[2]))?;
        let l = level.occ[row as usize];
        Some(1.0 / (1.0 + (-l).exp()))
    }
}

/// Adds per-vertex `CONFIDENCE` (the occupancy probability, sigmoid of the finest level's logit,
/// at the vertex's nearest predicted voxel) and `OBSERVED` (1 where the input observed the
/// vertex's voxel, 0 where the geometry was completed) to a mesh of `done.volume`.
pub fn annotate_mesh(mesh: &mut crate::mesh::TriMesh, done: &Completion, input: &TsdfVolume) {
    annotate_mesh_with(mesh, input, &occupancy_probabilities(done));
}

/// [`annotate_mesh`] with `CONFIDENCE` from `prob` (by voxel index), e.g. the calibrated
/// acceptance of the completed voxels ([`super::CompletedVoxels`]) falling back to the network's
/// probability elsewhere.
pub fn annotate_mesh_with(mesh: &mut crate::mesh::TriMesh, input: &TsdfVolume, prob: &dyn Fn([i32; 3]) -> Option<f32>) {
    let vs = input.grid().voxel_size;
    let mut confidence = Vec::with_capacity(mesh.positions.len());
    let mut observed = Vec::with_capacity(mesh.positions.len());
    for p in &mesh.positions {
        let q = p.map(|v| v / vs);
        let nearest = q.map(|v| v.round() as i32);
        let c = prob(nearest).unwrap_or_else(|| {
            let f = q.map(|v| v.floor() as i32);
            (0..8).filter_map(|o| prob([f[0] + (o & 1), f[1] + ((o >> 1) & 1), f[2] + (o >> 2)])).fold(0.0, f32::max)
        });
        confidence.push(c);
        let seen = input.get(nearest).known_state() != crate::fusion::KnownState::Unobserved;
        observed.push(if seen { 1.0 } else { 0.0 });
    }
    mesh.scalars.push(("CONFIDENCE".into(), confidence));
    mesh.scalars.push(("OBSERVED".into(), observed));
}

/// A completed surface split by what the input scan observed.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SurfaceAreas {
    /// Area of the triangles whose centre lies in a voxel the input observed (near a surface or
    /// as free space), square metres.
    pub observed_m2: f64,
    /// Area of the rest: geometry the network completed where the input saw nothing.
    pub completed_m2: f64,
}

/// Splits `mesh` (metres, voxel centres at `index · voxel_size`) by whether the voxel nearest
/// each triangle's centre was observed (`observed(voxel)`): observed area or completed area.
pub fn surface_areas(mesh: &crate::mesh::TriMesh, voxel_size: f32, observed: impl Fn([i32; 3]) -> bool) -> SurfaceAreas {
    let mut areas = SurfaceAreas::default();
    for (t, tri) in mesh.triangles.iter().enumerate() {
        let [a, b, c] = tri.map(|i| mesh.positions[i as usize]);
        let centre = [0, 1, 2].map(|k| ((a[k] + b[k] + c[k]) / 3.0 / voxel_size).round() as i32);
        let n = mesh.face_normal(t);
        let area = 0.5 * (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
        if observed(centre) {
            areas.observed_m2 += area;
        } else {
            areas.completed_m2 += area;
        }
    }
    areas
}

/// [`surface_areas`] by an input scan's known states: observed where the input saw the voxel
/// near a surface or as free space, completed where it is unobserved or only behind a surface.
pub fn input_surface_areas(mesh: &crate::mesh::TriMesh, input: &TsdfVolume) -> SurfaceAreas {
    surface_areas(mesh, input.grid().voxel_size, |v| input.get(v).known_state() != crate::fusion::KnownState::Unobserved)
}
