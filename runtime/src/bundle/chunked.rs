//! Completion in overlapping chunks, for scenes too large for one pass.
//!
//! The dense coarse stage and every refinement level but the last run on the whole scene: they
//! work on coarse grids, which are small, and their receptive fields are wide (the dense stage's
//! spans the whole grid; a coarse level's FCN reaches hundreds of voxels), so chunking them would
//! change predictions far from any border. The last refinement level (but for its first
//! convolution, which turns the wide skip join of the level before into the narrower
//! features the chunks then crop) and the surface prediction — the two finest resolutions,
//! whose candidate sets dominate memory — run chunk by chunk: the grid is tiled into cores of `chunk − 2·margin` voxels, each run with `margin`
//! voxels of context on every side, keeping the predictions inside its core. Cores are disjoint,
//! so there are no duplicate or missing voxels at seams; chunk origins are multiples of the
//! network's size multiple, so every level sees the same sites as in an unchunked run, and away
//! from core borders (farther than the sparse receptive field) the output is the unchunked one.
//!
//! The encoder works at the input's full resolution, but its receptive field is a few voxels:
//! it runs chunk by chunk too, with a margin that covers its whole reach
//! ([`Bundle::encoder_chunk_layout`]), so what it hands to the coarse stages is bit for bit the
//! unchunked run's while its kernel maps and activations stay the size of a chunk.

use std::collections::BTreeMap;
use std::sync::Arc;

use super::executor::Reg;
use super::program::{RegId, Step};
use super::streamed_tail::TailSink;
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
    super::completion::complete_anchored(bundle, input, Some(chunk), None, None).map(|(done, _)| done)
}

/// The chunks tiling a grid of `dims` voxels with cores of `core` voxels: each core's lowest
/// voxel and the chunk's origin `margin` voxels below it.
fn chunk_origins(dims: [usize; 3], core: usize, margin: usize) -> impl Iterator<Item = ([i32; 3], [i32; 3])> {
    let cores = dims.map(|d| d.div_ceil(core) as i32);
    (0..cores[0]).flat_map(move |ci| {
        (0..cores[1]).flat_map(move |cj| {
            (0..cores[2]).map(move |ck| {
                let core_lo = [ci, cj, ck].map(|k| k * core as i32);
                (core_lo, core_lo.map(|v| v - margin as i32))
            })
        })
    })
}

/// Input sites and their TSDF values.
type SiteValues = (Vec<Coord>, Vec<f32>);

impl Bundle {
    /// How [`Bundle::execute_chunked`] tiles the encoder for chunks of `chunk` voxels: `(margin,
    /// core)`, the margin the encoder's receptive field needs (rounded up to the grid multiple)
    /// and the core it leaves; `None` if the encoder runs on the whole scene (its plan is not
    /// local, or its reach leaves no core).
    pub fn encoder_chunk_layout(&self, chunk: usize) -> Option<(usize, usize)> {
        let multiple = self.size_multiple();
        let (_, radius) = self.program.local_prefix()?;
        let margin = radius.div_ceil(multiple).max(1) * multiple;
        (chunk > 2 * margin).then(|| (margin, chunk - 2 * margin))
    }

    /// Runs the plan's local prefix (the encoder, [`super::Program`]) over the scene in chunks
    /// of `chunk` voxels with a margin of its receptive field, and leaves in `regs` what the
    /// rest of the plan reads from it, on the whole scene's site sets in the order an unchunked
    /// run makes them, bit for bit what that run computes. Returns the step to go on from, or
    /// the input back if the plan's prefix is not local or its reach does not fit the chunk.
    #[allow(clippy::too_many_arguments)]
    fn encoder_in_chunks(
        &self,
        regs: &mut [Option<Reg>],
        sites: Vec<Coord>,
        tsdf: Vec<f32>,
        free_space: &super::FreeSpaceGrid,
        dims: [usize; 3],
        chunk: usize,
        out: &mut PlanResult,
    ) -> Result<Result<usize, SiteValues>, ExecuteError> {
        let (Some((end, _)), Some((margin, core))) = (self.program.local_prefix(), self.encoder_chunk_layout(chunk)) else {
            return Ok(Err((sites, tsdf)));
        };
        // Per live register at the prefix's end: stride, channels, sites (whole-grid
        // coordinates of its stride) and their rows.
        let mut merged: BTreeMap<RegId, (u32, usize, Vec<Coord>, Vec<f32>)> = BTreeMap::new();
        for (core_lo, origin) in chunk_origins(dims, core, margin) {
            let inside =
                |p: &Coord, lo: [i32; 3], size: i32| [p.x, p.y, p.z].iter().zip(lo).all(|(&v, l)| v >= l && v < l + size);
            let (mut crop, mut values, mut in_core) = (Vec::new(), Vec::new(), false);
            for (p, &v) in sites.iter().zip(&tsdf) {
                if inside(p, origin, chunk as i32) {
                    in_core |= inside(p, core_lo, core as i32);
                    crop.push(Coord::new(0, p.x - origin[0], p.y - origin[1], p.z - origin[2]));
                    values.push(v);
                }
            }
            if !in_core {
                continue;
            }
            let mut chunk_regs: Vec<Option<Reg>> = (0..self.program.registers()).map(|_| None).collect();
            let (maps, mut r) = (KernelMapCache::new(), PlanResult::default());
            let mut input = Some((crop, values));
            self.run_steps(0..end, &mut chunk_regs, &mut input, free_space, [chunk; 3], &mut r, &maps, None)?;
            out.kernel_maps.then(&maps.stats());
            out.add_stages(r.stages);
            for (id, reg) in chunk_regs.into_iter().enumerate() {
                let Some(Reg::Sparse { set, c, data }) = reg else { continue };
                let s = set.stride() as i32;
                let e = merged.entry(id).or_insert_with(|| (set.stride(), c, Vec::new(), Vec::new()));
                for (row, p) in set.coords().iter().enumerate() {
                    let g = [p.x * s + origin[0], p.y * s + origin[1], p.z * s + origin[2]];
                    if g.iter().zip(core_lo).all(|(&v, l)| v >= l && v < l + core as i32) {
                        e.2.push(Coord::new(0, g[0] / s, g[1] / s, g[2] / s));
                        e.3.extend_from_slice(&data[row * c..(row + 1) * c]);
                    }
                }
            }
        }
        drop(tsdf);
        // The whole scene's sets as the unchunked run makes them: the input's, then each
        // strided convolution's `downsample` of the set before.
        let max_stride = merged.values().map(|m| m.0).max().unwrap_or(1);
        let mut sets: BTreeMap<u32, Arc<CoordSet>> = BTreeMap::new();
        // The input's sites come sorted: their set then needs no index here (rows are placed by
        // binary search), and none later unless a step looks a site up.
        let sorted = sites.windows(2).all(|w| w[0] < w[1]);
        let mut set = Arc::new(match sorted {
            true => CoordSet::from_sorted(sites, 1)?.ok_or_else(|| ExecuteError::Input("unsorted sites".into()))?,
            false => CoordSet::new(sites, 1)?,
        });
        loop {
            let stride = set.stride();
            sets.insert(stride, set.clone());
            if stride >= max_stride {
                break;
            }
            set = Arc::new(set.downsample());
        }
        for (id, (stride, c, coords, rows)) in merged {
            let set = sets.get(&stride).ok_or_else(|| ExecuteError::Input(format!("no site set of stride {stride}")))?;
            if coords.len() != set.len() {
                return Err(ExecuteError::Input(format!(
                    "the chunked encoder produced {} sites of stride {stride}, the scene has {}",
                    coords.len(),
                    set.len()
                )));
            }
            let mut data = vec![0.0f32; rows.len()];
            for (k, p) in coords.iter().enumerate() {
                let row = if sorted && stride == 1 { set.find_sorted(*p) } else { set.find(*p) };
                let i = row.ok_or_else(|| ExecuteError::Input(format!("site {p:?} is not in the scene")))? as usize;
                data[i * c..(i + 1) * c].copy_from_slice(&rows[k * c..(k + 1) * c]);
            }
            regs[id] = Some(Reg::Sparse { set: set.clone(), c, data });
        }
        Ok(Ok(end))
    }

    /// [`Bundle::execute`] with the levels after the dense stage run in chunks of `chunk` voxels.
    pub fn execute_chunked(&self, scene: SceneInput, chunk: usize) -> Result<PlanResult, ExecuteError> {
        let mut levels: BTreeMap<usize, (u32, Merged)> = BTreeMap::new();
        let mut surface = Merged::default();
        let gather = |r: &PlanResult, origin: [i32; 3], inside: &dyn Fn(&Coord, i32) -> bool| {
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
            Ok(())
        };
        let (mut out, ran) = self.run_chunked(scene, chunk, gather)?;
        if !ran {
            return Ok(out);
        }
        // The merged vectors grew chunk by chunk: give back their spare capacity (up to half of
        // it) before they become the scene's outputs, which live to the end.
        let to_set = |mut coords: Vec<Coord>, stride: u32| {
            coords.shrink_to_fit();
            CoordSet::new(coords, stride).map(Arc::new).map_err(ExecuteError::from)
        };
        let fit = |mut v: Vec<f32>| {
            v.shrink_to_fit();
            v
        };
        for (level, (stride, mg)) in levels {
            out.levels.push(LevelResult { level, set: to_set(mg.coords, stride)?, occ: fit(mg.occ), sdf: fit(mg.sdf) });
        }
        if self.program.steps.iter().any(|s| matches!(s, Step::SurfaceOutput { .. })) {
            out.surface = Some((to_set(surface.coords, 1)?, fit(surface.sdf)));
        }
        Ok(out)
    }

    /// [`Bundle::execute_chunked`] with the chunked stages (the finest level and the surface
    /// stage) streamed into `sink` instead of gathered: the result holds the coarser levels only.
    pub(super) fn execute_chunked_streamed(
        &self,
        scene: SceneInput,
        chunk: usize,
        sink: &mut TailSink,
    ) -> Result<PlanResult, ExecuteError> {
        let (out, _) = self.run_chunked(scene, chunk, |r, origin, inside| sink.take(r, origin, inside))?;
        Ok(out)
    }

    /// Runs the plan with the stages from the last refinement level on chunk by chunk, handing
    /// each chunk's outputs (chunk-local coordinates), its origin and its core test to `take`.
    /// Returns the whole-scene stages' outputs and whether the chunked stages ran (a hierarchy
    /// that ends before them does not).
    fn run_chunked(
        &self,
        scene: SceneInput,
        chunk: usize,
        mut take: impl FnMut(&PlanResult, [i32; 3], &dyn Fn(&Coord, i32) -> bool) -> Result<(), ExecuteError>,
    ) -> Result<(PlanResult, bool), ExecuteError> {
        let SceneInput { sites, tsdf, dims, free_space, keep, .. } = scene;
        let multiple = self.size_multiple();
        let (margin, core) = chunk_layout(chunk, multiple).map_err(ExecuteError::Input)?;
        let program = &self.program;
        // Chunk from the last refinement level on (the finest two resolutions, where the
        // candidate sets — and memory — are largest); everything before runs on the whole scene.
        let last = format!("level{}", self.manifest.levels - 1);
        let stage = program
            .steps
            .iter()
            .position(|s| matches!(s, Step::Stage(name) if *name == last))
            .ok_or_else(|| ExecuteError::Input(format!("the plan has no stage {last:?} to chunk from")))?;
        // The level's first convolution runs on the whole scene too: it reads the skip join of
        // the level before, twice as wide as its output, which is then what every chunk crops
        // (the wide input dies here instead of being held through the chunks), and it is
        // computed once instead of in every overlapping chunk, exactly as unchunked.
        // What a chunk needs sites of to run (the level's own features): that convolution's
        // output, or without it the input of the level's first convolution.
        let (split, seeds) = match program.steps.get(stage + 1) {
            Some(Step::Conv { kind: super::ConvKind::Submanifold, out, .. }) => (stage + 2, Some(*out)),
            _ => (
                stage,
                program.steps[stage..].iter().find_map(|s| match s {
                    Step::Conv { input, .. } => Some(*input),
                    _ => None,
                }),
            ),
        };
        let seeds = seeds
            .filter(|&r| matches!(program.slots[r], super::program::Slot::Sparse { .. }))
            .ok_or_else(|| ExecuteError::Input(format!("no sparse features of stage {last:?} to chunk")))?;
        let mut regs: Vec<Option<Reg>> = (0..program.registers()).map(|_| None).collect();
        let mut out = PlanResult::default();
        self.check_input(&sites, &tsdf, &free_space, dims)?;
        let keep = keep.as_deref();
        // The encoder, whose receptive field is a few voxels, chunk by chunk as well: exactly
        // (every core sees all of its reach), so its full-resolution maps and activations are
        // the chunk's size, not the scene's.
        let (start, mut input) = match self.encoder_in_chunks(&mut regs, sites, tsdf, &free_space, dims, chunk, &mut out)? {
            Ok(end) => (end, None),
            Err(whole) => (0, Some(whole)),
        };
        let maps = KernelMapCache::new();
        let stopped =
            self.run_steps(start..split, &mut regs, &mut input, &free_space, dims, &mut out, &maps, keep.map(|k| (k, [0; 3])))?;
        out.kernel_maps.then(&maps.stats());
        if stopped {
            return Ok((out, false));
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
        for (core_lo, origin) in chunk_origins(dims, core, margin) {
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
            take(&r, origin, &inside)?;
            out.add_stages(r.stages);
        }
        Ok((out, true))
    }
}
