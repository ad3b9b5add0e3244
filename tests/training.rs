//! Training on a tiny configuration: the full model's input gradient against finite
//! differences, empty targets without NaN (masked and soft-masked), and resume reproducing an
//! uninterrupted run.

use std::path::PathBuf;
use std::sync::Arc;

use burn::tensor::{Device, Tensor, TensorData};
use sgnn::data::{CropConfig, CropSampler, PairOptions, SceneGrid, make_scan_pair};
use sgnn::model::{DenseUnetConfig, Sgnn, SgnnConfig, SgnnInput};
use sgnn::runtime::SplitMix64;
use sgnn::runtime::fusion::FusionParams;
use sgnn::runtime::scan::{FrameSelection, ScanLayout, ScanWriter};
use sgnn::runtime::scene::{demo_camera, demo_room, demo_trajectory};
use sgnn::runtime::sparse::KernelMapCache;
use sgnn::sparse::SparseTensor;
use sgnn::train::{
    DataSource, ScheduleConfig, TrainConfig, TrainError, TrainOptions, TrainingData, read_metrics, sgnn_losses, train,
};

struct Scratch(PathBuf);

impl Drop for Scratch {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// The demo room scanned with 24 frames, input = every other frame, at 6 cm.
pub fn scene(dir: &std::path::Path) -> Arc<SceneGrid> {
    let scan = dir.join("scan");
    let (room, k) = (demo_room(), demo_camera());
    let mut w = ScanWriter::create(&scan, ScanLayout::Sgnn, k).expect("create scan");
    for p in demo_trajectory(24) {
        w.push(&room.render_depth(&k, &p, 8.0), &p).expect("frame");
    }
    w.finish().expect("finish");
    let options = PairOptions {
        fusion: FusionParams { voxel_size: 0.06, ..FusionParams::default() },
        input_frames: "every:2".parse::<FrameSelection>().expect("selection"),
        ..PairOptions::default()
    };
    let (pair, _) = make_scan_pair(&scan, &options, None, &indicatif::ProgressBar::hidden()).expect("pair");
    Arc::new(SceneGrid::from_volumes("demo", &pair.input, &pair.target, None).expect("scene"))
}

pub fn tiny() -> TrainConfig {
    TrainConfig {
        seed: 3,
        voxel_size: 0.06,
        model: SgnnConfig {
            levels: 3,
            encoder_dim: 4,
            dense: DenseUnetConfig { enc: [6, 8], dec: [8, 6], c_out: 6 },
            refine_dim: 4,
            fcn_scales: 2,
            ..SgnnConfig::default()
        },
        crop: CropConfig { dims: [16, 16, 32], levels: 3, min_input_voxels: 50, ..CropConfig::default() },
        schedule: ScheduleConfig { level_iterations: 2, fade: 0, surface_weight: 1.0 },
        batch_size: 2,
        iterations: 8,
        learning_rate: 1e-3,
        // Decaying from iteration 2: the resume test then covers the schedule too.
        lr_final_fraction: 0.5,
        lr_decay_start: 2,
        checkpoint_every: 3,
        validate_every: 0,
        validation_crops: 0,
        real_fraction: 0.0,
    }
}

/// The loss; the kept sites of every level are recorded into `kept` when it is empty and
/// replayed from it otherwise (so the sparse structure is the same for every evaluation).
fn loss_at(
    model: &Sgnn,
    input: &SparseTensor,
    batch: &sgnn::data::Batch,
    config: &TrainConfig,
    kept: &mut Vec<Vec<u32>>,
) -> (f32, Tensor<1>) {
    let maps = KernelMapCache::new();
    let run = vec![true; config.model.levels + 1];
    let record = kept.is_empty();
    let mut prune = |h: usize, logits: &[f32]| {
        if record {
            kept.push(model.keep(logits));
        }
        kept[h].clone()
    };
    let input = SgnnInput::new(input.clone(), &batch.free_space, &input.features.device());
    let out = model.forward_with_pruning(&input, batch.size, batch.dims, &run, &maps, &mut prune).expect("forward");
    assert!(!out.levels.is_empty() && out.surface.is_some(), "every level should run");
    let l = sgnn_losses(&out, batch, &run.iter().map(|_| 1.0).collect::<Vec<_>>(), true);
    let v = l.total.clone().into_data().convert::<f32>().as_slice::<f32>().expect("f32")[0];
    (v, l.total)
}

#[test]
fn full_model_input_gradient_matches_finite_differences() {
    let dir = Scratch(std::env::temp_dir().join(format!("sgnn-test-{}-fd", std::process::id())));
    let config = tiny();
    let sampler = CropSampler::new(vec![scene(&dir.0)], config.crop.clone()).expect("sampler");
    let batch = sampler.sample(2, &mut SplitMix64::new(11));
    let dev = Device::flex().autodiff();
    let model = config.model.init(config.seed, &dev);
    let n = batch.input_sdf.len();
    assert!(n > 100, "the crops should hold input voxels ({n})");
    let make = |eps: f32, dir: &[f32]| {
        let v: Vec<f32> = batch.input_sdf.iter().zip(dir).map(|(s, d)| s + eps * d).collect();
        let t = Sgnn::input_tensor(batch.input_coords.clone(), v, &dev).expect("input");
        SparseTensor::new(t.set.clone(), t.features.require_grad())
    };
    let x = make(0.0, &vec![0.0; n]);
    let mut kept = Vec::new();
    let (_, total) = loss_at(&model, &x, &batch, &config, &mut kept);
    let g = total.backward();
    let grad = x.features.grad(&g).expect("input gradient").into_data().convert::<f32>().try_into_vec::<f32>().expect("f32");
    // Along the gradient's direction the derivative is |∇L|: large against the finite-difference
    // noise of ReLU kinks, and wrong in sign or size if any layer's backward is.
    let norm = grad.iter().map(|g| g * g).sum::<f32>().sqrt();
    assert!(norm > 0.0 && norm.is_finite(), "gradient norm {norm}");
    let v: Vec<f32> = grad.iter().map(|g| g / norm).collect();
    let analytic = norm;
    let eps = 2e-3;
    let (lp, _) = loss_at(&model, &make(eps, &v), &batch, &config, &mut kept);
    let (lm, _) = loss_at(&model, &make(-eps, &v), &batch, &config, &mut kept);
    let numeric = (lp - lm) / (2.0 * eps);
    let rel = (analytic - numeric).abs() / analytic.abs().max(1e-3);
    assert!(rel < 0.05, "directional derivative: autodiff {analytic}, finite differences {numeric} (relative error {rel})");
}

#[test]
fn losses_when_nothing_is_known_masked_and_soft() {
    let dir = Scratch(std::env::temp_dir().join(format!("sgnn-test-{}-empty", std::process::id())));
    let config = tiny();
    let sampler = CropSampler::new(vec![scene(&dir.0)], config.crop.clone()).expect("sampler");
    let mut batch = sampler.sample(1, &mut SplitMix64::new(2));
    let real = batch.clone();
    for level in &mut batch.levels {
        level.occ.iter_mut().for_each(|o| *o = -1);
    }
    let dev = Device::flex().autodiff();
    let model = config.model.init(config.seed, &dev);
    let input = Sgnn::input_tensor(batch.input_coords.clone(), batch.input_sdf.clone(), &dev).expect("input");
    let (v, total) = loss_at(&model, &input, &batch, &config, &mut Vec::new());
    assert_eq!(v, 0.0);
    let _ = total.backward();
    // The soft mask trains the same cells towards empty, each counting as its weight: the dense
    // level's BCE is then the mean of softplus(logit) over its cells, at any weight.
    let maps = KernelMapCache::new();
    let out = model.forward(&SgnnInput::new(input, &batch.free_space, &dev), 1, batch.dims, &[true; 4], &maps).expect("forward");
    let soft_losses = |b: &sgnn::data::Batch, w: f32| {
        sgnn_losses(&out, &sgnn::data::Batch { unobserved_weight: w, ..b.clone() }, &[1.0; 4], true)
    };
    let logits = out.dense.occ.clone().into_data().convert::<f32>().try_into_vec::<f32>().expect("f32");
    let reference = logits.iter().map(|&x| (x as f64).exp().ln_1p()).sum::<f64>() / logits.len() as f64;
    for w in [1.0, 0.1] {
        let bce = soft_losses(&batch, w).bce[0] as f64;
        assert!((bce - reference).abs() < 1e-5 * reference.max(1.0), "weight {w}: {bce} vs {reference}");
    }
    // On the real targets a vanishing weight is the masked loss; a real one is not.
    let total = |l: &sgnn::train::Losses| l.total.clone().into_data().convert::<f32>().as_slice::<f32>().expect("f32")[0];
    let (masked, tiny, soft) = (soft_losses(&real, 0.0), soft_losses(&real, 1e-7), soft_losses(&real, 0.3));
    let (m, t, s) = (total(&masked), total(&tiny), total(&soft));
    assert!(m > 0.0 && (t - m).abs() < 1e-4 * m && (s - m).abs() > 1e-3 * m, "masked {m}, 1e-7: {t}, 0.3: {s}");
    // An empty input: the dense stage still predicts, no NaN.
    let empty = Sgnn::input_tensor(vec![], vec![], &dev).expect("empty input");
    let maps = KernelMapCache::new();
    let out = model.forward(&SgnnInput::new(empty, &batch.free_space, &dev), 1, batch.dims, &[true; 4], &maps).expect("forward");
    let l = sgnn_losses(&out, &batch, &[1.0; 4], true);
    assert!(l.total.into_data().convert::<f32>().as_slice::<f32>().expect("f32")[0].is_finite());
    let _ = Tensor::<2>::from_data(TensorData::new(vec![0.0f32; 0], [0, 1]), &dev);
}

#[test]
fn resume_reproduces_an_uninterrupted_run() {
    let dir = Scratch(std::env::temp_dir().join(format!("sgnn-test-{}-resume", std::process::id())));
    let config = tiny();
    let source = |path: &str, fingerprint: &str| DataSource {
        path: path.into(),
        kind: "pair".into(),
        room_generator_version: None,
        train_scenes: 1,
        val_scenes: 0,
        fingerprint: fingerprint.into(),
    };
    let data = TrainingData { train: vec![scene(&dir.0)], val: vec![], sources: vec![source("here", "00000000000000aa")] };
    let bar = indicatif::ProgressBar::hidden();
    let full = dir.0.join("full");
    let s = train(&config, &data, &full, &TrainOptions::default(), &bar).expect("uninterrupted run");
    assert_eq!(s.step, 8);
    let split = dir.0.join("split");
    train(&config, &data, &split, &TrainOptions { stop_at: Some(4), ..TrainOptions::default() }, &bar).expect("first half");
    // Without --resume an existing run is refused.
    assert!(train(&config, &data, &split, &TrainOptions::default(), &bar).is_err());
    // A different configuration is refused.
    let other = TrainConfig { learning_rate: 2e-3, ..config.clone() };
    assert!(train(&other, &data, &split, &TrainOptions { resume: true, ..TrainOptions::default() }, &bar).is_err());
    // Other data is refused; the same data moved to another folder is not.
    let resume = TrainOptions { resume: true, ..TrainOptions::default() };
    let other = TrainingData { train: data.train.clone(), val: vec![], sources: vec![source("here", "00000000000000bb")] };
    assert!(matches!(train(&config, &other, &split, &resume, &bar), Err(TrainError::DataMismatch(_))));
    let data = TrainingData { train: data.train.clone(), val: vec![], sources: vec![source("moved", "00000000000000aa")] };
    let s = train(&config, &data, &split, &resume, &bar).expect("resumed");
    assert_eq!((s.started_at, s.step), (4, 8), "resumes from the checkpoint written at the stop");
    let (a, b) = (read_metrics(&full), read_metrics(&split));
    assert_eq!(a.len(), 8);
    assert_eq!(b.len(), 8);
    for (x, y) in a.iter().zip(&b) {
        assert_eq!(x.step, y.step);
        assert_eq!(x.loss.to_bits(), y.loss.to_bits(), "step {}: {} vs {}", x.step, x.loss, y.loss);
        assert_eq!(x.bce, y.bce);
    }
    assert!(a.iter().any(|m| m.surface.is_some()), "the surface stage should have run");
    assert!(full.join("config.json").is_file() && full.join("latest.json").is_file());
    let png = std::fs::read(full.join("curves.png")).expect("curves.png");
    assert_eq!(&png[1..4], b"PNG");
}

#[test]
fn default_network_has_the_papers_parameter_count() {
    let model = SgnnConfig::default().init(0, &Device::flex().autodiff());
    assert_eq!(model.trainable_parameters(), 643_735);
}

#[test]
fn sgnn_train_cli_reports_bad_input() {
    let dir = Scratch(std::env::temp_dir().join(format!("sgnn-test-{}-cli", std::process::id())));
    std::fs::create_dir_all(&dir.0).expect("scratch");
    let sgnn = env!("CARGO_BIN_EXE_sgnn");
    let run = |args: &[&str]| std::process::Command::new(sgnn).args(args).output().expect("run sgnn");
    // The effective configuration: the preset with the file's fields merged in.
    let cfg = dir.0.join("c.json");
    std::fs::write(&cfg, r#"{"batch_size": 2, "crop": {"dims": [32, 32, 32]}}"#).expect("config");
    let out = run(&["train", "--config", cfg.to_str().unwrap(), "--data", "x", "-o", "y", "--print-config"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let printed: TrainConfig = serde_json::from_slice(&out.stdout).expect("printed config");
    assert_eq!((printed.batch_size, printed.crop.dims, printed.voxel_size), (2, [32, 32, 32], 0.04));
    for (body, expect) in [
        ("{not json", "not valid JSON"),
        (r#"{"batch_sise": 2}"#, "not a training configuration"),
        (r#"{"crop": {"dims": [30, 32, 32]}}"#, "multiple of 32"),
        // Sizes that would wrap a shift or overflow an allocation are refused by name.
        (r#"{"crop": {"levels": 63}}"#, "levels must be 2..=6"),
        (r#"{"crop": {"dims": [1048576, 1048576, 1048576]}}"#, "larger than 1024"),
    ] {
        std::fs::write(&cfg, body).expect("config");
        let out = run(&["train", "--config", cfg.to_str().unwrap(), "--data", "x", "-o", "y"]);
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success() && err.contains(expect) && err.contains("c.json"), "{body}: {err}");
    }
    // A run folder's saved configuration is checked before a model is built from it.
    let mut saved: serde_json::Value = serde_json::from_slice(&out.stdout).expect("printed config");
    saved["model"]["levels"] = 1.into();
    let ckpt = dir.0.join("bad-run/checkpoints/step-0000001");
    std::fs::create_dir_all(&ckpt).expect("mkdir");
    std::fs::write(dir.0.join("bad-run/config.json"), saved.to_string()).expect("config");
    std::fs::write(ckpt.join("model.bpk"), b"not a model").expect("model");
    let out = run(&["export", ckpt.to_str().unwrap(), "-o", dir.0.join("bad-bundle").to_str().unwrap()]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success() && err.contains("config.json") && err.contains("levels must be 2..=6"), "{err}");
    assert!(!dir.0.join("bad-bundle").exists());
    let out = run(&["train", "--data", dir.0.to_str().unwrap(), "-o", dir.0.join("run").to_str().unwrap()]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success() && err.contains("neither a synthetic dataset"), "{err}");
    let out = run(&["train", "--preset", "gpu", "--data", "x", "-o", "y"]);
    assert!(String::from_utf8_lossy(&out.stderr).contains("unknown preset"));
    // Every shipped configuration parses and validates.
    let configs = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("configs");
    let mut n = 0;
    for e in std::fs::read_dir(&configs).expect("configs/") {
        let p = e.expect("entry").path();
        if p.extension().is_some_and(|x| x == "json") {
            let out = run(&["train", "--config", p.to_str().unwrap(), "--data", "x", "-o", "y", "--print-config"]);
            assert!(out.status.success(), "{}: {}", p.display(), String::from_utf8_lossy(&out.stderr));
            n += 1;
        }
    }
    assert!(n >= 7, "{n} configurations");
}

#[test]
fn crops_have_pooled_level_targets_and_are_seeded() {
    let dir = Scratch(std::env::temp_dir().join(format!("sgnn-test-{}-crops", std::process::id())));
    let scene = scene(&dir.0);
    let config = tiny();
    let sampler = CropSampler::new(vec![scene.clone()], config.crop.clone()).expect("sampler");
    let a = sampler.sample(2, &mut SplitMix64::new(21));
    let b = sampler.sample(2, &mut SplitMix64::new(21));
    assert_eq!((&a.input_coords, &a.input_sdf, &a.levels), (&b.input_coords, &b.input_sdf, &b.levels), "same seed, same batch");
    let tau = scene.truncation;
    // Level 0 against the scene itself.
    let d = a.dims;
    for (bi, (_, origin)) in a.origins.iter().enumerate() {
        for x in 0..d[0] {
            for y in 0..d[1] {
                for z in 0..d[2] {
                    let v = [origin[0] + x as i32, origin[1] + y as i32, origin[2] + z as i32];
                    let i = ((bi * d[0] + x) * d[1] + y) * d[2] + z;
                    let expect = match scene.target(v) {
                        Some(t) if t >= -1.0 => i8::from(t.abs() < tau),
                        _ => -1,
                    };
                    assert_eq!(a.levels[0].occ[i], expect);
                }
            }
        }
    }
    assert!(a.input_sdf.iter().all(|s| s.abs() < tau));
    // The free-space channels: shares of the crop's own input states per dense cell (a naive
    // count over each cell's voxels).
    let stride = 1usize << (config.model.levels - 1);
    for (g, (_, origin)) in a.free_space.iter().zip(&a.origins) {
        assert_eq!(g.dims, d.map(|n| n / stride));
        for (x, y, z) in (0..g.dims[0]).flat_map(|x| (0..g.dims[1]).flat_map(move |y| (0..g.dims[2]).map(move |z| (x, y, z)))) {
            let (mut empty, mut unseen) = (0, 0);
            for o in 0..stride * stride * stride {
                let l = [x * stride + o % stride, y * stride + (o / stride) % stride, z * stride + o / (stride * stride)];
                match scene.input([0, 1, 2].map(|k| origin[k] + l[k] as i32)) {
                    Some(s) if s > 1.0 => empty += 1,
                    Some(s) if s >= -1.0 => {}
                    _ => unseen += 1,
                }
            }
            let cell = (x * g.dims[1] + y) * g.dims[2] + z;
            let n = (stride * stride * stride) as f32;
            assert_eq!((g.empty(cell), g.unobserved(cell)), (empty as f32 / n, unseen as f32 / n), "cell {x} {y} {z}");
        }
    }
    assert!(a.free_space.iter().any(|g| (0..g.data.len() / 2).any(|c| g.empty(c) > 0.0 && g.unobserved(c) > 0.0)));
    // Naive pooling reference for every coarser level.
    for r in 1..a.levels.len() {
        let (f, c) = (&a.levels[r - 1], &a.levels[r]);
        for bi in 0..a.size {
            for x in 0..c.dims[0] {
                for y in 0..c.dims[1] {
                    for z in 0..c.dims[2] {
                        let children: Vec<usize> = (0..8)
                            .map(|o| {
                                ((bi * f.dims[0] + 2 * x + (o & 1)) * f.dims[1] + 2 * y + ((o >> 1) & 1)) * f.dims[2]
                                    + 2 * z
                                    + (o >> 2)
                            })
                            .collect();
                        let i = ((bi * c.dims[0] + x) * c.dims[1] + y) * c.dims[2] + z;
                        assert_eq!(c.occ[i], children.iter().map(|&j| f.occ[j]).max().unwrap());
                        let known: Vec<f32> = children.iter().filter(|&&j| f.occ[j] >= 0).map(|&j| f.sdf[j]).collect();
                        if !known.is_empty() {
                            let mean = known.iter().sum::<f32>() / known.len() as f32;
                            assert!((c.sdf[i] - mean).abs() < 1e-5);
                        }
                        let wmax = children.iter().map(|&j| f.weight[j]).fold(0.0f32, f32::max);
                        assert_eq!(c.weight[i], wmax);
                    }
                }
            }
        }
    }
    assert_eq!(a.unobserved_weight, 0.0);
    let soft = CropConfig { unobserved_weight: 0.25, ..config.crop.clone() };
    let soft = CropSampler::new(vec![scene.clone()], soft).expect("sampler").sample(2, &mut SplitMix64::new(21));
    assert_eq!((&soft.levels, soft.unobserved_weight), (&a.levels, 0.25), "the soft mask is the loss's, not the targets'");
    let bad = CropConfig { unobserved_weight: 1.5, ..config.crop.clone() };
    assert!(bad.validate().expect_err("out of range").contains("unobserved_weight"));
    // Weighted scene choice (real_fraction): zero weight never drawn.
    let mut other = (*scene).clone();
    other.name = "other".into();
    let two = CropSampler::new(vec![scene.clone(), Arc::new(other)], config.crop.clone()).expect("sampler");
    let weighted = two.with_weights(&[0.0, 1.0]).expect("weights");
    let w = weighted.sample(6, &mut SplitMix64::new(3));
    assert!(w.origins.iter().all(|(n, _)| n == "other"), "{:?}", w.origins);
    let surface = a.levels[0].occ.iter().filter(|&&o| o == 1).count();
    let missing = a.levels[0].weight.iter().filter(|&&w| w > 1.0).count();
    assert!(surface > 0 && missing > 0 && missing < surface, "surface {surface}, missing {missing}");
}

/// Collects every float parameter's gradient (in visiting order; `None` for running statistics).
struct GradCollector<'a> {
    grads: &'a burn::tensor::Gradients,
    out: Vec<Option<Vec<f32>>>,
}

impl burn::module::ModuleVisitor for GradCollector<'_> {
    fn visit_float<const D: usize>(&mut self, param: &burn::module::Param<Tensor<D>>) {
        let g = param.val().grad(self.grads).map(|t| t.into_data().convert::<f32>().try_into_vec::<f32>().expect("f32"));
        self.out.push(g);
    }
}

/// Adds `eps` to element `index` of the `target`-th float parameter.
struct Perturb {
    target: usize,
    index: usize,
    eps: f32,
    seen: usize,
}

impl burn::module::ModuleMapper for Perturb {
    fn map_float<const D: usize>(&mut self, param: burn::module::Param<Tensor<D>>) -> burn::module::Param<Tensor<D>> {
        let i = self.seen;
        self.seen += 1;
        if i != self.target {
            return param;
        }
        let (index, eps) = (self.index, self.eps);
        param.map(|t| {
            let dims = t.dims();
            let device = t.device();
            let mut v = t.into_data().convert::<f32>().try_into_vec::<f32>().expect("f32");
            v[index] += eps;
            Tensor::<D>::from_data(TensorData::new(v, dims), &device).require_grad()
        })
    }
}

#[test]
fn full_model_weight_gradients_match_finite_differences() {
    use burn::module::Module;
    let dir = Scratch(std::env::temp_dir().join(format!("sgnn-test-{}-fdw", std::process::id())));
    let config = tiny();
    let sampler = CropSampler::new(vec![scene(&dir.0)], config.crop.clone()).expect("sampler");
    let batch = sampler.sample(2, &mut SplitMix64::new(11));
    let dev = Device::flex().autodiff();
    let model = config.model.init(config.seed, &dev);
    let input = Sgnn::input_tensor(batch.input_coords.clone(), batch.input_sdf.clone(), &dev).expect("input");
    let mut kept = Vec::new();
    let (_, total) = loss_at(&model, &input, &batch, &config, &mut kept);
    let grads = total.backward();
    let mut c = GradCollector { grads: &grads, out: Vec::new() };
    model.visit(&mut c);
    let with_grad: Vec<usize> =
        (0..c.out.len()).filter(|&i| c.out[i].as_ref().is_some_and(|g| g.iter().any(|v| *v != 0.0))).collect();
    assert!(with_grad.len() > 20, "{} parameters with gradients", with_grad.len());
    // Parameters spread over the network: encoder, dense stage, refinement, surface.
    let picks: Vec<usize> =
        [0.0, 0.2, 0.4, 0.6, 0.8, 1.0].iter().map(|q| with_grad[((with_grad.len() - 1) as f64 * q) as usize]).collect();
    let mut checked = 0;
    for &p in &picks {
        let g = c.out[p].as_ref().expect("gradient");
        let (index, &analytic) = g.iter().enumerate().max_by(|a, b| a.1.abs().total_cmp(&b.1.abs())).expect("non-empty");
        let eps = 1e-3f32;
        let plus = model.clone().map(&mut Perturb { target: p, index, eps, seen: 0 });
        let minus = model.clone().map(&mut Perturb { target: p, index, eps: -eps, seen: 0 });
        let (lp, _) = loss_at(&plus, &input, &batch, &config, &mut kept);
        let (lm, _) = loss_at(&minus, &input, &batch, &config, &mut kept);
        let numeric = (lp - lm) / (2.0 * eps);
        let rel = (analytic - numeric).abs() / analytic.abs().max(1e-2);
        eprintln!("parameter {p} element {index}: autodiff {analytic:.5}, finite differences {numeric:.5}");
        assert!(rel < 0.05, "parameter {p} element {index}: autodiff {analytic}, finite differences {numeric} (relative {rel})");
        checked += 1;
    }
    assert_eq!(checked, picks.len());
}

#[test]
fn the_learning_rate_decays_along_a_half_cosine() {
    let c =
        TrainConfig { iterations: 1000, learning_rate: 1e-3, lr_final_fraction: 0.1, lr_decay_start: 200, ..TrainConfig::cpu() };
    let lr = |s| c.learning_rate_at(s);
    assert_eq!((lr(0), lr(200)), (1e-3, 1e-3), "constant before the decay starts");
    assert!((lr(600) - 0.55e-3).abs() < 1e-12, "half way: the mean of the two rates ({})", lr(600));
    assert!((lr(1000) - 1e-4).abs() < 1e-12 && (lr(5000) - 1e-4).abs() < 1e-12, "the final rate from the last iteration on");
    assert!((201..1000).all(|s| lr(s) < lr(s - 1)), "strictly falling");
    assert_eq!(TrainConfig::cpu().learning_rate_at(7999), 1e-3, "the preset keeps SG-NN's constant rate");
    assert!(TrainConfig { lr_final_fraction: 0.0, ..TrainConfig::cpu() }.validate().is_err());
    // A resumed run may shorten or lengthen the schedule still ahead, never the part already run.
    let shorter = TrainConfig { iterations: 800, lr_decay_start: 150, ..c.clone() };
    assert!(shorter.continues(&c, 150), "the rate of iterations 0..150 is unchanged");
    assert!(!shorter.continues(&c, 180), "iterations 151..179 already ran at the old rate");
    assert!(!shorter.continues(&c, 800), "no iteration left to run");
    assert!(!TrainConfig { learning_rate: 2e-3, ..c.clone() }.continues(&c, 10), "other fields must match");
    assert!(!TrainConfig { seed: 1, ..shorter.clone() }.continues(&c, 100));
    assert!(c.continues(&c, 5000), "the same configuration always continues");
}

#[test]
fn an_absurd_level_schedule_weights_and_plots_without_overflow() {
    // `level_iterations` comes from a run folder's config.json; `h · level_iterations` once
    // overflowed for a huge value (`sgnn curves` on such a folder panicked in a debug build).
    let huge = ScheduleConfig { level_iterations: usize::MAX / 2, fade: 100, surface_weight: 1.0 };
    assert_eq!(huge.weights(10, 3), vec![1.0, 0.0, 0.0, 0.0], "levels past the first never enter");
    let png = sgnn::train::render_curves(&[], 1000, usize::MAX / 2, 6);
    assert!(png.starts_with(b"\x89PNG"), "a plot without the level ticks");
}

#[test]
fn every_validated_model_is_kept_for_choosing_the_shipped_step() {
    let dir = Scratch(std::env::temp_dir().join(format!("sgnn-test-{}-validated", std::process::id())));
    let config = TrainConfig { validate_every: 4, validation_crops: 2, checkpoint_every: 4, ..tiny() };
    let source = DataSource {
        path: "here".into(),
        kind: "pair".into(),
        room_generator_version: None,
        train_scenes: 1,
        val_scenes: 1,
        fingerprint: "00000000000000aa".into(),
    };
    let s = scene(&dir.0);
    let data = TrainingData { train: vec![s.clone()], val: vec![s], sources: vec![source] };
    let run = dir.0.join("run");
    train(&config, &data, &run, &TrainOptions::default(), &indicatif::ProgressBar::hidden()).expect("run");
    for step in [4, 8] {
        let v = run.join(format!("validated/step-{step:07}"));
        let c = run.join(format!("checkpoints/step-{step:07}"));
        // The validated model is the checkpoint's model of the same step, byte for byte.
        assert_eq!(
            std::fs::read(v.join("model.bpk")).expect("validated"),
            std::fs::read(c.join("model.bpk")).expect("checkpoint")
        );
        let (_, _, state, _) = sgnn::export::load_trained(&v).expect("a validated model exports");
        assert_eq!(state.step, step);
    }
    assert_eq!(read_metrics(&run).iter().filter(|m| m.kind == "val").count(), 2);
}

#[test]
fn a_training_scene_spanning_more_than_the_cell_budget_is_refused_before_allocating() {
    use sgnn::runtime::fusion::{TsdfVolume, VoxelGrid};
    use sgnn::runtime::geometry::UpAlignment;
    // Two voxels at opposite corners of the coordinate range: a few hundred bytes on disk, a
    // bounding box of ~2^53 cells.
    let mut v = TsdfVolume::new(VoxelGrid { voxel_size: 0.04, alignment: UpAlignment::NONE }, 3.0);
    for p in [[-100_000, -100_000, -100_000], [100_000, 100_000, 100_000]] {
        v.set_fused(p, 1.0, 1.0).expect("in range");
    }
    let err = SceneGrid::from_volumes("far", &v, &v, None).err().unwrap_or_default();
    assert!(err.contains("more than") && err.contains("cells"), "{err}");
    // A scene inside the budget still loads.
    let mut near = TsdfVolume::new(*v.grid(), 3.0);
    near.set_fused([0, 0, 0], 1.0, 1.0).expect("in range");
    assert!(SceneGrid::from_volumes("near", &near, &near, None).is_ok());
}
