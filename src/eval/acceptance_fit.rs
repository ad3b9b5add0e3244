//! `sgnn calibrate --acceptance`: fitting the bundle's calibrated acceptance
//! ([`sgnn_runtime::bundle::AcceptanceModel`]) against ground truth on validation rooms, and the
//! measures of a confidence (AUROC, ECE) that `sgnn eval` reports.
//!
//! A sample is a voxel the network completed near its predicted surface (`|sdf| ≤ 1`) where the
//! input saw nothing; it is real surface (label 1) if the ground truth's surface lies within
//! [`LABEL_VOXELS`] of it (`|gt sdf| ≤ 2` voxels: the 8 cm at 4 cm voxels that the invention
//! metrics call invented beyond).

use std::collections::BTreeMap;

use sgnn_runtime::bundle::{
    ACCEPTANCE_FEATURES, ACCEPTANCE_VERSION, AcceptStats, AcceptanceModel, Bundle, CompletedVoxels, Completion, CompletionRule,
    FEATURES, accept, annotate_blended_with, blend_completion, complete_parts, occupancy_probabilities,
};
use sgnn_runtime::fusion::TsdfVolume;
use sgnn_runtime::mesh::{TriMesh, TriangleDistance, marching_cubes};

use super::{EvalError, SceneData};
use indicatif::ProgressBar;
use std::path::PathBuf;

/// A completed voxel is real if the GT surface lies within this many voxels of it.
pub const LABEL_VOXELS: f32 = 2.0;

/// Ridge penalty on the standardised weights, per sample.
const RIDGE: f64 = 1e-4;

/// Labelled completed voxels.
#[derive(Clone, Debug, Default)]
pub struct AcceptanceData {
    /// Features ([`ACCEPTANCE_FEATURES`]).
    pub features: Vec<[f32; FEATURES]>,
    /// Real surface?
    pub labels: Vec<bool>,
}

impl AcceptanceData {
    /// Appends `other`.
    pub fn extend(&mut self, other: AcceptanceData) {
        self.features.extend(other.features);
        self.labels.extend(other.labels);
    }

    /// The network's own occupancy probability of each sample (the sigmoid of its logit feature).
    pub fn raw_probabilities(&self) -> Vec<f32> {
        self.features.iter().map(|f| 1.0 / (1.0 + (-f[0]).exp())).collect()
    }
}

/// The labelled near-surface completed voxels of `completed` against the ground truth `gt`.
pub fn label(completed: &CompletedVoxels, gt: &TsdfVolume) -> AcceptanceData {
    let mut out = AcceptanceData::default();
    for ((v, s), f) in completed.voxels.iter().zip(&completed.sdf).zip(&completed.features) {
        if s.abs() > 1.0 {
            continue;
        }
        out.features.push(*f);
        out.labels.push(is_real(gt, *v));
    }
    out
}

/// A completed voxel's label: the GT surface lies within [`LABEL_VOXELS`] of it.
fn is_real(gt: &TsdfVolume, v: [i32; 3]) -> bool {
    gt.sdf(v).is_some_and(|g| g.abs() <= LABEL_VOXELS)
}

/// The labelled samples of one synthetic scene, completed by `bundle` under `rule` (`None`: all
/// the network predicts, as `--min-precision` runs it).
pub fn scene_samples(bundle: &Bundle, scene: &SceneData, rule: Option<&CompletionRule>) -> Result<AcceptanceData, EvalError> {
    let err = |what: String| EvalError::Scene { path: scene.dir.clone(), what };
    let gt = scene.gt.as_ref().ok_or_else(|| err("no gt.tsdf: the acceptance is fitted on synthetic scenes".into()))?;
    let done = complete_parts(bundle, &scene.input, None, rule).map_err(|e| err(e.to_string()))?.completion;
    let completed = CompletedVoxels::of(&done, &scene.input, &bundle.budget).map_err(|e| err(e.to_string()))?;
    Ok(label(&completed, gt))
}

/// Fits a logistic model to `data` by Newton's method on standardised features with a small
/// ridge penalty; `None` if there are no samples of one of the classes.
#[allow(clippy::needless_range_loop)] // matrix indices read as the algebra does
pub fn fit(data: &AcceptanceData, source: BTreeMap<String, serde_json::Value>) -> Option<AcceptanceModel> {
    let n = data.labels.len();
    let positives = data.labels.iter().filter(|&&l| l).count();
    if positives == 0 || positives == n {
        return None;
    }
    // Standardise: x' = (x − μ) / σ (σ = 1 for a constant feature).
    let mut mu = [0f64; FEATURES];
    let mut sd = [0f64; FEATURES];
    for f in &data.features {
        for k in 0..FEATURES {
            mu[k] += f64::from(f[k]);
        }
    }
    mu.iter_mut().for_each(|m| *m /= n as f64);
    for f in &data.features {
        for k in 0..FEATURES {
            sd[k] += (f64::from(f[k]) - mu[k]).powi(2);
        }
    }
    sd.iter_mut().for_each(|s| *s = (*s / n as f64).sqrt().max(1e-6));
    const D: usize = FEATURES + 1;
    let row = |f: &[f32; FEATURES]| {
        let mut x = [1f64; D];
        for k in 0..FEATURES {
            x[k] = (f64::from(f[k]) - mu[k]) / sd[k];
        }
        x
    };
    let mut w = [0f64; D];
    // The intercept starts at the base rate's logit.
    let rate = positives as f64 / n as f64;
    w[FEATURES] = (rate / (1.0 - rate)).ln();
    let lambda = RIDGE * n as f64;
    for _ in 0..50 {
        let mut grad = [0f64; D];
        let mut hess = [[0f64; D]; D];
        for (f, &y) in data.features.iter().zip(&data.labels) {
            let x = row(f);
            let z: f64 = x.iter().zip(&w).map(|(a, b)| a * b).sum();
            let p = 1.0 / (1.0 + (-z).exp());
            let r = p - if y { 1.0 } else { 0.0 };
            let h = (p * (1.0 - p)).max(1e-9);
            for a in 0..D {
                grad[a] += r * x[a];
                for b in a..D {
                    hess[a][b] += h * x[a] * x[b];
                }
            }
        }
        for a in 0..D {
            for b in 0..a {
                hess[a][b] = hess[b][a];
            }
        }
        // The penalty leaves the intercept free.
        for a in 0..FEATURES {
            grad[a] += lambda * w[a];
            hess[a][a] += lambda;
        }
        let step = solve(hess, grad)?;
        let mut largest = 0f64;
        for a in 0..D {
            w[a] -= step[a];
            largest = largest.max(step[a].abs());
        }
        if largest < 1e-7 {
            break;
        }
    }
    // Back to raw features: w·x' + b = Σ (w_k / σ_k) x_k + (b − Σ w_k μ_k / σ_k).
    let weights: Vec<f32> = (0..FEATURES).map(|k| (w[k] / sd[k]) as f32).collect();
    let bias = (w[FEATURES] - (0..FEATURES).map(|k| w[k] * mu[k] / sd[k]).sum::<f64>()) as f32;
    if !weights.iter().chain([&bias]).all(|x| x.is_finite()) {
        return None;
    }
    Some(AcceptanceModel {
        version: ACCEPTANCE_VERSION,
        features: ACCEPTANCE_FEATURES.iter().map(|s| s.to_string()).collect(),
        weights,
        bias,
        source,
    })
}

/// Solves `a · x = b` by Gaussian elimination with partial pivoting; `None` if singular.
#[allow(clippy::needless_range_loop)] // matrix indices read as the algebra does
fn solve<const D: usize>(mut a: [[f64; D]; D], mut b: [f64; D]) -> Option<[f64; D]> {
    for c in 0..D {
        let p = (c..D).max_by(|&i, &j| a[i][c].abs().total_cmp(&a[j][c].abs()))?;
        if a[p][c].abs() < 1e-12 {
            return None;
        }
        a.swap(c, p);
        b.swap(c, p);
        for r in c + 1..D {
            let f = a[r][c] / a[c][c];
            for k in c..D {
                a[r][k] -= f * a[c][k];
            }
            b[r] -= f * b[c];
        }
    }
    let mut x = [0f64; D];
    for c in (0..D).rev() {
        let s: f64 = (c + 1..D).map(|k| a[c][k] * x[k]).sum();
        x[c] = (b[c] - s) / a[c][c];
    }
    Some(x)
}

/// The area under the ROC curve of `scores` for `labels` (ties count half); `None` without
/// both classes.
pub fn auroc(scores: &[f32], labels: &[bool]) -> Option<f64> {
    let mut order: Vec<usize> = (0..scores.len()).collect();
    order.sort_unstable_by(|&a, &b| scores[a].total_cmp(&scores[b]));
    let positives = labels.iter().filter(|&&l| l).count() as f64;
    let negatives = labels.len() as f64 - positives;
    if positives == 0.0 || negatives == 0.0 {
        return None;
    }
    // Mann–Whitney U over mid-ranks.
    let (mut rank_sum, mut i) = (0f64, 0usize);
    while i < order.len() {
        let mut j = i;
        while j + 1 < order.len() && scores[order[j + 1]] == scores[order[i]] {
            j += 1;
        }
        let mid = (i + j) as f64 / 2.0 + 1.0;
        rank_sum += (i..=j).filter(|&k| labels[order[k]]).count() as f64 * mid;
        i = j + 1;
    }
    Some((rank_sum - positives * (positives + 1.0) / 2.0) / (positives * negatives))
}

/// Expected calibration error over `bins` equal-width probability bins; `None` if empty.
pub fn ece(probabilities: &[f32], labels: &[bool], bins: usize) -> Option<f64> {
    if probabilities.is_empty() || bins == 0 {
        return None;
    }
    let mut count = vec![0f64; bins];
    let mut conf = vec![0f64; bins];
    let mut hits = vec![0f64; bins];
    for (&p, &l) in probabilities.iter().zip(labels) {
        let b = ((p.clamp(0.0, 1.0) * bins as f32) as usize).min(bins - 1);
        count[b] += 1.0;
        conf[b] += f64::from(p);
        hits[b] += if l { 1.0 } else { 0.0 };
    }
    let n = probabilities.len() as f64;
    Some((0..bins).filter(|&b| count[b] > 0.0).map(|b| (conf[b] - hits[b]).abs() / n).sum())
}

/// How well a confidence ranks and is calibrated on labelled completed voxels.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ConfidenceMetrics {
    /// Samples.
    pub samples: usize,
    /// Share that is real surface.
    pub real_share: f64,
    /// Mean confidence.
    pub mean: f64,
    /// AUROC (`None` without both classes).
    pub auroc: Option<f64>,
    /// ECE over 10 bins.
    pub ece: Option<f64>,
}

impl ConfidenceMetrics {
    /// The metrics of `probabilities` for `labels`.
    pub fn of(probabilities: &[f32], labels: &[bool]) -> ConfidenceMetrics {
        let n = labels.len();
        let real = labels.iter().filter(|&&l| l).count();
        ConfidenceMetrics {
            samples: n,
            real_share: if n > 0 { real as f64 / n as f64 } else { 0.0 },
            mean: if n > 0 { probabilities.iter().map(|&p| f64::from(p)).sum::<f64>() / n as f64 } else { 0.0 },
            auroc: auroc(probabilities, labels),
            ece: ece(probabilities, labels, 10),
        }
    }
}

/// A fitted acceptance and how it ranks and calibrates the samples it was fitted on, and
/// 2-fold cross-validated (fitted on every other scene, scored on the rest, and back).
#[derive(Clone, Debug, serde::Serialize)]
pub struct FittedAcceptance {
    /// The model (its `source` holds these figures too).
    pub model: AcceptanceModel,
    /// The completions its samples came from: `unpruned`, then each rule.
    pub completions: Vec<String>,
    /// The network's own probability on all the samples.
    pub raw: ConfidenceMetrics,
    /// The fitted model on the samples it was fitted on.
    pub calibrated: ConfidenceMetrics,
    /// 2-fold cross-validated by scene, scored on each completion's samples: (fitted on, scored
    /// on, metrics), for the model fitted on every completion and, with rules, on the unpruned
    /// one alone (empty for one scene).
    pub cross_validated: Vec<(String, String, ConfidenceMetrics)>,
    /// Samples per scene.
    pub scenes: Vec<(String, usize)>,
}

impl FittedAcceptance {
    /// The report table (Markdown).
    pub fn table(&self) -> String {
        let row = |name: &str, m: &ConfidenceMetrics| {
            let c = |v: Option<f64>| v.map_or("–".into(), |x| format!("{x:.3}"));
            format!(
                "| {name} | {} | {:.1} % | {:.3} | {} | {} |\n",
                m.samples,
                100.0 * m.real_share,
                m.mean,
                c(m.auroc),
                c(m.ece)
            )
        };
        let mut t = format!(
            "Completed voxels near the predicted surface where the input saw nothing (of the completions: {}), real if the \
             GT surface lies within {LABEL_VOXELS} voxels.\n\n| confidence | voxels | real | mean | AUROC | ECE |\n\
             |---|---|---|---|---|---|\n",
            self.completions.join(", ")
        );
        t.push_str(&row("network occupancy probability", &self.raw));
        t.push_str(&row("acceptance (fitted on these)", &self.calibrated));
        for (fitted, scored, m) in &self.cross_validated {
            t.push_str(&row(&format!("2-fold by scene: fitted on {fitted}, scored on {scored}").replace('|', "\\|"), m));
        }
        t.push_str("\n| feature | weight |\n|---|---|\n");
        for (f, w) in self.model.features.iter().zip(&self.model.weights) {
            t.push_str(&format!("| {f} | {w:.4} |\n"));
        }
        t.push_str(&format!("| (bias) | {:.4} |\n", self.model.bias));
        t
    }
}

/// The samples of `sources` (indices into each scene's list) of the scenes of one parity.
fn gather(per_scene: &[Vec<AcceptanceData>], sources: &[usize], parity: Option<usize>) -> AcceptanceData {
    let mut d = AcceptanceData::default();
    for (i, scene) in per_scene.iter().enumerate() {
        if parity.is_none_or(|p| i % 2 == p) {
            for &k in sources {
                d.extend(scene[k].clone());
            }
        }
    }
    d
}

/// Fits the acceptance on the synthetic scenes `dirs`, on the voxels of the network's unpruned
/// completion (what `--min-precision` runs) and of its completion under each of `rules` (what
/// `_CONFIDENCE` then rates); `source` goes into the model's provenance.
pub fn fit_on_scenes(
    bundle: &Bundle,
    dirs: &[PathBuf],
    rules: &[CompletionRule],
    source: serde_json::Value,
    bar: &ProgressBar,
) -> Result<FittedAcceptance, EvalError> {
    let mut per_scene: Vec<Vec<AcceptanceData>> = Vec::with_capacity(dirs.len());
    let mut names = Vec::with_capacity(dirs.len());
    for d in dirs {
        let name = d.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
        bar.set_message(name.clone());
        let scene = SceneData::load(d)?;
        let mut sources = vec![scene_samples(bundle, &scene, None)?];
        for r in rules {
            sources.push(scene_samples(bundle, &scene, Some(r))?);
        }
        per_scene.push(sources);
        names.push(name);
        bar.inc(1);
    }
    let completions: Vec<String> = std::iter::once("unpruned".to_string()).chain(rules.iter().map(|r| r.to_string())).collect();
    let every: Vec<usize> = (0..completions.len()).collect();
    let all = gather(&per_scene, &every, None);
    let nothing = |what: &str| EvalError::Scene { path: dirs.first().cloned().unwrap_or_default(), what: what.into() };
    let mut model =
        fit(&all, BTreeMap::new()).ok_or_else(|| nothing("the completed voxels are all real or all invented: nothing to fit"))?;
    let calibrated = ConfidenceMetrics::of(&all.features.iter().map(|f| model.probability(f)).collect::<Vec<_>>(), &all.labels);
    let raw = ConfidenceMetrics::of(&all.raw_probabilities(), &all.labels);
    // 2-fold by scene: fitted on the even-indexed scenes, scored on the odd-indexed ones, and back.
    let mut cross_validated = Vec::new();
    if per_scene.len() >= 2 {
        let mut fitted_on: Vec<(String, Vec<usize>)> = vec![("every completion".into(), every.clone())];
        if !rules.is_empty() {
            fitted_on.push(("the unpruned one".into(), vec![0]));
        }
        for (label, train) in &fitted_on {
            let models = [
                fit(&gather(&per_scene, train, Some(0)), BTreeMap::new()),
                fit(&gather(&per_scene, train, Some(1)), BTreeMap::new()),
            ];
            let [Some(m0), Some(m1)] = models else { continue };
            for (k, scored) in completions.iter().enumerate() {
                let (mut p, mut l) = (Vec::new(), Vec::new());
                for (m, parity) in [(&m0, 1), (&m1, 0)] {
                    let test = gather(&per_scene, &[k], Some(parity));
                    p.extend(test.features.iter().map(|f| m.probability(f)));
                    l.extend(test.labels);
                }
                cross_validated.push((label.clone(), scored.clone(), ConfidenceMetrics::of(&p, &l)));
            }
        }
    }
    model.source.insert("fitted_on".into(), source);
    model.source.insert("completions".into(), serde_json::json!(completions));
    model.source.insert("label".into(), serde_json::json!(format!("GT surface within {LABEL_VOXELS} voxels")));
    model.source.insert("in_sample".into(), serde_json::to_value(calibrated).unwrap_or_default());
    model.source.insert("cross_validated".into(), serde_json::to_value(&cross_validated).unwrap_or_default());
    let scenes = names.into_iter().zip(per_scene.iter().map(|s| s.iter().map(|d| d.labels.len()).sum())).collect();
    Ok(FittedAcceptance { model, completions, raw, calibrated, cross_validated, scenes })
}

/// A completion's confidence against the GT: the network's own probability and the bundle's
/// calibrated acceptance (if it has one) over the same completed voxels.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ConfidenceCheck {
    /// The network's occupancy probability.
    pub raw: ConfidenceMetrics,
    /// The calibrated acceptance.
    pub calibrated: Option<ConfidenceMetrics>,
    /// For a completion kept by `--min-precision`: what it kept.
    pub accepted: Option<AcceptStats>,
    /// Over the completed vertices of the blended mesh `complete` writes (`_OBSERVED` = 0; real:
    /// within [`LABEL_VOXELS`] of the GT mesh): the `_CONFIDENCE` without and with the
    /// acceptance. Absent in summaries written before it existed.
    #[serde(default)]
    pub vertices: Option<VertexConfidence>,
}

/// [`ConfidenceCheck::vertices`].
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct VertexConfidence {
    /// The network's occupancy probability (`_CONFIDENCE` of a bundle without an acceptance).
    pub raw: ConfidenceMetrics,
    /// The calibrated acceptance (`_CONFIDENCE` of a bundle with one).
    pub calibrated: Option<ConfidenceMetrics>,
}

/// The `_CONFIDENCE` of the completed vertices of `done` blended into `input` (as `complete`
/// writes it at the model's voxel size), against the GT mesh `gt_mesh`; `completed` holds the
/// completed voxels' features.
fn vertex_confidence(
    done: &Completion,
    completed: &CompletedVoxels,
    input: &TsdfVolume,
    gt_mesh: &TriMesh,
    bundle: &Bundle,
) -> Result<VertexConfidence, String> {
    let mut blended = input.clone();
    let stats = blend_completion(&mut blended, &done.volume, input).map_err(|e| e.to_string())?;
    let mesh = marching_cubes(&blended).map_err(|e| e.to_string())?;
    let vs = input.grid().voxel_size;
    let near_gt = TriangleDistance::new(gt_mesh, vs);
    let max = f64::from(3.0 * LABEL_VOXELS * vs);
    let network = occupancy_probabilities(done);
    let score = |prob: &dyn Fn([i32; 3]) -> Option<f32>| {
        let mut m = mesh.clone();
        annotate_blended_with(&mut m, done, &blended, &stats, prob);
        let get = |name: &str| m.scalars.iter().find(|(n, _)| n == name).map(|(_, v)| v.clone()).unwrap_or_default();
        let (confidence, observed) = (get("CONFIDENCE"), get("OBSERVED"));
        let (mut p, mut l) = (Vec::new(), Vec::new());
        for ((pos, c), o) in m.positions.iter().zip(&confidence).zip(&observed) {
            if *o < 0.5 {
                p.push(*c);
                l.push(near_gt.nearest(*pos, max) <= f64::from(LABEL_VOXELS * vs));
            }
        }
        ConfidenceMetrics::of(&p, &l)
    };
    let calibrated = bundle.manifest.acceptance.as_ref().map(|model| {
        let map = completed.probability_map(&completed.probabilities(model));
        score(&|v| map.get(&v).copied().or_else(|| network(v)))
    });
    Ok(VertexConfidence { raw: score(&network), calibrated })
}

/// [`ConfidenceCheck`] of the voxels `done` completed where `input` saw nothing (`completed`,
/// their features), against the GT volume `gt` and, if given, the GT mesh (the vertices).
pub fn score_confidence(
    done: &Completion,
    completed: &CompletedVoxels,
    input: &TsdfVolume,
    (gt, gt_mesh): (&TsdfVolume, Option<&TriMesh>),
    bundle: &Bundle,
) -> Result<ConfidenceCheck, String> {
    let data = label(completed, gt);
    let calibrated = bundle.manifest.acceptance.as_ref().map(|m| {
        let p: Vec<f32> = data.features.iter().map(|f| m.probability(f)).collect();
        ConfidenceMetrics::of(&p, &data.labels)
    });
    Ok(ConfidenceCheck {
        raw: ConfidenceMetrics::of(&data.raw_probabilities(), &data.labels),
        calibrated,
        accepted: None,
        vertices: gt_mesh.map(|m| vertex_confidence(done, completed, input, m, bundle)).transpose()?,
    })
}

/// What `complete --min-precision p` keeps of the unpruned completion `done` (`completed`, its
/// completed voxels' features), and, with a ground truth, the confidence of the kept
/// near-surface voxels against it (its `calibrated.real_share` is the precision reached,
/// `calibrated.mean` the one expected).
pub fn keep_min_precision(
    done: &Completion,
    completed: &CompletedVoxels,
    gt: Option<&TsdfVolume>,
    bundle: &Bundle,
    p: f32,
) -> Result<(TsdfVolume, Option<ConfidenceCheck>), String> {
    let model = bundle
        .manifest
        .acceptance
        .as_ref()
        .ok_or("the bundle has no calibrated acceptance (`sgnn calibrate --acceptance --apply` fits one)")?;
    let probabilities = completed.probabilities(model);
    let (kept, stats) = accept(done, completed, &probabilities, p).map_err(|e| e.to_string())?;
    let check = gt.map(|gt| {
        let mut data = AcceptanceData::default();
        let mut cal = Vec::new();
        for (i, (v, s)) in completed.voxels.iter().zip(&completed.sdf).enumerate() {
            if s.abs() <= 1.0 && stats.near_surface_kept > 0 && probabilities[i] >= stats.threshold {
                data.features.push(completed.features[i]);
                data.labels.push(is_real(gt, *v));
                cal.push(probabilities[i]);
            }
        }
        ConfidenceCheck {
            raw: ConfidenceMetrics::of(&data.raw_probabilities(), &data.labels),
            calibrated: Some(ConfidenceMetrics::of(&cal, &data.labels)),
            accepted: Some(stats),
            vertices: None,
        }
    });
    Ok((kept, check))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn auroc_and_ece_against_hand_counts() {
        // Scores 0.1 0.4 0.35 0.8 with labels 0 0 1 1: 3 of the 4 positive-negative pairs are ordered.
        let s = [0.1, 0.4, 0.35, 0.8];
        let l = [false, false, true, true];
        assert!((auroc(&s, &l).expect("auroc") - 0.75).abs() < 1e-12);
        assert!((auroc(&[0.5; 4], &l).expect("ties") - 0.5).abs() < 1e-12);
        assert!(auroc(&s, &[true; 4]).is_none());
        // Bins of 0.5: [0.1 (0), 0.4 (0), 0.35 (1)] → |0.85 − 1| / 4; [0.8 (1)] → |0.8 − 1| / 4.
        let e = ece(&s, &l, 2).expect("ece");
        assert!((e - (0.15 + 0.2) / 4.0).abs() < 1e-6, "{e}");
    }

    #[test]
    fn the_fit_recovers_a_logistic_model() {
        // Labels drawn from p = σ(2·x0 − 1) with x0 on a grid; the other features constant.
        let mut data = AcceptanceData::default();
        let mut rng = 12345u64;
        for i in 0..20000 {
            let x = (i % 200) as f32 / 50.0 - 2.0;
            let p = 1.0 / (1.0 + (-(2.0 * x - 1.0)).exp());
            rng = rng.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            let u = (rng >> 11) as f32 / (1u64 << 53) as f32;
            let mut f = [0.5f32; FEATURES];
            f[0] = x;
            data.features.push(f);
            data.labels.push(u < p);
        }
        let m = fit(&data, BTreeMap::new()).expect("fit");
        m.check().expect("a valid model");
        assert!((m.weights[0] - 2.0).abs() < 0.15, "{:?}", m.weights);
        let p = m.probability(&{
            let mut f = [0.5f32; FEATURES];
            f[0] = 0.5;
            f
        });
        assert!((p - 0.5).abs() < 0.03, "{p}");
    }
}
