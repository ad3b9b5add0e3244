//! Depth images: 16-bit PNG in, metres out.

use std::io::{BufReader, BufWriter};
use std::path::{Path, PathBuf};

/// The most pixels a depth image may have (64 Mpx, eight times a 4K frame; depth cameras have
/// at most about 1 Mpx).
pub const MAX_DEPTH_PIXELS: u64 = 1 << 26;

/// Why a depth image could not be read or written.
#[derive(Debug, thiserror::Error)]
pub enum DepthImageError {
    /// The file could not be opened or written.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// The PNG is malformed or truncated.
    #[error("{path}: not a readable PNG ({source})")]
    Decode {
        /// The file.
        path: PathBuf,
        /// The decoder's message.
        source: png::DecodingError,
    },
    /// The PNG is not a 16-bit single-channel image.
    #[error("{path}: depth PNG must be 16-bit grayscale, found {found}")]
    Format {
        /// The file.
        path: PathBuf,
        /// What was found instead.
        found: String,
    },
    /// The image is larger than any depth camera's.
    #[error("{path}: depth image {width}×{height} has more than the {max} pixels a depth frame may have")]
    TooLarge {
        /// The file.
        path: PathBuf,
        /// Width, pixels.
        width: u32,
        /// Height, pixels.
        height: u32,
        /// The limit, pixels.
        max: u64,
    },
    /// The image is too small to be a depth frame.
    #[error("{path}: depth image {width}×{height} is too small (at least 2×2 pixels)")]
    TooSmall {
        /// The file.
        path: PathBuf,
        /// Width, pixels.
        width: u32,
        /// Height, pixels.
        height: u32,
    },
    /// The PNG encoder failed.
    #[error("{path}: cannot encode PNG ({source})")]
    Encode {
        /// The file.
        path: PathBuf,
        /// The encoder's message.
        source: png::EncodingError,
    },
}

/// How raw 16-bit depth values map to metres.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DepthEncoding {
    /// Raw units per metre (1000 for millimetres, 5000 for TUM).
    pub scale: f64,
    /// Raw values that mean "no measurement" besides 0 (e.g. 65535 in 7-Scenes).
    pub invalid: Option<u16>,
}

impl DepthEncoding {
    /// Millimetres, 0 = invalid.
    pub const MILLIMETRES: DepthEncoding = DepthEncoding { scale: 1000.0, invalid: None };
}

/// A depth image in metres, row-major, `0.0` where there is no measurement.
///
/// Depth is the z coordinate in the camera frame (not the ray length), as in every RGB-D dataset.
#[derive(Clone, Debug, PartialEq)]
pub struct DepthImage {
    /// Width, pixels.
    pub width: u32,
    /// Height, pixels.
    pub height: u32,
    /// `width·height` depths in metres; 0 = invalid.
    pub depth: Vec<f32>,
}

impl DepthImage {
    /// An image of `width × height` invalid pixels.
    pub fn empty(width: u32, height: u32) -> DepthImage {
        DepthImage { width, height, depth: vec![0.0; width as usize * height as usize] }
    }

    /// The depth at pixel `(u, v)` (column, row), metres; 0 = invalid.
    pub fn at(&self, u: u32, v: u32) -> f32 {
        self.depth[v as usize * self.width as usize + u as usize]
    }

    /// Reads a 16-bit grayscale PNG of at most [`MAX_DEPTH_PIXELS`] pixels and converts it to
    /// metres.
    pub fn read_png(path: &Path, encoding: DepthEncoding) -> Result<DepthImage, DepthImageError> {
        let file = std::fs::File::open(path).map_err(|source| DepthImageError::Io { path: path.into(), source })?;
        let decode = |source| DepthImageError::Decode { path: path.into(), source };
        let mut reader = png::Decoder::new(BufReader::new(file)).read_info().map_err(decode)?;
        let info = reader.info();
        let (width, height) = (info.width, info.height);
        if info.color_type != png::ColorType::Grayscale || info.bit_depth != png::BitDepth::Sixteen {
            let found = format!("{:?} {:?}-bit", info.color_type, info.bit_depth as u8);
            return Err(DepthImageError::Format { path: path.into(), found });
        }
        if width < 2 || height < 2 {
            return Err(DepthImageError::TooSmall { path: path.into(), width, height });
        }
        // Checked before the pixel buffer is taken: a header of a few bytes can declare any size.
        if u64::from(width) * u64::from(height) > MAX_DEPTH_PIXELS {
            return Err(DepthImageError::TooLarge { path: path.into(), width, height, max: MAX_DEPTH_PIXELS });
        }
        let size = reader.output_buffer_size().ok_or_else(|| DepthImageError::Format {
            path: path.into(),
            found: format!("an image too large to decode ({width}×{height})"),
        })?;
        let mut buf = vec![0u8; size];
        let frame = reader.next_frame(&mut buf).map_err(decode)?;
        let bytes = &buf[..frame.buffer_size()];
        let inv_scale = (1.0 / encoding.scale) as f32;
        let depth = bytes
            .chunks_exact(2)
            .map(|b| {
                let raw = u16::from_be_bytes([b[0], b[1]]);
                if raw == 0 || Some(raw) == encoding.invalid { 0.0 } else { raw as f32 * inv_scale }
            })
            .collect();
        Ok(DepthImage { width, height, depth })
    }

    /// Writes the image as a 16-bit grayscale PNG (`raw = round(depth·scale)`, 0 where invalid or out of range).
    /// The file is written to a temporary name and renamed, so a failure leaves no partial file.
    pub fn write_png(&self, path: &Path, scale: f64) -> Result<(), DepthImageError> {
        let io = |source| DepthImageError::Io { path: path.into(), source };
        let encode = |source| DepthImageError::Encode { path: path.into(), source };
        let mut data = Vec::with_capacity(self.depth.len() * 2);
        for &d in &self.depth {
            let raw = (d as f64 * scale).round();
            let raw = if d > 0.0 && (1.0..65535.0).contains(&raw) { raw as u16 } else { 0 };
            data.extend_from_slice(&raw.to_be_bytes());
        }
        crate::atomic_write(path, |file| {
            let mut enc = png::Encoder::new(BufWriter::new(file), self.width, self.height);
            enc.set_color(png::ColorType::Grayscale);
            enc.set_depth(png::BitDepth::Sixteen);
            let mut writer = enc.write_header().map_err(encode)?;
            writer.write_image_data(&data).map_err(encode)?;
            writer.finish().map_err(encode)
        })
        .map_err(|e| match e {
            crate::AtomicWriteError::Io(source) => io(source),
            crate::AtomicWriteError::Inner(e) => e,
        })
    }
}
