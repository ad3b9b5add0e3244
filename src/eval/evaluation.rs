//! `sgnn eval`: a bundle on held-out scenes through the portable runtime (what users run),
//! against the target scans (the paper's protocol) and, for synthetic scenes, the complete
//! ground truth; per-scene JSON, a summary table, and renders.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

use sgnn_runtime::bundle::{
    Bundle, CompletedVoxels, Completion, CompletionRule, TurnEnsemble, blend_completion, complete_parts, complete_turned,
    complete_volume, predicted_volume, scene_input,
};

use crate::model::Sgnn;
use sgnn_runtime::fusion::{BLOCK_SIZE, TsdfVolume};
use sgnn_runtime::mesh::{TriMesh, View, marching_cubes, render_panels};
use sgnn_runtime::tsdf::read_tsdf;

use super::{
    DistanceMetrics, InventionMetrics, PoissonBaseline, Reference, ScanAgreement, SurfaceMetrics, distance_metrics,
    invention_metrics, scan_agreement, surface_metrics, voxel_agreement,
};

/// Why an evaluation failed.
#[derive(Debug, thiserror::Error)]
pub enum EvalError {
    /// File system.
    #[error("{path}: {source}")]
    Io {
        /// The path.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// A scene could not be read or completed.
    #[error("{path}: {what}")]
    Scene {
        /// The scene folder.
        path: PathBuf,
        /// What went wrong.
        what: String,
    },
}

/// The results of one scene.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SceneEval {
    /// Scene folder name.
    pub scene: String,
    /// `synthetic` (has ground truth) or `real`.
    pub kind: String,
    /// Input sites (|tsdf| < τ).
    pub input_sites: usize,
    /// Completion seconds (runtime, all stages).
    pub seconds: f64,
    /// Voxels with a predicted distance.
    #[serde(default)]
    pub predicted_voxels: usize,
    /// ℓ1 against the target scan, per method.
    pub vs_target: BTreeMap<String, DistanceMetrics>,
    /// ℓ1 against the ground truth where the target observed, per method (synthetic scenes).
    pub vs_ground_truth: BTreeMap<String, DistanceMetrics>,
    /// ℓ1 against the ground truth over the whole box, per method (synthetic scenes).
    #[serde(default)]
    pub vs_ground_truth_all: BTreeMap<String, DistanceMetrics>,
    /// Surface metrics against the ground truth, per method (including the target scan).
    pub surface: BTreeMap<String, SurfaceMetrics>,
    /// Invented surface against the ground truth, area-weighted, per method (including the
    /// target scan).
    #[serde(default)]
    pub invention: BTreeMap<String, InventionMetrics>,
    /// Agreement with the input and target scans (no ground truth needed), per method.
    #[serde(default)]
    pub agreement: BTreeMap<String, ScanAgreement>,
    /// The confidence of the completed voxels against the GT, per method (a bundle's
    /// completions on synthetic scenes; `sgnn-minprecP`: what `--min-precision P` kept).
    #[serde(default)]
    pub confidence: BTreeMap<String, super::ConfidenceCheck>,
}

fn target_box(target: &TsdfVolume) -> ([i32; 3], [i32; 3]) {
    let mut lo = [i32::MAX; 3];
    let mut hi = [i32::MIN; 3];
    for b in target.blocks() {
        for k in 0..3 {
            lo[k] = lo[k].min(b.coord[k] * BLOCK_SIZE);
            hi[k] = hi[k].max(b.coord[k] * BLOCK_SIZE + BLOCK_SIZE);
        }
    }
    (lo, hi)
}

/// What completes a scene: a bundle through the portable runtime (what users run), or a
/// checkpoint through burn (the reference implementation).
pub enum Completer<'a> {
    /// A bundle.
    Bundle(&'a Bundle),
    /// A trained burn model (inference mode) with its voxel size.
    Burn(&'a Sgnn, f32),
    /// A bundle voting over quarter turns of the scene (see
    /// [`sgnn_runtime::bundle::complete_turned`]).
    Turned(&'a Bundle, TurnEnsemble),
}

impl Completer<'_> {
    /// Truncation, voxels.
    pub fn truncation(&self) -> f32 {
        match self {
            Completer::Bundle(b) | Completer::Turned(b, _) => b.manifest.truncation_voxels,
            Completer::Burn(..) => 3.0,
        }
    }

    /// The completion under `rule`, as `sgnn-infer complete --keep RULE` computes it: a bundle
    /// prunes every level to the rule's region ([`sgnn_runtime::bundle::KeepMask`]) and applies
    /// the rule to what it predicts; a burn model (no pruning) has the rule applied to its
    /// completion `pred` of `input`.
    pub fn complete_under(
        &self,
        rule: &CompletionRule,
        input: &TsdfVolume,
        pred: &TsdfVolume,
    ) -> Result<(TsdfVolume, Option<Completion>), String> {
        match self {
            Completer::Bundle(b) => complete_parts(b, input, None, Some(rule))
                .map(|d| (d.completion.volume.clone(), Some(d.completion)))
                .map_err(|e| e.to_string()),
            Completer::Burn(..) => {
                rule.apply(pred, input, &Default::default()).map(|(v, _)| (v, None)).map_err(|e| e.to_string())
            }
            Completer::Turned(b, e) => {
                complete_turned(b, input, None, Some(rule), e).map(|d| (d.completion.volume, None)).map_err(|e| e.to_string())
            }
        }
    }

    /// The completed volume and the number of input sites, and for a bundle the completion
    /// itself (its probabilities, for the acceptance).
    pub fn complete(&self, input: &TsdfVolume) -> Result<(TsdfVolume, usize, Option<Completion>), String> {
        match self {
            Completer::Bundle(b) => {
                complete_volume(b, input).map(|d| (d.volume.clone(), d.input_sites, Some(d))).map_err(|e| e.to_string())
            }
            Completer::Turned(b, e) => {
                let sites = b.scene_input(input).map_err(|e| e.to_string())?.sites.len();
                complete_turned(b, input, None, None, e).map(|d| (d.completion.volume, sites, None)).map_err(|e| e.to_string())
            }
            Completer::Burn(model, voxel) => {
                let tau = self.truncation();
                let scene = scene_input(
                    input,
                    *voxel,
                    tau,
                    4usize << (model.levels() - 1),
                    1usize << (model.levels() - 1),
                    &Default::default(),
                )
                .map_err(|e| e.to_string())?;
                let result = model.predict_scene(&scene).map_err(|e| e.to_string())?;
                let v = predicted_volume(input, tau, 0.0, scene.origin, &result).map_err(|e| e.to_string())?;
                Ok((v, scene.sites.len(), None))
            }
        }
    }
}

/// A scene folder loaded for evaluation: `input.tsdf`, `target.tsdf`, optional `gt.tsdf`, the
/// evaluated box (the target's blocks) and the meshes every method is compared against.
pub struct SceneData {
    /// The folder.
    pub dir: PathBuf,
    /// The input scan.
    pub input: TsdfVolume,
    /// The target scan.
    pub target: TsdfVolume,
    /// The complete ground truth (synthetic scenes).
    pub gt: Option<TsdfVolume>,
    /// Marching-cubes meshes of the input, the target and the ground truth.
    pub meshes: (TriMesh, TriMesh, Option<TriMesh>),
    lo: [i32; 3],
    hi: [i32; 3],
}

impl SceneData {
    /// Reads and meshes the scene folder `dir`.
    pub fn load(dir: &Path) -> Result<SceneData, EvalError> {
        let err = |what: String| EvalError::Scene { path: dir.into(), what };
        let read = |name: &str| read_tsdf(&dir.join(name)).map(|f| f.volume).map_err(|e| err(e.to_string()));
        let (input, target) = (read("input.tsdf")?, read("target.tsdf")?);
        let gt = if dir.join("gt.tsdf").is_file() { Some(read("gt.tsdf")?) } else { None };
        let mesh = |v: &TsdfVolume| marching_cubes(v).map_err(|e| err(e.to_string()));
        let meshes = (mesh(&input)?, mesh(&target)?, gt.as_ref().map(mesh).transpose()?);
        let (lo, hi) = target_box(&target);
        Ok(SceneData { dir: dir.into(), input, target, gt, meshes, lo, hi })
    }

    fn err(&self, what: String) -> EvalError {
        EvalError::Scene { path: self.dir.clone(), what }
    }

    /// An empty result for this scene (no method scored yet).
    fn result(&self, input_sites: usize, seconds: f64) -> SceneEval {
        SceneEval {
            scene: self.dir.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default(),
            kind: if self.gt.is_some() { "synthetic".into() } else { "real".into() },
            input_sites,
            seconds,
            predicted_voxels: 0,
            vs_target: BTreeMap::new(),
            vs_ground_truth: BTreeMap::new(),
            vs_ground_truth_all: BTreeMap::new(),
            surface: BTreeMap::new(),
            invention: BTreeMap::new(),
            agreement: BTreeMap::new(),
            confidence: BTreeMap::new(),
        }
    }

    /// Scores the distance field `v` (truncation `tau`) and its mesh as method `name`.
    fn score(&self, name: &str, v: &TsdfVolume, mesh: Option<&TriMesh>, tau: f32, out: &mut SceneEval) {
        let f = |p: [i32; 3]| v.sdf(p);
        let (input, target, lo, hi) = (&self.input, &self.target, self.lo, self.hi);
        out.vs_target.insert(name.into(), distance_metrics(Reference::Scan(target), input, &f, lo, hi, tau));
        self.score_against_gt(name, v, tau, out);
        self.score_surface(name, mesh, out);
        if let Some(a) = out.agreement.get_mut(name) {
            a.voxels = voxel_agreement(v, target);
        }
    }

    /// Meshes `v` and scores it as method `name`.
    fn score_meshed(&self, name: &str, v: &TsdfVolume, tau: f32, out: &mut SceneEval) -> Result<(), EvalError> {
        let mesh = marching_cubes(v).map_err(|e| self.err(e.to_string()))?;
        self.score(name, v, Some(&mesh), tau, out);
        Ok(())
    }

    /// Blends `completion` into the input (the scan's own values wherever it observed, as
    /// `sgnn-infer complete` writes it) and scores the result as method `name`.
    fn score_blended(&self, name: &str, completion: &TsdfVolume, tau: f32, out: &mut SceneEval) -> Result<(), EvalError> {
        let mut blended = self.input.clone();
        blend_completion(&mut blended, completion, &self.input).map_err(|e| self.err(e.to_string()))?;
        self.score_meshed(name, &blended, tau, out)
    }

    /// The ℓ1 metrics of `v` against the ground truth (both masks), where there is one.
    fn score_against_gt(&self, name: &str, v: &TsdfVolume, tau: f32, out: &mut SceneEval) {
        let Some(g) = &self.gt else { return };
        let f = |p: [i32; 3]| v.sdf(p);
        let (input, target, lo, hi) = (&self.input, &self.target, self.lo, self.hi);
        let where_observed = distance_metrics(Reference::GroundTruthWhereObserved(g, target), input, &f, lo, hi, tau);
        out.vs_ground_truth.insert(name.into(), where_observed);
        out.vs_ground_truth_all.insert(name.into(), distance_metrics(Reference::GroundTruth(g), input, &f, lo, hi, tau));
    }

    /// Scores a scan that is itself a reference (the target): everything but the ℓ1 against
    /// the target, where it would score zero. Its ℓ1 against the GT is what self-supervision
    /// learns from — the floor a model trained on such targets starts from.
    fn score_reference(&self, name: &str, v: &TsdfVolume, mesh: &TriMesh, tau: f32, out: &mut SceneEval) {
        self.score_against_gt(name, v, tau, out);
        self.score_surface(name, Some(mesh), out);
    }

    fn score_surface(&self, name: &str, mesh: Option<&TriMesh>, out: &mut SceneEval) {
        let Some(m) = mesh else { return };
        let (mi, mt) = (&self.meshes.0, &self.meshes.1);
        if let Some(mg) = &self.meshes.2 {
            if let Some(s) = surface_metrics(m, mg, self.target.grid().voxel_size) {
                out.surface.insert(name.into(), s);
            }
            if let Some(i) = invention_metrics(m, mg, mi, &self.input, &self.target) {
                out.invention.insert(name.into(), i);
            }
        }
        if let Some(a) = scan_agreement(m, mi, mt, &self.target) {
            out.agreement.insert(name.into(), a);
        }
    }

    /// Completes the input with `completer` and scores only the model (`sgnn`); a bundle's
    /// completion is returned too.
    pub fn evaluate_model(
        &self,
        completer: &Completer<'_>,
    ) -> Result<(SceneEval, TsdfVolume, TriMesh, Option<Completion>), EvalError> {
        let t = Instant::now();
        let (pred, input_sites, done) = completer.complete(&self.input).map_err(|e| self.err(e))?;
        let mut out = self.result(input_sites, t.elapsed().as_secs_f64());
        out.predicted_voxels = pred.stats().fused_voxels;
        let mp = marching_cubes(&pred).map_err(|e| self.err(e.to_string()))?;
        self.score("sgnn", &pred, Some(&mp), completer.truncation(), &mut out);
        Ok((out, pred, mp, done))
    }
}

/// Evaluates a model on the scene folder `dir` (`input.tsdf`, `target.tsdf`, optional
/// `gt.tsdf`) against the input scan (and Poisson, if given) as baselines, and the blended
/// output (`blended`: the input's own values wherever it observed, the model's only where it
/// did not, as `sgnn-infer complete` writes); writes a render to `render` if given. Each of
/// `rules` also scores the model and the blend with that [`CompletionRule`] applied, as methods
/// `sgnn-RULE` and `blended-RULE` (e.g. `sgnn-gap:2`).
pub fn evaluate_scene(
    completer: &Completer<'_>,
    dir: &Path,
    render: Option<&Path>,
    poisson: Option<(&PoissonBaseline, &Path)>,
    rules: &[CompletionRule],
    min_precisions: &[f32],
) -> Result<SceneEval, EvalError> {
    let scene = SceneData::load(dir)?;
    let tau = completer.truncation();
    let (mut out, pred, mp, done) = scene.evaluate_model(completer)?;
    let mut confidence_of = Vec::new();
    let (mi, mt, mg) = (&scene.meshes.0, &scene.meshes.1, scene.meshes.2.as_ref());
    scene.score("input", &scene.input, Some(mi), tau, &mut out);
    // What `sgnn-infer complete` writes when the scan is at the model's voxel size or finer: the
    // scan's own values wherever it observed, the network's only where it did not.
    scene.score_blended("blended", &pred, tau, &mut out)?;
    for rule in rules {
        let (kept, kept_done) = completer.complete_under(rule, &scene.input, &pred).map_err(|e| scene.err(e))?;
        confidence_of.extend(kept_done.map(|d| (format!("sgnn-{rule}"), d)));
        scene.score_meshed(&format!("sgnn-{rule}"), &kept, tau, &mut out)?;
        scene.score_blended(&format!("blended-{rule}"), &kept, tau, &mut out)?;
    }
    // The confidence of the completed voxels against the GT, and the completion kept at each
    // expected precision (a bundle with a calibrated acceptance).
    if let (Completer::Bundle(b), Some(done)) = (completer, done) {
        confidence_of.insert(0, ("sgnn".to_string(), done));
        // Each completion's features, computed once: all of them are scored against a GT, and
        // the unpruned one's (the first) also serve --min-precision.
        let needed = if scene.gt.is_some() { confidence_of.len() } else { usize::from(!min_precisions.is_empty()) };
        let features = confidence_of[..needed]
            .iter()
            .map(|(_, d)| CompletedVoxels::of(d, &scene.input, &b.budget).map_err(|e| scene.err(e.to_string())))
            .collect::<Result<Vec<_>, _>>()?;
        if let Some(gt) = &scene.gt {
            for ((name, d), completed) in confidence_of.iter().zip(&features) {
                let c =
                    super::acceptance_fit::score_confidence(d, completed, &scene.input, (gt, mg), b).map_err(|e| scene.err(e))?;
                out.confidence.insert(name.clone(), c);
            }
        }
        if let Some((unpruned, completed)) = confidence_of.first().map(|(_, d)| d).zip(features.first()) {
            for &p in min_precisions {
                let (kept, check) = super::acceptance_fit::keep_min_precision(unpruned, completed, scene.gt.as_ref(), b, p)
                    .map_err(|e| scene.err(e))?;
                let name = format!("minprec{p}");
                scene.score_meshed(&format!("sgnn-{name}"), &kept, tau, &mut out)?;
                scene.score_blended(&format!("blended-{name}"), &kept, tau, &mut out)?;
                if let Some(c) = check {
                    out.confidence.insert(format!("sgnn-{name}"), c);
                }
            }
        }
    }
    scene.score_reference("target", &scene.target, mt, tau, &mut out);
    if let Some((p, work)) = poisson {
        let variants = p.run(mi, *scene.input.grid(), tau, scene.lo, scene.hi, work).map_err(|e| scene.err(e))?;
        for v in &variants {
            scene.score(&v.name, &v.volume, Some(&v.mesh), tau, &mut out);
        }
        // Poisson cut by each rule as the network's completion is (its geometric tests; a `conf`
        // test passes, Poisson has no confidence), in the scan where it observed: what a user
        // gets from the classical tool held to the same rule.
        if let Some(untrimmed) = variants.first() {
            let sure = |_: [i32; 3]| Some(1.0f32);
            for rule in rules {
                let sure: Option<&dyn Fn([i32; 3]) -> Option<f32>> =
                    rule.uses_conf().then_some(&sure as &dyn Fn([i32; 3]) -> Option<f32>);
                let (kept, _) = rule
                    .apply_with(&untrimmed.volume, &scene.input, &Default::default(), sure, None)
                    .map_err(|e| scene.err(e.to_string()))?;
                scene.score_blended(&format!("poisson-{rule}"), &kept, tau, &mut out)?;
            }
        }
    }
    if let Some(path) = render {
        let mut meshes = vec![mi, &mp, mt];
        meshes.extend(mg);
        let tints = [[170, 190, 220], [225, 205, 160], [170, 215, 170], [230, 175, 180]];
        if let Some(img) = render_panels(&meshes, &tints, &[View::TopDown, View::Oblique], (360, 270)) {
            let bytes = img.to_png().map_err(|e| scene.err(e.to_string()))?;
            sgnn_runtime::atomic_write_bytes(path, &bytes).map_err(|source| EvalError::Io { path: path.into(), source })?;
        }
    }
    Ok(out)
}

fn mean(values: impl Iterator<Item = Option<f64>>) -> Option<f64> {
    let v: Vec<f64> = values.flatten().collect();
    (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
}

fn cell(v: Option<f64>) -> String {
    v.map_or("–".into(), |x| format!("{x:.3}"))
}

/// The summary tables (Markdown) over `scenes` of one kind.
pub fn summary_table(scenes: &[SceneEval], kind: &str) -> String {
    let scenes: Vec<&SceneEval> = scenes.iter().filter(|s| s.kind == kind).collect();
    if scenes.is_empty() {
        return String::new();
    }
    let mut out = format!("### {kind} scenes ({})\n\n", scenes.len());
    let methods = |f: &dyn Fn(&SceneEval) -> Vec<String>| {
        let mut m: Vec<String> = scenes.iter().flat_map(|s| f(s)).collect();
        m.sort();
        m.dedup();
        m
    };
    let l1_table = |title: &str, near: &str, get: &dyn Fn(&SceneEval) -> &BTreeMap<String, DistanceMetrics>| {
        let ms = methods(&|s: &SceneEval| get(s).keys().cloned().collect());
        if ms.is_empty() {
            return String::new();
        }
        let mut t = format!(
            "ℓ1 against the {title} (voxel units, truncation 3; lower is better)\n\n| method | entire | unobserved | near {near} | near predicted | near input |\n|---|---|---|---|---|---|\n"
        );
        for m in ms {
            let name = table_cell(&m);
            let col = |f: &dyn Fn(&DistanceMetrics) -> Option<f64>| mean(scenes.iter().map(|s| get(s).get(&m).and_then(f)));
            t.push_str(&format!(
                "| {name} | {} | {} | {} | {} | {} |\n",
                cell(col(&|d| d.entire)),
                cell(col(&|d| d.unobserved)),
                cell(col(&|d| d.near_reference)),
                cell(col(&|d| d.near_predicted)),
                cell(col(&|d| d.near_input))
            ));
        }
        t.push('\n');
        t
    };
    out.push_str(&l1_table("target", "target", &|s| &s.vs_target));
    out.push_str(&l1_table("ground truth, where the target observed", "ground truth", &|s| &s.vs_ground_truth));
    out.push_str(&l1_table(
        "ground truth, whole box (includes space no scan sees: inside and behind walls)",
        "ground truth",
        &|s| &s.vs_ground_truth_all,
    ));
    let ms = methods(&|s: &SceneEval| s.surface.keys().cloned().collect());
    if !ms.is_empty() {
        out.push_str("Surfaces against the ground truth (voxel units; F-score and recall higher is better)\n\n| method | Chamfer-ℓ1 | accuracy | completeness | F@1 | F@2 | GT surface recovered (≤ 1 voxel) |\n|---|---|---|---|---|---|---|\n");
        for m in ms {
            let name = table_cell(&m);
            let col = |f: &dyn Fn(&SurfaceMetrics) -> f64| mean(scenes.iter().map(|s| s.surface.get(&m).map(f)));
            out.push_str(&format!(
                "| {name} | {} | {} | {} | {} | {} | {} |\n",
                cell(col(&|s| s.chamfer_l1)),
                cell(col(&|s| s.accuracy)),
                cell(col(&|s| s.completeness)),
                cell(col(&|s| s.f_score_1)),
                cell(col(&|s| s.f_score_2)),
                cell(col(&|s| s.recall_1))
            ));
        }
        out.push('\n');
    }
    out.push_str(&invention_table(&scenes));
    out.push_str(&recovery_table(&scenes));
    out.push_str(&agreement_table(&scenes));
    out.push_str(&confidence_table(&scenes));
    out
}

/// The confidence of the completed voxels against the GT (means over scenes).
fn confidence_table(scenes: &[&SceneEval]) -> String {
    let ms = methods_of(scenes, |s| &s.confidence);
    if ms.is_empty() {
        return String::new();
    }
    let mut t = String::from(
        "Confidence of the completed voxels (near the predicted surface, where the input saw nothing) against the GT \
         (real = GT surface within 2 voxels): the network's occupancy probability and the calibrated acceptance; for \
         `sgnn-minprecP`, the voxels `--min-precision P` kept (expected = their mean acceptance, real = the precision \
         reached; vertices: the `_CONFIDENCE` of the completed vertices of the blended mesh, real within 2 voxels of the GT \
         mesh)\n\n| method | voxels | real | raw mean | raw AUROC | raw ECE | calibrated mean | calibrated AUROC | \
         calibrated ECE | vertices | real | raw AUROC | calibrated AUROC | calibrated ECE |\n\
         |---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    for m in ms {
        let get =
            |f: &dyn Fn(&super::ConfidenceCheck) -> Option<f64>| mean(scenes.iter().map(|s| s.confidence.get(&m).and_then(f)));
        t.push_str(&format!(
            "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |\n",
            table_cell(&m),
            get(&|c| Some(c.raw.samples as f64)).map_or("–".into(), |v| format!("{v:.0}")),
            percent(get(&|c| Some(c.raw.real_share))),
            cell(get(&|c| Some(c.raw.mean))),
            cell(get(&|c| c.raw.auroc)),
            cell(get(&|c| c.raw.ece)),
            cell(get(&|c| c.calibrated.map(|k| k.mean))),
            cell(get(&|c| c.calibrated.and_then(|k| k.auroc))),
            cell(get(&|c| c.calibrated.and_then(|k| k.ece))),
            get(&|c| c.vertices.map(|v| v.raw.samples as f64)).map_or("–".into(), |v| format!("{v:.0}")),
            percent(get(&|c| c.vertices.map(|v| v.raw.real_share))),
            cell(get(&|c| c.vertices.and_then(|v| v.raw.auroc))),
            cell(get(&|c| c.vertices.and_then(|v| v.calibrated).and_then(|k| k.auroc))),
            cell(get(&|c| c.vertices.and_then(|v| v.calibrated).and_then(|k| k.ece))),
        ));
    }
    t.push('\n');
    t
}

fn methods_of<'a, T: 'a>(scenes: &[&'a SceneEval], get: impl Fn(&'a SceneEval) -> &'a BTreeMap<String, T>) -> Vec<String> {
    let mut m: Vec<String> = scenes.iter().flat_map(|s| get(s).keys().cloned()).collect();
    m.sort();
    m.dedup();
    m
}

/// A method name as a Markdown table cell: rules joined by `|` are escaped.
fn table_cell(name: &str) -> String {
    name.replace('|', "\\|")
}

fn percent(v: Option<f64>) -> String {
    // Small shares (the contradicted surface) keep two decimals.
    v.map_or("–".into(), |x| if x.abs() < 0.01 { format!("{:.2} %", 100.0 * x) } else { format!("{:.1} %", 100.0 * x) })
}

/// Invented surface against the ground truth (area-weighted means over scenes).
fn invention_table(scenes: &[&SceneEval]) -> String {
    let ms = methods_of(scenes, |s| &s.invention);
    if ms.is_empty() {
        return String::new();
    }
    let mut t = String::from(
        "Invented surface against the ground truth (area-weighted; invented = farther than 1 / 2 voxels from the GT surface; \
         completion precision = of the surface farther than 2 voxels from the input's, the share within 2 voxels of the GT; \
         regions by where the surface lies: observed by the input / only by the target / by neither, each as share of the \
         surface and its precision at 2 voxels)\n\n\
         | method | invented > 1 | invented > 2 | recall ≤ 1 | F@1 (area) | F@2 (area) | added | completion precision | input observed | target only | neither |\n\
         |---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    for m in ms {
        let name = table_cell(&m);
        let col = |f: &dyn Fn(&InventionMetrics) -> Option<f64>| mean(scenes.iter().map(|s| s.invention.get(&m).and_then(f)));
        let region = |r: usize| {
            format!("{} ({})", percent(col(&|i| Some(i.regions[r].area_share))), percent(col(&|i| i.regions[r].precision_2)))
        };
        t.push_str(&format!(
            "| {name} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |\n",
            percent(col(&|i| Some(i.invented_1))),
            percent(col(&|i| Some(i.invented_2))),
            cell(col(&|i| Some(i.recall_1))),
            cell(col(&|i| Some(i.f_score_1))),
            cell(col(&|i| Some(i.f_score_2))),
            percent(col(&|i| Some(i.completed_share))),
            percent(col(&|i| i.completion_precision)),
            region(0),
            region(1),
            region(2),
        ));
    }
    t.push('\n');
    t
}

/// Where the recovered GT surface lies (area-weighted means over scenes): what a method brings
/// back of the part the input observed, the part only the target saw and the part no scan saw.
fn recovery_table(scenes: &[&SceneEval]) -> String {
    let ms = methods_of(scenes, |s| &s.invention);
    // Summaries of older runs carry no GT regions (all shares zero): leave the table out.
    let any = scenes.iter().any(|s| s.invention.values().any(|i| i.truth_regions.iter().any(|r| r.area_share > 0.0)));
    if ms.is_empty() || !any {
        return String::new();
    }
    let share =
        |r: usize| percent(mean(scenes.iter().map(|s| s.invention.values().next().map(|i| i.truth_regions[r].area_share))));
    let mut t = format!(
        "GT surface recovered (≤ 1 voxel) by where the GT surface lies (area-weighted; regions as above; the GT's own \
         area shares: input observed {}, target only {}, neither {})\n\n\
         | method | all | input observed | target only | neither |\n|---|---|---|---|---|\n",
        share(0),
        share(1),
        share(2)
    );
    for m in &ms {
        let name = table_cell(m);
        let col = |f: &dyn Fn(&InventionMetrics) -> Option<f64>| mean(scenes.iter().map(|s| s.invention.get(m).and_then(f)));
        let region = |r: usize| cell(col(&|i| i.truth_regions[r].recall_1));
        t.push_str(&format!(
            "| {name} | {} | {} | {} | {} |\n",
            cell(col(&|i| Some(i.recall_1))),
            region(0),
            region(1),
            region(2)
        ));
    }
    t.push('\n');
    t.push_str(&unseen_facing_table(scenes, &ms));
    t
}

/// The GT surface neither scan saw, by which way it faces: what of the ceilings, floors and
/// walls no camera looked at a method brings back. Left out for summaries without the split.
fn unseen_facing_table(scenes: &[&SceneEval], ms: &[String]) -> String {
    let any = scenes.iter().any(|s| s.invention.values().any(|i| i.unseen_truth_facing.iter().any(|r| r.area_share > 0.0)));
    if !any {
        return String::new();
    }
    let share =
        |f: usize| percent(mean(scenes.iter().map(|s| s.invention.values().next().map(|i| i.unseen_truth_facing[f].area_share))));
    let mut t = format!(
        "GT surface neither scan observed, recovered (≤ 1 voxel) by which way it faces (outward normal more than 45° \
         up or down, else sideways; its area shares: up {}, down {}, sideways {})\n\n\
         | method | facing up (floors, tops) | facing down (ceilings, undersides) | sideways (walls, sides) |\n|---|---|---|---|\n",
        share(0),
        share(1),
        share(2)
    );
    for m in ms {
        let col =
            |f: usize| cell(mean(scenes.iter().map(|s| s.invention.get(m).and_then(|i| i.unseen_truth_facing[f].recall_1))));
        t.push_str(&format!("| {} | {} | {} | {} |\n", table_cell(m), col(0), col(1), col(2)));
    }
    t.push('\n');
    t
}

/// Agreement with the scans, no ground truth needed (means over scenes).
fn agreement_table(scenes: &[&SceneEval]) -> String {
    let ms = methods_of(scenes, |s| &s.agreement);
    if ms.is_empty() {
        return String::new();
    }
    let mut t = String::from(
        "Agreement with the scans (area-weighted; kept = share of the input's surface within 1 voxel of the output; \
         contradicted = output surface in space the target saw as empty; unverifiable = output surface where the target \
         observed nothing; target recovered = share of the target's surface within 1 voxel of the output, beyond the input = \
         the same for the target's surface farther than 1 voxel from the input's; counted over voxels: the output TSDF's \
         near-surface voxels, |distance| ≤ 1 voxel, where the target has no voxel and no carved free space, and their \
         number over the target's)\n\n| method | kept | contradicted | unverifiable | unverifiable (voxels) | \
         target recovered | beyond the input | output / target area | output / target near-surface voxels | output area (m²) |\n\
         |---|---|---|---|---|---|---|---|---|---|\n",
    );
    for m in ms {
        let name = table_cell(&m);
        let col = |f: &dyn Fn(&ScanAgreement) -> Option<f64>| mean(scenes.iter().map(|s| s.agreement.get(&m).and_then(f)));
        t.push_str(&format!(
            "| {name} | {} | {} | {} | {} | {} | {} | {} | {} | {} |\n",
            percent(col(&|a| Some(a.kept))),
            percent(col(&|a| Some(a.contradicted))),
            percent(col(&|a| Some(a.unverifiable))),
            percent(col(&|a| a.voxels.map(|v| v.unverifiable))),
            percent(col(&|a| Some(a.target_recovered))),
            percent(col(&|a| a.target_recovered_beyond_input)),
            cell(col(&|a| a.area_ratio)),
            cell(col(&|a| a.voxels.and_then(|v| v.near_surface_ratio))),
            cell(col(&|a| Some(a.area_m2))),
        ));
    }
    t.push('\n');
    t
}
