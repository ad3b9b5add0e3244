//! Opening a scan folder: frames, poses, intrinsics, depth encoding.

use std::path::{Path, PathBuf};

use super::color_frames::{ColorSpec, color_files, read_camera_json_color, scannet_color};
use super::text_matrix::{missing, read_camera_matrix, read_matrix4};
use super::tum::{TUM_DEPTH_SCALE, TUM_MAX_TIME_DIFFERENCE, freiburg_camera, read_tum};
use super::{ColorImage, ColorImageError, DepthEncoding, DepthImage, DepthImageError, ScanLayout};
use crate::geometry::{CameraToWorld, ColorCamera, IntrinsicsError, PinholeIntrinsics, Rigid3, RigidError};

/// Why a scan could not be opened or a frame not loaded. Every variant names the file.
#[derive(Debug, thiserror::Error)]
pub enum ScanError {
    /// A file or folder could not be read.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// A required file is missing.
    #[error("{path}: missing {what}")]
    Missing {
        /// Where it was looked for.
        path: PathBuf,
        /// What the file would hold.
        what: String,
    },
    /// The folder is not a scan of any known layout.
    #[error(
        "{path}: not a scan folder of a known layout (sgnn: depth/ + pose/ + camera.json|intrinsics.txt; 7scenes: frame-*.depth.png; tum: depth.txt + groundtruth.txt; scannet: depth/ + pose/ + intrinsic/intrinsic_depth.txt)"
    )]
    UnknownLayout {
        /// The folder.
        path: PathBuf,
    },
    /// The scan holds no frames.
    #[error("{path}: the scan has no depth frames")]
    NoFrames {
        /// The folder.
        path: PathBuf,
    },
    /// A text file does not parse.
    #[error("{path}: {message}")]
    Parse {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// A pose file holds a matrix that is not a rigid transform.
    #[error("{path}: not a valid camera-to-world pose: {source}")]
    Pose {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        source: RigidError,
    },
    /// Intrinsics are unusable.
    #[error("{path}: {source}")]
    Intrinsics {
        /// The file (or the scan folder, for intrinsics given on the command line).
        path: PathBuf,
        /// What is wrong.
        source: IntrinsicsError,
    },
    /// A depth image is unreadable.
    #[error(transparent)]
    Depth(#[from] DepthImageError),
    /// A colour image is unreadable.
    #[error(transparent)]
    Color(#[from] ColorImageError),
    /// A colour image's size differs from the colour camera's.
    #[error(
        "{path}: colour image is {found_w}×{found_h}, but the colour camera (its intrinsics or the first colour frame) is {width}×{height}"
    )]
    ColorSizeMismatch {
        /// The file.
        path: PathBuf,
        /// Expected width.
        width: u32,
        /// Expected height.
        height: u32,
        /// Width found.
        found_w: u32,
        /// Height found.
        found_h: u32,
    },
    /// A depth image's size differs from the camera's.
    #[error("{path}: depth image is {found_w}×{found_h}, but the camera (intrinsics or the first frame) is {width}×{height}")]
    SizeMismatch {
        /// The file.
        path: PathBuf,
        /// Expected width.
        width: u32,
        /// Expected height.
        height: u32,
        /// Width found.
        found_w: u32,
        /// Height found.
        found_h: u32,
    },
}

/// Options that override what the scan folder says.
#[derive(Clone, Debug, PartialEq)]
pub struct ScanOptions {
    /// Force a layout instead of detecting it.
    pub layout: Option<ScanLayout>,
    /// Intrinsics `(fx, fy, cx, cy)` in pixels, overriding the folder's.
    pub intrinsics: Option<[f64; 4]>,
    /// Raw depth units per metre, overriding the layout's default.
    pub depth_scale: Option<f64>,
    /// TUM: largest pose/depth timestamp difference, seconds.
    pub tum_max_time_difference: f64,
    /// Keep frames whose camera is far from the main part of the scan
    /// ([`split_stray_frames`](super::split_stray_frames)); by default they are skipped.
    pub keep_stray: bool,
}

impl Default for ScanOptions {
    fn default() -> Self {
        ScanOptions {
            layout: None,
            intrinsics: None,
            depth_scale: None,
            tum_max_time_difference: TUM_MAX_TIME_DIFFERENCE,
            keep_stray: false,
        }
    }
}

/// One depth frame with a valid camera-to-world pose.
#[derive(Clone, Debug, PartialEq)]
pub struct Frame {
    /// A name for messages (file stem or timestamp).
    pub name: String,
    /// The depth PNG.
    pub depth_path: PathBuf,
    /// The colour image (PNG or JPEG) taken with it, if the scan has one for this frame.
    pub color_path: Option<PathBuf>,
    /// Camera-to-world pose, metres.
    pub pose: CameraToWorld,
}

/// A frame left out because the dataset marks its pose invalid (or has none).
#[derive(Clone, Debug, PartialEq)]
pub struct SkippedFrame {
    /// A name for messages.
    pub name: String,
    /// Why it was skipped.
    pub reason: String,
}

/// An opened scan: intrinsics, depth encoding and the frames in capture order.
#[derive(Clone, Debug, PartialEq)]
pub struct Scan {
    /// The scan folder.
    pub root: PathBuf,
    /// Its layout.
    pub layout: ScanLayout,
    /// The depth camera.
    pub intrinsics: PinholeIntrinsics,
    /// How raw depth maps to metres.
    pub encoding: DepthEncoding,
    /// The colour camera, if any frame has a colour image.
    pub color: Option<ColorCamera>,
    /// Frames with valid poses, in capture order.
    pub frames: Vec<Frame>,
    /// Frames skipped for invalid or missing poses, or stray poses.
    pub skipped: Vec<SkippedFrame>,
}

impl Scan {
    /// Opens a scan folder (layout detected unless `options.layout` forces one).
    pub fn open(root: &Path, options: &ScanOptions) -> Result<Scan, ScanError> {
        if !root.is_dir() {
            let source = std::io::Error::new(std::io::ErrorKind::NotFound, "not a folder");
            return Err(ScanError::Io { path: root.into(), source });
        }
        let layout = match options.layout {
            Some(l) => l,
            None => ScanLayout::detect(root).ok_or_else(|| ScanError::UnknownLayout { path: root.into() })?,
        };
        let listing = match layout {
            ScanLayout::Sgnn => list_folders(root, false)?,
            ScanLayout::ScanNet => list_folders(root, true)?,
            ScanLayout::SevenScenes => list_seven_scenes(root)?,
            ScanLayout::Tum => list_tum(root, options)?,
        };
        let (frames, mut skipped) = listing.frames;
        if frames.is_empty() && skipped.is_empty() {
            return Err(ScanError::NoFrames { path: root.into() });
        }
        let frames = if options.keep_stray {
            frames
        } else {
            let (kept, stray) = super::split_stray_frames(frames);
            skipped.extend(stray);
            kept
        };
        let k = match options.intrinsics {
            Some(k) => (k, None, root.to_path_buf()),
            None => listing.intrinsics.ok_or_else(|| missing(root.join(listing.intrinsics_hint), "camera intrinsics"))?,
        };
        let (fx_fy_cx_cy, size, k_path) = k;
        let [fx, fy, cx, cy] = fx_fy_cx_cy;
        let size = match (size, frames.first()) {
            (Some(s), _) => s,
            (None, Some(f)) => png_size(&f.depth_path)?,
            (None, None) => (2, 2),
        };
        let intrinsics = PinholeIntrinsics::new(size.0, size.1, fx, fy, cx, cy)
            .map_err(|source| ScanError::Intrinsics { path: k_path, source })?;
        let mut encoding = listing.encoding;
        if let Some(s) = options.depth_scale {
            encoding.scale = s;
        }
        if !(encoding.scale.is_finite() && encoding.scale > 0.0) {
            return Err(ScanError::Parse {
                path: root.into(),
                message: format!("depth scale must be positive, got {}", encoding.scale),
            });
        }
        let color = match frames.iter().find_map(|f| f.color_path.as_deref()) {
            None => None,
            Some(first) => {
                let (w, h) = ColorImage::read_size(first)?;
                Some(match listing.color {
                    Some(spec) => spec.camera(w, h)?,
                    None => ColorCamera::registered(&intrinsics, w, h),
                })
            }
        };
        Ok(Scan { root: root.into(), layout, intrinsics, encoding, color, frames, skipped })
    }

    /// Loads the depth image of `frame`, in metres, checking its size against the camera.
    pub fn load_depth(&self, frame: &Frame) -> Result<DepthImage, ScanError> {
        let image = DepthImage::read_png(&frame.depth_path, self.encoding)?;
        let k = &self.intrinsics;
        if image.width != k.width || image.height != k.height {
            return Err(ScanError::SizeMismatch {
                path: frame.depth_path.clone(),
                width: k.width,
                height: k.height,
                found_w: image.width,
                found_h: image.height,
            });
        }
        Ok(image)
    }

    /// Loads the colour image of `frame` (8-bit sRGB), checking its size against the colour
    /// camera; `None` if the frame has none.
    pub fn load_color(&self, frame: &Frame) -> Result<Option<ColorImage>, ScanError> {
        let (Some(path), Some(camera)) = (&frame.color_path, &self.color) else { return Ok(None) };
        let image = ColorImage::read(path)?;
        let k = &camera.intrinsics;
        if image.width != k.width || image.height != k.height {
            return Err(ScanError::ColorSizeMismatch {
                path: path.clone(),
                width: k.width,
                height: k.height,
                found_w: image.width,
                found_h: image.height,
            });
        }
        Ok(Some(image))
    }
}

/// Intrinsics `(fx, fy, cx, cy)`, image size if the file states it, and the file they came from.
type FoundIntrinsics = ([f64; 4], Option<(u32, u32)>, PathBuf);

/// What a layout reader found before validation.
struct Listing {
    frames: (Vec<Frame>, Vec<SkippedFrame>),
    intrinsics: Option<FoundIntrinsics>,
    intrinsics_hint: &'static str,
    encoding: DepthEncoding,
    color: Option<ColorSpec>,
}

/// The width and height in a PNG header.
fn png_size(path: &Path) -> Result<(u32, u32), ScanError> {
    let file = std::fs::File::open(path).map_err(|source| ScanError::Io { path: path.into(), source })?;
    let reader = png::Decoder::new(std::io::BufReader::new(file))
        .read_info()
        .map_err(|source| DepthImageError::Decode { path: path.into(), source })?;
    Ok((reader.info().width, reader.info().height))
}

pub(super) fn read_dir_sorted(dir: &Path) -> Result<Vec<PathBuf>, ScanError> {
    let rd = std::fs::read_dir(dir).map_err(|source| ScanError::Io { path: dir.into(), source })?;
    let mut v: Vec<PathBuf> = rd.flatten().map(|e| e.path()).collect();
    v.sort();
    Ok(v)
}

/// A pose file → frame, or a skip for dataset-marked invalid poses (any ±inf entry, as ScanNet writes).
fn pose_frame(
    name: String,
    depth_path: PathBuf,
    color_path: Option<PathBuf>,
    pose_path: &Path,
) -> Result<Result<Frame, SkippedFrame>, ScanError> {
    if !pose_path.exists() {
        return Ok(Err(SkippedFrame { name, reason: format!("no pose file {}", pose_path.display()) }));
    }
    let m = read_matrix4(pose_path)?;
    if m.iter().flatten().any(|v| v.is_infinite()) {
        return Ok(Err(SkippedFrame { name, reason: "pose marked invalid (inf)".into() }));
    }
    let rigid = Rigid3::from_matrix(m).map_err(|source| ScanError::Pose { path: pose_path.into(), source })?;
    Ok(Ok(Frame { name, depth_path, color_path, pose: CameraToWorld(rigid) }))
}

fn push(out: &mut (Vec<Frame>, Vec<SkippedFrame>), r: Result<Frame, SkippedFrame>) {
    match r {
        Ok(f) => out.0.push(f),
        Err(s) => out.1.push(s),
    }
}

/// `depth/*.png` + `pose/*.txt`: our layout (zero-padded names) or ScanNet's (plain integers).
fn list_folders(root: &Path, scannet: bool) -> Result<Listing, ScanError> {
    let depth_dir = root.join("depth");
    if !depth_dir.is_dir() {
        return Err(missing(depth_dir, "folder of depth PNGs"));
    }
    let mut pngs: Vec<PathBuf> =
        read_dir_sorted(&depth_dir)?.into_iter().filter(|p| p.extension().is_some_and(|e| e == "png")).collect();
    if scannet {
        // 0.png, 1.png, …, 10.png: order numerically.
        pngs.sort_by_key(|p| p.file_stem().and_then(|s| s.to_str()).and_then(|s| s.parse::<u64>().ok()).unwrap_or(u64::MAX));
    }
    let colors = color_files(&root.join("color"), "")?;
    let mut frames = (Vec::new(), Vec::new());
    for p in pngs {
        let stem = p.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
        let pose = root.join("pose").join(format!("{stem}.txt"));
        let color = colors.get(&stem).cloned();
        push(&mut frames, pose_frame(stem, p, color, &pose)?);
    }
    let mut encoding = DepthEncoding::MILLIMETRES;
    let mut color = None;
    let (intrinsics, hint) = if scannet {
        let p = root.join("intrinsic/intrinsic_depth.txt");
        color = scannet_color(root)?;
        (p.exists().then(|| read_camera_matrix(&p).map(|k| (k, None, p.clone()))).transpose()?, "intrinsic/intrinsic_depth.txt")
    } else {
        let json = root.join("camera.json");
        let txt = root.join("intrinsics.txt");
        let found = if json.exists() {
            let (k, size, enc) = read_camera_json(&json)?;
            encoding = enc;
            color = read_camera_json_color(&json)?;
            Some((k, size, json))
        } else if txt.exists() {
            Some((read_camera_matrix(&txt)?, None, txt))
        } else {
            None
        };
        (found, "camera.json")
    };
    Ok(Listing { frames, intrinsics, intrinsics_hint: hint, encoding, color })
}

/// Intrinsics `(fx, fy, cx, cy)`, the image size if stated, and the depth encoding.
type CameraJson = ([f64; 4], Option<(u32, u32)>, DepthEncoding);

/// `camera.json`: `fx fy cx cy` (required), `width height` and `depth_scale`, `depth_invalid` (optional).
fn read_camera_json(path: &Path) -> Result<CameraJson, ScanError> {
    let bad = |message: String| ScanError::Parse { path: path.into(), message };
    let text = std::fs::read_to_string(path).map_err(|source| ScanError::Io { path: path.into(), source })?;
    let v: serde_json::Value = serde_json::from_str(&text).map_err(|e| bad(format!("not valid JSON: {e}")))?;
    let num = |key: &str| v.get(key).and_then(|x| x.as_f64());
    let need = |key: &str| num(key).ok_or_else(|| bad(format!("missing number {key:?}")));
    let k = [need("fx")?, need("fy")?, need("cx")?, need("cy")?];
    let size = match (num("width"), num("height")) {
        (Some(w), Some(h)) if w >= 1.0 && h >= 1.0 && w.fract() == 0.0 && h.fract() == 0.0 => Some((w as u32, h as u32)),
        (None, None) => None,
        _ => return Err(bad("width and height must both be positive integers".into())),
    };
    let scale = num("depth_scale").unwrap_or(1000.0);
    let invalid = match num("depth_invalid") {
        None | Some(0.0) => None,
        Some(x) if (1.0..=65535.0).contains(&x) && x.fract() == 0.0 => Some(x as u16),
        Some(x) => return Err(bad(format!("depth_invalid {x} is not a 16-bit value"))),
    };
    Ok((k, size, DepthEncoding { scale, invalid }))
}

/// 7-Scenes / 3DMatch: `frame-NNNNNN.depth.png` + `.pose.txt` here or in `seq-*/`.
fn list_seven_scenes(root: &Path) -> Result<Listing, ScanError> {
    let mut dirs = vec![root.to_path_buf()];
    dirs.extend(
        read_dir_sorted(root)?
            .into_iter()
            .filter(|p| p.is_dir() && p.file_name().is_some_and(|n| n.to_string_lossy().starts_with("seq-"))),
    );
    let mut frames = (Vec::new(), Vec::new());
    for dir in &dirs {
        let colors = color_files(dir, ".color")?;
        for p in read_dir_sorted(dir)? {
            let Some(name) = p.file_name().map(|n| n.to_string_lossy().into_owned()) else { continue };
            let Some(stem) = name.strip_suffix(".depth.png") else { continue };
            let pose = dir.join(format!("{stem}.pose.txt"));
            let label = if dir == root {
                stem.to_string()
            } else {
                format!("{}/{stem}", dir.file_name().unwrap_or_default().to_string_lossy())
            };
            let color = colors.get(stem).cloned();
            push(&mut frames, pose_frame(label, p.clone(), color, &pose)?);
        }
    }
    let k = [root.join("camera-intrinsics.txt"), root.join("../camera-intrinsics.txt")].into_iter().find(|p| p.exists());
    let intrinsics = k.map(|p| read_camera_matrix(&p).map(|k| (k, None, p))).transpose()?;
    let encoding = DepthEncoding { scale: 1000.0, invalid: Some(65535) };
    Ok(Listing { frames, intrinsics, intrinsics_hint: "camera-intrinsics.txt", encoding, color: None })
}

/// TUM RGB-D: associated lists; intrinsics from `camera.json`/`intrinsics.txt`, else from the
/// Freiburg camera named in the folder name (`rgbd_dataset_freiburg1_xyz` → fr1).
fn list_tum(root: &Path, options: &ScanOptions) -> Result<Listing, ScanError> {
    let mut frames = (Vec::new(), Vec::new());
    for f in read_tum(root, options)? {
        let name = format!("{:.6}", f.timestamp);
        let r = match f.pose {
            Ok(pose) => Ok(Frame {
                name,
                depth_path: root.join(&f.depth_file),
                color_path: f.color_file.as_ref().map(|c| root.join(c)),
                pose,
            }),
            Err(reason) => Err(SkippedFrame { name, reason }),
        };
        push(&mut frames, r);
    }
    let json = root.join("camera.json");
    let txt = root.join("intrinsics.txt");
    let mut encoding = DepthEncoding { scale: TUM_DEPTH_SCALE, invalid: None };
    let color = if json.exists() { read_camera_json_color(&json)? } else { None };
    let intrinsics = if json.exists() {
        let (k, size, enc) = read_camera_json(&json)?;
        encoding.invalid = enc.invalid;
        Some((k, size, json))
    } else if txt.exists() {
        Some((read_camera_matrix(&txt)?, None, txt))
    } else {
        let name = std::fs::canonicalize(root).unwrap_or(root.into());
        freiburg_camera(&name.file_name().unwrap_or_default().to_string_lossy()).map(|k| (k, None, root.to_path_buf()))
    };
    Ok(Listing { frames, intrinsics, intrinsics_hint: "camera.json (or --intrinsics fr1|fr2|fr3|fx,fy,cx,cy)", encoding, color })
}
