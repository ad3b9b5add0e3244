//! Random training crops with per-level targets and known masks, collated into batches.
//!
//! # Targets per level
//! Level `r` has resolution `1/2^r` (level 0 = the input's voxels). At level 0 a voxel's
//! occupancy target is 1 inside the truncation band (`|sdf| < τ`), 0 outside it, and −1
//! (ignored) where the target never observed it (`KnownState::Unobserved`: unseen, or seen only
//! behind a surface, sdf < −1 voxel); its distance target is the target's distance clamped to
//! `±τ` (voxel units of level 0), `−τ` where unobserved. A soft mask
//! ([`CropConfig::unobserved_weight`] > 0) is applied by the loss, per level, after pooling: a
//! voxel unobserved at its level (all children unobserved) is then supervised as empty at that
//! weight ([`LevelTargets::supervised`]).
//!
//! Coarser levels are **pooled**, not fused again: occupancy is the 2×2×2 max of the finer
//! level (SG-NN's rule: −1 only if all eight children are −1, 1 if any child is 1); the distance
//! target is the mean of the *known* children (still in level-0 voxel units), which is the
//! distance at the coarse voxel's centre for any locally planar surface, and needs no second
//! fusion per level (SG-NN's hierarchy grids were precomputed by an unreleased tool). The
//! missing-geometry weight pools by max, so a coarse voxel containing missing geometry is
//! weighted like it.

use std::sync::Arc;

use sgnn_runtime::SplitMix64;
use sgnn_runtime::bundle::FreeSpaceGrid;
use sgnn_runtime::fusion::KnownState;
use sgnn_runtime::sparse::Coord;

use super::SceneGrid;

/// Where the network's input and targets come from (the paper's ablations).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Supervision {
    /// Input: the partial scan; target: the fuller scan, loss masked where it is unobserved
    /// (SG-NN's self-supervision).
    #[default]
    SelfSupervised,
    /// As `SelfSupervised` but without the mask: unobserved target space counts as empty
    /// (occupancy 0, distance −τ, as SG-NN's data loader clamps −∞).
    NoMasking,
    /// Input: the *target* scan with random boxes cut out; target: the target scan, masked
    /// ("crops for self-supervision").
    CropHoles,
    /// Target: the complete ground truth (synthetic scenes only), everything known.
    GroundTruth,
}

impl std::fmt::Display for Supervision {
    /// The configuration's spelling (`self-supervised`, `no-masking`, …).
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Supervision::SelfSupervised => "self-supervised",
            Supervision::NoMasking => "no-masking",
            Supervision::CropHoles => "crop-holes",
            Supervision::GroundTruth => "ground-truth",
        })
    }
}

/// Which voxels get the missing-geometry weight.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum MissingRule {
    /// Target surface voxels (occupancy 1) absent from the input — the paper's intent.
    #[default]
    TargetSurfaceNotInInput,
    /// Every voxel absent from the input — what SG-NN's code does (its check is always true).
    NotInInput,
}

/// How crops are cut and targets built.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CropConfig {
    /// Crop size in voxels (x, y, z; z up). Each must be a multiple of `4 · 2^(levels−1)`.
    /// Default `[32, 32, 64]` (at 4 cm the paper's 1.28 × 1.28 × 2.56 m crop of 64×64×128 at 2 cm).
    pub dims: [usize; 3],
    /// Hierarchy levels (as the model's). Default 4.
    pub levels: usize,
    /// Crops with fewer input voxels are redrawn (up to 32 times). Default 64.
    pub min_input_voxels: usize,
    /// Input and target source. Default self-supervised.
    pub supervision: Supervision,
    /// Weight of missing geometry in the losses. Default 5 (SG-NN's `weight_missing_geo`).
    pub missing_weight: f32,
    /// Which voxels count as missing geometry. Default: target surface not in the input.
    pub missing_rule: MissingRule,
    /// Boxes cut from the target for [`Supervision::CropHoles`]. Default 3.
    pub holes: usize,
    /// A soft mask for [`Supervision::SelfSupervised`] and [`Supervision::CropHoles`]: above 0,
    /// the voxels the masked loss ignores — never seen by the target, or seen only behind a
    /// surface (sdf < −1 voxel) — are trained towards empty (occupancy 0, distance −τ) at this
    /// weight, each counting as this fraction of an observed voxel in the loss's mean: a weak
    /// prior against inventing geometry where no target ever looked, and against guessed back
    /// faces behind observed surfaces. At coarser levels a cell is unobserved when all its
    /// children are; mixed cells keep their observed targets. Default 0: masked, as SG-NN.
    /// (`no-masking` differs even at weight 1: it trusts the behind-surface distances.)
    pub unobserved_weight: f32,
}

impl Default for CropConfig {
    fn default() -> Self {
        CropConfig {
            dims: [32, 32, 64],
            levels: 4,
            min_input_voxels: 64,
            supervision: Supervision::SelfSupervised,
            missing_weight: 5.0,
            missing_rule: MissingRule::TargetSurfaceNotInInput,
            holes: 3,
            unobserved_weight: 0.0,
        }
    }
}

/// Longest crop side, voxels (the paper's crops are 64×64×128).
pub const MAX_CROP_SIDE: usize = 1024;
/// Most cells of one crop (a batch holds `batch_size` of them per volume and level).
pub const MAX_CROP_CELLS: usize = 1 << 24;

impl CropConfig {
    /// Checks sizes (levels 2..=6, sides positive multiples of `4·2^(levels−1)` up to
    /// [`MAX_CROP_SIDE`], at most [`MAX_CROP_CELLS`] cells); the message says what is wrong.
    pub fn validate(&self) -> Result<(), String> {
        if !crate::model::LEVELS.contains(&self.levels) {
            return Err(format!("levels must be {:?} (got {})", crate::model::LEVELS, self.levels));
        }
        let m = 4usize << (self.levels - 1);
        if let Some(d) = self.dims.iter().find(|&&d| d == 0 || d % m != 0) {
            return Err(format!("crop size {d} is not a positive multiple of {m} (4 · 2^(levels−1))"));
        }
        if let Some(d) = self.dims.iter().find(|&&d| d > MAX_CROP_SIDE) {
            return Err(format!("crop size {d} is larger than {MAX_CROP_SIDE} voxels"));
        }
        let cells: usize = self.dims.iter().product();
        if cells > MAX_CROP_CELLS {
            return Err(format!(
                "a crop of {}×{}×{} has {cells} cells, more than {MAX_CROP_CELLS}",
                self.dims[0], self.dims[1], self.dims[2]
            ));
        }
        if !(self.missing_weight.is_finite() && self.missing_weight >= 0.0) {
            return Err(format!("missing_weight must be a non-negative number (got {})", self.missing_weight));
        }
        if !(self.unobserved_weight.is_finite() && (0.0..=1.0).contains(&self.unobserved_weight)) {
            return Err(format!("unobserved_weight must be a number in [0, 1] (got {})", self.unobserved_weight));
        }
        if self.unobserved_weight > 0.0 && !matches!(self.supervision, Supervision::SelfSupervised | Supervision::CropHoles) {
            return Err(format!(
                "unobserved_weight applies to self-supervised and crop-holes training (supervision is {})",
                self.supervision
            ));
        }
        Ok(())
    }
}

/// Targets of one level for a whole batch, dense, cell `((b·X + x)·Y + y)·Z + z`.
#[derive(Clone, Debug, PartialEq)]
pub struct LevelTargets {
    /// Cells per axis at this level.
    pub dims: [usize; 3],
    /// Occupancy target: 1, 0, or −1 (ignored).
    pub occ: Vec<i8>,
    /// Distance target, level-0 voxel units, clamped to `±τ`.
    pub sdf: Vec<f32>,
    /// Loss weight (1, or the missing-geometry weight).
    pub weight: Vec<f32>,
}

impl LevelTargets {
    /// The values at a site of this level, if inside.
    pub fn at(&self, c: Coord) -> Option<(i8, f32, f32)> {
        let i = crate::sparse::dense_cell(c, self.occ.len() / (self.dims[0] * self.dims[1] * self.dims[2]), self.dims)?;
        Some((self.occ[i], self.sdf[i], self.weight[i]))
    }

    /// What the loss trains a cell's value `(occ, sdf, weight)` (from [`LevelTargets::at`]) towards:
    /// `(occupancy, distance, weight)`, or `None` where the loss is masked. Observed cells keep
    /// their targets; an unobserved one (occupancy −1, distance −τ) is empty at
    /// `unobserved_weight` if that is above 0 (the soft mask), masked otherwise.
    pub fn supervised((occ, sdf, weight): (i8, f32, f32), unobserved_weight: f32) -> Option<(f32, f32, f32)> {
        if occ >= 0 {
            Some((f32::from(occ), sdf, weight))
        } else if unobserved_weight > 0.0 {
            Some((0.0, sdf, unobserved_weight))
        } else {
            None
        }
    }
}

/// A batch of crops: the sparse input and the targets of every level.
#[derive(Clone, Debug)]
pub struct Batch {
    /// Crops in the batch.
    pub size: usize,
    /// Crop size at level 0.
    pub dims: [usize; 3],
    /// Input sites (crop-local voxel indices, batch = crop).
    pub input_coords: Vec<Coord>,
    /// Input distance per site (voxel units, `|sdf| < τ`).
    pub input_sdf: Vec<f32>,
    /// Targets; index `r` has resolution `1/2^r`.
    pub levels: Vec<LevelTargets>,
    /// `(scene, crop origin)` of every crop.
    pub origins: Vec<(String, [i32; 3])>,
    /// The soft mask's weight for unobserved cells ([`CropConfig::unobserved_weight`]; 0 = masked).
    pub unobserved_weight: f32,
    /// Per crop, what its input saw as empty or never observed on the dense grid
    /// (`2^(levels−1)` voxels per cell; holes cut by crop-holes supervision count as unobserved).
    pub free_space: Vec<FreeSpaceGrid>,
}

/// Cuts crops from scenes.
#[derive(Clone, Debug)]
pub struct CropSampler {
    scenes: Vec<Arc<SceneGrid>>,
    config: CropConfig,
    /// Cumulative scene probabilities; `None` = uniform.
    cumulative: Option<Vec<f64>>,
}

impl CropSampler {
    /// A sampler over `scenes` (all on one voxel size and truncation).
    pub fn new(scenes: Vec<Arc<SceneGrid>>, config: CropConfig) -> Result<CropSampler, String> {
        config.validate()?;
        let first = scenes.first().ok_or("no scenes to sample crops from")?;
        if let Some(s) = scenes.iter().find(|s| s.voxel_size != first.voxel_size || s.truncation != first.truncation) {
            return Err(format!(
                "scene {} has voxel size {} m / truncation {}, scene {} has {} m / {}",
                s.name, s.voxel_size, s.truncation, first.name, first.voxel_size, first.truncation
            ));
        }
        if config.supervision == Supervision::GroundTruth
            && let Some(s) = scenes.iter().find(|s| !s.has_ground_truth())
        {
            return Err(format!("ground-truth supervision needs synthetic scenes; {} has no gt.tsdf", s.name));
        }
        Ok(CropSampler { scenes, config, cumulative: None })
    }

    /// Draws scenes with these relative weights (one per scene, non-negative, not all zero)
    /// instead of uniformly.
    pub fn with_weights(mut self, weights: &[f64]) -> Result<CropSampler, String> {
        if weights.len() != self.scenes.len() || weights.iter().any(|w| !(w.is_finite() && *w >= 0.0)) {
            return Err(format!("{} scene weights for {} scenes, or a negative weight", weights.len(), self.scenes.len()));
        }
        let total: f64 = weights.iter().sum();
        if total <= 0.0 {
            return Err("all scene weights are zero".into());
        }
        let mut acc = 0.0;
        self.cumulative = Some(
            weights
                .iter()
                .map(|w| {
                    acc += w / total;
                    acc
                })
                .collect(),
        );
        Ok(self)
    }

    fn pick(&self, rng: &mut SplitMix64) -> usize {
        match &self.cumulative {
            None => rng.below(self.scenes.len()),
            Some(c) => {
                let u = rng.unit_f64();
                c.iter().position(|&p| u < p).unwrap_or(self.scenes.len() - 1)
            }
        }
    }

    /// The configuration.
    pub fn config(&self) -> &CropConfig {
        &self.config
    }

    /// Scenes.
    pub fn scenes(&self) -> &[Arc<SceneGrid>] {
        &self.scenes
    }

    /// A batch of `size` random crops (scenes drawn uniformly); all randomness from `rng`.
    pub fn sample(&self, size: usize, rng: &mut SplitMix64) -> Batch {
        let crops: Vec<(usize, [i32; 3])> = (0..size).map(|_| self.draw(rng)).collect();
        let holes: Vec<Vec<([i32; 3], [i32; 3])>> = crops.iter().map(|_| self.draw_holes(rng)).collect();
        self.collate(&crops, &holes)
    }

    fn draw(&self, rng: &mut SplitMix64) -> (usize, [i32; 3]) {
        let d = self.config.dims;
        let mut best = (0, [0; 3], 0usize);
        for _ in 0..32 {
            let s = self.pick(rng);
            let scene = &self.scenes[s];
            let origin = [0, 1, 2].map(|k| {
                let slack = scene.dims[k] as i64 - d[k] as i64;
                let off = if slack > 0 { rng.below(slack as usize + 1) as i64 } else { slack / 2 };
                scene.origin[k] + off as i32
            });
            let n = self.count_input(scene, origin);
            if n > best.2 {
                best = (s, origin, n);
            }
            if n >= self.config.min_input_voxels {
                break;
            }
        }
        (best.0, best.1)
    }

    fn draw_holes(&self, rng: &mut SplitMix64) -> Vec<([i32; 3], [i32; 3])> {
        if self.config.supervision != Supervision::CropHoles {
            return Vec::new();
        }
        let d = self.config.dims;
        (0..self.config.holes)
            .map(|_| {
                let size = d.map(|n| (n / 8 + rng.below(n / 4 + 1)) as i32);
                let lo = [0, 1, 2].map(|k| rng.below(d[k] - size[k] as usize + 1) as i32);
                (lo, [0, 1, 2].map(|k| lo[k] + size[k]))
            })
            .collect()
    }

    fn count_input(&self, scene: &SceneGrid, origin: [i32; 3]) -> usize {
        let d = self.config.dims;
        let tau = scene.truncation;
        let mut n = 0;
        for x in 0..d[0] as i32 {
            for y in 0..d[1] as i32 {
                for z in 0..d[2] as i32 {
                    let v = [origin[0] + x, origin[1] + y, origin[2] + z];
                    if scene.input(v).is_some_and(|s| s.abs() < tau) {
                        n += 1;
                    }
                }
            }
        }
        n
    }

    /// The batch of the given crops (`(scene index, origin)`), e.g. a fixed validation set.
    pub fn collate(&self, crops: &[(usize, [i32; 3])], holes: &[Vec<([i32; 3], [i32; 3])>]) -> Batch {
        let d = self.config.dims;
        let cells = d[0] * d[1] * d[2];
        let b = crops.len();
        let mut level0 =
            LevelTargets { dims: d, occ: vec![0; b * cells], sdf: vec![0.0; b * cells], weight: vec![1.0; b * cells] };
        let (mut input_coords, mut input_sdf) = (Vec::new(), Vec::new());
        let cfg = &self.config;
        let stride = 1usize << (cfg.levels - 1);
        let mut free_space = Vec::with_capacity(b);
        let mut states = vec![KnownState::Unobserved; cells];
        for (bi, &(s, origin)) in crops.iter().enumerate() {
            let scene = &self.scenes[s];
            let tau = scene.truncation;
            let cut = holes.get(bi).map(Vec::as_slice).unwrap_or(&[]);
            for x in 0..d[0] as i32 {
                for y in 0..d[1] as i32 {
                    for z in 0..d[2] as i32 {
                        let v = [origin[0] + x, origin[1] + y, origin[2] + z];
                        let cell = ((bi * d[0] + x as usize) * d[1] + y as usize) * d[2] + z as usize;
                        let target = scene.target(v);
                        let input = match cfg.supervision {
                            Supervision::CropHoles => {
                                let inside =
                                    cut.iter().any(|(lo, hi)| (0..3).all(|k| [x, y, z][k] >= lo[k] && [x, y, z][k] < hi[k]));
                                if inside { None } else { target }
                            }
                            _ => scene.input(v),
                        };
                        let in_input = input.is_some_and(|s| s.abs() < tau);
                        states[cell - bi * cells] = input.map_or(KnownState::Unobserved, KnownState::from_sdf);
                        if let Some(s) = input.filter(|_| in_input) {
                            input_coords.push(Coord::new(bi as u32, x, y, z));
                            input_sdf.push(s);
                        }
                        let (occ, sdf) = match cfg.supervision {
                            Supervision::GroundTruth => match scene.ground_truth(v) {
                                Some(g) => {
                                    let g = g.clamp(-tau, tau);
                                    (i8::from(g.abs() < tau), g)
                                }
                                None => (-1, -tau),
                            },
                            Supervision::NoMasking => match target {
                                Some(t) => (i8::from(t.abs() < tau), t.clamp(-tau, tau)),
                                None => (0, -tau),
                            },
                            Supervision::SelfSupervised | Supervision::CropHoles => match target {
                                Some(t) if t >= -1.0 => (i8::from(t.abs() < tau), t.clamp(-tau, tau)),
                                _ => (-1, -tau),
                            },
                        };
                        level0.occ[cell] = occ;
                        level0.sdf[cell] = sdf;
                        let missing = match cfg.missing_rule {
                            MissingRule::TargetSurfaceNotInInput => occ == 1 && !in_input,
                            MissingRule::NotInInput => !in_input,
                        };
                        level0.weight[cell] = if missing { cfg.missing_weight } else { 1.0 };
                    }
                }
            }
            free_space.push(FreeSpaceGrid::from_states(d, stride, |v| {
                states[(v[0] as usize * d[1] + v[1] as usize) * d[2] + v[2] as usize]
            }));
        }
        let mut levels = vec![level0];
        for _ in 1..cfg.levels {
            let next = pool(levels.last().expect("level 0 exists"), b);
            levels.push(next);
        }
        let origins = crops.iter().map(|&(s, o)| (self.scenes[s].name.clone(), o)).collect();
        Batch { size: b, dims: d, input_coords, input_sdf, levels, origins, unobserved_weight: cfg.unobserved_weight, free_space }
    }
}

/// 2×2×2 pooling: occupancy max, distance mean of known children, weight max.
fn pool(fine: &LevelTargets, batch: usize) -> LevelTargets {
    let f = fine.dims;
    let c = f.map(|n| n / 2);
    let cells = c[0] * c[1] * c[2];
    let mut out =
        LevelTargets { dims: c, occ: vec![-1; batch * cells], sdf: vec![0.0; batch * cells], weight: vec![1.0; batch * cells] };
    for b in 0..batch {
        for x in 0..c[0] {
            for y in 0..c[1] {
                for z in 0..c[2] {
                    let (mut occ, mut sum, mut n, mut w, mut unknown_sdf) = (-1i8, 0.0f32, 0u32, 0.0f32, 0.0f32);
                    for o in 0..8 {
                        let (cx, cy, cz) = (2 * x + (o & 1), 2 * y + ((o >> 1) & 1), 2 * z + (o >> 2));
                        let i = ((b * f[0] + cx) * f[1] + cy) * f[2] + cz;
                        occ = occ.max(fine.occ[i]);
                        w = w.max(fine.weight[i]);
                        if fine.occ[i] >= 0 {
                            sum += fine.sdf[i];
                            n += 1;
                        } else {
                            unknown_sdf = fine.sdf[i];
                        }
                    }
                    let i = ((b * c[0] + x) * c[1] + y) * c[2] + z;
                    out.occ[i] = occ;
                    out.sdf[i] = if n > 0 { sum / n as f32 } else { unknown_sdf };
                    out.weight[i] = w;
                }
            }
        }
    }
    out
}
