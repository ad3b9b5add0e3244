//! SG-NN's losses: per level binary cross-entropy on occupancy and ℓ1 on log-transformed
//! distances, the final ℓ1 on the surface prediction, all masked where the target is unobserved
//! (or, with a soft mask, trained towards empty there at a small weight) and weighted for missing
//! geometry (`../shared/reference/sgnn-reference.md` §5).

use burn::tensor::{Device, Tensor, TensorData};
use sgnn_runtime::sparse::CoordSet;

use crate::data::{Batch, LevelTargets};
use crate::model::SgnnOutput;

/// The loss terms of one batch (scalars as `f32`, the total as a differentiable tensor).
#[derive(Clone, Debug)]
pub struct Losses {
    /// `Σ_h w_h (BCE_h + L1_h) + w_s · L1_surface`.
    pub total: Tensor<1>,
    /// Occupancy BCE per level that ran (level 0 first).
    pub bce: Vec<f32>,
    /// Distance ℓ1 (log-transformed) per level that ran.
    pub l1: Vec<f32>,
    /// Final surface ℓ1, if the surface prediction ran.
    pub surface: Option<f32>,
    /// Occupancy IoU per level that ran (predicted occupied vs target occupied, known voxels).
    pub iou: Vec<f32>,
}

/// `sign(x) · ln(1 + |x|)` (3D-EPN's log transform).
pub fn log_transform(x: Tensor<2>) -> Tensor<2> {
    x.clone().sign() * (x.abs() + 1.0).log()
}

/// Per-element binary cross-entropy with logits, numerically stable.
pub fn bce_with_logits(x: Tensor<2>, t: Tensor<2>) -> Tensor<2> {
    x.clone().clamp_min(0.0) - x.clone() * t + (x.abs().neg().exp() + 1.0).log()
}

fn column(v: Vec<f32>, device: &Device) -> Tensor<2> {
    let n = v.len();
    Tensor::<2>::from_data(TensorData::new(v, [n, 1]), device)
}

fn scalar(t: &Tensor<1>) -> f32 {
    t.clone().into_data().convert::<f32>().as_slice::<f32>().ok().and_then(|s| s.first().copied()).unwrap_or(f32::NAN)
}

/// Targets gathered at the candidates of one level.
struct Gathered {
    occ: Vec<f32>,
    mask: Vec<f32>,
    weight: Vec<f32>,
    sdf: Vec<f32>,
    /// Observed in the target (the soft mask's cells are supervised but not observed).
    observed: Vec<bool>,
    known: f32,
}

fn gather(set: Option<&CoordSet>, t: &LevelTargets, unobserved_weight: f32) -> Gathered {
    let n = set.map_or(t.occ.len(), CoordSet::len);
    let mut g = Gathered {
        occ: vec![0.0; n],
        mask: vec![0.0; n],
        weight: vec![0.0; n],
        sdf: vec![0.0; n],
        observed: vec![false; n],
        known: 0.0,
    };
    for i in 0..n {
        let v = match set {
            Some(s) => t.at(s.coords()[i]),
            None => Some((t.occ[i], t.sdf[i], t.weight[i])),
        };
        if let Some(v) = v
            && let Some((occ, sdf, w)) = LevelTargets::supervised(v, unobserved_weight)
        {
            g.occ[i] = occ;
            g.mask[i] = 1.0;
            g.weight[i] = w;
            g.sdf[i] = sdf;
            g.observed[i] = v.0 >= 0;
            // A soft-masked cell counts as a fraction of an observed one, so a small weight is
            // close to the masked loss, not a masked loss scaled by the observed share.
            g.known += if g.observed[i] { 1.0 } else { w };
        }
    }
    g
}

/// IoU of `logit > 0` against target occupancy over observed voxels; target-occupied voxels
/// outside the candidates count as missed.
fn iou(logits: &[f32], g: &Gathered, target_total: usize) -> f32 {
    let (mut inter, mut pred) = (0usize, 0usize);
    for (i, &logit) in logits.iter().enumerate() {
        if g.observed[i] && logit > 0.0 {
            pred += 1;
            if g.occ[i] > 0.5 {
                inter += 1;
            }
        }
    }
    let union = pred + target_total - inter;
    if union == 0 { 1.0 } else { inter as f32 / union as f32 }
}

fn masked_mean(values: Tensor<2>, mask_weight: &Tensor<2>, count: f32) -> Tensor<1> {
    (values * mask_weight.clone()).sum() / count.max(1.0)
}

fn values(t: &Tensor<2>) -> Vec<f32> {
    t.clone().into_data().convert::<f32>().try_into_vec::<f32>().unwrap_or_default()
}

/// Computes the losses of `out` against `batch`'s targets with level weights `weights`
/// (`[w_0, …, w_{L−1}, w_surface]`); `sdf_terms = false` drops the distance terms
/// (occupancy-only ablation).
pub fn sgnn_losses(out: &SgnnOutput, batch: &Batch, weights: &[f32], sdf_terms: bool) -> Losses {
    let l = batch.levels.len();
    let device = out.dense.occ.device();
    let mut total = Tensor::<1>::zeros([1], &device);
    let mut losses = Losses { total: total.clone(), bce: Vec::new(), l1: Vec::new(), surface: None, iou: Vec::new() };
    let mut level_term = |logits: Tensor<2>, sdf: Tensor<2>, set: Option<&CoordSet>, targets: &LevelTargets, w: f32| {
        let g = gather(set, targets, batch.unobserved_weight);
        let target_total = targets.occ.iter().filter(|&&o| o == 1).count();
        let lv = values(&logits);
        let mw = column(g.mask.iter().zip(&g.weight).map(|(m, w)| m * w).collect(), &device);
        let bce = masked_mean(bce_with_logits(logits, column(g.occ.clone(), &device)), &mw, g.known);
        let l1 = masked_mean((log_transform(sdf) - log_transform(column(g.sdf.clone(), &device))).abs(), &mw, g.known);
        losses.bce.push(scalar(&bce));
        losses.l1.push(scalar(&l1));
        losses.iou.push(iou(&lv, &g, target_total));
        let term = if sdf_terms { bce + l1 } else { bce };
        term * w
    };
    let d = &out.dense;
    let n0 = d.occ.dims().iter().product::<usize>();
    total = total
        + level_term(d.occ.clone().reshape([n0, 1]), d.sdf.clone().reshape([n0, 1]), None, &batch.levels[l - 1], weights[0]);
    for (h, level) in out.levels.iter().enumerate().map(|(i, v)| (i + 1, v)) {
        let w = weights.get(h).copied().unwrap_or(0.0);
        total = total + level_term(level.occ.clone(), level.sdf.clone(), Some(&level.set), &batch.levels[l - 1 - h], w);
    }
    if let Some((set, sdf)) = &out.surface {
        let g = gather(Some(set), &batch.levels[0], batch.unobserved_weight);
        let mw = column(g.mask.iter().zip(&g.weight).map(|(m, w)| m * w).collect(), &device);
        let s = masked_mean((log_transform(sdf.clone()) - log_transform(column(g.sdf, &device))).abs(), &mw, g.known);
        losses.surface = Some(scalar(&s));
        total = total + s * weights.get(l).copied().unwrap_or(0.0);
    }
    losses.total = total;
    losses
}
