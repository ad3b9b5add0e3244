//! The training loop: progressive growing, Adam, metrics log, validation, atomic checkpoints,
//! exact resume.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Instant;

use burn::module::Module;
use burn::optim::{AdamConfig, GradientsParams, ModuleOptimizer};
use burn::tensor::Device;
use indicatif::ProgressBar;
use sgnn_runtime::SplitMix64;
use sgnn_runtime::sparse::{CoordError, KernelMapCache};

use super::{
    CheckpointError, CheckpointState, Losses, TrainConfig, checkpoint_step, latest_checkpoint, load_checkpoint, save_checkpoint,
    save_validated, sgnn_losses,
};
use crate::data::{Batch, CropSampler};
use crate::model::Sgnn;
use crate::train::{DataSource, TrainingData, write_curves};

/// Why training stopped.
#[derive(Debug, thiserror::Error)]
pub enum TrainError {
    /// The configuration is invalid.
    #[error("configuration: {0}")]
    Config(String),
    /// File system.
    #[error("{path}: {source}")]
    Io {
        /// The path.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// A checkpoint failed.
    #[error(transparent)]
    Checkpoint(#[from] CheckpointError),
    /// Sites left the coordinate range.
    #[error(transparent)]
    Coord(#[from] CoordError),
    /// The run folder holds a different configuration.
    #[error(
        "{0}: the run was started with a different configuration; use a new run folder or the same config (only the schedule \
         still ahead — iterations, lr_decay_start, lr_final_fraction — may change, if the learning rate of every iteration \
         already run stays the same)"
    )]
    ConfigMismatch(PathBuf),
    /// The run was started on other data (its `data.json` differs).
    #[error(
        "{0}: the run was started on other data (scene names or sizes differ); resume it on the same data or use a new run folder"
    )]
    DataMismatch(PathBuf),
    /// The run folder already holds a run and `--resume` was not given.
    #[error("{0}: already holds a run (latest.json); pass --resume to continue it or choose another folder")]
    Exists(PathBuf),
    /// The loss became NaN or infinite.
    #[error("iteration {0}: the loss is not finite")]
    NotFinite(usize),
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> TrainError + '_ {
    move |source| TrainError::Io { path: path.into(), source }
}

/// One line of `metrics.jsonl`.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct MetricsLine {
    /// `"train"` or `"val"`.
    pub kind: String,
    /// Iteration (1-based: after this many updates).
    pub step: usize,
    /// Total loss.
    pub loss: f32,
    /// Occupancy BCE per level that ran.
    pub bce: Vec<f32>,
    /// Distance ℓ1 per level that ran.
    pub l1: Vec<f32>,
    /// Final surface ℓ1.
    pub surface: Option<f32>,
    /// IoU per level that ran.
    pub iou: Vec<f32>,
    /// Level weights used.
    pub weights: Vec<f32>,
    /// Seconds for this iteration (train) or the whole validation (val).
    pub seconds: f64,
    /// Seconds of a training iteration's phases: crop sampling, forward + losses, backward,
    /// optimizer step (absent in lines written before it existed).
    #[serde(default)]
    pub phases: [f64; 4],
    /// Of these, seconds inside the runtime's sparse-convolution kernels (forward and both
    /// gradients) and building kernel maps (absent in lines written before they existed).
    #[serde(default)]
    pub sparse_kernels: f64,
    /// Seconds building kernel maps.
    #[serde(default)]
    pub kernel_maps: f64,
}

impl MetricsLine {
    fn new(kind: &str, step: usize, l: &Losses, weights: &[f32], seconds: f64) -> MetricsLine {
        let loss = l.total.clone().into_data().convert::<f32>().as_slice::<f32>().ok().and_then(|s| s.first().copied());
        MetricsLine {
            kind: kind.into(),
            step,
            loss: loss.unwrap_or(f32::NAN),
            bce: l.bce.clone(),
            l1: l.l1.clone(),
            surface: l.surface,
            iou: l.iou.clone(),
            weights: weights.to_vec(),
            seconds,
            phases: [0.0; 4],
            sparse_kernels: 0.0,
            kernel_maps: 0.0,
        }
    }
}

/// Reads `metrics.jsonl` (skipping a torn last line).
pub fn read_metrics(run: &Path) -> Vec<MetricsLine> {
    std::fs::read_to_string(run.join("metrics.jsonl"))
        .unwrap_or_default()
        .lines()
        .filter_map(|l| serde_json::from_str(l).ok())
        .collect()
}

/// What a finished (or stopped) run reports.
#[derive(Clone, Debug)]
pub struct TrainSummary {
    /// Iterations completed.
    pub step: usize,
    /// Iteration this invocation started from.
    pub started_at: usize,
    /// Seconds of this invocation.
    pub seconds: f64,
    /// The last checkpoint.
    pub checkpoint: PathBuf,
    /// Parameter count.
    pub parameters: usize,
}

/// Options of one invocation.
#[derive(Clone, Debug, Default)]
pub struct TrainOptions {
    /// Continue from the run's latest checkpoint.
    pub resume: bool,
    /// Stop after this iteration even if the configuration asks for more (for tests and
    /// time-boxed sessions); the run can be resumed.
    pub stop_at: Option<usize>,
}

fn batch_input(batch: &Batch, device: &Device) -> Result<crate::model::SgnnInput, CoordError> {
    Sgnn::input(batch.input_coords.clone(), batch.input_sdf.clone(), &batch.free_space, device)
}

/// Trains (or continues) the run in `run` on `data`.
pub fn train(
    config: &TrainConfig,
    data: &TrainingData,
    run: &Path,
    options: &TrainOptions,
    progress: &ProgressBar,
) -> Result<TrainSummary, TrainError> {
    config.validate().map_err(TrainError::Config)?;
    std::fs::create_dir_all(run).map_err(io(run))?;
    let config_path = run.join("config.json");
    let config_json = serde_json::to_string_pretty(config).unwrap_or_default();
    let existing = latest_checkpoint(run)?;
    if existing.is_some() && !options.resume {
        return Err(TrainError::Exists(run.into()));
    }
    if config_path.exists()
        && let Some(dir) = &existing
    {
        let saved: Option<TrainConfig> = std::fs::read_to_string(&config_path).ok().and_then(|t| serde_json::from_str(&t).ok());
        let step = checkpoint_step(dir)?;
        if !saved.is_some_and(|s| config.continues(&s, step)) {
            return Err(TrainError::ConfigMismatch(config_path));
        }
    }
    // What the run trains on: a resumed run must see the same scenes (moved folders are fine).
    let data_path = run.join("data.json");
    if existing.is_some() {
        let saved: Option<Vec<DataSource>> = std::fs::read_to_string(&data_path).ok().and_then(|t| serde_json::from_str(&t).ok());
        if let Some(saved) = saved {
            let same = saved.len() == data.sources.len() && saved.iter().zip(&data.sources).all(|(a, b)| a.same_data(b));
            if !same {
                return Err(TrainError::DataMismatch(data_path));
            }
        }
    }
    sgnn_runtime::atomic_write_bytes(&config_path, config_json.as_bytes()).map_err(io(&config_path))?;
    let data_json = serde_json::to_string_pretty(&data.sources).unwrap_or_default();
    sgnn_runtime::atomic_write_bytes(&data_path, data_json.as_bytes()).map_err(io(&data_path))?;

    let device = Device::flex().autodiff();
    let mut model = config.model.init(config.seed, &device);
    let parameters = model.trainable_parameters();
    log::info!("model: {parameters} trainable parameters");
    let mut optimizer: ModuleOptimizer = AdamConfig::new().with_epsilon(1e-8).init();
    let mut state = CheckpointState { step: 0, rng_state: config.seed ^ 0xC0_FFEE, train_seconds: 0.0 };
    if let Some(dir) = existing.filter(|_| options.resume) {
        let (m, o, s) = load_checkpoint(&dir, model, optimizer)?;
        (model, optimizer, state) = (m, o, s);
        log::info!("resumed from {} at iteration {}", dir.display(), state.step);
    }
    // Metrics: drop lines written after the checkpoint we resume from.
    let metrics_path = run.join("metrics.jsonl");
    let kept: Vec<MetricsLine> = read_metrics(run).into_iter().filter(|m| m.step <= state.step).collect();
    let mut text = String::new();
    for m in &kept {
        text.push_str(&serde_json::to_string(m).unwrap_or_default());
        text.push('\n');
    }
    sgnn_runtime::atomic_write_bytes(&metrics_path, text.as_bytes()).map_err(io(&metrics_path))?;
    let mut metrics = std::fs::OpenOptions::new().append(true).open(&metrics_path).map_err(io(&metrics_path))?;

    let mut sampler = CropSampler::new(data.train.clone(), config.crop.clone()).map_err(TrainError::Config)?;
    let n_real = data.train.iter().filter(|s| !s.has_ground_truth()).count();
    let n_syn = data.train.len() - n_real;
    if config.real_fraction > 0.0 && n_real > 0 && n_syn > 0 {
        let (wr, ws) = (config.real_fraction / n_real as f64, (1.0 - config.real_fraction) / n_syn as f64);
        let weights: Vec<f64> = data.train.iter().map(|s| if s.has_ground_truth() { ws } else { wr }).collect();
        sampler = sampler.with_weights(&weights).map_err(TrainError::Config)?;
    }
    let val = if data.val.is_empty() || config.validate_every == 0 {
        None
    } else {
        let s = CropSampler::new(data.val.clone(), config.crop.clone()).map_err(TrainError::Config)?;
        let mut vrng = SplitMix64::new(config.seed ^ 0x7A1);
        let batches: Vec<Batch> = (0..config.validation_crops.div_ceil(config.batch_size))
            .map(|_| s.sample(config.batch_size.min(config.validation_crops.max(1)), &mut vrng))
            .collect();
        Some(batches)
    };

    let end = options.stop_at.map_or(config.iterations, |s| s.min(config.iterations));
    let started_at = state.step;
    let t0 = Instant::now();
    let mut rng = SplitMix64::new(state.rng_state);
    let levels = config.model.levels;
    let sdf_terms = !config.model.occupancy_only;
    progress.set_length(config.iterations as u64);
    progress.set_position(state.step as u64);
    let mut last_checkpoint = run.join("checkpoints");
    while state.step < end {
        let it0 = Instant::now();
        let k0 = crate::sparse::sparse_kernel_seconds();
        let batch = sampler.sample(config.batch_size, &mut rng);
        let t_data = it0.elapsed().as_secs_f64();
        let weights = config.schedule.weights(state.step, levels);
        let run_levels: Vec<bool> = weights.iter().map(|&w| w > 0.0).collect();
        let maps = KernelMapCache::new();
        let input = batch_input(&batch, &device)?;
        let out = model.forward(&input, batch.size, batch.dims, &run_levels, &maps)?;
        let losses = sgnn_losses(&out, &batch, &weights, sdf_terms);
        let line = MetricsLine::new("train", state.step + 1, &losses, &weights, 0.0);
        if !line.loss.is_finite() {
            return Err(TrainError::NotFinite(state.step + 1));
        }
        let t_forward = it0.elapsed().as_secs_f64();
        let grads = GradientsParams::from_grads(losses.total.backward(), &model);
        let t_backward = it0.elapsed().as_secs_f64();
        model = optimizer.step(config.learning_rate_at(state.step), model, grads);
        state.step += 1;
        state.rng_state = rng.state();
        let seconds = it0.elapsed().as_secs_f64();
        state.train_seconds += seconds;
        let phases = [t_data, t_forward - t_data, t_backward - t_forward, seconds - t_backward];
        let sparse_kernels = crate::sparse::sparse_kernel_seconds() - k0;
        let line = MetricsLine { seconds, phases, sparse_kernels, kernel_maps: maps.stats().build_seconds, ..line };
        writeln!(metrics, "{}", serde_json::to_string(&line).unwrap_or_default()).map_err(io(&metrics_path))?;
        progress.set_position(state.step as u64);
        progress.set_message(format!(
            "loss {:.4} | iou {} | {:.2} s/it",
            line.loss,
            line.iou.iter().map(|v| format!("{v:.2}")).collect::<Vec<_>>().join(" "),
            seconds
        ));
        if let Some(val) = &val
            && state.step.is_multiple_of(config.validate_every)
        {
            let vl = validate(&model, val, &weights, sdf_terms, state.step)?;
            writeln!(metrics, "{}", serde_json::to_string(&vl).unwrap_or_default()).map_err(io(&metrics_path))?;
            save_validated(run, &model, &state)?;
        }
        if state.step.is_multiple_of(config.checkpoint_every) || state.step == end {
            metrics.sync_data().map_err(io(&metrics_path))?;
            last_checkpoint = save_checkpoint(run, &model, &optimizer, &state, 2)?;
            let curves = read_metrics(run);
            write_curves(run, &curves, config.iterations, config.schedule.level_iterations, levels)
                .map_err(io(&run.join("curves.png")))?;
        }
    }
    Ok(TrainSummary {
        step: state.step,
        started_at,
        seconds: t0.elapsed().as_secs_f64(),
        checkpoint: last_checkpoint,
        parameters,
    })
}

/// Mean losses over fixed validation batches, in inference mode (running batch-norm statistics).
fn validate(model: &Sgnn, batches: &[Batch], weights: &[f32], sdf_terms: bool, step: usize) -> Result<MetricsLine, TrainError> {
    let t = Instant::now();
    let m = model.valid();
    let device = Device::flex();
    let levels = m.levels();
    let all = vec![true; levels + 1];
    let mut acc: Option<MetricsLine> = None;
    for batch in batches {
        let maps = KernelMapCache::new();
        let out = m.forward(&batch_input(batch, &device)?, batch.size, batch.dims, &all, &maps)?;
        let l = sgnn_losses(&out, batch, &vec![1.0; levels + 1], sdf_terms);
        let line = MetricsLine::new("val", step, &l, weights, 0.0);
        acc = Some(match acc {
            None => line,
            Some(mut a) => {
                a.loss += line.loss;
                let add = |a: &mut Vec<f32>, b: &[f32]| {
                    a.resize(a.len().max(b.len()), 0.0);
                    a.iter_mut().zip(b).for_each(|(x, y)| *x += y);
                };
                add(&mut a.bce, &line.bce);
                add(&mut a.l1, &line.l1);
                add(&mut a.iou, &line.iou);
                a.surface = match (a.surface, line.surface) {
                    (Some(x), Some(y)) => Some(x + y),
                    (x, y) => x.or(y),
                };
                a
            }
        });
    }
    let n = batches.len().max(1) as f32;
    let mut a = acc.unwrap_or_else(|| MetricsLine {
        kind: "val".into(),
        step,
        loss: 0.0,
        bce: vec![],
        l1: vec![],
        surface: None,
        iou: vec![],
        weights: weights.to_vec(),
        seconds: 0.0,
        phases: [0.0; 4],
        sparse_kernels: 0.0,
        kernel_maps: 0.0,
    });
    a.loss /= n;
    a.bce.iter_mut().chain(a.l1.iter_mut()).chain(a.iou.iter_mut()).for_each(|v| *v /= n);
    a.surface = a.surface.map(|s| s / n);
    a.seconds = t.elapsed().as_secs_f64();
    Ok(a)
}
