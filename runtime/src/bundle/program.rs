//! The layer plan compiled once into a checked program: registers by index, the channel count
//! and the site set of every register, the weights each step uses in their execution layout,
//! and the last step that reads each register (so the executor frees it there).
//!
//! Compilation is the only check of a plan: a manifest that compiles runs without reaching an
//! inconsistent state, and the executor accepts nothing else.

use std::collections::HashMap;

use super::{ConvKind, FREE_SPACE_CHANNELS, Manifest, PlanOp, Weights};
use crate::sparse::{ConvWeights, Linear};

/// A register index.
pub(super) type RegId = usize;

/// What a register holds: sparse features on a site set, or a dense grid.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum Slot {
    /// `c` channels on site set `set` (an index into [`Program::strides`]).
    Sparse { c: usize, set: usize },
    /// `c` channels on the dense grid.
    Dense { c: usize },
}

/// One executable step.
#[derive(Clone, Debug)]
pub(super) enum Step {
    Stage(String),
    Input { out: RegId },
    Conv { input: RegId, out: RegId, kind: ConvKind, weights: ConvWeights, relu: bool },
    Affine { input: RegId, out: RegId, scale: Vec<f32>, shift: Vec<f32>, relu: bool },
    Add { a: RegId, b: RegId, out: RegId },
    Concat { inputs: Vec<RegId>, out: RegId },
    Unpool { input: RegId, like: RegId, out: RegId },
    Expand { input: RegId, out: RegId },
    Linear { input: RegId, out: RegId, linear: Linear },
    ToDense { input: RegId, out: RegId, stride: u32, free_space: bool },
    Dense { input: RegId, outs: [RegId; 3] },
    Sparsify { logits: RegId, inputs: Vec<RegId>, out: RegId, stride: u32 },
    Prune { logits: RegId, input: RegId, out: RegId },
    Skip { input: RegId, skip: RegId, out: RegId },
    LevelOutput { level: usize, occ: RegId, sdf: RegId },
    SurfaceOutput { sdf: RegId },
}

impl Step {
    /// The registers the step reads (a register read twice counts twice).
    fn reads(&self) -> Vec<RegId> {
        match self {
            Step::Stage(_) | Step::Input { .. } => vec![],
            Step::Conv { input, .. }
            | Step::Affine { input, .. }
            | Step::Expand { input, .. }
            | Step::Linear { input, .. }
            | Step::ToDense { input, .. }
            | Step::Dense { input, .. } => vec![*input],
            Step::Add { a, b, .. } => vec![*a, *b],
            Step::Concat { inputs, .. } => inputs.clone(),
            Step::Unpool { input, like, .. } => vec![*input, *like],
            Step::Sparsify { logits, inputs, .. } => std::iter::once(*logits).chain(inputs.iter().copied()).collect(),
            Step::Prune { logits, input, .. } => vec![*logits, *input],
            Step::Skip { input, skip, .. } => vec![*input, *skip],
            Step::LevelOutput { occ, sdf, .. } => vec![*occ, *sdf],
            Step::SurfaceOutput { sdf } => vec![*sdf],
        }
    }
}

/// A compiled plan.
#[derive(Clone, Debug)]
pub struct Program {
    pub(super) steps: Vec<Step>,
    pub(super) slots: Vec<Slot>,
    /// Register names, for messages.
    pub(super) names: Vec<String>,
    /// Stride of each site set.
    pub(super) strides: Vec<u32>,
    /// Per step, the registers whose last reader it is (freed after it).
    pub(super) frees: Vec<Vec<RegId>>,
    /// The last step reading each register (its defining step if none reads it).
    pub(super) last_use: Vec<usize>,
    /// Per step, true for the last convolution using its kernel map (dropped after it).
    pub(super) map_dies: Vec<bool>,
    /// Per step, true for an expansion fused into the one convolution reading it.
    pub(super) fused_expand: Vec<bool>,
    /// Channels of the dense stage's outputs: occupancy, distance, features.
    pub(super) dense_outputs: [usize; 3],
}

/// The largest tensor stride a plan may reach.
const MAX_STRIDE: u32 = 1 << 10;

impl Program {
    /// Compiles and checks `m`'s plan against the weights.
    pub fn compile(m: &Manifest, w: &Weights) -> Result<Program, String> {
        let mut b = Builder { ids: HashMap::new(), slots: Vec::new(), names: Vec::new(), strides: Vec::new(), reads: Vec::new() };
        let dense_stride = 1u32
            .checked_shl(u32::try_from(m.levels.saturating_sub(1)).unwrap_or(u32::MAX))
            .filter(|&s| s <= MAX_STRIDE)
            .ok_or_else(|| format!("levels {}: too many", m.levels))?;
        let tensor = |name: &str| {
            w.get(name)
                .map(|(s, d)| (s.to_vec(), d.to_vec()))
                .ok_or_else(|| format!("tensor {name:?} is missing from sparse.safetensors"))
        };
        let mut steps = Vec::with_capacity(m.plan.len());
        let (mut levels, mut surface, mut inputs, mut grid) = (Vec::new(), false, 0, false);
        let dense_outputs = [1, 1, m.dense.feature_channels];
        for (i, op) in m.plan.iter().enumerate() {
            let at = |e: String| format!("op {i} ({op:?}): {e}");
            let step = (|| -> Result<Step, String> {
                Ok(match op {
                    PlanOp::Stage { name } => Step::Stage(name.clone()),
                    PlanOp::Input { output } => {
                        inputs += 1;
                        if inputs > 1 {
                            return Err("a second input".into());
                        }
                        let set = b.new_set(1);
                        Step::Input { out: b.write(output, Slot::Sparse { c: 1, set }, i)? }
                    }
                    PlanOp::Conv { input, output, kind, weight, bias, relu } => {
                        let (c, set) = b.sparse(input, i)?;
                        let (s, wd) = tensor(weight)?;
                        let vol = if *kind == ConvKind::Down { 8 } else { 27 };
                        if s.len() != 3 || s[0] != vol || s[1] != c || s[2] == 0 {
                            return Err(format!("weight {weight:?} has shape {s:?}, expected [{vol}, {c}, c_out]"));
                        }
                        let bias = match bias {
                            Some(name) => {
                                let (bs, bd) = tensor(name)?;
                                if bs != vec![s[2]] {
                                    return Err(format!("bias {name:?} must have shape [{}]", s[2]));
                                }
                                Some(bd)
                            }
                            None => None,
                        };
                        let out_set = match kind {
                            ConvKind::Submanifold => set,
                            ConvKind::Down => {
                                let stride = b.strides[set] * 2;
                                if stride > MAX_STRIDE {
                                    return Err(format!("downsampling beyond stride {MAX_STRIDE}"));
                                }
                                b.new_set(stride)
                            }
                        };
                        let weights = ConvWeights { volume: vol, c_in: c, c_out: s[2], w: wd, bias };
                        let out = b.write(output, Slot::Sparse { c: s[2], set: out_set }, i)?;
                        Step::Conv { input: b.id(input)?, out, kind: *kind, weights, relu: *relu }
                    }
                    PlanOp::Affine { input, output, scale, shift, relu } => {
                        let (c, set) = b.sparse(input, i)?;
                        let (ss, sd) = tensor(scale)?;
                        let (ts, td) = tensor(shift)?;
                        if ss != vec![c] || ts != vec![c] {
                            return Err(format!("{scale:?} and {shift:?} must have shape [{c}]"));
                        }
                        let out = b.write(output, Slot::Sparse { c, set }, i)?;
                        Step::Affine { input: b.id(input)?, out, scale: sd, shift: td, relu: *relu }
                    }
                    PlanOp::Add { a, b: rb, output } => {
                        let (ca, sa) = b.sparse(a, i)?;
                        let (cb, sb) = b.sparse(rb, i)?;
                        if ca != cb || sa != sb {
                            return Err(format!(
                                "adding {cb} channels to {ca} on {} site sets",
                                if sa == sb { "the same" } else { "different" }
                            ));
                        }
                        let out = b.write(output, Slot::Sparse { c: ca, set: sa }, i)?;
                        Step::Add { a: b.id(a)?, b: b.id(rb)?, out }
                    }
                    PlanOp::Concat { inputs: parts, output } => {
                        let first = parts.first().ok_or("a concatenation of nothing")?;
                        let (_, set) = b.sparse(first, i)?;
                        let mut c = 0;
                        for r in parts {
                            let (rc, rs) = b.sparse(r, i)?;
                            if rs != set {
                                return Err(format!("{r:?} lives on another site set than {first:?}"));
                            }
                            c += rc;
                        }
                        let ids = parts.iter().map(|r| b.id(r)).collect::<Result<Vec<_>, _>>()?;
                        Step::Concat { inputs: ids, out: b.write(output, Slot::Sparse { c, set }, i)? }
                    }
                    PlanOp::Unpool { input, like, output } => {
                        let (c, set) = b.sparse(input, i)?;
                        let (_, fine) = b.sparse(like, i)?;
                        if b.strides[set] != 2 * b.strides[fine] {
                            return Err(format!("unpooling stride {} onto stride {}", b.strides[set], b.strides[fine]));
                        }
                        let out = b.write(output, Slot::Sparse { c, set: fine }, i)?;
                        Step::Unpool { input: b.id(input)?, like: b.id(like)?, out }
                    }
                    PlanOp::Expand { input, output } => {
                        let (c, set) = b.sparse(input, i)?;
                        if b.strides[set] < 2 {
                            return Err("expanding sites of stride 1 (there are no finer children)".into());
                        }
                        let children = b.new_set(b.strides[set] / 2);
                        let out = b.write(output, Slot::Sparse { c, set: children }, i)?;
                        Step::Expand { input: b.id(input)?, out }
                    }
                    PlanOp::Linear { input, output, weight, bias } => {
                        let (c, set) = b.sparse(input, i)?;
                        let (s, wd) = tensor(weight)?;
                        let (bs, bd) = tensor(bias)?;
                        if s.len() != 2 || s[0] != c || bs != vec![s[1]] {
                            return Err(format!("linear {weight:?} {s:?} / {bias:?} {bs:?} do not fit {c} input channels"));
                        }
                        let linear = Linear::new(c, s[1], wd, bd).map_err(|e| e.to_string())?;
                        let out = b.write(output, Slot::Sparse { c: s[1], set }, i)?;
                        Step::Linear { input: b.id(input)?, out, linear }
                    }
                    PlanOp::ToDense { input, output, stride, free_space } => {
                        let (c, set) = b.sparse(input, i)?;
                        if *stride != dense_stride || b.strides[set] != dense_stride {
                            return Err(format!(
                                "stride {stride} of sites at stride {}; the dense grid of {} levels has stride {dense_stride}",
                                b.strides[set], m.levels
                            ));
                        }
                        if grid {
                            return Err("a second dense grid".into());
                        }
                        grid = true;
                        let extra = if *free_space { FREE_SPACE_CHANNELS } else { 0 };
                        let out = b.write(output, Slot::Dense { c: c + extra }, i)?;
                        Step::ToDense { input: b.id(input)?, out, stride: *stride, free_space: *free_space }
                    }
                    PlanOp::Dense { input, outputs } => {
                        let c = b.dense(input, i)?;
                        if c != m.dense.input_channels {
                            return Err(format!("the dense stage takes {} channels, got {c}", m.dense.input_channels));
                        }
                        let mut outs = [0; 3];
                        for (k, name) in outputs.iter().enumerate() {
                            outs[k] = b.write(name, Slot::Dense { c: dense_outputs[k] }, i)?;
                        }
                        Step::Dense { input: b.id(input)?, outs }
                    }
                    PlanOp::Sparsify { logits, inputs: parts, output, stride } => {
                        if b.dense(logits, i)? != 1 {
                            return Err("logits must have one channel".into());
                        }
                        if *stride != dense_stride {
                            return Err(format!("stride {stride}; the dense grid has stride {dense_stride}"));
                        }
                        let mut c = 0;
                        for r in parts {
                            c += b.dense(r, i)?;
                        }
                        let ids = parts.iter().map(|r| b.id(r)).collect::<Result<Vec<_>, _>>()?;
                        let set = b.new_set(*stride);
                        let out = b.write(output, Slot::Sparse { c, set }, i)?;
                        Step::Sparsify { logits: b.id(logits)?, inputs: ids, out, stride: *stride }
                    }
                    PlanOp::Prune { logits, input, output } => {
                        let (lc, ls) = b.sparse(logits, i)?;
                        let (c, set) = b.sparse(input, i)?;
                        if lc != 1 || ls != set {
                            return Err("logits must have one channel on the input's sites".into());
                        }
                        let kept = b.new_set(b.strides[set]);
                        let out = b.write(output, Slot::Sparse { c, set: kept }, i)?;
                        Step::Prune { logits: b.id(logits)?, input: b.id(input)?, out }
                    }
                    PlanOp::Skip { input, skip, output } => {
                        let (c, set) = b.sparse(input, i)?;
                        let (sc, ss) = b.sparse(skip, i)?;
                        if b.strides[ss] != b.strides[set] {
                            return Err(format!("a skip of stride {} onto stride {}", b.strides[ss], b.strides[set]));
                        }
                        let out = b.write(output, Slot::Sparse { c: c + sc, set }, i)?;
                        Step::Skip { input: b.id(input)?, skip: b.id(skip)?, out }
                    }
                    PlanOp::LevelOutput { level, occ, sdf } => {
                        let (oc, os) = b.sparse(occ, i)?;
                        let (sc, ss) = b.sparse(sdf, i)?;
                        if oc != 1 || sc != 1 || os != ss {
                            return Err("level outputs must have one channel each on one site set".into());
                        }
                        levels.push(*level);
                        Step::LevelOutput { level: *level, occ: b.id(occ)?, sdf: b.id(sdf)? }
                    }
                    PlanOp::SurfaceOutput { sdf } => {
                        let (c, set) = b.sparse(sdf, i)?;
                        if c != 1 || b.strides[set] != 1 {
                            return Err("the surface output must have one channel at stride 1".into());
                        }
                        surface = true;
                        Step::SurfaceOutput { sdf: b.id(sdf)? }
                    }
                })
            })()
            .map_err(at)?;
            steps.push(step);
        }
        if inputs != 1 {
            return Err("the plan has no input".into());
        }
        if levels != (1..m.levels).collect::<Vec<_>>() {
            return Err(format!("level outputs {levels:?}, expected 1..{} in order", m.levels));
        }
        if !surface && levels.is_empty() {
            return Err("the plan has no output".into());
        }
        let mut frees = vec![Vec::new(); steps.len()];
        let last_use = b.reads.clone();
        for (r, &last) in last_use.iter().enumerate() {
            frees[last].push(r);
        }
        // An expansion read only by one submanifold convolution is fused into it: the
        // convolution is computed on the parents' rows (`conv_forward_of_children`), never on
        // eight copies of each.
        let mut readers = vec![0usize; b.slots.len()];
        for step in &steps {
            for r in step.reads() {
                readers[r] += 1;
            }
        }
        let fused_expand: Vec<bool> = steps
            .iter()
            .map(|step| match step {
                Step::Expand { out, .. } => {
                    readers[*out] == 1
                        && steps
                            .iter()
                            .any(|s| matches!(s, Step::Conv { input, kind: ConvKind::Submanifold, .. } if input == out))
                }
                _ => false,
            })
            .collect();
        // A kernel map is identified by its sets and kind; the last convolution using it drops
        // it from the cache. The convolution of a fused expansion's children uses its parents'
        // submanifold map.
        let parent_of: HashMap<RegId, RegId> = steps
            .iter()
            .zip(&fused_expand)
            .filter_map(|(step, &fused)| match step {
                Step::Expand { input, out } if fused => Some((*out, *input)),
                _ => None,
            })
            .collect();
        let map_of = |step: &Step| match step {
            Step::Conv { input, out, kind, .. } => {
                let (input, out) = match parent_of.get(input) {
                    Some(&parent) => (parent, parent),
                    None => (*input, *out),
                };
                match (b.slots[input], b.slots[out]) {
                    (Slot::Sparse { set: a, .. }, Slot::Sparse { set: o, .. }) => Some((a, o, *kind == ConvKind::Down)),
                    _ => None,
                }
            }
            _ => None,
        };
        let mut map_dies = vec![false; steps.len()];
        let mut seen = std::collections::HashSet::new();
        for (i, step) in steps.iter().enumerate().rev() {
            if let Some(key) = map_of(step) {
                map_dies[i] = seen.insert(key);
            }
        }
        Ok(Program {
            steps,
            slots: b.slots,
            names: b.names,
            strides: b.strides,
            frees,
            last_use,
            map_dies,
            fused_expand,
            dense_outputs,
        })
    }

    /// Registers in the program.
    pub fn registers(&self) -> usize {
        self.slots.len()
    }

    /// The plan's local prefix: the steps from the start up to the first stage after the input
    /// (the encoder), if every one of them computes a site from sites near it only, with its
    /// end and a bound on its receptive field in voxels (a submanifold convolution on stride `s`
    /// reaches `s` voxels, a strided one `2s`). `None` if another kind of step occurs there.
    pub(super) fn local_prefix(&self) -> Option<(usize, usize)> {
        let input = self.steps.iter().position(|s| matches!(s, Step::Input { .. }))?;
        let end = input + self.steps[input..].iter().position(|s| matches!(s, Step::Stage(_)))?;
        let mut radius = 0usize;
        for step in &self.steps[..end] {
            match step {
                Step::Conv { input, kind, .. } => {
                    let Slot::Sparse { set, .. } = self.slots[*input] else { return None };
                    let s = self.strides[set] as usize;
                    radius += if *kind == ConvKind::Down { 2 * s } else { s };
                }
                Step::Stage(_)
                | Step::Input { .. }
                | Step::Affine { .. }
                | Step::Add { .. }
                | Step::Concat { .. }
                | Step::Skip { .. }
                | Step::Linear { .. }
                | Step::Unpool { .. } => {}
                _ => return None,
            }
        }
        Some((end, radius))
    }

    /// The step that reads register `r` last.
    pub(super) fn last_use(&self, r: RegId) -> usize {
        self.last_use[r]
    }
}

struct Builder<'a> {
    ids: HashMap<&'a str, RegId>,
    slots: Vec<Slot>,
    names: Vec<String>,
    strides: Vec<u32>,
    /// Last reading step of each register (initially its defining step).
    reads: Vec<usize>,
}

impl<'a> Builder<'a> {
    fn new_set(&mut self, stride: u32) -> usize {
        self.strides.push(stride);
        self.strides.len() - 1
    }

    fn id(&self, name: &str) -> Result<RegId, String> {
        self.ids.get(name).copied().ok_or_else(|| format!("register {name:?} is read before it is written"))
    }

    fn read(&mut self, name: &str, step: usize) -> Result<Slot, String> {
        let id = self.id(name)?;
        self.reads[id] = step;
        Ok(self.slots[id])
    }

    fn sparse(&mut self, name: &str, step: usize) -> Result<(usize, usize), String> {
        match self.read(name, step)? {
            Slot::Sparse { c, set } => Ok((c, set)),
            Slot::Dense { .. } => Err(format!("register {name:?} is dense, a sparse one is needed")),
        }
    }

    fn dense(&mut self, name: &str, step: usize) -> Result<usize, String> {
        match self.read(name, step)? {
            Slot::Dense { c } => Ok(c),
            Slot::Sparse { .. } => Err(format!("register {name:?} is sparse, a dense one is needed")),
        }
    }

    fn write(&mut self, name: &'a str, slot: Slot, step: usize) -> Result<RegId, String> {
        if self.ids.contains_key(name) {
            return Err(format!("register {name:?} is written twice"));
        }
        let id = self.slots.len();
        self.ids.insert(name, id);
        self.slots.push(slot);
        self.names.push(name.to_string());
        self.reads.push(step);
        Ok(id)
    }
}
