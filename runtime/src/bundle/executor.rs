//! Executes a bundle's layer plan on one scene (batch 1) with the runtime's sparse kernels and
//! the dense stage through tract.

use std::collections::HashMap;
use std::sync::Arc;
use std::time::Instant;

use super::{Bundle, ConvKind, FREE_SPACE_CHANNELS, FreeSpaceGrid, PlanOp, SceneInput};
use crate::sparse::{
    CacheStats, ConvWeights, Coord, CoordError, CoordSet, KernelMapCache, Linear, RowMap, concat_skip, conv_forward, gather_rows,
};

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

pub(super) enum Reg {
    Sparse { set: Arc<CoordSet>, c: usize, data: Vec<f32> },
    Dense { c: usize, data: Vec<f32> },
}

impl Bundle {
    /// Runs the plan on a scene's input sites (local voxel coordinates in `[0, dims)`, batch 0)
    /// with their TSDF values and free-space shares; `dims` must be multiples of
    /// [`Bundle::size_multiple`] (see [`Bundle::scene_input`]).
    pub fn execute(&self, scene: SceneInput) -> Result<PlanResult, ExecuteError> {
        let SceneInput { sites, tsdf, dims, free_space, .. } = scene;
        self.check_input(&sites, &tsdf, &free_space, dims)?;
        let maps = KernelMapCache::new();
        let mut regs: HashMap<&str, Reg> = HashMap::new();
        let mut out = PlanResult::default();
        let mut input = Some((sites, tsdf));
        self.run_ops(&self.manifest.plan, 0, &mut regs, &mut input, &free_space, dims, &mut out, &maps)?;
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

    /// Runs `ops` (plan indices from `offset`) over `regs`; returns true if the hierarchy stopped
    /// early because a level kept no site.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn run_ops<'a>(
        &'a self,
        ops: &'a [PlanOp],
        offset: usize,
        regs: &mut HashMap<&'a str, Reg>,
        input: &mut Option<(Vec<Coord>, Vec<f32>)>,
        free_space: &FreeSpaceGrid,
        dims: [usize; 3],
        out: &mut PlanResult,
        maps: &KernelMapCache,
    ) -> Result<bool, ExecuteError> {
        let m = &self.manifest;
        let mut stage: Option<(String, Instant)> = None;
        let close = |stage: &mut Option<(String, Instant)>, out: &mut PlanResult| {
            if let Some((name, t)) = stage.take() {
                out.stages.push((name, t.elapsed().as_secs_f64()));
            }
        };
        for (i, op) in ops.iter().enumerate().map(|(i, op)| (i + offset, op)) {
            let err = |what: String| ExecuteError::Plan { op: i, what };
            let sparse = |regs: &HashMap<&str, Reg>, name: &str| match regs.get(name) {
                Some(Reg::Sparse { set, c, data }) => Ok((set.clone(), *c, data.clone())),
                _ => Err(err(format!("{name:?} is not a sparse register"))),
            };
            let tensor =
                |name: &str| self.weights.get(name).map(|(_, d)| d.to_vec()).ok_or_else(|| err(format!("no tensor {name:?}")));
            let (name, reg) = match op {
                PlanOp::Stage { name } => {
                    close(&mut stage, out);
                    stage = Some((name.clone(), Instant::now()));
                    continue;
                }
                PlanOp::Input { output } => {
                    let (s, v) = input.take().ok_or_else(|| err("a second input".into()))?;
                    let set = Arc::new(CoordSet::new(s, 1)?);
                    (output, Reg::Sparse { set, c: 1, data: v })
                }
                PlanOp::Conv { input, output, kind, weight, bias, relu } => {
                    let (set, c, x) = sparse(regs, input)?;
                    let (shape, w) = self.weights.get(weight).ok_or_else(|| err(format!("no tensor {weight:?}")))?;
                    let cw = ConvWeights {
                        volume: shape[0],
                        c_in: shape[1],
                        c_out: shape[2],
                        w: w.to_vec(),
                        bias: bias.as_deref().map(tensor).transpose()?,
                    };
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
                        debug_assert_eq!(x.len(), set.len() * c);
                        conv_forward(&x, &map, &cw, *relu).map_err(|e| err(e.to_string()))?
                    };
                    (output, Reg::Sparse { set: out_set, c: cw.c_out, data: y })
                }
                PlanOp::Affine { input, output, scale, shift, relu } => {
                    let (set, c, mut x) = sparse(regs, input)?;
                    let (s, t) = (tensor(scale)?, tensor(shift)?);
                    for row in x.chunks_exact_mut(c.max(1)) {
                        for ((v, a), b) in row.iter_mut().zip(&s).zip(&t) {
                            *v = *v * a + b;
                            if *relu {
                                *v = v.max(0.0);
                            }
                        }
                    }
                    (output, Reg::Sparse { set, c, data: x })
                }
                PlanOp::Add { a, b, output } => {
                    let (set, c, mut x) = sparse(regs, a)?;
                    let (_, _, y) = sparse(regs, b)?;
                    x.iter_mut().zip(&y).for_each(|(p, q)| *p += q);
                    (output, Reg::Sparse { set, c, data: x })
                }
                PlanOp::Concat { inputs, output } => {
                    let parts: Vec<(Arc<CoordSet>, usize, Vec<f32>)> =
                        inputs.iter().map(|r| sparse(regs, r)).collect::<Result<_, _>>()?;
                    let set = parts[0].0.clone();
                    let c: usize = parts.iter().map(|p| p.1).sum();
                    let mut data = Vec::with_capacity(set.len() * c);
                    for r in 0..set.len() {
                        for (_, pc, d) in &parts {
                            data.extend_from_slice(&d[r * pc..(r + 1) * pc]);
                        }
                    }
                    (output, Reg::Sparse { set, c, data })
                }
                PlanOp::Unpool { input, like, output } => {
                    let (coarse, c, x) = sparse(regs, input)?;
                    let (fine, _, _) = sparse(regs, like)?;
                    let map = RowMap::parents(&fine, &coarse).ok_or_else(|| err("a fine site has no parent".into()))?;
                    (output, Reg::Sparse { set: fine, c, data: gather_rows(&x, c, &map) })
                }
                PlanOp::Expand { input, output } => {
                    let (set, c, x) = sparse(regs, input)?;
                    // Children's coordinates (16 B) and features (4 B per channel), eight each.
                    let bytes = crate::MemoryBudget::bytes_of(set.len() as u64 * 8, 16 + 4 * c as u64);
                    self.budget.check(
                        format!("expanding {} kept sites into {} children", set.len(), 8 * set.len()),
                        bytes,
                        "complete the scene in chunks (--chunk 128), raise --occupancy-threshold, or raise --max-memory",
                    )?;
                    let children = Arc::new(set.children()?);
                    (output, Reg::Sparse { set: children, c, data: gather_rows(&x, c, &RowMap::expansion(set.len())) })
                }
                PlanOp::Linear { input, output, weight, bias } => {
                    let (set, _, x) = sparse(regs, input)?;
                    let (shape, w) = self.weights.get(weight).ok_or_else(|| err(format!("no tensor {weight:?}")))?;
                    let lin = Linear { c_in: shape[0], c_out: shape[1], w: w.to_vec(), b: tensor(bias)? };
                    (output, Reg::Sparse { set, c: lin.c_out, data: lin.forward(&x) })
                }
                PlanOp::ToDense { input, output, stride, free_space: with_free_space } => {
                    let (set, c, x) = sparse(regs, input)?;
                    let d = dims.map(|n| n / *stride as usize);
                    let cells = d[0] * d[1] * d[2];
                    let extra = if *with_free_space { FREE_SPACE_CHANNELS } else { 0 };
                    let mut data = vec![0.0f32; (c + extra) * cells];
                    for (r, s) in set.coords().iter().enumerate() {
                        let cell = local_cell(*s, d).ok_or_else(|| err(format!("site {s:?} outside the dense grid {d:?}")))?;
                        for ch in 0..c {
                            data[ch * cells + cell] = x[r * c + ch];
                        }
                    }
                    if extra > 0 {
                        if free_space.dims != d || free_space.data.len() != extra * cells {
                            return Err(err(format!("the free-space grid is {:?} cells, the dense grid {d:?}", free_space.dims)));
                        }
                        data[c * cells..].copy_from_slice(&free_space.data);
                    }
                    out.dense_dims = d;
                    (output, Reg::Dense { c: c + extra, data })
                }
                PlanOp::Dense { input, outputs } => {
                    let (c, data) = match regs.get(input.as_str()) {
                        Some(Reg::Dense { c, data }) => (*c, data.clone()),
                        _ => return Err(err(format!("{input:?} is not a dense register"))),
                    };
                    let d = out.dense_dims;
                    let res = self.dense.run([1, c, d[0], d[1], d[2]], data).map_err(ExecuteError::Dense)?;
                    if res.len() != 3 {
                        return Err(ExecuteError::Dense(format!("{} outputs, expected 3", res.len())));
                    }
                    let mut it = res.into_iter();
                    for (name, (shape, data)) in outputs.iter().zip(it.by_ref()) {
                        regs.insert(name, Reg::Dense { c: shape.get(1).copied().unwrap_or(1), data });
                    }
                    if let (Some(Reg::Dense { data: o, .. }), Some(Reg::Dense { data: s, .. })) =
                        (regs.get(outputs[0].as_str()), regs.get(outputs[1].as_str()))
                    {
                        out.dense_occ = o.clone();
                        out.dense_sdf = s.clone();
                    }
                    continue;
                }
                PlanOp::Sparsify { logits, inputs, output, stride } => {
                    let d = out.dense_dims;
                    let cells = d[0] * d[1] * d[2];
                    let occ = match regs.get(logits.as_str()) {
                        Some(Reg::Dense { data, .. }) => data.clone(),
                        _ => return Err(err(format!("{logits:?} is not a dense register"))),
                    };
                    let kept = keep_rows(&occ, m.occupancy_logit_threshold, m.max_sites);
                    let sites: Vec<Coord> = kept
                        .iter()
                        .map(|&cell| {
                            let c = cell as usize;
                            Coord::new(0, (c / (d[1] * d[2])) as i32, ((c / d[2]) % d[1]) as i32, (c % d[2]) as i32)
                        })
                        .collect();
                    let mut parts = Vec::new();
                    for r in inputs {
                        match regs.get(r.as_str()) {
                            Some(Reg::Dense { c, data }) => parts.push((*c, data)),
                            _ => return Err(err(format!("{r:?} is not a dense register"))),
                        }
                    }
                    let c: usize = parts.iter().map(|p| p.0).sum();
                    let mut data = Vec::with_capacity(kept.len() * c);
                    for &cell in &kept {
                        for (pc, pd) in &parts {
                            data.extend((0..*pc).map(|ch| pd[ch * cells + cell as usize]));
                        }
                    }
                    let set = Arc::new(CoordSet::new(sites, *stride)?);
                    let empty = set.is_empty();
                    regs.insert(output, Reg::Sparse { set, c, data });
                    if empty {
                        close(&mut stage, out);
                        return Ok(true);
                    }
                    continue;
                }
                PlanOp::Prune { logits, input, output } => {
                    let (_, _, l) = sparse(regs, logits)?;
                    let (set, c, x) = sparse(regs, input)?;
                    let kept = keep_rows(&l, m.occupancy_logit_threshold, m.max_sites);
                    let mut data = Vec::with_capacity(kept.len() * c);
                    for &r in &kept {
                        data.extend_from_slice(&x[r as usize * c..(r as usize + 1) * c]);
                    }
                    let set = Arc::new(set.select(&kept));
                    let empty = set.is_empty();
                    regs.insert(output, Reg::Sparse { set, c, data });
                    if empty {
                        close(&mut stage, out);
                        return Ok(true);
                    }
                    continue;
                }
                PlanOp::Skip { input, skip, output } => {
                    let (set, c, x) = sparse(regs, input)?;
                    let (sset, sc, s) = sparse(regs, skip)?;
                    let map = RowMap::matching(&set, &sset);
                    (output, Reg::Sparse { set, c: c + sc, data: concat_skip(&x, c, &s, sc, &map) })
                }
                PlanOp::LevelOutput { level, occ, sdf } => {
                    let (set, _, o) = sparse(regs, occ)?;
                    let (_, _, s) = sparse(regs, sdf)?;
                    out.levels.push(LevelResult { level: *level, set, occ: o, sdf: s });
                    continue;
                }
                PlanOp::SurfaceOutput { sdf } => {
                    let (set, _, s) = sparse(regs, sdf)?;
                    out.surface = Some((set, s));
                    continue;
                }
            };
            regs.insert(name, reg);
        }
        close(&mut stage, out);
        Ok(false)
    }

    /// Every grid size must be a multiple of this: the dense stage's multiple at the coarsest
    /// scale, times `2^(levels−1)`.
    pub fn size_multiple(&self) -> usize {
        self.manifest.dense.size_multiple << (self.manifest.levels - 1)
    }
}

fn local_cell(c: Coord, d: [usize; 3]) -> Option<usize> {
    let ok = c.x >= 0 && c.y >= 0 && c.z >= 0 && (c.x as usize) < d[0] && (c.y as usize) < d[1] && (c.z as usize) < d[2];
    ok.then(|| (c.x as usize * d[1] + c.y as usize) * d[2] + c.z as usize)
}
