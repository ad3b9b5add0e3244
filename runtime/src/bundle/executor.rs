//! Executes a bundle's layer plan on one scene (batch 1) with the runtime's sparse kernels and
//! the dense stage through tract.

use std::sync::Arc;
use std::time::Instant;

use rayon::prelude::*;

use super::program::{Program, RegId, Step};
use super::{Bundle, ConvKind, FREE_SPACE_CHANNELS, FreeSpaceGrid, PlanOp, SceneInput};
use crate::sparse::{
    CacheStats, Coord, CoordError, CoordSet, KernelMapCache, RowMap, concat_skip, conv_forward, conv_forward_of_children,
    gather_rows,
};

/// Rows per parallel work item of the row-wise steps (affine, add, concat, prune); every row is
/// computed alone, so the results are the same at any thread count.
const ROWS_PER_TASK: usize = 4096;

/// The rows to keep: `logit > threshold`, at most `max` (highest logits first, ties by row; 0 =
/// no limit), returned in row order. The one pruning rule of training (threshold 0, SG-NN's
/// probability 0.5) and inference (the bundle's `occupancy_logit_threshold`).
pub fn keep_rows(logits: &[f32], threshold: f32, max: usize) -> Vec<u32> {
    let mut rows: Vec<u32> = (0..logits.len() as u32).filter(|&r| logits[r as usize] > threshold).collect();
    if max > 0 && rows.len() > max {
        rows.sort_by(|&a, &b| logits[b as usize].total_cmp(&logits[a as usize]).then(a.cmp(&b)));
        rows.truncate(max);
        rows.sort_unstable();
    }
    rows
}

/// Why running a plan failed.
#[derive(Debug, thiserror::Error)]
pub enum ExecuteError {
    /// Sites left the coordinate range.
    #[error(transparent)]
    Coord(#[from] CoordError),
    /// The dense stage failed.
    #[error("dense stage: {0}")]
    Dense(String),
    /// The plan and the data disagree (a plan that passed validation never does this).
    #[error("plan op {op}: {what}")]
    Plan {
        /// Op index.
        op: usize,
        /// What went wrong.
        what: String,
    },
    /// The input does not fit the network.
    #[error("{0}")]
    Input(String),
    /// A buffer sized by the scene does not fit the memory budget.
    #[error(transparent)]
    Budget(#[from] crate::BudgetError),
}

/// A sparse level's prediction.
#[derive(Clone, Debug)]
pub struct LevelResult {
    /// Level index (1 … L−1).
    pub level: usize,
    /// Candidate sites.
    pub set: Arc<CoordSet>,
    /// Occupancy logits per site.
    pub occ: Vec<f32>,
    /// Distances per site (level-0 voxel units).
    pub sdf: Vec<f32>,
}

/// Everything a plan predicts for one scene, in the input's local voxel coordinates.
#[derive(Clone, Debug, Default)]
pub struct PlanResult {
    /// Dense level-0 grid size.
    pub dense_dims: [usize; 3],
    /// Dense occupancy logits `[X·Y·Z]` (cell `(x·Y + y)·Z + z`).
    pub dense_occ: Vec<f32>,
    /// Dense distances.
    pub dense_sdf: Vec<f32>,
    /// Levels 1 … L−1 that ran (a level whose input is empty stops the hierarchy).
    pub levels: Vec<LevelResult>,
    /// Final distances at full resolution.
    pub surface: Option<(Arc<CoordSet>, Vec<f32>)>,
    /// Seconds per stage, in order.
    pub stages: Vec<(String, f64)>,
    /// Kernel maps built and reused (their build time is part of the stages' seconds).
    pub kernel_maps: CacheStats,
}

impl PlanResult {
    /// Adds another run's seconds per stage (a chunk's, a part's, a turned pass's) to these,
    /// stage by stage in first-seen order.
    pub fn add_stages(&mut self, stages: impl IntoIterator<Item = (String, f64)>) {
        for (name, s) in stages {
            match self.stages.iter_mut().find(|(n, _)| *n == name) {
                Some(e) => e.1 += s,
                None => self.stages.push((name, s)),
            }
        }
    }
}

pub(super) enum Reg {
    Sparse {
        set: Arc<CoordSet>,
        c: usize,
        data: Vec<f32>,
    },
    /// The children (`set`) of `parent_set`'s sites, each with its parent's features
    /// (`parents`, one row per parent), for the one convolution that reads them ([`Program`]'s
    /// fused expansions).
    Expanded {
        set: Arc<CoordSet>,
        parent_set: Arc<CoordSet>,
        parents: Vec<f32>,
    },
    Dense {
        c: usize,
        data: Vec<f32>,
    },
}

impl Bundle {
    /// Runs the plan on a scene's input sites (local voxel coordinates in `[0, dims)`, batch 0)
    /// with their TSDF values and free-space shares; `dims` must be multiples of
    /// [`Bundle::size_multiple`] (see [`Bundle::scene_input`]).
    pub fn execute(&self, scene: SceneInput) -> Result<PlanResult, ExecuteError> {
        let SceneInput { sites, tsdf, dims, free_space, keep, .. } = scene;
        self.check_input(&sites, &tsdf, &free_space, dims)?;
        let maps = KernelMapCache::new();
        let mut regs: Vec<Option<Reg>> = (0..self.program.registers()).map(|_| None).collect();
        let mut out = PlanResult::default();
        let mut input = Some((sites, tsdf));
        let keep = keep.as_deref().map(|k| (k, [0; 3]));
        self.run_steps(0..self.program.steps.len(), &mut regs, &mut input, &free_space, dims, &mut out, &maps, keep)?;
        out.kernel_maps = maps.stats();
        Ok(out)
    }

    pub(super) fn check_input(
        &self,
        sites: &[Coord],
        tsdf: &[f32],
        free_space: &FreeSpaceGrid,
        dims: [usize; 3],
    ) -> Result<(), ExecuteError> {
        let multiple = self.size_multiple();
        if dims.iter().any(|&d| d == 0 || d % multiple != 0) {
            return Err(ExecuteError::Input(format!("grid {dims:?} is not a multiple of {multiple} voxels")));
        }
        if sites.len() != tsdf.len() {
            return Err(ExecuteError::Input(format!("{} sites but {} values", sites.len(), tsdf.len())));
        }
        let stride = self.dense_stride();
        let cells = dims.map(|d| d / stride);
        let wants = free_space.stride != stride
            || free_space.dims != cells
            || free_space.data.len() != FREE_SPACE_CHANNELS * cells.iter().product::<usize>();
        if self.uses_free_space() && wants {
            return Err(ExecuteError::Input(format!(
                "the free-space grid is {:?} cells of {} voxels ({} values), the plan needs {cells:?} cells of {stride}",
                free_space.dims,
                free_space.stride,
                free_space.data.len()
            )));
        }
        Ok(())
    }

    /// True if the plan feeds the input's free-space shares to the dense stage.
    pub fn uses_free_space(&self) -> bool {
        self.manifest.plan.iter().any(|op| matches!(op, PlanOp::ToDense { free_space: true, .. }))
    }

    /// Input voxels per cell of the dense stage's grid (`2^(levels − 1)`).
    pub fn dense_stride(&self) -> usize {
        1 << (self.manifest.levels - 1)
    }

    /// Runs the program's steps `range` over `regs` (one slot per register); returns true if the
    /// hierarchy stopped early because a level kept no site. Registers are freed after their
    /// last reader, and a step that is the last reader of its input works on it in place.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn run_steps(
        &self,
        range: std::ops::Range<usize>,
        regs: &mut [Option<Reg>],
        input: &mut Option<(Vec<Coord>, Vec<f32>)>,
        free_space: &FreeSpaceGrid,
        dims: [usize; 3],
        out: &mut PlanResult,
        maps: &KernelMapCache,
        keep: Option<(&super::KeepMask, [i32; 3])>,
    ) -> Result<bool, ExecuteError> {
        // A site of stride `s` at `c` (coordinates of this run's grid, whose voxel origin is
        // `offset` in the mask's grid) may be kept.
        let allowed = |c: Coord, s: u32| {
            keep.is_none_or(|(mask, offset)| {
                let si = s as i32;
                mask.keeps(s, Coord::new(0, c.x + offset[0] / si, c.y + offset[1] / si, c.z + offset[2] / si))
            })
        };
        let m = &self.manifest;
        let p = &self.program;
        // A range that starts inside a stage times its steps under that stage.
        let mut stage: Option<(String, Instant)> = p.steps[..range.start.min(p.steps.len())]
            .iter()
            .rev()
            .find_map(|s| match s {
                Step::Stage(name) => Some(name.clone()),
                _ => None,
            })
            .filter(|_| !range.is_empty() && !matches!(p.steps.get(range.start), Some(Step::Stage(_))))
            .map(|name| (name, Instant::now()));
        let close = |stage: &mut Option<(String, Instant)>, out: &mut PlanResult| {
            if let Some((name, t)) = stage.take() {
                out.stages.push((name, t.elapsed().as_secs_f64()));
            }
        };
        for i in range {
            let err = |what: String| ExecuteError::Plan { op: i, what };
            let missing = |r: RegId| missing_register(p, i, r);
            // The input's data, moved out if this step is its last reader, else copied.
            let take = |regs: &mut [Option<Reg>],
                        r: RegId,
                        read_again: bool|
             -> Result<(Arc<CoordSet>, usize, Vec<f32>), ExecuteError> {
                let last = p.last_use(r) == i && !read_again;
                match regs.get_mut(r) {
                    Some(slot @ Some(Reg::Sparse { .. })) if last => match slot.take() {
                        Some(Reg::Sparse { set, c, data }) => Ok((set, c, data)),
                        _ => Err(missing(r)),
                    },
                    Some(Some(Reg::Sparse { set, c, data })) => Ok((set.clone(), *c, data.clone())),
                    _ => Err(missing(r)),
                }
            };
            let (target, reg) = match &p.steps[i] {
                Step::Stage(name) => {
                    close(&mut stage, out);
                    stage = Some((name.clone(), Instant::now()));
                    continue;
                }
                Step::Input { out: o } => {
                    let (s, v) = input.take().ok_or_else(|| err("the input was already used".into()))?;
                    let set = Arc::new(CoordSet::new(s, 1)?);
                    (*o, Reg::Sparse { set, c: 1, data: v })
                }
                Step::Conv { input: r, out: o, kind: ConvKind::Submanifold, weights, relu }
                    if matches!(regs.get(*r), Some(Some(Reg::Expanded { .. }))) =>
                {
                    // A fused expansion: the children's convolution computed on the parents,
                    // with the parents' own map.
                    let Some(Reg::Expanded { set, parent_set, parents }) = regs[*r].take() else { return Err(missing(*r)) };
                    let y = if set.is_empty() {
                        Vec::new()
                    } else {
                        let map = maps.submanifold(&parent_set, 3).ok_or_else(|| err("no kernel map".into()))?;
                        let y = conv_forward_of_children(&parents, &map, weights, *relu).map_err(|e| err(e.to_string()))?;
                        if p.map_dies[i] {
                            drop(map);
                            maps.forget_submanifold(&parent_set, 3);
                        }
                        y
                    };
                    (*o, Reg::Sparse { set, c: weights.c_out, data: y })
                }
                Step::Conv { input: r, out: o, kind, weights, relu } => {
                    let (set, _, x) = sparse_register(p, i, regs, *r)?;
                    let out_set = match kind {
                        ConvKind::Submanifold => set.clone(),
                        ConvKind::Down => Arc::new(set.downsample()),
                    };
                    let y = if set.is_empty() {
                        Vec::new()
                    } else {
                        let map = match kind {
                            ConvKind::Submanifold => maps.submanifold(&set, 3),
                            ConvKind::Down => maps.down(&set, &out_set),
                        }
                        .ok_or_else(|| err("no kernel map".into()))?;
                        let y = conv_forward(x, &map, weights, *relu).map_err(|e| err(e.to_string()))?;
                        if p.map_dies[i] {
                            // No later step uses this map: memory peaks at the maps in use.
                            drop(map);
                            match kind {
                                ConvKind::Submanifold => maps.forget_submanifold(&set, 3),
                                ConvKind::Down => maps.forget_down(&set, &out_set),
                            }
                        }
                        y
                    };
                    (*o, Reg::Sparse { set: out_set, c: weights.c_out, data: y })
                }
                Step::Affine { input: r, out: o, scale, shift, relu } => {
                    let (set, c, mut x) = take(regs, *r, false)?;
                    x.par_chunks_mut(ROWS_PER_TASK * c.max(1)).for_each(|rows| {
                        for row in rows.chunks_exact_mut(c.max(1)) {
                            for ((v, a), b) in row.iter_mut().zip(scale).zip(shift) {
                                *v = *v * a + b;
                                if *relu {
                                    *v = v.max(0.0);
                                }
                            }
                        }
                    });
                    (*o, Reg::Sparse { set, c, data: x })
                }
                Step::Add { a, b, out: o } => {
                    let (set, c, mut x) = take(regs, *a, a == b)?;
                    let (_, _, y) = sparse_register(p, i, regs, *b)?;
                    if x.len() != y.len() {
                        return Err(err(format!("adding {} values to {}", y.len(), x.len())));
                    }
                    x.par_chunks_mut(ROWS_PER_TASK * c.max(1))
                        .zip(y.par_chunks(ROWS_PER_TASK * c.max(1)))
                        .for_each(|(x, y)| x.iter_mut().zip(y).for_each(|(p, q)| *p += q));
                    (*o, Reg::Sparse { set, c, data: x })
                }
                Step::Concat { inputs, out: o } => {
                    let parts: Vec<(Arc<CoordSet>, usize, &[f32])> =
                        inputs.iter().map(|&r| sparse_register(p, i, regs, r)).collect::<Result<_, _>>()?;
                    let set = parts[0].0.clone();
                    let c: usize = parts.iter().map(|p| p.1).sum();
                    if let Some((_, pc, d)) = parts.iter().find(|(_, pc, d)| d.len() != set.len() * pc) {
                        return Err(err(format!("concatenating {} values of {pc} channels on {} sites", d.len(), set.len())));
                    }
                    let mut data = vec![0.0f32; set.len() * c];
                    data.par_chunks_mut(ROWS_PER_TASK * c.max(1)).enumerate().for_each(|(t, rows)| {
                        for (i, row) in rows.chunks_exact_mut(c.max(1)).enumerate() {
                            let r = t * ROWS_PER_TASK + i;
                            let mut at = 0;
                            for (_, pc, d) in &parts {
                                row[at..at + pc].copy_from_slice(&d[r * pc..(r + 1) * pc]);
                                at += pc;
                            }
                        }
                    });
                    (*o, Reg::Sparse { set, c, data })
                }
                Step::Unpool { input: r, like, out: o } => {
                    let (coarse, c, x) = sparse_register(p, i, regs, *r)?;
                    let (fine, _, _) = sparse_register(p, i, regs, *like)?;
                    let map = RowMap::parents(&fine, &coarse).ok_or_else(|| err("a fine site has no parent".into()))?;
                    (*o, Reg::Sparse { set: fine, c, data: gather_rows(x, c, &map) })
                }
                Step::Expand { input: r, out: o } if p.fused_expand[i] => {
                    let (set, _, x) = take(regs, *r, false)?;
                    // Children's coordinates (16 B); their features stay their parents' rows.
                    let bytes = crate::MemoryBudget::bytes_of(set.len() as u64 * 8, 16);
                    self.budget.check(
                        format!("expanding {} kept sites into {} children", set.len(), 8 * set.len()),
                        bytes,
                        "complete the scene in chunks (--chunk 128), raise --occupancy-threshold, or raise --max-memory",
                    )?;
                    (*o, Reg::Expanded { set: Arc::new(set.children()?), parent_set: set, parents: x })
                }
                Step::Expand { input: r, out: o } => {
                    let (set, c, x) = sparse_register(p, i, regs, *r)?;
                    // Children's coordinates (16 B) and features (4 B per channel), eight each.
                    let bytes = crate::MemoryBudget::bytes_of(set.len() as u64 * 8, 16 + 4 * c as u64);
                    self.budget.check(
                        format!("expanding {} kept sites into {} children", set.len(), 8 * set.len()),
                        bytes,
                        "complete the scene in chunks (--chunk 128), raise --occupancy-threshold, or raise --max-memory",
                    )?;
                    let children = Arc::new(set.children()?);
                    (*o, Reg::Sparse { set: children, c, data: gather_rows(x, c, &RowMap::expansion(set.len())) })
                }
                Step::Linear { input: r, out: o, linear } => {
                    let (set, _, x) = sparse_register(p, i, regs, *r)?;
                    let y = linear.forward(x).map_err(|e| err(e.to_string()))?;
                    (*o, Reg::Sparse { set, c: linear.c_out(), data: y })
                }
                Step::ToDense { input: r, out: o, stride, free_space: with_free_space } => {
                    let (set, c, x) = sparse_register(p, i, regs, *r)?;
                    let d = dims.map(|n| n / *stride as usize);
                    let cells = d[0] * d[1] * d[2];
                    let extra = if *with_free_space { FREE_SPACE_CHANNELS } else { 0 };
                    let mut data = vec![0.0f32; (c + extra) * cells];
                    for (row, s) in set.coords().iter().enumerate() {
                        let cell = local_cell(*s, d).ok_or_else(|| err(format!("site {s:?} outside the dense grid {d:?}")))?;
                        for ch in 0..c {
                            data[ch * cells + cell] = x[row * c + ch];
                        }
                    }
                    if extra > 0 {
                        if free_space.dims != d || free_space.data.len() != extra * cells {
                            return Err(err(format!("the free-space grid is {:?} cells, the dense grid {d:?}", free_space.dims)));
                        }
                        data[c * cells..].copy_from_slice(&free_space.data);
                    }
                    out.dense_dims = d;
                    (*o, Reg::Dense { c: c + extra, data })
                }
                Step::Dense { input: r, outs } => {
                    let (c, data) = dense_register(p, i, regs, *r)?;
                    let d = out.dense_dims;
                    let res = self.dense.run([1, c, d[0], d[1], d[2]], data.to_vec()).map_err(ExecuteError::Dense)?;
                    if res.len() != 3 {
                        return Err(ExecuteError::Dense(format!("{} outputs, expected 3", res.len())));
                    }
                    for (k, (shape, data)) in res.into_iter().enumerate() {
                        let want = [1, p.dense_outputs[k], d[0], d[1], d[2]];
                        if shape != want || data.len() != want.iter().product::<usize>() {
                            return Err(ExecuteError::Dense(format!(
                                "output {:?} has shape {shape:?}, the manifest needs {want:?}",
                                m.dense.outputs[k]
                            )));
                        }
                        match k {
                            0 => out.dense_occ = data.clone(),
                            1 => out.dense_sdf = data.clone(),
                            _ => {}
                        }
                        regs[outs[k]] = Some(Reg::Dense { c: want[1], data });
                    }
                    self.free_after(i, regs);
                    continue;
                }
                Step::Sparsify { logits, inputs, out: o, stride } => {
                    let d = out.dense_dims;
                    let cells = d[0] * d[1] * d[2];
                    let (_, occ) = dense_register(p, i, regs, *logits)?;
                    let cell_coord = |cell: u32| {
                        let c = cell as usize;
                        Coord::new(0, (c / (d[1] * d[2])) as i32, ((c / d[2]) % d[1]) as i32, (c % d[2]) as i32)
                    };
                    let mut kept = keep_rows(occ, m.occupancy_logit_threshold, m.max_sites);
                    if keep.is_some() {
                        kept.retain(|&cell| allowed(cell_coord(cell), *stride));
                    }
                    let sites: Vec<Coord> = kept.iter().map(|&cell| cell_coord(cell)).collect();
                    let parts: Vec<(usize, &[f32])> =
                        inputs.iter().map(|&r| dense_register(p, i, regs, r)).collect::<Result<_, _>>()?;
                    let c: usize = parts.iter().map(|p| p.0).sum();
                    let mut data = Vec::with_capacity(kept.len() * c);
                    for &cell in &kept {
                        for (pc, pd) in &parts {
                            data.extend((0..*pc).map(|ch| pd[ch * cells + cell as usize]));
                        }
                    }
                    let set = Arc::new(CoordSet::new(sites, *stride)?);
                    let empty = set.is_empty();
                    regs[*o] = Some(Reg::Sparse { set, c, data });
                    self.free_after(i, regs);
                    if empty {
                        close(&mut stage, out);
                        return Ok(true);
                    }
                    continue;
                }
                Step::Prune { logits, input: r, out: o } => {
                    let (_, _, l) = sparse_register(p, i, regs, *logits)?;
                    let mut kept = keep_rows(l, m.occupancy_logit_threshold, m.max_sites);
                    let (set, c, x) = sparse_register(p, i, regs, *r)?;
                    if keep.is_some() {
                        let (coords, s) = (set.coords(), set.stride());
                        kept.retain(|&row| allowed(coords[row as usize], s));
                    }
                    let mut data = vec![0.0f32; kept.len() * c];
                    data.par_chunks_mut(ROWS_PER_TASK * c.max(1)).zip(kept.par_chunks(ROWS_PER_TASK)).for_each(|(out, rows)| {
                        for (dst, &row) in out.chunks_exact_mut(c.max(1)).zip(rows) {
                            dst.copy_from_slice(&x[row as usize * c..(row as usize + 1) * c]);
                        }
                    });
                    let set = Arc::new(set.select(&kept));
                    let empty = set.is_empty();
                    regs[*o] = Some(Reg::Sparse { set, c, data });
                    self.free_after(i, regs);
                    if empty {
                        close(&mut stage, out);
                        return Ok(true);
                    }
                    continue;
                }
                Step::Skip { input: r, skip, out: o } => {
                    let (set, c, x) = sparse_register(p, i, regs, *r)?;
                    let (sset, sc, s) = sparse_register(p, i, regs, *skip)?;
                    let map = RowMap::matching(&set, &sset);
                    (*o, Reg::Sparse { set, c: c + sc, data: concat_skip(x, c, s, sc, &map) })
                }
                Step::LevelOutput { level, occ, sdf } => {
                    let (set, _, o) = sparse_register(p, i, regs, *occ)?;
                    let (_, _, s) = sparse_register(p, i, regs, *sdf)?;
                    out.levels.push(LevelResult { level: *level, set, occ: o.to_vec(), sdf: s.to_vec() });
                    self.free_after(i, regs);
                    continue;
                }
                Step::SurfaceOutput { sdf } => {
                    let (set, _, s) = sparse_register(p, i, regs, *sdf)?;
                    out.surface = Some((set, s.to_vec()));
                    self.free_after(i, regs);
                    continue;
                }
            };
            regs[target] = Some(reg);
            self.free_after(i, regs);
        }
        close(&mut stage, out);
        Ok(false)
    }

    /// Drops the registers whose last reader is step `i`.
    fn free_after(&self, i: usize, regs: &mut [Option<Reg>]) {
        for &r in &self.program.frees[i] {
            regs[r] = None;
        }
    }

    /// Every grid size must be a multiple of this: the dense stage's multiple at the coarsest
    /// scale, times `2^(levels−1)`.
    pub fn size_multiple(&self) -> usize {
        self.manifest.dense.size_multiple << (self.manifest.levels - 1)
    }
}

fn missing_register(p: &Program, step: usize, r: RegId) -> ExecuteError {
    let name = p.names.get(r).map_or("?", String::as_str);
    ExecuteError::Plan { op: step, what: format!("register {name:?} holds nothing here") }
}

fn sparse_register<'r>(
    p: &Program,
    step: usize,
    regs: &'r [Option<Reg>],
    r: RegId,
) -> Result<(Arc<CoordSet>, usize, &'r [f32]), ExecuteError> {
    match regs.get(r).and_then(Option::as_ref) {
        Some(Reg::Sparse { set, c, data }) => Ok((set.clone(), *c, data.as_slice())),
        _ => Err(missing_register(p, step, r)),
    }
}

fn dense_register<'r>(p: &Program, step: usize, regs: &'r [Option<Reg>], r: RegId) -> Result<(usize, &'r [f32]), ExecuteError> {
    match regs.get(r).and_then(Option::as_ref) {
        Some(Reg::Dense { c, data }) => Ok((*c, data.as_slice())),
        _ => Err(missing_register(p, step, r)),
    }
}

fn local_cell(c: Coord, d: [usize; 3]) -> Option<usize> {
    let ok = c.x >= 0 && c.y >= 0 && c.z >= 0 && (c.x as usize) < d[0] && (c.y as usize) < d[1] && (c.z as usize) < d[2];
    ok.then(|| (c.x as usize * d[1] + c.y as usize) * d[2] + c.z as usize)
}
