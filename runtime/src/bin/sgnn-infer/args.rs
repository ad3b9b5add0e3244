//! Command-line arguments.

use std::path::PathBuf;

use clap::{Args, Parser, Subcommand, ValueEnum};

/// The portable SG-NN runtime: RGB-D scan → sparse TSDF → mesh (GLB, metres, +Y up).
#[derive(Debug, Parser)]
#[command(name = "sgnn-infer", version, about, long_about = None)]
pub struct Cli {
    /// Worker threads (default: all cores).
    #[arg(long, global = true)]
    pub threads: Option<usize>,
    /// No progress bars and no summary on standard output.
    #[arg(long, short, global = true)]
    pub quiet: bool,
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// Fuse the depth frames of a scan folder into a sparse TSDF file (.tsdf).
    Fuse(FuseArgs),
    /// Extract the surface of a .tsdf file as a mesh (.glb or .ply).
    Mesh(MeshArgs),
    /// Print what a .tsdf file, a scan folder or a model bundle holds.
    Info(InfoArgs),
    /// Render the built-in demo room as a scan, fuse it, complete it with a model (--model) and
    /// write a mesh.
    Demo(DemoArgs),
    /// Complete a scan with a trained model: fuse (a scan folder) or read (.tsdf), run the
    /// sparse generative network, and write the completed mesh.
    Complete(CompleteArgs),
    /// Render the surfaces of .tsdf files side by side (top-down and oblique, shaded) as a PNG.
    Render(RenderArgs),
    /// Write one self-contained HTML page that shows a GLB in a browser (offline; three.js
    /// embedded): orbit controls, surface / observed-completed / confidence colouring.
    View(ViewArgs),
}

#[derive(Debug, Args)]
pub struct ViewArgs {
    /// The mesh (.glb, e.g. from `complete --attributes`).
    pub input: PathBuf,
    /// Output page (.html).
    #[arg(short, long)]
    pub output: PathBuf,
    /// Page title (default: the GLB's file name).
    #[arg(long)]
    pub title: Option<String>,
}

#[derive(Debug, Args)]
pub struct RenderArgs {
    /// .tsdf files, one column each (in this order).
    #[arg(required = true)]
    pub inputs: Vec<PathBuf>,
    /// Output PNG.
    #[arg(short, long)]
    pub output: PathBuf,
    /// Panel size in pixels, WIDTHxHEIGHT.
    #[arg(long, default_value = "480x360")]
    pub size: String,
}

#[derive(Debug, Args)]
pub struct CompleteArgs {
    /// A scan folder (any layout `fuse` reads) or a .tsdf file at the model's voxel size.
    pub input: PathBuf,
    /// Output voxel size for scan folders, metres: the scan is fused at this size and meshed
    /// as measured wherever it observed, with the network's completion (run at the model's own
    /// voxel size, an integer multiple of this one) only where it did not. Default 0.02. A
    /// .tsdf input keeps its own voxel size, which must be the model's.
    #[arg(long)]
    pub voxel_size: Option<f32>,
    /// Write the network's own output everywhere, also where the scan observed (only at the
    /// model's voxel size); by default observed surfaces keep the scan's measured values.
    #[arg(long)]
    pub raw: bool,
    /// The model bundle folder (manifest.json, dense.onnx, sparse.safetensors).
    #[arg(short, long)]
    pub model: PathBuf,
    /// Output mesh: .glb (metres, +Y up) or .ply.
    #[arg(short, long)]
    pub output: PathBuf,
    /// Also write the completed TSDF (.tsdf).
    #[arg(long)]
    pub save_tsdf: Option<PathBuf>,
    /// Complete in overlapping chunks of this many voxels per edge (bounded memory; a multiple
    /// of the model's size multiple). Default: the whole scene in one pass.
    #[arg(long)]
    pub chunk: Option<usize>,
    /// Occupancy threshold on the logit for pruning (default: the bundle's
    /// `occupancy_logit_threshold`; higher keeps less, 0 is probability 0.5).
    #[arg(long, allow_negative_numbers = true)]
    pub occupancy_threshold: Option<f32>,
    /// Memory the buffers sized by the scene may take, e.g. `4G` or `512M` (default: half the
    /// machine's memory). A scene that needs more ends with an error naming what was too big.
    #[arg(long, value_name = "SIZE", value_parser = parse_budget)]
    pub max_memory: Option<sgnn_runtime::MemoryBudget>,
    /// Which completed geometry to keep: `all` the network predicts, or a rule applied after
    /// the network that keeps only what fills what the cameras missed: `gap:M` (unobserved
    /// space between two observations at most M metres apart along a line) or `reach:M`
    /// (unobserved space within M metres of seen free space with nothing observed in between),
    /// `rise:M` (unobserved space at most M metres straight above an observed surface: a wall
    /// seen low continued upwards), or `conf:P` (the network's occupancy probability at least
    /// P), joined by `,` (pass each)
    /// and `|` (pass either; quote it in a shell): `gap:M,reach:R`, `gap:M|reach:R`,
    /// `gap:M|reach:R,conf:P`. The geometric tests drop geometry past walls and behind
    /// observed surfaces; the network then skips what the rule would remove (every level is
    /// pruned to its region, unless a term is `conf` alone). Default: `gap:4|reach:0.5,conf:0.8|rise:1`
    /// for a room, `gap:0.3` for a scan that is not one (see --domain).
    #[arg(long, value_name = "RULE", value_parser = parse_keep)]
    pub keep: Option<KeepArg>,
    /// What the scan shows: `auto` (default) tells a room from an object or tabletop scan by its
    /// frames' depth, its extent and whether a floor was seen (the summary says which and why);
    /// `room` or `object` overrides it. The models learnt rooms: an object-scale scan is
    /// completed conservatively (unless --keep is given: only holes bridged by observations at
    /// most 30 cm apart, no floor laid under it).
    #[arg(long, value_enum, default_value_t = DomainArg::Auto)]
    pub domain: DomainArg,
    /// Keep the completion by the bundle's calibrated acceptance instead of a rule: the most
    /// probable completed voxels whose expected precision (mean probability of being real
    /// surface, fitted on validation rooms) is at least P, e.g. 0.9. Needs a bundle with an
    /// acceptance (`sgnn calibrate --acceptance --apply`).
    #[arg(long, value_name = "P", conflicts_with_all = ["keep", "turns"])]
    pub min_precision: Option<f32>,
    /// Complete the scene at this many quarter turns about the up axis (1–4; each turn a full
    /// network pass, so N times the network's time) and keep the voxels at least --votes of the
    /// completions predict, with their mean distance: what one pass invents and the others do
    /// not is dropped. Measured in docs/evaluation.md ("A vote over quarter turns"): 4 turns
    /// with --keep 'gap:4|reach:1,conf:0.8'.
    #[arg(long, value_name = "N", default_value_t = 1)]
    pub turns: usize,
    /// Votes a voxel needs with --turns (default: a strict majority, N / 2 + 1).
    #[arg(long, value_name = "M")]
    pub votes: Option<usize>,
    /// Add per-vertex glTF attributes `_CONFIDENCE` (completed surface: the bundle's calibrated
    /// probability that it is real, or, for a bundle without one, the network's occupancy
    /// probability; 1 on observed surface) and `_OBSERVED` (1 = seen in the input, 0 = completed).
    #[arg(long)]
    pub attributes: bool,
    /// GLB storage: `none` (float), `quantize` (KHR_mesh_quantization: 16-bit positions on 1/64
    /// of the voxel grid, error at most 1/128 voxel for meshes up to 1024 voxels across, coarser
    /// steps beyond) or `meshopt` (the quantisation, compressed with EXT_meshopt_compression).
    #[arg(long, value_enum, default_value_t = CompressArg::None)]
    pub compress: CompressArg,
    /// Simplify the mesh to at most N triangles (quadric error; open borders and the
    /// observed/completed boundary stay in place); the summary reports the geometric error
    /// against the unsimplified mesh.
    #[arg(long, value_name = "N")]
    pub max_triangles: Option<usize>,
    /// Frames to fuse (scan folders only; see `fuse --help`).
    #[arg(long, default_value = "all")]
    pub frames: String,
    /// Up direction for scan folders (see `fuse --help`); default `auto`: estimated from the
    /// cameras and the floor, since the model learnt rooms with +z up. `none` keeps the world axes.
    #[arg(long)]
    pub up: Option<String>,
    /// Force a scan layout.
    #[arg(long, value_enum)]
    pub layout: Option<LayoutArg>,
    /// Depth camera intrinsics (see `fuse --help`).
    #[arg(long)]
    pub intrinsics: Option<String>,
    /// Raw depth units per metre.
    #[arg(long)]
    pub depth_scale: Option<f64>,
    /// Fuse frames whose camera lies far (more than 5 m) from every camera of the main part of
    /// the scan; by default such stray poses (tracking jumps) are skipped and counted.
    #[arg(long)]
    pub keep_stray: bool,
    /// Vertex colours (`COLOR_0`, linear): `rgb` the scan's colour frames (the default when the
    /// scan or .tsdf has colour), `height` a ramp by height, `none` (the default otherwise).
    #[arg(long, value_enum)]
    pub color: Option<ColorArg>,
    /// With `rgb`: the colour of completed surface: `nearest` (the nearest observed colour along
    /// the surface) or `flat` (a uniform grey, so completion stands out).
    #[arg(long, value_enum, default_value_t = CompletedColorArg::Nearest)]
    pub completed_color: CompletedColorArg,
    /// Write a JSON summary here as well.
    #[arg(long)]
    pub summary_json: Option<PathBuf>,
}

/// Fusion parameters shared by `fuse` and `demo`.
#[derive(Debug, Args)]
pub struct FusionArgs {
    /// Voxel edge, metres.
    #[arg(long, default_value_t = 0.02, allow_negative_numbers = true)]
    pub voxel_size: f32,
    /// Truncation distance, voxels.
    #[arg(long, default_value_t = 3.0, allow_negative_numbers = true)]
    pub trunc: f32,
    /// Depths below this are ignored, metres.
    #[arg(long, default_value_t = 0.4)]
    pub depth_min: f32,
    /// Depths beyond this are ignored, metres.
    #[arg(long, default_value_t = 4.0)]
    pub depth_max: f32,
    /// Do not carve free space (faster; every voxel outside the truncation band stays unobserved).
    #[arg(long)]
    pub no_carve: bool,
    /// Plain projective distances (camera-z difference, unit weights, as Open3D and SG-NN's
    /// data generation) instead of the default point-to-plane distances.
    #[arg(long)]
    pub projective: bool,
    /// Do not fuse the scan's colour frames (they are fused by default where the scan has them).
    #[arg(long)]
    pub no_color: bool,
}

#[derive(Debug, Args)]
pub struct FuseArgs {
    /// The scan folder.
    pub scan: PathBuf,
    /// Output sparse TSDF (.tsdf).
    #[arg(short, long)]
    pub output: PathBuf,
    #[command(flatten)]
    pub fusion: FusionArgs,
    /// Frames to fuse: all, every:K (or every:K+OFFSET), random:FRACTION (or random:FRACTION@SEED), block:START..END, block:FRACTION (or block:FRACTION@SEED).
    #[arg(long, default_value = "all")]
    pub frames: String,
    /// Up direction: a file holding the gravity vector (pointing down, like 7-Scenes'
    /// gravity-direction.txt), an up vector x,y,z, `auto` (estimated from the cameras' x axes,
    /// refined by the horizontal surfaces) or `none`. Without it the world axes are kept.
    #[arg(long)]
    pub up: Option<String>,
    /// Force a layout instead of detecting it.
    #[arg(long, value_enum)]
    pub layout: Option<LayoutArg>,
    /// Depth camera intrinsics: fx,fy,cx,cy in pixels, fr1|fr2|fr3 (TUM), or a 3×3/4×4 matrix file.
    #[arg(long)]
    pub intrinsics: Option<String>,
    /// Raw depth units per metre (default: the layout's, 1000 or TUM's 5000).
    #[arg(long)]
    pub depth_scale: Option<f64>,
    /// Fuse frames whose camera lies far (more than 5 m) from every camera of the main part of
    /// the scan; by default such stray poses (tracking jumps) are skipped and counted.
    #[arg(long)]
    pub keep_stray: bool,
    /// Memory the volume may take, e.g. `4G` or `512M` (default: half the machine's memory); a
    /// frame that would take it further ends the fusion with an error naming the frame.
    #[arg(long, value_name = "SIZE", value_parser = parse_budget)]
    pub max_memory: Option<sgnn_runtime::MemoryBudget>,
    /// Write a JSON summary here as well.
    #[arg(long)]
    pub summary_json: Option<PathBuf>,
}

#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum LayoutArg {
    /// depth/NNNNNN.png, pose/NNNNNN.txt, camera.json or intrinsics.txt.
    Sgnn,
    /// frame-NNNNNN.depth.png, frame-NNNNNN.pose.txt, camera-intrinsics.txt.
    #[value(name = "7scenes")]
    SevenScenes,
    /// depth.txt, groundtruth.txt, depth/*.png (scale 5000).
    Tum,
    /// depth/N.png, pose/N.txt, intrinsic/intrinsic_depth.txt.
    Scannet,
}

#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, ValueEnum)]
pub enum CompressArg {
    /// Float positions and normals, u32 indices.
    #[default]
    None,
    /// KHR_mesh_quantization: 16-bit positions on the bounding box, 8-bit normals, 16-bit
    /// indices where they fit.
    Quantize,
    /// The quantisation plus EXT_meshopt_compression (meshoptimizer's codecs; three.js,
    /// Babylon.js and glTF-Transform decode it).
    Meshopt,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum ColorArg {
    /// The scan's fused colour (linear RGB from its sRGB frames).
    Rgb,
    /// Colour vertices by height.
    Height,
    /// No vertex colours.
    None,
}

#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, ValueEnum)]
pub enum CompletedColorArg {
    /// The colour of the nearest observed surface (along the surface, else in space).
    #[default]
    Nearest,
    /// A flat grey.
    Flat,
}

#[derive(Debug, Args)]
pub struct MeshArgs {
    /// The sparse TSDF (.tsdf).
    pub input: PathBuf,
    /// Output mesh: .glb (glTF 2.0, metres, +Y up) or .ply (binary, the grid's z-up frame).
    #[arg(short, long)]
    pub output: PathBuf,
    /// Vertex colours: `rgb` (the fused colour; the default when the .tsdf has colour),
    /// `height`, or `none` (the default otherwise).
    #[arg(long, value_enum)]
    pub color: Option<ColorArg>,
    /// GLB storage: `none` (float), `quantize` (KHR_mesh_quantization: 16-bit positions on 1/64
    /// of the voxel grid, error at most 1/128 voxel for meshes up to 1024 voxels across, coarser
    /// steps beyond) or `meshopt` (the quantisation, compressed with EXT_meshopt_compression).
    #[arg(long, value_enum, default_value_t = CompressArg::None)]
    pub compress: CompressArg,
    /// Simplify the mesh to at most N triangles (quadric error; open borders and the
    /// observed/completed boundary stay in place); the summary reports the geometric error
    /// against the unsimplified mesh.
    #[arg(long, value_name = "N")]
    pub max_triangles: Option<usize>,
    /// Write a JSON summary here as well.
    #[arg(long)]
    pub summary_json: Option<PathBuf>,
}

#[derive(Debug, Args)]
pub struct InfoArgs {
    /// A .tsdf file, a scan folder or a bundle folder.
    pub path: PathBuf,
    /// Print JSON instead of text.
    #[arg(long)]
    pub json: bool,
}

#[derive(Debug, Args)]
pub struct DemoArgs {
    /// Output mesh (.glb or .ply).
    #[arg(short, long, default_value = "demo.glb")]
    pub output: PathBuf,
    /// Number of frames rendered along the camera loop.
    #[arg(long, default_value_t = 120)]
    pub frames: usize,
    /// Also write the rendered scan here (this project's folder layout).
    #[arg(long)]
    pub scan_dir: Option<PathBuf>,
    /// Also write the fused TSDF here.
    #[arg(long)]
    pub tsdf: Option<PathBuf>,
    #[command(flatten)]
    pub fusion: FusionArgs,
    /// Vertex colours: `rgb` (the room's albedo, rendered into colour frames and fused; default),
    /// `height` or `none`.
    #[arg(long, value_enum, default_value_t = ColorArg::Rgb)]
    pub color: ColorArg,
    /// With --model and `rgb`: the colour of completed surface (`nearest` or `flat`).
    #[arg(long, value_enum, default_value_t = CompletedColorArg::Nearest, requires = "model")]
    pub completed_color: CompletedColorArg,
    /// Complete the fused scan with this model bundle before meshing (fused at the model's voxel
    /// size and truncation, which then replace --voxel-size and --trunc).
    #[arg(short, long)]
    pub model: Option<PathBuf>,
    /// With --model: also write the mesh of the scan as fused, before completion (.glb or .ply).
    #[arg(long, requires = "model")]
    pub input_mesh: Option<PathBuf>,
    /// With --model: add the per-vertex `_CONFIDENCE` and `_OBSERVED` glTF attributes.
    #[arg(long, requires = "model")]
    pub attributes: bool,
    /// With --model: the occupancy threshold on the logit (default: the bundle's).
    #[arg(long, requires = "model", allow_negative_numbers = true)]
    pub occupancy_threshold: Option<f32>,
    /// With --model: which completed geometry to keep (see `complete --help`).
    #[arg(long, value_name = "RULE", default_value = DEFAULT_KEEP, value_parser = parse_keep)]
    pub keep: KeepArg,
    /// With --model: the network's own output everywhere, also where the scan observed.
    #[arg(long, requires = "model")]
    pub raw: bool,
}

/// `complete --domain`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum DomainArg {
    /// Decide from the scan.
    Auto,
    /// A room, whatever the scan looks like.
    Room,
    /// An object or tabletop, whatever the scan looks like.
    Object,
}

/// The default of `complete --keep` for rooms.
pub const DEFAULT_KEEP: &str = sgnn_runtime::bundle::DEFAULT_RULE;

/// A completion rule, or none (`all`).
#[derive(Clone, Debug, PartialEq)]
pub struct KeepArg(pub Option<sgnn_runtime::bundle::CompletionRule>);

fn parse_keep(text: &str) -> Result<KeepArg, String> {
    sgnn_runtime::bundle::CompletionRule::parse(text).map(KeepArg).map_err(|e| e.to_string())
}

fn parse_budget(text: &str) -> Result<sgnn_runtime::MemoryBudget, String> {
    sgnn_runtime::MemoryBudget::parse(text)
}
