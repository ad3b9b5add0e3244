//! The `.tsdf` file: a documented, versioned, checksummed sparse TSDF.
//!
//! # Format, versions 1 and 2 (all integers and floats little-endian)
//!
//! | offset | size | content |
//! |---|---|---|
//! | 0 | 8 | magic `SGNNTSDF` |
//! | 8 | 4 | `u32` format version: 1, or 2 for a volume with colour |
//! | 12 | 4 | `u32` header length `H` in bytes |
//! | 16 | H | header, UTF-8 JSON (see [`TsdfHeader`]) |
//! | | 12·N | `N` voxel coordinates, `i32` × 3 (x, y, z) |
//! | | 4·N | signed distance per voxel, `f32`, **voxel units**, in `[−τ, τ]` |
//! | | 4·N | integration weight per voxel, `f32`, > 0 |
//! | | N | known state per voxel, `u8` (0 known empty, 1 near surface, 2 unobserved/behind) |
//! | | 12·M | `M` free-space block coordinates, `i32` × 3 |
//! | | 64·M | per block, 512 free-space bits as 8 × `u64` (voxel `x + 8y + 64z` of the block is bit `i % 64` of word `i / 64`) |
//! | | 6·N | version 2 only: **linear** RGB per voxel, `u16` × 3, `0..=65535` for `0..=1` |
//! | | 4·N | version 2 only: colour weight per voxel, `f32`, ≥ 0 (0 = no colour; RGB then 0) |
//! | | 8 | `u64` FNV-1a-64 checksum of every preceding byte |
//!
//! A volume without colour is written as version 1, so files of earlier releases and their
//! readers keep working; version 2 sets the header's `color` to `true`.
//!
//! `N` and `M` are the header's `voxels` and `free_blocks`. Voxels listed with a distance take
//! precedence over free bits. A voxel neither listed nor free is unobserved. The known state
//! column is redundant (it follows from the distance) and is checked on reading.

use std::io::Write;
use std::path::{Path, PathBuf};

use rustc_hash::FxHashSet;

use crate::fusion::{BLOCK_SIZE, BLOCK_VOXELS, KnownState, TsdfVolume, VoxelGrid, voxel_of};
use crate::geometry::Vec3;

/// File magic.
pub const TSDF_MAGIC: &[u8; 8] = b"SGNNTSDF";
/// The newest format version this build writes and reads (1 is written for volumes without colour).
pub const TSDF_VERSION: u32 = 2;

/// Why a `.tsdf` file could not be read or written; always names the file.
#[derive(Debug, thiserror::Error)]
pub enum TsdfFileError {
    /// File system error.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// The content is not a valid `.tsdf` file.
    #[error("{path}: invalid TSDF file: {problem}")]
    Invalid {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        problem: String,
    },
}

/// The JSON header of a `.tsdf` file.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct TsdfHeader {
    /// Always `"sgnn-tsdf"`.
    pub format: String,
    /// Same as the binary version field.
    pub version: u32,
    /// Voxel edge, metres.
    pub voxel_size_m: f32,
    /// Truncation, voxels.
    pub truncation_voxels: f32,
    /// Always `"voxel"`: distances are in voxel units.
    pub sdf_unit: String,
    /// Always `"xyz"`: coordinates are (x, y, z), right-handed.
    pub axis_order: String,
    /// The up vector in the *input* world frame that was rotated to +z, or `null` if the world
    /// axes were kept.
    pub up_vector_world: Option<[f64; 3]>,
    /// Row-major 4×4: world metres = M · (i, j, k, 1); voxel centres at integer indices.
    pub grid_to_world: [[f64; 4]; 4],
    /// Always 8.
    pub block_size: u32,
    /// Number of voxels with a distance.
    pub voxels: u64,
    /// Number of free-space blocks.
    pub free_blocks: u64,
    /// Where the volume came from (scan folder, frames, parameters); free-form.
    #[serde(default)]
    pub source: serde_json::Value,
    /// Version 2: the voxels carry colour (the colour section follows the free masks).
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub color: bool,
}

/// A `.tsdf` file's content.
#[derive(Clone, Debug)]
pub struct TsdfFile {
    /// The volume.
    pub volume: TsdfVolume,
    /// Provenance from the header.
    pub source: serde_json::Value,
}

fn fnv1a(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325, |h, &b| (h ^ b as u64).wrapping_mul(0x0000_0100_0000_01b3))
}

/// Encodes `volume` as a `.tsdf` file, in memory.
pub fn encode_tsdf(volume: &TsdfVolume, source: serde_json::Value) -> Vec<u8> {
    let grid = volume.grid();
    let (mut coords, mut sdf, mut weight, mut known) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    let with_color = volume.has_color();
    let (mut rgb, mut color_weight) = (Vec::new(), Vec::new());
    let (mut free_coords, mut free_masks) = (Vec::new(), Vec::new());
    for bi in volume.sorted_block_indices() {
        let block = &volume.blocks()[bi];
        for i in 0..BLOCK_VOXELS {
            if let Some((s, w)) = block.sample(i) {
                coords.push(voxel_of(block.coord, i));
                sdf.push(s);
                weight.push(w);
                known.push(KnownState::from_sdf(s) as u8);
                if with_color {
                    let c = block.color.as_deref().filter(|c| c.weight[i] > 0.0);
                    rgb.push(c.map_or([0; 3], |c| c.rgb[i]));
                    color_weight.push(c.map_or(0.0, |c| c.weight[i]));
                }
            }
        }
        if block.free.iter().any(|&w| w != 0) {
            free_coords.push(block.coord);
            free_masks.push(block.free);
        }
    }
    let version = if with_color { 2 } else { 1 };
    let header = TsdfHeader {
        format: "sgnn-tsdf".into(),
        version,
        voxel_size_m: grid.voxel_size,
        truncation_voxels: volume.truncation(),
        sdf_unit: "voxel".into(),
        axis_order: "xyz".into(),
        up_vector_world: grid.alignment.up.map(Vec3::to_array),
        grid_to_world: grid.grid_to_world(),
        block_size: BLOCK_SIZE as u32,
        voxels: coords.len() as u64,
        free_blocks: free_coords.len() as u64,
        source,
        color: with_color,
    };
    let json = serde_json::to_vec_pretty(&header).unwrap_or_default();
    let mut out = Vec::with_capacity(16 + json.len() + coords.len() * 21 + free_coords.len() * 76 + 8);
    out.extend_from_slice(TSDF_MAGIC);
    out.extend_from_slice(&version.to_le_bytes());
    out.extend_from_slice(&(json.len() as u32).to_le_bytes());
    out.extend_from_slice(&json);
    coords.iter().flatten().for_each(|c| out.extend_from_slice(&c.to_le_bytes()));
    sdf.iter().for_each(|v| out.extend_from_slice(&v.to_le_bytes()));
    weight.iter().for_each(|v| out.extend_from_slice(&v.to_le_bytes()));
    out.extend_from_slice(&known);
    free_coords.iter().flatten().for_each(|c| out.extend_from_slice(&c.to_le_bytes()));
    free_masks.iter().flatten().for_each(|m| out.extend_from_slice(&m.to_le_bytes()));
    rgb.iter().flatten().for_each(|c| out.extend_from_slice(&c.to_le_bytes()));
    color_weight.iter().for_each(|w| out.extend_from_slice(&w.to_le_bytes()));
    let sum = fnv1a(&out);
    out.extend_from_slice(&sum.to_le_bytes());
    out
}

/// Writes `volume` to `path` atomically (temporary file + rename).
pub fn write_tsdf(path: &Path, volume: &TsdfVolume, source: serde_json::Value) -> Result<(), TsdfFileError> {
    let bytes = encode_tsdf(volume, source);
    crate::atomic_write(path, |f| f.write_all(&bytes)).map_err(|e| match e {
        crate::AtomicWriteError::Io(source) | crate::AtomicWriteError::Inner(source) => {
            TsdfFileError::Io { path: path.into(), source }
        }
    })
}

/// Reads and fully validates a `.tsdf` file.
pub fn read_tsdf(path: &Path) -> Result<TsdfFile, TsdfFileError> {
    let bytes = std::fs::read(path).map_err(|source| TsdfFileError::Io { path: path.into(), source })?;
    decode_tsdf(&bytes).map_err(|problem| TsdfFileError::Invalid { path: path.into(), problem })
}

/// Reads only the header of a `.tsdf` file (validating magic and version).
pub fn read_tsdf_header(path: &Path) -> Result<TsdfHeader, TsdfFileError> {
    let bytes = std::fs::read(path).map_err(|source| TsdfFileError::Io { path: path.into(), source })?;
    parse_header(&bytes).map(|(h, _)| h).map_err(|problem| TsdfFileError::Invalid { path: path.into(), problem })
}

/// A cursor over the payload that reports truncation instead of panicking.
struct Cursor<'a> {
    bytes: &'a [u8],
    at: usize,
}

impl<'a> Cursor<'a> {
    fn take(&mut self, n: usize, what: &str) -> Result<&'a [u8], String> {
        let end = self.at.checked_add(n).filter(|&e| e <= self.bytes.len());
        let end =
            end.ok_or_else(|| format!("file is truncated in the {what} section (needs {n} bytes at offset {})", self.at))?;
        let s = &self.bytes[self.at..end];
        self.at = end;
        Ok(s)
    }
}

fn parse_header(bytes: &[u8]) -> Result<(TsdfHeader, usize), String> {
    if bytes.len() < 16 || &bytes[..8] != TSDF_MAGIC {
        return Err("not a .tsdf file (bad magic; expected SGNNTSDF)".into());
    }
    let version = u32::from_le_bytes([bytes[8], bytes[9], bytes[10], bytes[11]]);
    if !(1..=TSDF_VERSION).contains(&version) {
        return Err(format!("format version {version} is not supported (this build reads versions 1 to {TSDF_VERSION})"));
    }
    let hlen = u32::from_le_bytes([bytes[12], bytes[13], bytes[14], bytes[15]]) as usize;
    let json = bytes.get(16..16 + hlen).ok_or_else(|| format!("header length {hlen} runs past the end of the file"))?;
    let header: TsdfHeader = serde_json::from_slice(json).map_err(|e| format!("header is not valid: {e}"))?;
    let expect = |ok: bool, what: &str| if ok { Ok(()) } else { Err(what.to_string()) };
    expect(header.format == "sgnn-tsdf", "header format is not \"sgnn-tsdf\"")?;
    expect(header.version == version, "header version differs from the binary version field")?;
    expect(header.voxel_size_m.is_finite() && header.voxel_size_m > 0.0, "voxel size must be positive")?;
    expect(header.truncation_voxels.is_finite() && header.truncation_voxels > 0.0, "truncation must be positive")?;
    expect(header.sdf_unit == "voxel", "sdf_unit must be \"voxel\"")?;
    expect(header.axis_order == "xyz", "axis_order must be \"xyz\"")?;
    expect(header.block_size == BLOCK_SIZE as u32, "block_size must be 8")?;
    expect(header.color == (version == 2), "header color must be true exactly in version 2")?;
    Ok((header, 16 + hlen))
}

/// Decodes and validates a `.tsdf` file held in memory; the error says what is wrong.
pub fn decode_tsdf(bytes: &[u8]) -> Result<TsdfFile, String> {
    let (header, start) = parse_header(bytes)?;
    let n = usize::try_from(header.voxels).map_err(|_| "voxel count too large")?;
    let m = usize::try_from(header.free_blocks).map_err(|_| "free block count too large")?;
    let per_voxel = if header.color { 31 } else { 21 };
    let expected = n
        .checked_mul(per_voxel)
        .and_then(|a| m.checked_mul(76).and_then(|b| a.checked_add(b)))
        .and_then(|p| p.checked_add(start + 8));
    match expected {
        Some(e) if e == bytes.len() => {}
        Some(e) => {
            return Err(format!("file is {} bytes, but its header ({n} voxels, {m} free blocks) implies {e}", bytes.len()));
        }
        None => return Err("voxel or block counts overflow".into()),
    }
    let body_end = bytes.len() - 8;
    let stored = u64::from_le_bytes(bytes[body_end..].try_into().map_err(|_| "checksum missing")?);
    if fnv1a(&bytes[..body_end]) != stored {
        return Err("checksum mismatch: the file is corrupted".into());
    }
    let up = header.up_vector_world.map(|u| Vec3::new(u[0], u[1], u[2]));
    let grid = VoxelGrid::from_grid_to_world(&header.grid_to_world, up)
        .filter(|g| (g.voxel_size - header.voxel_size_m).abs() <= 1e-6 * header.voxel_size_m)
        .ok_or("grid_to_world is not voxel_size × a rotation")?;
    let mut c = Cursor { bytes: &bytes[..body_end], at: start };
    let i32s = |s: &[u8]| s.chunks_exact(4).map(|b| i32::from_le_bytes([b[0], b[1], b[2], b[3]])).collect::<Vec<_>>();
    let f32s = |s: &[u8]| s.chunks_exact(4).map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]])).collect::<Vec<_>>();
    let coords = i32s(c.take(12 * n, "coordinates")?);
    let sdf = f32s(c.take(4 * n, "distances")?);
    let weight = f32s(c.take(4 * n, "weights")?);
    let known = c.take(n, "known states")?;
    let free_coords = i32s(c.take(12 * m, "free block coordinates")?);
    let masks = c.take(64 * m, "free masks")?;
    let (rgb, color_weight) = if header.color {
        let u16s = |s: &[u8]| s.chunks_exact(2).map(|b| u16::from_le_bytes([b[0], b[1]])).collect::<Vec<_>>();
        (u16s(c.take(6 * n, "colours")?), f32s(c.take(4 * n, "colour weights")?))
    } else {
        (Vec::new(), Vec::new())
    };

    let tau = header.truncation_voxels;
    let mut volume = TsdfVolume::new(grid, tau);
    for i in 0..n {
        let v = [coords[3 * i], coords[3 * i + 1], coords[3 * i + 2]];
        let (s, w) = (sdf[i], weight[i]);
        if !s.is_finite() || s.abs() > tau * (1.0 + 1e-5) {
            return Err(format!("voxel {v:?}: distance {s} is outside [−{tau}, {tau}]"));
        }
        if !(w.is_finite() && w > 0.0) {
            return Err(format!("voxel {v:?}: weight {w} must be positive"));
        }
        match KnownState::from_code(known[i]) {
            Some(k) if k == KnownState::from_sdf(s) => {}
            Some(k) => return Err(format!("voxel {v:?}: known state {} contradicts its distance {s}", k.name())),
            None => return Err(format!("voxel {v:?}: known state code {} is not 0, 1 or 2", known[i])),
        }
        // Every weight is positive (checked above), so a voxel set before has one.
        if !volume.set_fused_new(v, s, w).map_err(|e| e.to_string())? {
            return Err(format!("voxel {v:?} is listed twice"));
        }
        if let Some(&cw) = color_weight.get(i) {
            if !(cw.is_finite() && cw >= 0.0) {
                return Err(format!("voxel {v:?}: colour weight {cw} must be a number ≥ 0"));
            }
            if cw > 0.0 {
                let c = [rgb[3 * i], rgb[3 * i + 1], rgb[3 * i + 2]].map(|x| f32::from(x) / 65535.0);
                volume.set_color(v, c, cw).map_err(|e| e.to_string())?;
            }
        }
    }
    let mut seen_blocks = FxHashSet::default();
    for j in 0..m {
        let b = [free_coords[3 * j], free_coords[3 * j + 1], free_coords[3 * j + 2]];
        if !seen_blocks.insert(b) {
            return Err(format!("free block {b:?} is listed twice"));
        }
        let mask: [u64; 8] = std::array::from_fn(|w| {
            let o = 64 * j + 8 * w;
            u64::from_le_bytes(masks[o..o + 8].try_into().unwrap_or([0; 8]))
        });
        volume.set_free_mask(b, mask).map_err(|e| e.to_string())?;
    }
    Ok(TsdfFile { volume, source: header.source })
}
