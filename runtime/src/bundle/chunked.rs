//! Completion in overlapping chunks, for scenes too large for one pass.
//!
//! The encoder, the dense coarse stage and every refinement level but the last run on the whole
//! scene: they work on the input's sites and on coarse grids, which are small, and their receptive
//! fields are wide (the dense stage's spans the whole grid; a coarse level's FCN reaches hundreds
//! of voxels), so chunking them would change predictions far from any border. The last
//! refinement level and the surface prediction — the two finest resolutions, whose candidate sets
//! dominate memory — run chunk by chunk: the grid is tiled into cores of `chunk − 2·margin` voxels, each run with `margin`
//! voxels of context on every side, keeping the predictions inside its core. Cores are disjoint,
//! so there are no duplicate or missing voxels at seams; chunk origins are multiples of the
//! network's size multiple, so every level sees the same sites as in an unchunked run, and away
//! from core borders (farther than the sparse receptive field) the output is the unchunked one.

use std::collections::BTreeMap;
use std::sync::Arc;

use super::executor::Reg;
use super::program::{RegId, Step};
use super::{Bundle, CompleteError, Completion, ExecuteError, LevelResult, PlanResult, SceneInput};
use crate::fusion::TsdfVolume;
use crate::sparse::{Coord, CoordSet, KernelMapCache};

/// The chunk layout for a chunk edge of `chunk` voxels: `(margin, core)`. `chunk` must be a
/// multiple of `multiple` and at least `3 · multiple`; the margin is the largest multiple of
/// `multiple` not above `chunk / 4`.
pub fn chunk_layout(chunk: usize, multiple: usize) -> Result<(usize, usize), String> {
    if chunk == 0 || !chunk.is_multiple_of(multiple) || chunk < 3 * multiple {
        return Err(format!("--chunk {chunk}: must be a multiple of {multiple} voxels and at least {}", 3 * multiple));
    }
    let margin = ((chunk / 4) / multiple).max(1) * multiple;
    Ok((margin, chunk - 2 * margin))
}

/// A level's sites gathered from several runs (chunks, or parts of a scene).
#[derive(Default)]
pub(super) struct Merged {
    pub(super) coords: Vec<Coord>,
    pub(super) occ: Vec<f32>,
    pub(super) sdf: Vec<f32>,
}

/// Completes `input` with the refinement levels chunk by chunk (see the module docs).
pub fn complete_volume_chunked(bundle: &Bundle, input: &TsdfVolume, chunk: usize) -> Result<Completion, CompleteError> {
    super::completion::complete_anchored(bundle, input, Some(chunk), None, None)
}

impl Bundle {
    /// [`Bundle::execute`] with the levels after the dense stage run in chunks of `chunk` voxels.
    pub fn execute_chunked(&self, scene: SceneInput, chunk: usize) -> Result<PlanResult, ExecuteError> {
        let SceneInput { sites, tsdf, dims, free_space, keep, .. } = scene;
        let multiple = self.size_multiple();
        let (margin, core) = chunk_layout(chunk, multiple).map_err(ExecuteError::Input)?;
        let program = &self.program;
        // Chunk from the last refinement level on (the finest two resolutions, where the
        // candidate sets — and memory — are largest); everything before runs on the whole scene.
        let last = format!("level{}", self.manifest.levels - 1);
        let split = program
            .steps
            .iter()
            .position(|s| matches!(s, Step::Stage(name) if *name == last))
            .ok_or_else(|| ExecuteError::Input(format!("the plan has no stage {last:?} to chunk from")))?;
        let seeds = program.steps[split..]
            .iter()
            .find_map(|s| match s {
                Step::Conv { input, .. } => Some(*input),
                _ => None,
            })
            .ok_or_else(|| ExecuteError::Input("no convolution after the chunk split".into()))?;
        let maps = KernelMapCache::new();
        let mut regs: Vec<Option<Reg>> = (0..program.registers()).map(|_| None).collect();
        let mut out = PlanResult::default();
        self.check_input(&sites, &tsdf, &free_space, dims)?;
        let mut input = Some((sites, tsdf));
        let keep = keep.as_deref();
        let stopped =
            self.run_steps(0..split, &mut regs, &mut input, &free_space, dims, &mut out, &maps, keep.map(|k| (k, [0; 3])))?;
        out.kernel_maps = maps.stats();
        if stopped {
            return Ok(out);
        }
        drop(maps);
        // What the chunked steps read from before the split: the registers still alive.
        let shared: Vec<(RegId, Arc<CoordSet>, usize, Vec<f32>)> = regs
            .into_iter()
            .enumerate()
            .filter_map(|(r, reg)| match reg {
                Some(Reg::Sparse { set, c, data }) => Some((r, set, c, data)),
                _ => None,
            })
            .collect();
        let mut levels: BTreeMap<usize, (u32, Merged)> = BTreeMap::new();
        let mut surface = Merged::default();
        let cores = dims.map(|d| d.div_ceil(core));
        for ci in 0..cores[0] as i32 {
            for cj in 0..cores[1] as i32 {
                for ck in 0..cores[2] as i32 {
                    let core_lo = [ci, cj, ck].map(|k| k * core as i32);
                    let origin = core_lo.map(|v| v - margin as i32);
                    // Crop every shared register to the chunk.
                    let mut chunk_regs: Vec<Option<Reg>> = (0..program.registers()).map(|_| None).collect();
                    for (r, set, c, data) in &shared {
                        let s = set.stride() as i32;
                        let o = origin.map(|v| v / s);
                        let lim = (chunk as i32) / s;
                        let mut coords = Vec::new();
                        let mut rows = Vec::new();
                        for (row, p) in set.coords().iter().enumerate() {
                            let l = [p.x - o[0], p.y - o[1], p.z - o[2]];
                            if l.iter().all(|&v| v >= 0 && v < lim) {
                                coords.push(Coord::new(0, l[0], l[1], l[2]));
                                rows.extend_from_slice(&data[row * c..(row + 1) * c]);
                            }
                        }
                        let cropped = CoordSet::new(coords, set.stride())?;
                        chunk_regs[*r] = Some(Reg::Sparse { set: Arc::new(cropped), c: *c, data: rows });
                    }
                    let empty = match &chunk_regs[seeds] {
                        Some(Reg::Sparse { set, .. }) => set.is_empty(),
                        _ => true,
                    };
                    if empty {
                        continue;
                    }
                    let chunk_maps = KernelMapCache::new();
                    let mut r = PlanResult::default();
                    let steps = split..program.steps.len();
                    let at = keep.map(|k| (k, origin));
                    self.run_steps(steps, &mut chunk_regs, &mut None, &free_space, [chunk; 3], &mut r, &chunk_maps, at)?;
                    let st = chunk_maps.stats();
                    out.kernel_maps.then(&st);
                    let inside = |c: &Coord, stride: i32| {
                        let g = [c.x * stride + origin[0], c.y * stride + origin[1], c.z * stride + origin[2]];
                        (0..3).all(|k| g[k] >= core_lo[k] && g[k] < core_lo[k] + core as i32 && (g[k] as usize) < dims[k])
                    };
                    let shift = |c: &Coord, stride: i32| {
                        Coord::new(0, c.x + origin[0] / stride, c.y + origin[1] / stride, c.z + origin[2] / stride)
                    };
                    for l in &r.levels {
                        let stride = l.set.stride() as i32;
                        let e = levels.entry(l.level).or_insert_with(|| (l.set.stride(), Merged::default()));
                        for (i, c) in l.set.coords().iter().enumerate() {
                            if inside(c, stride) {
                                e.1.coords.push(shift(c, stride));
                                e.1.occ.push(l.occ[i]);
                                e.1.sdf.push(l.sdf[i]);
                            }
                        }
                    }
                    if let Some((set, sdf)) = &r.surface {
                        for (c, &s) in set.coords().iter().zip(sdf) {
                            if inside(c, 1) {
                                surface.coords.push(shift(c, 1));
                                surface.sdf.push(s);
                            }
                        }
                    }
                    for (name, s) in r.stages {
                        match out.stages.iter_mut().find(|(n, _)| *n == name) {
                            Some(e) => e.1 += s,
                            None => out.stages.push((name, s)),
                        }
                    }
                }
            }
        }
        let to_set = |coords: Vec<Coord>, stride: u32| CoordSet::new(coords, stride).map(Arc::new).map_err(ExecuteError::from);
        for (level, (stride, mg)) in levels {
            out.levels.push(LevelResult { level, set: to_set(mg.coords, stride)?, occ: mg.occ, sdf: mg.sdf });
        }
        if program.steps.iter().any(|s| matches!(s, Step::SurfaceOutput { .. })) {
            out.surface = Some((to_set(surface.coords, 1)?, surface.sdf));
        }
        Ok(out)
    }
}
