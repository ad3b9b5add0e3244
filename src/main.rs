//! `sgnn`: the SG-NN toolchain command line.

use std::path::PathBuf;
use std::process::ExitCode;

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
        /// Output folder.
        #[arg(short, long)]
        output: PathBuf,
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
            eprintln!("error: {err:#}");
            ExitCode::FAILURE
        }
    }
}

fn run(cli: Cli) -> anyhow::Result<()> {
    match cli.command {
        Command::Data(DataCommand::Generate { scenes, seed, frames, input_frames, output }) => {
            anyhow::ensure!(scenes > 0, "--scenes must be at least 1");
            anyhow::ensure!(frames > 0, "--frames must be at least 1");
            let _: FrameSelection = input_frames.parse()?;
            let options = sgnn::data::GenerateOptions { scenes, seed, frames, input_frames, ..Default::default() };
            let bar = indicatif::ProgressBar::new(scenes as u64);
            let started = std::time::Instant::now();
            let summary = sgnn::data::generate_dataset(&output, &options, &bar)?;
            bar.finish_and_clear();
            let n = summary["scenes"].as_array().map_or(0, Vec::len);
            println!("generated {n} scenes in {:.1} s into {}", started.elapsed().as_secs_f64(), output.display());
            Ok(())
        }
        Command::Data(DataCommand::Real { scan, output, input_frames, voxel_size, trunc, gravity }) => {
            let fusion = FusionParams { voxel_size, truncation_voxels: trunc, ..FusionParams::default() };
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
