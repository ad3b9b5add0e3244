//! `sgnn`: the SG-NN toolchain command line.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use clap::{Parser, Subcommand};
use sgnn::data::{PairOptions, make_scan_pair};
use sgnn::runtime::fusion::FusionParams;
use sgnn::runtime::geometry::{UpAlignment, Vec3};
use sgnn::runtime::scan::{FrameSelection, read_numbers};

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
        Command::Data(DataCommand::Real { scan, output, input_frames, voxel_size, trunc, gravity }) => {
            let fusion = FusionParams { voxel_size, truncation_voxels: trunc, ..FusionParams::default() };
            fusion.validate()?;
            let alignment = match gravity {
                Some(p) => {
                    let v = read_numbers(&p)?;
                    anyhow::ensure!(v.len() == 3, "{}: a gravity direction needs 3 numbers, found {}", p.display(), v.len());
                    UpAlignment::from_gravity(Vec3::new(v[0], v[1], v[2]))
                        .with_context(|| format!("{}: gravity direction is zero or not finite", p.display()))?
                }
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
