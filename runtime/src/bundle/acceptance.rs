//! Calibrated acceptance: per voxel the network completed where the input saw nothing, the
//! probability that it lies on real surface, from a logistic model over what the scan and the
//! network say about it, fitted against ground truth on validation rooms (`sgnn calibrate
//! --acceptance`) and stored in the bundle's manifest. It gives the completed surface a
//! `_CONFIDENCE` a user can rank by, and `complete --min-precision P` keeps the most probable
//! completion whose expected precision (the mean probability of what is kept) is at least `P`.
//!
//! # Features
//! For a predicted voxel `v` the input holds nothing at ([`ACCEPTANCE_FEATURES`], in order):
//! the network's finest occupancy logit (clamped to ±8); whether the rule tests `gap:4`,
//! `reach:0.5`, `reach:1.5` and `rise:1` pass ([`super::CompletionRule`]); how many steps through
//! unobserved predicted voxels (26-neighbours) it lies from an observed voxel (capped at 32),
//! as `steps / 16` and `ln(1 + steps) / ln 33`; the shares of seen free space and of unobserved
//! space in the 5³ box around it; its height above the scan's floor (the 2nd percentile of the
//! height of its near-surface voxels, metres, clamped to −1…3) and a floor indicator
//! `exp(−(height / 0.1 m)²)`; and `|sdf| / τ` of the prediction there.

use std::collections::BTreeMap;

use rustc_hash::FxHashMap;

use super::Completion;
use super::completion::occupancy_probabilities;
use super::completion_rule::{CompletionRuleError, RuleKind};
use super::line_sweep::{BoxGrid, FREE, UNOBSERVED, passes};
use crate::fusion::{BLOCK_VOXELS, TsdfVolume, VoxelValue, voxel_of};

/// The acceptance model format this runtime reads.
pub const ACCEPTANCE_VERSION: u32 = 1;

/// The features of [`AcceptanceModel`], in order (see the module documentation).
pub const ACCEPTANCE_FEATURES: [&str; 13] = [
    "logit",
    "gap4",
    "reach0.5",
    "reach1.5",
    "rise1",
    "steps",
    "log_steps",
    "free5",
    "unobserved5",
    "height",
    "near_floor",
    "abs_sdf",
    "logit_x_log_steps",
];

/// Features per voxel.
pub const FEATURES: usize = ACCEPTANCE_FEATURES.len();

/// Steps through unobserved predicted voxels counted at most.
const MAX_STEPS: u16 = 32;

/// Why the acceptance could not be computed or applied.
#[derive(Debug, thiserror::Error)]
pub enum AcceptanceError {
    /// The model in the manifest is not one this runtime can use.
    #[error("the manifest's acceptance model: {0}")]
    Model(String),
    /// The rule sweeps behind the features failed (budget).
    #[error(transparent)]
    Rule(#[from] CompletionRuleError),
    /// The expected precision asked for is not a probability.
    #[error("--min-precision must lie in (0, 1), got {0}")]
    Precision(f32),
    /// A voxel fell outside the coordinate range.
    #[error("{0}")]
    Range(String),
}

/// A logistic model `p = σ(w · f + b)` over [`ACCEPTANCE_FEATURES`] (`manifest.json`'s
/// `acceptance`).
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AcceptanceModel {
    /// [`ACCEPTANCE_VERSION`].
    pub version: u32,
    /// The feature names, which must be [`ACCEPTANCE_FEATURES`].
    pub features: Vec<String>,
    /// One weight per feature.
    pub weights: Vec<f32>,
    /// The intercept.
    pub bias: f32,
    /// What it was fitted on and how well it ranks and calibrates there; free-form.
    #[serde(default)]
    pub source: BTreeMap<String, serde_json::Value>,
}

impl AcceptanceModel {
    /// Checks the version, the feature list and that every number is finite.
    pub fn check(&self) -> Result<(), AcceptanceError> {
        if self.version != ACCEPTANCE_VERSION {
            return Err(AcceptanceError::Model(format!(
                "version {}, this runtime reads version {ACCEPTANCE_VERSION}",
                self.version
            )));
        }
        if self.features.iter().map(String::as_str).ne(ACCEPTANCE_FEATURES) {
            return Err(AcceptanceError::Model(format!(
                "features {:?}, this runtime computes {:?}",
                self.features, ACCEPTANCE_FEATURES
            )));
        }
        if self.weights.len() != FEATURES || !self.weights.iter().chain([&self.bias]).all(|w| w.is_finite()) {
            return Err(AcceptanceError::Model(format!("{} weights, expected {FEATURES} finite numbers", self.weights.len())));
        }
        Ok(())
    }

    /// The probability that a voxel with features `f` is real surface.
    pub fn probability(&self, f: &[f32; FEATURES]) -> f32 {
        let z: f32 = self.weights.iter().zip(f).map(|(w, x)| w * x).sum::<f32>() + self.bias;
        1.0 / (1.0 + (-z).exp())
    }
}

/// The voxels a completion predicted where its input holds nothing, with their features.
#[derive(Clone, Debug, Default)]
pub struct CompletedVoxels {
    /// Voxel indices on the input's grid.
    pub voxels: Vec<[i32; 3]>,
    /// Their predicted distances (voxel units).
    pub sdf: Vec<f32>,
    /// Their features ([`ACCEPTANCE_FEATURES`]).
    pub features: Vec<[f32; FEATURES]>,
}

impl CompletedVoxels {
    /// The features of every voxel of `done.volume` that `input` holds nothing at (see the
    /// module documentation); the rule sweeps run over the predicted voxels' bounding box,
    /// checked against `budget`.
    pub fn of(done: &Completion, input: &TsdfVolume, budget: &crate::MemoryBudget) -> Result<CompletedVoxels, AcceptanceError> {
        let prediction = &done.volume;
        let mut out = CompletedVoxels::default();
        for b in prediction.blocks() {
            for i in 0..BLOCK_VOXELS {
                let Some((sdf, _)) = b.sample(i) else { continue };
                let v = voxel_of(b.coord, i);
                if input.get(v) == VoxelValue::Unobserved {
                    out.voxels.push(v);
                    out.sdf.push(sdf);
                }
            }
        }
        if out.voxels.is_empty() {
            return Ok(out);
        }
        let vs = input.grid().voxel_size;
        let tau = prediction.truncation();
        let grid = BoxGrid::around(out.voxels.iter().copied());
        let tests: Vec<Vec<(RuleKind, f32)>> =
            [(RuleKind::Gap, 4.0), (RuleKind::Reach, 0.5), (RuleKind::Reach, 1.5), (RuleKind::Rise, 1.0)]
                .iter()
                .map(|&(k, m)| vec![(k, (m / vs).max(1.0))])
                .collect();
        grid.check_budget(budget, tests.len() + 1)?;
        let states = grid.states(input);
        let pass = passes(&tests, &states, &grid);
        let steps = steps_from_observed(&out.voxels, &states, &grid);
        let floor = floor_height(input);
        let prob = occupancy_probabilities(done);
        let hi = [0, 1, 2].map(|k| grid.lo[k] + grid.dims[k] as i32 - 1);
        out.features = out
            .voxels
            .iter()
            .zip(&out.sdf)
            .zip(&steps)
            .map(|((&v, &sdf), &s)| {
                let i = grid.index(v);
                let (mut free, mut unseen, mut n) = (0u32, 0u32, 0u32);
                for dz in -2..=2 {
                    for dy in -2..=2 {
                        for dx in -2..=2 {
                            let w = [v[0] + dx, v[1] + dy, v[2] + dz];
                            if (0..3).all(|k| w[k] >= grid.lo[k] && w[k] <= hi[k]) {
                                n += 1;
                                match states[grid.index(w)] {
                                    FREE => free += 1,
                                    UNOBSERVED => unseen += 1,
                                    _ => {}
                                }
                            }
                        }
                    }
                }
                let n = n.max(1) as f32;
                let p = prob(v).unwrap_or(0.0).clamp(3.4e-4, 1.0 - 3.4e-4);
                let logit = (p / (1.0 - p)).ln().clamp(-8.0, 8.0);
                let height = (v[2] as f32 * vs - floor).clamp(-1.0, 3.0);
                let log_steps = (1.0 + f32::from(s)).ln() / (1.0 + f32::from(MAX_STEPS)).ln();
                let flag = |t: usize| if pass[t][i] { 1.0 } else { 0.0 };
                [
                    logit,
                    flag(0),
                    flag(1),
                    flag(2),
                    flag(3),
                    f32::from(s) / 16.0,
                    log_steps,
                    free as f32 / n,
                    unseen as f32 / n,
                    height,
                    (-(height / 0.1).powi(2)).exp(),
                    sdf.abs() / tau,
                    logit * log_steps,
                ]
            })
            .collect();
        Ok(out)
    }

    /// Each voxel's probability under `model`.
    pub fn probabilities(&self, model: &AcceptanceModel) -> Vec<f32> {
        self.features.iter().map(|f| model.probability(f)).collect()
    }

    /// `probabilities` (one per voxel, in order) by voxel index.
    pub fn probability_map(&self, probabilities: &[f32]) -> FxHashMap<[i32; 3], f32> {
        self.voxels.iter().copied().zip(probabilities.iter().copied()).collect()
    }
}

/// Per voxel of `voxels` (all unobserved by the input), the fewest 26-neighbour steps through
/// `voxels` to one next to a voxel the input observed, capped at [`MAX_STEPS`].
fn steps_from_observed(voxels: &[[i32; 3]], states: &[u8], grid: &BoxGrid) -> Vec<u16> {
    let index: FxHashMap<[i32; 3], u32> = voxels.iter().enumerate().map(|(i, &v)| (v, i as u32)).collect();
    let hi = [0, 1, 2].map(|k| grid.lo[k] + grid.dims[k] as i32 - 1);
    let inside = |w: [i32; 3]| (0..3).all(|k| w[k] >= grid.lo[k] && w[k] <= hi[k]);
    let neighbours =
        |v: [i32; 3]| (0..27).filter(|&o| o != 13).map(move |o| [v[0] + o % 3 - 1, v[1] + (o / 3) % 3 - 1, v[2] + o / 9 - 1]);
    let mut steps = vec![MAX_STEPS; voxels.len()];
    let mut frontier: Vec<u32> = Vec::new();
    for (i, &v) in voxels.iter().enumerate() {
        // Outside the box counts as unobserved (the box holds every predicted voxel).
        if neighbours(v).any(|w| inside(w) && states[grid.index(w)] != UNOBSERVED) {
            steps[i] = 1;
            frontier.push(i as u32);
        }
    }
    let mut d = 1;
    while !frontier.is_empty() && d < MAX_STEPS {
        d += 1;
        let mut next = Vec::new();
        for &i in &frontier {
            for w in neighbours(voxels[i as usize]) {
                if let Some(&j) = index.get(&w)
                    && steps[j as usize] > d
                {
                    steps[j as usize] = d;
                    next.push(j);
                }
            }
        }
        frontier = next;
    }
    steps
}

/// The scan's floor height (metres in the grid's frame): the 2nd percentile of the heights of
/// its near-surface voxels (0 for a scan with none).
fn floor_height(input: &TsdfVolume) -> f32 {
    let mut z: Vec<i32> = Vec::new();
    for b in input.blocks() {
        for i in 0..BLOCK_VOXELS {
            if b.sample(i).is_some_and(|(s, _)| s.abs() <= 1.0) {
                z.push(voxel_of(b.coord, i)[2]);
            }
        }
    }
    if z.is_empty() {
        return 0.0;
    }
    z.sort_unstable();
    z[((z.len() - 1) as f64 * 0.02).round() as usize] as f32 * input.grid().voxel_size
}

/// What [`accept`] kept.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct AcceptStats {
    /// The expected precision asked for.
    pub min_precision: f32,
    /// The least probability kept (1 if nothing was).
    pub threshold: f32,
    /// Completed near-surface voxels (|sdf| ≤ 1) before and after.
    pub near_surface_candidates: usize,
    /// Of those, kept.
    pub near_surface_kept: usize,
    /// The mean probability of the kept near-surface voxels: the expected precision.
    pub expected_precision: f32,
    /// Completed voxels removed (the whole band).
    pub removed: usize,
}

/// The probability threshold that keeps the most near-surface voxels (`|sdf| ≤ 1`) whose mean
/// probability is at least `min_precision`, taking the most probable first.
pub fn precision_threshold(near_surface_probabilities: &[f32], min_precision: f32) -> (f32, usize, f32) {
    let mut p = near_surface_probabilities.to_vec();
    p.sort_unstable_by(|a, b| b.total_cmp(a));
    let (mut sum, mut best) = (0.0f64, 0usize);
    for (k, &q) in p.iter().enumerate() {
        sum += f64::from(q);
        if sum / (k + 1) as f64 >= f64::from(min_precision) {
            best = k + 1;
        }
    }
    let mean = if best > 0 { (p[..best].iter().map(|&q| f64::from(q)).sum::<f64>() / best as f64) as f32 } else { 0.0 };
    (if best > 0 { p[best - 1] } else { 1.0 }, best, mean)
}

/// `done.volume` with the completed voxels below the probability threshold of
/// [`precision_threshold`] removed (a removed voxel next to a kept completed voxel of the other
/// sign stays, so kept surfaces stay closed, as the rules do); every voxel the input holds stays.
pub fn accept(
    done: &Completion,
    completed: &CompletedVoxels,
    probabilities: &[f32],
    min_precision: f32,
) -> Result<(TsdfVolume, AcceptStats), AcceptanceError> {
    if !(min_precision > 0.0 && min_precision < 1.0) {
        return Err(AcceptanceError::Precision(min_precision));
    }
    let near: Vec<f32> = completed.sdf.iter().zip(probabilities).filter(|(s, _)| s.abs() <= 1.0).map(|(_, &p)| p).collect();
    let (threshold, kept_near, expected) = precision_threshold(&near, min_precision);
    let index: FxHashMap<[i32; 3], usize> = completed.voxels.iter().enumerate().map(|(i, &v)| (v, i)).collect();
    let keeps = |i: usize| kept_near > 0 && probabilities[i] >= threshold;
    let prediction = &done.volume;
    let mut out = TsdfVolume::new(*prediction.grid(), prediction.truncation());
    let mut removed = 0;
    for b in prediction.blocks() {
        for j in 0..BLOCK_VOXELS {
            let Some((sdf, weight)) = b.sample(j) else { continue };
            let v = voxel_of(b.coord, j);
            let keep = match index.get(&v) {
                None => true,
                Some(&i) if keeps(i) => true,
                Some(_) => (0..6).any(|n| {
                    let mut w = v;
                    w[n / 2] += if n % 2 == 0 { 1 } else { -1 };
                    index.get(&w).is_some_and(|&k| keeps(k) && (completed.sdf[k] > 0.0) != (sdf > 0.0))
                }),
            };
            if keep {
                out.set_fused(v, sdf, weight).map_err(|e| AcceptanceError::Range(e.to_string()))?;
            } else {
                removed += 1;
            }
        }
    }
    let stats = AcceptStats {
        min_precision,
        threshold,
        near_surface_candidates: near.len(),
        near_surface_kept: kept_near,
        expected_precision: expected,
        removed,
    };
    Ok((out, stats))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_threshold_keeps_the_largest_prefix_meeting_the_precision() {
        let p = [0.95, 0.9, 0.85, 0.6, 0.3, 0.99];
        // Sorted: .99 .95 .9 .85 .6 .3; running means .99 .97 .947 .9225 .858 .765.
        let (t, k, mean) = precision_threshold(&p, 0.9);
        assert_eq!((t, k), (0.85, 4));
        assert!((mean - 0.9225).abs() < 1e-6);
        assert_eq!(precision_threshold(&p, 0.995).1, 0);
        assert_eq!(precision_threshold(&p, 0.5).1, 6);
    }

    #[test]
    fn a_model_with_other_features_is_refused() {
        let mut m = AcceptanceModel {
            version: ACCEPTANCE_VERSION,
            features: ACCEPTANCE_FEATURES.iter().map(|s| s.to_string()).collect(),
            weights: vec![0.0; FEATURES],
            bias: 0.0,
            source: BTreeMap::new(),
        };
        m.check().expect("valid");
        assert!((m.probability(&[0.0; FEATURES]) - 0.5).abs() < 1e-6);
        m.features.swap(0, 1);
        assert!(m.check().expect_err("order").to_string().contains("features"));
        m.features.swap(0, 1);
        m.weights[3] = f32::NAN;
        assert!(m.check().is_err());
        m.weights[3] = 0.0;
        m.version = 2;
        assert!(m.check().expect_err("version").to_string().contains("version 2"));
    }
}
