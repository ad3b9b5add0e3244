//! `sgnn calibrate`: choosing a bundle's occupancy threshold on validation scenes.
//!
//! Training prunes at logit 0 (probability 0.5, as SG-NN). At inference the threshold is a free
//! choice that trades completion against hallucination: a higher one drops the low-confidence
//! geometry the masked loss never penalised (space no target observed), a lower one completes
//! more. The sweep runs the bundle through the runtime at each threshold on the same scenes and
//! keeps the one that scores best on an [`Objective`] — on validation scenes, never on the test
//! split that reports the numbers.

use std::path::PathBuf;

use indicatif::ProgressBar;
use sgnn_runtime::bundle::Bundle;

use super::{Completer, DistanceMetrics, EvalError, SceneData, SceneEval, SurfaceMetrics};

/// What the sweep maximises or minimises.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Objective {
    /// F-score at 1 voxel against the ground-truth surface (higher is better; synthetic scenes).
    FScore1,
    /// Chamfer-ℓ1 against the ground-truth surface (lower is better; synthetic scenes).
    Chamfer,
    /// ℓ1 against the target scan over the entire observed volume (lower is better; any scene,
    /// but blind to geometry the target never observed).
    TargetL1,
}

impl std::str::FromStr for Objective {
    type Err = String;

    fn from_str(s: &str) -> Result<Objective, String> {
        match s {
            "f-score1" => Ok(Objective::FScore1),
            "chamfer" => Ok(Objective::Chamfer),
            "target-l1" => Ok(Objective::TargetL1),
            _ => Err(format!("unknown objective {s:?}: one of f-score1, chamfer, target-l1")),
        }
    }
}

impl std::fmt::Display for Objective {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Objective::FScore1 => "f-score1 (F@1 vs the GT surface, higher is better)",
            Objective::Chamfer => "chamfer (Chamfer-ℓ1 vs the GT surface, lower is better)",
            Objective::TargetL1 => "target-l1 (ℓ1 vs the target, entire volume, lower is better)",
        })
    }
}

impl Objective {
    /// The objective's value for one threshold's means (`None` if the scenes cannot measure it).
    pub fn value(self, r: &ThresholdResult) -> Option<f64> {
        match self {
            Objective::FScore1 => r.surface.map(|s| s.f_score_1),
            Objective::Chamfer => r.surface.map(|s| s.chamfer_l1),
            Objective::TargetL1 => r.vs_target.entire,
        }
    }

    fn higher_is_better(self) -> bool {
        self == Objective::FScore1
    }
}

/// Means over the scenes at one threshold (the model's rows of `sgnn eval`).
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ThresholdResult {
    /// The occupancy threshold on the logit.
    pub threshold: f32,
    /// ℓ1 against the target scans.
    pub vs_target: DistanceMetrics,
    /// ℓ1 against the ground truth over the whole box (synthetic scenes).
    pub vs_ground_truth_all: DistanceMetrics,
    /// Surface metrics against the ground truth (synthetic scenes).
    pub surface: Option<SurfaceMetrics>,
    /// Predicted voxels per scene, mean.
    pub predicted_voxels: f64,
    /// Completion seconds, summed over the scenes.
    pub seconds: f64,
}

/// A finished sweep.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Calibration {
    /// The objective.
    pub objective: Objective,
    /// Scenes evaluated at every threshold.
    pub scenes: Vec<String>,
    /// One row per threshold, in the order given.
    pub results: Vec<ThresholdResult>,
    /// The best threshold.
    pub best: f32,
}

fn mean(v: impl Iterator<Item = Option<f64>>) -> Option<f64> {
    let v: Vec<f64> = v.flatten().collect();
    (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
}

fn mean_distance(v: &[&DistanceMetrics]) -> DistanceMetrics {
    DistanceMetrics {
        entire: mean(v.iter().map(|d| d.entire)),
        unobserved: mean(v.iter().map(|d| d.unobserved)),
        near_reference: mean(v.iter().map(|d| d.near_reference)),
        near_predicted: mean(v.iter().map(|d| d.near_predicted)),
        near_input: mean(v.iter().map(|d| d.near_input)),
        voxels: v.iter().map(|d| d.voxels).sum(),
    }
}

fn mean_surface(v: &[&SurfaceMetrics]) -> Option<SurfaceMetrics> {
    let m = |f: &dyn Fn(&SurfaceMetrics) -> f64| mean(v.iter().map(|s| Some(f(s))));
    Some(SurfaceMetrics {
        accuracy: m(&|s| s.accuracy)?,
        completeness: m(&|s| s.completeness)?,
        chamfer_l1: m(&|s| s.chamfer_l1)?,
        precision_1: m(&|s| s.precision_1)?,
        recall_1: m(&|s| s.recall_1)?,
        f_score_1: m(&|s| s.f_score_1)?,
        f_score_2: m(&|s| s.f_score_2)?,
        points: [v.iter().map(|s| s.points[0]).sum(), v.iter().map(|s| s.points[1]).sum()],
    })
}

/// The model's means over per-scene results. Surface means need a surface in every synthetic
/// scene: where the prediction has none there (the threshold pruned everything) they are `None`,
/// so such a threshold cannot win a surface objective on its easier scenes alone.
pub fn threshold_result(threshold: f32, scenes: &[SceneEval]) -> ThresholdResult {
    let pick =
        |f: &dyn Fn(&SceneEval) -> Option<&DistanceMetrics>| -> Vec<&DistanceMetrics> { scenes.iter().filter_map(f).collect() };
    let surfaces: Vec<&SurfaceMetrics> = scenes.iter().filter_map(|s| s.surface.get("sgnn")).collect();
    let synthetic = scenes.iter().filter(|s| s.kind == "synthetic").count();
    ThresholdResult {
        threshold,
        vs_target: mean_distance(&pick(&|s| s.vs_target.get("sgnn"))),
        vs_ground_truth_all: mean_distance(&pick(&|s| s.vs_ground_truth_all.get("sgnn"))),
        surface: if surfaces.len() == synthetic { mean_surface(&surfaces) } else { None },
        predicted_voxels: mean(scenes.iter().map(|s| Some(s.predicted_voxels as f64))).unwrap_or(0.0),
        seconds: scenes.iter().map(|s| s.seconds).sum(),
    }
}

/// Why a sweep could not start or finish.
#[derive(Debug, thiserror::Error)]
pub enum CalibrateError {
    /// The arguments cannot give an answer.
    #[error("{0}")]
    Arguments(String),
    /// A scene failed.
    #[error(transparent)]
    Eval(#[from] EvalError),
}

/// Runs `bundle` on every scene at every threshold (each scene is read and meshed once; the
/// progress bar counts network runs) and picks the best on `objective` (on a tie, the first in
/// `thresholds`); leaves the bundle at the best threshold (at its own if the sweep fails).
pub fn calibrate(
    bundle: &mut Bundle,
    scenes: &[PathBuf],
    thresholds: &[f32],
    objective: Objective,
    bar: &ProgressBar,
) -> Result<Calibration, CalibrateError> {
    if scenes.is_empty() || thresholds.is_empty() {
        return Err(CalibrateError::Arguments("give at least one scene and one threshold".into()));
    }
    if let Some(t) = thresholds.iter().find(|t| !t.is_finite()) {
        return Err(CalibrateError::Arguments(format!("threshold {t} is not a finite number")));
    }
    bar.set_length((scenes.len() * thresholds.len()) as u64);
    let original = bundle.manifest.occupancy_logit_threshold;
    let mut evals: Vec<Vec<SceneEval>> = vec![Vec::new(); thresholds.len()];
    for dir in scenes {
        let name = dir.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
        let scene = SceneData::load(dir).inspect_err(|_| bundle.manifest.occupancy_logit_threshold = original)?;
        for (&t, out) in thresholds.iter().zip(&mut evals) {
            bar.set_message(format!("{name}: logit > {t}"));
            bundle.manifest.occupancy_logit_threshold = t;
            let e = scene.evaluate_model(&Completer::Bundle(bundle));
            out.push(e.inspect_err(|_| bundle.manifest.occupancy_logit_threshold = original)?.0);
            bar.inc(1);
        }
    }
    let results: Vec<ThresholdResult> = thresholds.iter().zip(&evals).map(|(&t, e)| threshold_result(t, e)).collect();
    let sign = if objective.higher_is_better() { 1.0 } else { -1.0 };
    let best = results
        .iter()
        .filter_map(|r| objective.value(r).map(|v| (r.threshold, sign * v)))
        .fold(None, |best: Option<(f32, f64)>, r| match best {
            Some(b) if b.1 >= r.1 => Some(b),
            _ => Some(r),
        })
        .map(|(t, _)| t)
        .ok_or_else(|| {
            bundle.manifest.occupancy_logit_threshold = original;
            CalibrateError::Arguments(format!(
                "the scenes cannot measure {objective} at any threshold (surface objectives need ground truth — synthetic scenes — and a predicted surface in every scene)"
            ))
        })?;
    bundle.manifest.occupancy_logit_threshold = best;
    let names = scenes.iter().map(|d| d.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default()).collect();
    Ok(Calibration { objective, scenes: names, results, best })
}

/// The sweep as a Markdown table, the best row in bold.
pub fn calibration_table(c: &Calibration) -> String {
    let f = |v: Option<f64>| v.map_or("–".into(), |x| format!("{x:.3}"));
    let mut out = format!(
        "Occupancy threshold sweep over {} scenes; objective {}; best: logit > {}\n\n\
         | logit > | ℓ1 vs target: entire | unobserved | near target | near predicted | ℓ1 vs GT, whole box: entire | unobserved \
         | Chamfer-ℓ1 | accuracy | completeness | F@1 | GT surface recovered | predicted voxels |\n\
         |---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n",
        c.scenes.len(),
        c.objective,
        c.best
    );
    for r in &c.results {
        let s = |g: &dyn Fn(&SurfaceMetrics) -> f64| r.surface.as_ref().map(g);
        let cells = [
            f(r.vs_target.entire),
            f(r.vs_target.unobserved),
            f(r.vs_target.near_reference),
            f(r.vs_target.near_predicted),
            f(r.vs_ground_truth_all.entire),
            f(r.vs_ground_truth_all.unobserved),
            f(s(&|s| s.chamfer_l1)),
            f(s(&|s| s.accuracy)),
            f(s(&|s| s.completeness)),
            f(s(&|s| s.f_score_1)),
            f(s(&|s| s.recall_1)),
            format!("{:.0}", r.predicted_voxels),
        ];
        let t = if r.threshold == c.best { format!("**{}**", r.threshold) } else { r.threshold.to_string() };
        out.push_str(&format!("| {t} | {} |\n", cells.join(" | ")));
    }
    out
}
