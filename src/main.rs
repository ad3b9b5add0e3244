//! `sgnn`: the SG-NN toolchain command line.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::Context;
use clap::{Parser, Subcommand};
use sgnn::data::{PairOptions, make_scan_pair};
use sgnn::runtime::fusion::FusionParams;
use sgnn::runtime::geometry::UpAlignment;
use sgnn::runtime::scan::{FrameSelection, read_gravity};

/// The SG-NN toolchain: training data, training, export, evaluation.
#[derive(Debug, Parser)]
#[command(name = "sgnn", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Training data.
    #[command(subcommand)]
    Data(DataCommand),
    /// Train SG-NN self-supervised on incomplete scans (progressive, checkpointed, resumable).
    Train {
        /// Configuration (JSON) merged onto the preset: fields missing from the file keep the
        /// preset's values.
        #[arg(long)]
        config: Option<PathBuf>,
        /// The base configuration: `cpu` (4 cm, 32×32×64 crops, ≈4 h on 2 cores) or `paper`
        /// (2 cm, 64×64×128, batch 8).
        #[arg(long, default_value = "cpu")]
        preset: String,
        /// Data: a synthetic dataset folder (dataset.json) or a scan pair folder (input.tsdf +
        /// target.tsdf, from `sgnn data real`); repeat to mix.
        #[arg(long, required_unless_present = "print_config")]
        data: Vec<PathBuf>,
        /// Run folder: config.json, data.json (what it trains on), checkpoints/, latest.json, metrics.jsonl.
        #[arg(short, long, required_unless_present = "print_config")]
        output: Option<PathBuf>,
        /// Continue from the run's latest checkpoint.
        #[arg(long)]
        resume: bool,
        /// Stop after this iteration (resumable); default: the configured total.
        #[arg(long)]
        stop_at: Option<usize>,
        /// Print the effective configuration and exit.
        #[arg(long)]
        print_config: bool,
    },
    /// Export a trained model as a bundle for `sgnn-infer complete`: manifest.json (format
    /// version, voxel size, levels, widths, thresholds, checksums, the layer plan), dense.onnx
    /// (the dense coarse U-Net, batch norm folded) and sparse.safetensors (GEMM-ready weights).
    Export {
        /// A run folder (its latest checkpoint) or a checkpoint folder (RUN/checkpoints/step-N).
        checkpoint: PathBuf,
        /// The bundle folder to write (replaced if present).
        #[arg(short, long)]
        output: PathBuf,
    },
    /// Complete a whole scene with a checkpoint through burn (the reference implementation):
    /// writes the completed TSDF and, optionally, every level's output as golden JSON.
    Predict {
        /// A run folder or a checkpoint folder.
        checkpoint: PathBuf,
        /// The input TSDF (fused at the model's voxel size).
        input: PathBuf,
        /// The completed TSDF (.tsdf).
        #[arg(short, long)]
        output: Option<PathBuf>,
        /// Write every level's sites and values as JSON (golden outputs for the runtime).
        #[arg(long)]
        golden: Option<PathBuf>,
    },
    /// Evaluate a bundle on held-out scenes through the portable runtime: the paper's four ℓ1
    /// metrics against the target scans, the same against the ground truth and surface metrics
    /// (synthetic scenes); the input scan as a baseline. Writes scenes/*.json, summary.md,
    /// summary.json and renders/*.png.
    Eval {
        /// The bundle folder (evaluated through the portable runtime).
        #[arg(short, long, required_unless_present = "checkpoint", conflicts_with = "checkpoint")]
        model: Option<PathBuf>,
        /// Or a run / checkpoint folder, evaluated through burn (the reference implementation).
        #[arg(long)]
        checkpoint: Option<PathBuf>,
        /// A synthetic dataset (its `--split` scenes are evaluated).
        #[arg(long)]
        data: Option<PathBuf>,
        /// The split of `--data`.
        #[arg(long, default_value = "test")]
        split: String,
        /// Real scan pairs (input.tsdf + target.tsdf, from `sgnn data real`); repeatable.
        #[arg(long)]
        real: Vec<PathBuf>,
        /// Render this many scenes (input | prediction | target | GT).
        #[arg(long, default_value_t = 4)]
        renders: usize,
        /// Add the Poisson baseline: a Python with open3d (runs scripts/poisson_baseline.py).
        #[arg(long)]
        poisson: Option<PathBuf>,
        /// Octree depth of the Poisson baseline.
        #[arg(long, default_value_t = 9)]
        poisson_depth: u32,
        /// Density quantiles at which the Poisson baseline is also trimmed (comma-separated;
        /// methods `poisson-trim0.5%` …; `none` for the untrimmed only). Each --rule also cuts
        /// the untrimmed Poisson (method `poisson-RULE`, blended into the scan).
        #[arg(long, default_value = "0.005,0.02", value_parser = parse_trims)]
        poisson_trim: Trims,
        /// Override the bundle's occupancy threshold on the logit.
        #[arg(long, requires = "model", allow_negative_numbers = true)]
        occupancy_threshold: Option<f32>,
        /// Also score the model under a completion rule of `sgnn-infer complete --keep`
        /// (e.g. `gap:M`, `reach:M`, `rise:M`; methods `sgnn-RULE` and `blended-RULE`); repeatable.
        #[arg(long, value_parser = parse_rule)]
        rule: Vec<sgnn::runtime::bundle::CompletionRule>,
        /// Also score the completion `sgnn-infer complete --min-precision P` keeps (methods
        /// `sgnn-minprecP`, `blended-minprecP`; a bundle with a calibrated acceptance); repeatable.
        #[arg(long, requires = "model")]
        min_precision: Vec<f32>,
        /// Complete every scene at this many quarter turns about the up axis (1–4) and keep the
        /// voxels at least --votes of the completions predict (a bundle only; every method).
        #[arg(long, requires = "model")]
        turns: Option<usize>,
        /// Votes a voxel needs with --turns (default: a strict majority, turns / 2 + 1).
        #[arg(long, requires = "turns")]
        votes: Option<usize>,
        /// Output folder.
        #[arg(short, long)]
        output: PathBuf,
    },
    /// Choose a bundle's occupancy threshold on validation scenes: runs the bundle at each
    /// threshold, writes calibration.md / calibration.json with the model's means per threshold,
    /// and with --apply stores the best one in the bundle's manifest.
    Calibrate {
        /// The bundle folder.
        #[arg(short, long)]
        model: PathBuf,
        /// A synthetic dataset (its `--split` scenes are used).
        #[arg(long)]
        data: PathBuf,
        /// The split of `--data` (never the test split the numbers are reported on).
        #[arg(long, default_value = "val")]
        split: String,
        /// Occupancy thresholds on the logit to try, comma-separated.
        #[arg(long, value_delimiter = ',', allow_negative_numbers = true, default_value = "-1,-0.5,0,0.5,1,1.5,2,3")]
        thresholds: Vec<f32>,
        /// What to optimise: chamfer (Chamfer-ℓ1 vs the GT surface: accuracy and completeness
        /// weighed equally), f-score1 (F@1 vs the GT surface; favours precision) or target-l1
        /// (ℓ1 vs the target scans; blind where no target observed).
        #[arg(long, default_value = "chamfer")]
        objective: sgnn::eval::Objective,
        /// Fit the calibrated acceptance of completed voxels instead (a logistic model over the
        /// network's logit and what the scan shows around each voxel, against the GT: the
        /// `_CONFIDENCE` of completed surface and `sgnn-infer complete --min-precision`);
        /// --thresholds and --objective do not apply.
        #[arg(long)]
        acceptance: bool,
        /// With --acceptance: also fit on the completion under this rule (e.g. the default
        /// `gap:4|reach:0.5,conf:0.8|rise:1`, whose `_CONFIDENCE` it then rates); repeatable.
        #[arg(long, requires = "acceptance", value_parser = parse_rule)]
        rule: Vec<sgnn::runtime::bundle::CompletionRule>,
        /// Write the best threshold (or the fitted acceptance) into the bundle's manifest.json,
        /// with the provenance.
        #[arg(long)]
        apply: bool,
        /// Report folder.
        #[arg(short, long)]
        output: PathBuf,
    },
    /// Re-render a run's curves.png (loss curves, validation IoU per level) from metrics.jsonl.
    Curves {
        /// The run folder.
        run: PathBuf,
    },
}

#[derive(Debug, Subcommand)]
enum DataCommand {
    /// Generate synthetic scenes with complete ground truth: per scene a procedural room
    /// (scene.json), a handheld scan with sensor noise (scan/, this project's layout) and the
    /// gt / target (all frames) / input (a subset) TSDFs; splits train/val/test by scene index.
    Generate {
        /// Number of scenes.
        #[arg(long, default_value_t = 10)]
        scenes: usize,
        /// Dataset seed (same seed → byte-identical files).
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Frames per scan.
        #[arg(long, default_value_t = 100)]
        frames: usize,
        /// The input's frames (see `sgnn-infer fuse --help`).
        #[arg(long, default_value = "random:0.5")]
        input_frames: String,
        /// Voxel edge, metres (the CPU default model trains at 4 cm; the paper used 2 cm).
        #[arg(long, default_value_t = 0.02)]
        voxel_size: f32,
        /// Furniture per 4 m² of floor.
        #[arg(long, default_value_t = 1.0)]
        density: f64,
        /// Put every scene into this split (train, val or test) instead of 80/10/10.
        #[arg(long, value_parser = ["train", "val", "test"])]
        split: Option<String>,
        /// Camera path: handheld (a walk, ScanNet-like) or panoramas (tripod turns at 3 stations,
        /// Matterport-like; about --frames frames).
        #[arg(long, default_value = "handheld", value_parser = ["handheld", "panoramas"])]
        trajectory: String,
        /// Depth resolution WIDTHxHEIGHT (4:3).
        #[arg(long, default_value = "320x240")]
        resolution: String,
        /// Noise-free depth (no sensor model: exact depth, no quantisation or dropout).
        #[arg(long)]
        ideal_sensor: bool,
        /// Delete each scene's rendered scan after fusing it (keeps the TSDFs; about half the disk).
        #[arg(long)]
        no_scan: bool,
        /// Share of the room's longer side the camera path stays in (0–1]: below 1 the scan
        /// covers part of the room and its far end lies beyond the 4 m depth range.
        #[arg(long, default_value_t = 1.0)]
        coverage: f64,
        /// Share of the handheld walk's frames that look up at the upper walls and the ceiling's
        /// edge (0–1); the others look at 0.3–1.2 m above the floor, so at 0 no frame sees a
        /// ceiling.
        #[arg(long, default_value_t = 0.0)]
        look_up: f64,
        /// Output folder.
        #[arg(short, long)]
        output: PathBuf,
    },
    /// Scan a triangle mesh (OBJ or PLY, metres) like a synthetic room: handheld walk, sensor
    /// model, scan/, target.tsdf, input.tsdf, gt.tsdf (the mesh's truncation band), preview.png.
    Mesh {
        /// The mesh file (.obj or .ply).
        mesh: PathBuf,
        /// Output folder.
        #[arg(short, long)]
        output: PathBuf,
        /// Frames of the handheld walk.
        #[arg(long, default_value_t = 100)]
        frames: usize,
        /// Seed of the trajectory and the noise.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// The input's frames.
        #[arg(long, default_value = "random:0.5")]
        input_frames: String,
        /// Voxel edge, metres.
        #[arg(long, default_value_t = 0.02)]
        voxel_size: f32,
        /// The mesh is Y-up (rotated to z-up).
        #[arg(long)]
        y_up: bool,
    },
    /// Make a self-supervised input/target pair from a real scan: input.tsdf (a subset of the
    /// frames) and target.tsdf (all frames), on one grid.
    Real {
        /// The scan folder (any layout `sgnn-infer fuse` reads).
        scan: PathBuf,
        /// Output folder.
        #[arg(short, long)]
        output: PathBuf,
        /// The input's frames (see `sgnn-infer fuse --help`).
        #[arg(long, default_value = "random:0.5")]
        input_frames: String,
        /// Voxel edge, metres.
        #[arg(long, default_value_t = 0.02)]
        voxel_size: f32,
        /// Truncation, voxels.
        #[arg(long, default_value_t = 3.0)]
        trunc: f32,
        /// Gravity file (pointing down, like 7-Scenes' gravity-direction.txt).
        #[arg(long)]
        gravity: Option<PathBuf>,
    },
}

fn main() -> ExitCode {
    env_logger::Builder::from_env(env_logger::Env::default().default_filter_or("warn")).init();
    match run(Cli::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(err) => {
            eprintln!("error: {}", sgnn::runtime::error_chain(err.as_ref()));
            ExitCode::FAILURE
        }
    }
}

fn train_config(config: Option<PathBuf>, preset: &str) -> anyhow::Result<sgnn::train::TrainConfig> {
    let base = sgnn::train::TrainConfig::preset(preset)
        .ok_or_else(|| anyhow::anyhow!("unknown preset {preset:?} (expected cpu or paper)"))?;
    let Some(path) = config else { return Ok(base) };
    let text = std::fs::read_to_string(&path).with_context(|| format!("reading {}", path.display()))?;
    // Fields missing from the file keep the preset's values.
    let mut merged = serde_json::to_value(&base)?;
    let patch: serde_json::Value = serde_json::from_str(&text).with_context(|| format!("{}: not valid JSON", path.display()))?;
    merge(&mut merged, patch);
    let config: sgnn::train::TrainConfig =
        serde_json::from_value(merged).with_context(|| format!("{}: not a training configuration", path.display()))?;
    config.validate().map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
    Ok(config)
}

/// The scene folders (input.tsdf + target.tsdf) of `data/split`, sorted.
fn split_scenes(data: &std::path::Path, split: &str) -> anyhow::Result<Vec<PathBuf>> {
    let split_dir = data.join(split);
    let mut v: Vec<PathBuf> = std::fs::read_dir(&split_dir)
        .with_context(|| split_dir.display().to_string())?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.join("input.tsdf").is_file() && p.join("target.tsdf").is_file())
        .collect();
    v.sort();
    anyhow::ensure!(!v.is_empty(), "{}: no scenes (input.tsdf + target.tsdf)", split_dir.display());
    Ok(v)
}

/// `sgnn calibrate --acceptance`: fits the acceptance on the `split` scenes of `data`, writes
/// acceptance.md / acceptance.json to `output` and, with `apply`, the model into the bundle.
fn fit_acceptance(
    model: &Path,
    data: &Path,
    split: &str,
    rules: &[sgnn::runtime::bundle::CompletionRule],
    apply: bool,
    output: &Path,
) -> anyhow::Result<()> {
    let t0 = std::time::Instant::now();
    let mut bundle = sgnn::runtime::bundle::Bundle::load(model)?;
    let dirs = split_scenes(data, split)?;
    std::fs::create_dir_all(output).with_context(|| output.display().to_string())?;
    let bar = indicatif::ProgressBar::new(dirs.len() as u64).with_style(
        indicatif::ProgressStyle::with_template(
            "fitting the acceptance [{bar:30}] {pos}/{len} {elapsed_precise} eta {eta} {msg}",
        )
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar())
        .progress_chars("=> "),
    );
    let source = serde_json::json!({ "data": data.display().to_string(), "split": split, "scenes": dirs.len() });
    let fitted = sgnn::eval::fit_on_scenes(&bundle, &dirs, rules, source, &bar)?;
    bar.finish_and_clear();
    let md = format!(
        "# Calibrated acceptance of {}\n\n{} `{split}` scenes of {}, {:.1} s.\n\n{}",
        model.display(),
        dirs.len(),
        data.display(),
        t0.elapsed().as_secs_f64(),
        fitted.table()
    );
    let p = output.join("acceptance.md");
    sgnn::runtime::atomic_write_bytes(&p, md.as_bytes()).with_context(|| p.display().to_string())?;
    let p = output.join("acceptance.json");
    sgnn::runtime::atomic_write_bytes(&p, serde_json::to_string_pretty(&fitted)?.as_bytes())
        .with_context(|| p.display().to_string())?;
    println!("{md}");
    if apply {
        bundle.manifest.acceptance = Some(fitted.model);
        let p = write_manifest(model, &bundle.manifest)?;
        println!("wrote the acceptance into {}", p.display());
    }
    Ok(())
}

/// Replaces the bundle folder `model`'s manifest.json (atomically) with `m`; returns its path.
fn write_manifest(model: &Path, m: &sgnn::runtime::bundle::Manifest) -> anyhow::Result<PathBuf> {
    let p = model.join("manifest.json");
    let text = serde_json::to_string_pretty(m)?;
    sgnn::runtime::atomic_write_bytes(&p, text.as_bytes()).with_context(|| p.display().to_string())?;
    Ok(p)
}

/// `sgnn eval --poisson-trim`: density quantiles in (0, 1), or none.
#[derive(Clone, Debug)]
struct Trims(Vec<f64>);

fn parse_trims(text: &str) -> Result<Trims, String> {
    if text == "none" {
        return Ok(Trims(Vec::new()));
    }
    text.split(',')
        .map(|q| match q.trim().parse::<f64>() {
            Ok(v) if v > 0.0 && v < 1.0 => Ok(v),
            _ => Err(format!("expected density quantiles in (0, 1) joined by `,` (e.g. 0.005,0.02) or `none`, got `{q}`")),
        })
        .collect::<Result<Vec<_>, _>>()
        .map(Trims)
}

fn parse_rule(text: &str) -> Result<sgnn::runtime::bundle::CompletionRule, String> {
    match sgnn::runtime::bundle::CompletionRule::parse(text) {
        Ok(Some(rule)) => Ok(rule),
        Ok(None) => {
            Err("`all` is the model itself (always scored as `sgnn`); give a rule such as gap:M, reach:M or rise:M".into())
        }
        Err(e) => Err(e.to_string()),
    }
}

fn parse_resolution(s: &str) -> anyhow::Result<[u32; 2]> {
    let parts: Vec<u32> = s
        .split('x')
        .map(str::parse)
        .collect::<Result<_, _>>()
        .with_context(|| format!("--resolution {s:?}: expected WIDTHxHEIGHT"))?;
    match parts[..] {
        [w, h] if (32..=4096).contains(&w) && (24..=4096).contains(&h) && w * 3 == h * 4 => Ok([w, h]),
        _ => anyhow::bail!("--resolution {s:?}: expected a 4:3 WIDTHxHEIGHT such as 320x240 or 640x480"),
    }
}

fn merge(base: &mut serde_json::Value, patch: serde_json::Value) {
    match (base, patch) {
        (serde_json::Value::Object(b), serde_json::Value::Object(p)) => {
            for (k, v) in p {
                merge(b.entry(k).or_insert(serde_json::Value::Null), v);
            }
        }
        (b, p) => *b = p,
    }
}

fn run(cli: Cli) -> anyhow::Result<()> {
    match cli.command {
        Command::Export { checkpoint, output } => {
            let t = std::time::Instant::now();
            let (model, config, state, ckpt) = sgnn::export::load_trained(&checkpoint)?;
            let mut source = std::collections::BTreeMap::new();
            source.insert("checkpoint".to_string(), serde_json::json!(ckpt.display().to_string()));
            source.insert("step".to_string(), serde_json::json!(state.step));
            source.insert("train_seconds".to_string(), serde_json::json!(state.train_seconds));
            source.insert("config".to_string(), serde_json::to_value(&config)?);
            source.insert("generator".to_string(), serde_json::json!(concat!("sgnn ", env!("CARGO_PKG_VERSION"))));
            // The run's configuration, log (up to the exported step) and curves travel with it.
            let run = ckpt.parent().and_then(std::path::Path::parent).unwrap_or(&checkpoint);
            let mut extras = vec![("training/config.json".to_string(), serde_json::to_vec_pretty(&config)?)];
            let log: String = sgnn::train::read_metrics(run)
                .into_iter()
                .filter(|m| m.step <= state.step)
                .map(|m| serde_json::to_string(&m).map(|l| l + "\n"))
                .collect::<Result<_, _>>()?;
            if !log.is_empty() {
                extras.push(("training/metrics.jsonl".to_string(), log.into_bytes()));
            }
            if let Ok(data) = std::fs::read(run.join("data.json")) {
                extras.push(("training/data.json".to_string(), data));
            }
            if let Ok(png) = std::fs::read(run.join("curves.png")) {
                extras.push(("training/curves.png".to_string(), png));
            }
            let manifest = sgnn::export::export_bundle(&model, &config, source, &extras, &output)?;
            let bytes: u64 = manifest.files.iter().map(|f| f.bytes).sum();
            println!(
                "exported {} (step {}, {} plan ops, {} files, {:.1} KiB) to {} in {:.2} s",
                ckpt.display(),
                state.step,
                manifest.plan.len(),
                manifest.files.len() + 1,
                bytes as f64 / 1024.0,
                output.display(),
                t.elapsed().as_secs_f64()
            );
            Ok(())
        }
        Command::Predict { checkpoint, input, output, golden } => {
            let (model, config, state, _) = sgnn::export::load_trained(&checkpoint)?;
            let volume = sgnn::runtime::tsdf::read_tsdf(&input)?.volume;
            let stride = 1usize << (config.model.levels - 1);
            let scene =
                sgnn::runtime::bundle::scene_input(&volume, config.voxel_size, 3.0, 4 * stride, stride, &Default::default())
                    .with_context(|| input.display().to_string())?;
            let t = std::time::Instant::now();
            let result = model.predict_scene(&scene)?;
            let seconds = t.elapsed().as_secs_f64();
            if let Some(p) = &golden {
                let g = sgnn::runtime::bundle::Golden::of(&result, scene.dims, scene.origin);
                sgnn::runtime::atomic_write_bytes(p, serde_json::to_string(&g)?.as_bytes())
                    .with_context(|| p.display().to_string())?;
            }
            if let Some(p) = &output {
                let v = sgnn::runtime::bundle::predicted_volume(&volume, 3.0, 0.0, scene.origin, &result)?;
                let src = serde_json::json!({ "input": input.display().to_string(), "checkpoint": checkpoint.display().to_string(), "step": state.step });
                sgnn::runtime::tsdf::write_tsdf(p, &v, src)?;
            }
            let levels: Vec<String> = result.levels.iter().map(|l| format!("{}: {}", l.level, l.set.len())).collect();
            println!(
                "predicted {} ({} input sites, grid {:?}) with step {} in {seconds:.2} s; level candidates {}; {} final voxels",
                input.display(),
                scene.sites.len(),
                scene.dims,
                state.step,
                levels.join(", "),
                result.surface.as_ref().map_or(0, |(s, _)| s.len())
            );
            Ok(())
        }
        Command::Eval {
            model,
            checkpoint,
            data,
            split,
            real,
            renders,
            poisson,
            poisson_depth,
            poisson_trim,
            occupancy_threshold,
            rule,
            min_precision,
            turns,
            votes,
            output,
        } => {
            let t0 = std::time::Instant::now();
            let mut bundle = model.as_deref().map(sgnn::runtime::bundle::Bundle::load).transpose()?;
            if let (Some(b), Some(t)) = (&mut bundle, occupancy_threshold) {
                b.set_occupancy_threshold(t).context("--occupancy-threshold")?;
            }
            let trained = checkpoint.as_deref().map(sgnn::export::load_trained).transpose()?;
            let completer = match (&bundle, &trained) {
                (Some(b), _) => match turns {
                    Some(n) => {
                        use sgnn::runtime::bundle::TurnEnsemble;
                        let e = match votes {
                            Some(v) => TurnEnsemble::new(n, v),
                            None => TurnEnsemble::majority(n),
                        };
                        let e = e.map_err(anyhow::Error::msg).context("--turns")?;
                        sgnn::eval::Completer::Turned(b, e)
                    }
                    None => sgnn::eval::Completer::Bundle(b),
                },
                (None, Some((m, cfg, _, _))) => sgnn::eval::Completer::Burn(m, cfg.voxel_size),
                (None, None) => anyhow::bail!("give -m BUNDLE or --checkpoint RUN"),
            };
            let model = model.or(checkpoint).unwrap_or_default();
            let mut dirs = Vec::new();
            if let Some(d) = &data {
                dirs.extend(split_scenes(d, &split)?);
            }
            dirs.extend(real.iter().cloned());
            anyhow::ensure!(!dirs.is_empty(), "nothing to evaluate: give --data and/or --real");
            for sub in ["scenes", "renders"] {
                std::fs::create_dir_all(output.join(sub)).with_context(|| output.join(sub).display().to_string())?;
            }
            let bar = indicatif::ProgressBar::new(dirs.len() as u64).with_style(
                indicatif::ProgressStyle::with_template("evaluating [{bar:30}] {pos}/{len} {elapsed_precise} eta {eta} {msg}")
                    .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar())
                    .progress_chars("=> "),
            );
            let script = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scripts/poisson_baseline.py");
            let baseline = poisson.map(|python| sgnn::eval::PoissonBaseline {
                python,
                script: script.clone(),
                depth: poisson_depth,
                trims: poisson_trim.0.clone(),
            });
            let mut results = Vec::new();
            for (i, d) in dirs.iter().enumerate() {
                let name = d.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_else(|| format!("scene{i}"));
                bar.set_message(name.clone());
                let render = (i < renders).then(|| output.join("renders").join(format!("{name}.png")));
                let work = output.join("work");
                let r = sgnn::eval::evaluate_scene(
                    &completer,
                    d,
                    render.as_deref(),
                    baseline.as_ref().map(|b| (b, work.as_path())),
                    &rule,
                    &min_precision,
                )?;
                let p = output.join("scenes").join(format!("{name}.json"));
                sgnn::runtime::atomic_write_bytes(&p, serde_json::to_string_pretty(&r)?.as_bytes())
                    .with_context(|| p.display().to_string())?;
                results.push(r);
                bar.inc(1);
            }
            bar.finish_and_clear();
            let seconds = t0.elapsed().as_secs_f64();
            let mut pruning =
                bundle.as_ref().map_or("logit > 0".to_string(), |b| format!("logit > {}", b.manifest.occupancy_logit_threshold));
            if let sgnn::eval::Completer::Turned(_, e) = &completer {
                pruning += &format!(
                    "; every completion a vote over {} quarter turns about +z, a voxel kept where at least {} predict it",
                    e.turns.len(),
                    e.min_votes
                );
            }
            let mut md = format!(
                "# Evaluation of {}\n\n{} scenes in {seconds:.1} s ({} threads); occupancy {pruning}. Protocol: `src/eval/distance_metrics.rs`.\n\n",
                model.display(),
                results.len(),
                rayon::current_num_threads()
            );
            for kind in ["synthetic", "real"] {
                md.push_str(&sgnn::eval::summary_table(&results, kind));
            }
            let p = output.join("summary.md");
            sgnn::runtime::atomic_write_bytes(&p, md.as_bytes()).with_context(|| p.display().to_string())?;
            let threshold = bundle.as_ref().map_or(0.0, |b| b.manifest.occupancy_logit_threshold);
            let summary = serde_json::json!({
                "model": model.display().to_string(),
                "data": data.as_ref().map(|d| d.display().to_string()),
                "split": data.as_ref().map(|_| split.clone()),
                "real": real.iter().map(|r| r.display().to_string()).collect::<Vec<_>>(),
                "poisson": baseline.is_some(),
                "occupancy_logit_threshold": threshold,
                "rules": rule.iter().map(|r| r.to_string()).collect::<Vec<_>>(),
                "seconds": seconds,
                "scenes": results
            });
            let p = output.join("summary.json");
            sgnn::runtime::atomic_write_bytes(&p, serde_json::to_string_pretty(&summary)?.as_bytes())
                .with_context(|| p.display().to_string())?;
            println!("{md}");
            Ok(())
        }
        Command::Calibrate { model, data, split, thresholds, objective, acceptance, rule, apply, output } => {
            anyhow::ensure!(
                split != "test",
                "--split test: calibrating on the test split would tune on the numbers it reports; use the validation split"
            );
            if acceptance {
                return fit_acceptance(&model, &data, &split, &rule, apply, &output);
            }
            let t0 = std::time::Instant::now();
            let mut bundle = sgnn::runtime::bundle::Bundle::load(&model)?;
            let dirs = split_scenes(&data, &split)?;
            let bar = indicatif::ProgressBar::new(0).with_style(
                indicatif::ProgressStyle::with_template("calibrating [{bar:30}] {pos}/{len} {elapsed_precise} eta {eta} {msg}")
                    .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar())
                    .progress_chars("=> "),
            );
            // The report's folder first: a bad -o fails before the sweep, not after it.
            std::fs::create_dir_all(&output).with_context(|| output.display().to_string())?;
            let previous = bundle.manifest.occupancy_logit_threshold;
            let cal = sgnn::eval::calibrate(&mut bundle, &dirs, &thresholds, objective, &bar)?;
            bar.finish_and_clear();
            let seconds = t0.elapsed().as_secs_f64();
            let md = format!(
                "# Occupancy threshold of {}\n\n{} `{split}` scenes of {}, {seconds:.1} s.\n\n{}",
                model.display(),
                dirs.len(),
                data.display(),
                sgnn::eval::calibration_table(&cal)
            );
            let p = output.join("calibration.md");
            sgnn::runtime::atomic_write_bytes(&p, md.as_bytes()).with_context(|| p.display().to_string())?;
            let p = output.join("calibration.json");
            sgnn::runtime::atomic_write_bytes(&p, serde_json::to_string_pretty(&cal)?.as_bytes())
                .with_context(|| p.display().to_string())?;
            println!("{md}");
            if apply {
                let m = &mut bundle.manifest;
                m.source.insert(
                    "occupancy_calibration".into(),
                    serde_json::json!({
                        "data": data.display().to_string(),
                        "split": split,
                        "scenes": dirs.len(),
                        "objective": cal.objective,
                        "thresholds": thresholds,
                        "chosen": cal.best,
                        "previous": previous,
                    }),
                );
                let p = write_manifest(&model, m)?;
                println!("wrote occupancy_logit_threshold {} into {}", cal.best, p.display());
            }
            Ok(())
        }
        Command::Curves { run } => {
            let path = run.join("config.json");
            let text = std::fs::read_to_string(&path).with_context(|| format!("reading {}", path.display()))?;
            let config: sgnn::train::TrainConfig =
                serde_json::from_str(&text).with_context(|| format!("{}: not a training configuration", path.display()))?;
            config.validate().map_err(|what| anyhow::anyhow!("{}: {what}", path.display()))?;
            let metrics = sgnn::train::read_metrics(&run);
            anyhow::ensure!(!metrics.is_empty(), "{}: no metrics", run.join("metrics.jsonl").display());
            sgnn::train::write_curves(&run, &metrics, config.iterations, config.schedule.level_iterations, config.model.levels)
                .with_context(|| format!("writing {}", run.join("curves.png").display()))?;
            println!("wrote {} ({} metric lines)", run.join("curves.png").display(), metrics.len());
            Ok(())
        }
        Command::Train { config, preset, data, output, resume, stop_at, print_config } => {
            let config = train_config(config, &preset)?;
            if print_config {
                println!("{}", serde_json::to_string_pretty(&config)?);
                return Ok(());
            }
            let output = output.context("--output is required")?;
            let style =
                indicatif::ProgressStyle::with_template("{prefix} [{bar:30}] {pos}/{len} {elapsed_precise} eta {eta} {msg}")
                    .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar())
                    .progress_chars("=> ");
            let bar = indicatif::ProgressBar::new(0).with_style(style.clone()).with_prefix("loading");
            let t = std::time::Instant::now();
            let training_data = sgnn::train::TrainingData::load(&data, config.voxel_size, &bar)?;
            bar.finish_and_clear();
            let mb: usize = training_data.train.iter().chain(&training_data.val).map(|s| s.bytes()).sum::<usize>() >> 20;
            println!(
                "data: {} training and {} validation scenes ({mb} MiB) loaded in {:.1} s",
                training_data.train.len(),
                training_data.val.len(),
                t.elapsed().as_secs_f64()
            );
            let params = config.model.init(config.seed, &burn::tensor::Device::flex().autodiff()).trainable_parameters();
            println!("model: {params} trainable parameters ({} levels; the paper's network has 643735)", config.model.levels);
            let bar = indicatif::ProgressBar::new(0).with_style(style).with_prefix("training");
            let options = sgnn::train::TrainOptions { resume, stop_at };
            let summary = sgnn::train::train(&config, &training_data, &output, &options, &bar)?;
            bar.finish_and_clear();
            println!(
                "trained iterations {}..{} in {:.1} s ({} parameters); checkpoint {}",
                summary.started_at,
                summary.step,
                summary.seconds,
                summary.parameters,
                summary.checkpoint.display()
            );
            Ok(())
        }
        Command::Data(DataCommand::Generate {
            scenes,
            seed,
            frames,
            input_frames,
            voxel_size,
            density,
            split,
            trajectory,
            resolution,
            ideal_sensor,
            no_scan,
            coverage,
            look_up,
            output,
        }) => {
            anyhow::ensure!(scenes > 0, "--scenes must be at least 1");
            anyhow::ensure!(frames > 0, "--frames must be at least 1");
            anyhow::ensure!(coverage > 0.0 && coverage <= 1.0, "--coverage must be in (0, 1] (got {coverage})");
            anyhow::ensure!((0.0..=1.0).contains(&look_up), "--look-up must be in [0, 1] (got {look_up})");
            anyhow::ensure!(density.is_finite() && density >= 0.0, "--density must be a non-negative number");
            let _: FrameSelection = input_frames.parse()?;
            // Training pairs need no colour.
            let fusion = FusionParams { voxel_size, color: false, ..FusionParams::default() };
            fusion.validate()?;
            let options = sgnn::data::GenerateOptions {
                scenes,
                seed,
                frames,
                input_frames,
                density,
                fusion,
                split,
                keep_scan: !no_scan,
                trajectory,
                coverage,
                look_up,
                resolution: parse_resolution(&resolution)?,
                sensor: if ideal_sensor { sgnn::runtime::scene::SensorModel::IDEAL } else { Default::default() },
            };
            let bar = indicatif::ProgressBar::new(scenes as u64);
            let started = std::time::Instant::now();
            let summary = sgnn::data::generate_dataset(&output, &options, &bar)?;
            bar.finish_and_clear();
            let n = summary["scenes"].as_array().map_or(0, Vec::len);
            println!("generated {n} scenes in {:.1} s into {}", started.elapsed().as_secs_f64(), output.display());
            Ok(())
        }
        Command::Data(DataCommand::Mesh { mesh, output, frames, seed, input_frames, voxel_size, y_up }) => {
            anyhow::ensure!(frames > 0, "--frames must be at least 1");
            let _: FrameSelection = input_frames.parse()?;
            // Training pairs need no colour.
            let fusion = FusionParams { voxel_size, color: false, ..FusionParams::default() };
            fusion.validate()?;
            let options = sgnn::data::MeshScanOptions { frames, seed, input_frames, fusion, y_up, ..Default::default() };
            let bar = indicatif::ProgressBar::new(0);
            let t = std::time::Instant::now();
            let s = sgnn::data::scan_mesh(&mesh, &output, &options, &bar)?;
            bar.finish_and_clear();
            println!(
                "scanned {} ({} triangles) with {} frames in {:.1} s: target {} voxels, input {} voxels, ground-truth band {} voxels → {}",
                mesh.display(),
                s["triangles"],
                s["frames"],
                t.elapsed().as_secs_f64(),
                s["target_voxels"],
                s["input_voxels"],
                s["gt_voxels"],
                output.display()
            );
            Ok(())
        }
        Command::Data(DataCommand::Real { scan, output, input_frames, voxel_size, trunc, gravity }) => {
            // Training pairs need no colour.
            let fusion = FusionParams { voxel_size, truncation_voxels: trunc, color: false, ..FusionParams::default() };
            fusion.validate()?;
            let alignment = match gravity {
                Some(p) => read_gravity(&p)?,
                None => UpAlignment::NONE,
            };
            let input_frames: FrameSelection = input_frames.parse()?;
            let options = PairOptions { fusion, input_frames, alignment, ..PairOptions::default() };
            let bar = indicatif::ProgressBar::new(0);
            let (pair, report) = make_scan_pair(&scan, &options, Some(&output), &bar)?;
            bar.finish_and_clear();
            let (i, t) = (pair.input.stats(), pair.target.stats());
            println!("input  ({}): {} frames, {} fused voxels", report.input_frames, report.input.frames_used, i.fused_voxels);
            println!("target (all): {} frames, {} fused voxels", report.target.frames_used, t.fused_voxels);
            println!("wrote {} and {}", output.join("input.tsdf").display(), output.join("target.tsdf").display());
            Ok(())
        }
    }
}
