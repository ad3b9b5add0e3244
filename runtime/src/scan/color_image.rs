//! Colour images: 8- or 16-bit PNG or baseline/progressive JPEG in, sRGB bytes held, linear RGB
//! out.

use std::io::{BufReader, BufWriter};
use std::path::{Path, PathBuf};

/// The most pixels a colour image may have (64 Mpx; RGB-D colour cameras have at most 2–12 Mpx).
pub const MAX_COLOR_PIXELS: u64 = 1 << 26;

/// The largest colour file read into memory (JPEG is decoded from memory), bytes.
pub const MAX_COLOR_FILE_BYTES: u64 = 256 << 20;

/// Why a colour image could not be read or written.
#[derive(Debug, thiserror::Error)]
pub enum ColorImageError {
    /// The file could not be opened or written.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// The file is not a decodable PNG or JPEG.
    #[error("{path}: not a readable {format} ({message})")]
    Decode {
        /// The file.
        path: PathBuf,
        /// `PNG` or `JPEG`.
        format: &'static str,
        /// The decoder's message.
        message: String,
    },
    /// The file's extension names no supported format.
    #[error("{path}: colour images must be .png, .jpg or .jpeg")]
    Extension {
        /// The file.
        path: PathBuf,
    },
    /// The image is larger than the limit.
    #[error("{path}: colour image {width}×{height} has more than the {max} pixels a colour frame may have")]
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
    /// The file is larger than [`MAX_COLOR_FILE_BYTES`].
    #[error("{path}: {bytes} bytes is more than a colour frame may take ({max} bytes)")]
    FileTooLarge {
        /// The file.
        path: PathBuf,
        /// Its size.
        bytes: u64,
        /// The limit.
        max: u64,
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

/// A colour image: row-major 8-bit **sRGB** triples as stored by cameras and files.
///
/// [`ColorImage::linear`] and [`srgb_to_linear`] give the linear values that fusion averages
/// and glTF's `COLOR_0` holds.
#[derive(Clone, Debug, PartialEq)]
pub struct ColorImage {
    /// Width, pixels.
    pub width: u32,
    /// Height, pixels.
    pub height: u32,
    /// `width·height` sRGB triples, row-major.
    pub rgb: Vec<[u8; 3]>,
}

/// The linear value of each 8-bit sRGB code (IEC 61966-2-1).
fn srgb_table() -> &'static [f32; 256] {
    static TABLE: std::sync::OnceLock<[f32; 256]> = std::sync::OnceLock::new();
    TABLE.get_or_init(|| std::array::from_fn(|i| srgb_to_linear(i as f32 / 255.0)))
}

/// sRGB transfer function, inverse (IEC 61966-2-1): encoded `c` in `[0, 1]` → linear.
pub fn srgb_to_linear(c: f32) -> f32 {
    if c <= 0.04045 { c / 12.92 } else { ((c + 0.055) / 1.055).powf(2.4) }
}

/// sRGB transfer function (IEC 61966-2-1): linear `c` in `[0, 1]` → encoded.
pub fn linear_to_srgb(c: f32) -> f32 {
    let c = c.clamp(0.0, 1.0);
    if c <= 0.003_130_8 { c * 12.92 } else { 1.055 * c.powf(1.0 / 2.4) - 0.055 }
}

impl ColorImage {
    /// An all-black image.
    pub fn black(width: u32, height: u32) -> ColorImage {
        ColorImage { width, height, rgb: vec![[0; 3]; width as usize * height as usize] }
    }

    /// The linear RGB value of pixel `(u, v)` (column, row).
    pub fn linear(&self, u: u32, v: u32) -> [f32; 3] {
        let t = srgb_table();
        self.rgb[v as usize * self.width as usize + u as usize].map(|c| t[c as usize])
    }

    /// Bilinear interpolation of the linear values at continuous pixel coordinates `(u, v)`
    /// (pixel centres at integers); `None` outside the image's pixel centres.
    pub fn sample_linear(&self, u: f32, v: f32) -> Option<[f32; 3]> {
        let (w, h) = (self.width as f32, self.height as f32);
        if !(u >= 0.0 && v >= 0.0 && u <= w - 1.0 && v <= h - 1.0) {
            return None;
        }
        let (u0, v0) = (u.floor() as u32, v.floor() as u32);
        let (u1, v1) = ((u0 + 1).min(self.width - 1), (v0 + 1).min(self.height - 1));
        let (fu, fv) = (u - u0 as f32, v - v0 as f32);
        let [a, b, c, d] = [(u0, v0), (u1, v0), (u0, v1), (u1, v1)].map(|(x, y)| self.linear(x, y));
        Some(std::array::from_fn(|k| (a[k] * (1.0 - fu) + b[k] * fu) * (1.0 - fv) + (c[k] * (1.0 - fu) + d[k] * fu) * fv))
    }

    /// Reads a PNG (8- or 16-bit; grey, grey+alpha, RGB, RGBA or palette) or a JPEG, chosen by
    /// the file's extension, of at most [`MAX_COLOR_PIXELS`] pixels. Alpha is dropped, 16-bit
    /// values are rounded to 8 bits, grey becomes R = G = B.
    pub fn read(path: &Path) -> Result<ColorImage, ColorImageError> {
        let ext = path.extension().map(|e| e.to_string_lossy().to_ascii_lowercase());
        match ext.as_deref() {
            Some("png") => Self::read_png(path),
            Some("jpg" | "jpeg") => Self::read_jpeg(path),
            _ => Err(ColorImageError::Extension { path: path.into() }),
        }
    }

    /// The width and height in a PNG or JPEG header, without decoding the pixels.
    pub fn read_size(path: &Path) -> Result<(u32, u32), ColorImageError> {
        let ext = path.extension().map(|e| e.to_string_lossy().to_ascii_lowercase());
        match ext.as_deref() {
            Some("png") => {
                let reader = png_reader(path)?;
                Ok((reader.info().width, reader.info().height))
            }
            Some("jpg" | "jpeg") => {
                let bytes = read_limited(path)?;
                let mut decoder = zune_jpeg::JpegDecoder::new(zune_core::bytestream::ZCursor::new(&bytes));
                decoder.decode_headers().map_err(|e| jpeg_error(path, e))?;
                let info = decoder.info().ok_or_else(|| jpeg_message(path, "no frame header"))?;
                Ok((u32::from(info.width), u32::from(info.height)))
            }
            _ => Err(ColorImageError::Extension { path: path.into() }),
        }
    }

    fn check_size(path: &Path, width: u32, height: u32) -> Result<(), ColorImageError> {
        if width == 0 || height == 0 || u64::from(width) * u64::from(height) > MAX_COLOR_PIXELS {
            return Err(ColorImageError::TooLarge { path: path.into(), width, height, max: MAX_COLOR_PIXELS });
        }
        Ok(())
    }

    fn read_png(path: &Path) -> Result<ColorImage, ColorImageError> {
        let mut reader = png_reader(path)?;
        let (width, height) = (reader.info().width, reader.info().height);
        // Checked before the pixel buffer is taken: a header of a few bytes can declare any size.
        Self::check_size(path, width, height)?;
        let size = reader.output_buffer_size().ok_or_else(|| png_message(path, "image too large to decode".into()))?;
        let mut buf = vec![0u8; size];
        let frame = reader.next_frame(&mut buf).map_err(|e| png_message(path, e.to_string()))?;
        let channels = frame.color_type.samples();
        let bytes_per_sample = if frame.bit_depth == png::BitDepth::Sixteen { 2 } else { 1 };
        let stride = frame.line_size;
        let sample = |row: &[u8], i: usize| -> u8 {
            if bytes_per_sample == 2 {
                let v = u16::from_be_bytes([row[2 * i], row[2 * i + 1]]);
                ((u32::from(v) * 255 + 32767) / 65535) as u8
            } else {
                row[i]
            }
        };
        let mut rgb = Vec::with_capacity(width as usize * height as usize);
        for row in buf[..frame.buffer_size()].chunks_exact(stride).take(height as usize) {
            for x in 0..width as usize {
                let px = x * channels;
                rgb.push(match channels {
                    1 | 2 => [sample(row, px); 3],
                    _ => [sample(row, px), sample(row, px + 1), sample(row, px + 2)],
                });
            }
        }
        Ok(ColorImage { width, height, rgb })
    }

    fn read_jpeg(path: &Path) -> Result<ColorImage, ColorImageError> {
        use zune_core::colorspace::ColorSpace;
        let bytes = read_limited(path)?;
        let options = zune_core::options::DecoderOptions::default().jpeg_set_out_colorspace(ColorSpace::RGB);
        let mut decoder = zune_jpeg::JpegDecoder::new_with_options(zune_core::bytestream::ZCursor::new(&bytes), options);
        decoder.decode_headers().map_err(|e| jpeg_error(path, e))?;
        let info = decoder.info().ok_or_else(|| jpeg_message(path, "no frame header"))?;
        let (width, height) = (u32::from(info.width), u32::from(info.height));
        Self::check_size(path, width, height)?;
        let size = decoder.output_buffer_size().ok_or_else(|| jpeg_message(path, "image too large to decode"))?;
        if size != width as usize * height as usize * 3 {
            return Err(jpeg_message(path, "decoder does not give 3 channels"));
        }
        let mut buf = vec![0u8; size];
        decoder.decode_into(&mut buf).map_err(|e| jpeg_error(path, e))?;
        let rgb = buf.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect();
        Ok(ColorImage { width, height, rgb })
    }

    /// Writes the image as an 8-bit RGB PNG, atomically.
    pub fn write_png(&self, path: &Path) -> Result<(), ColorImageError> {
        let encode = |source| ColorImageError::Encode { path: path.into(), source };
        let data: Vec<u8> = self.rgb.iter().flatten().copied().collect();
        crate::atomic_write(path, |file| {
            let mut enc = png::Encoder::new(BufWriter::new(file), self.width, self.height);
            enc.set_color(png::ColorType::Rgb);
            enc.set_depth(png::BitDepth::Eight);
            enc.set_source_srgb(png::SrgbRenderingIntent::Perceptual);
            let mut writer = enc.write_header().map_err(encode)?;
            writer.write_image_data(&data).map_err(encode)?;
            writer.finish().map_err(encode)
        })
        .map_err(|e| match e {
            crate::AtomicWriteError::Io(source) => ColorImageError::Io { path: path.into(), source },
            crate::AtomicWriteError::Inner(e) => e,
        })
    }
}

fn png_message(path: &Path, message: String) -> ColorImageError {
    ColorImageError::Decode { path: path.into(), format: "PNG", message }
}

fn jpeg_message(path: &Path, message: &str) -> ColorImageError {
    ColorImageError::Decode { path: path.into(), format: "JPEG", message: message.into() }
}

fn jpeg_error(path: &Path, e: zune_jpeg::errors::DecodeErrors) -> ColorImageError {
    ColorImageError::Decode { path: path.into(), format: "JPEG", message: format!("{e:?}") }
}

/// A PNG reader that expands palettes and keeps 16-bit samples.
fn png_reader(path: &Path) -> Result<png::Reader<BufReader<std::fs::File>>, ColorImageError> {
    let file = std::fs::File::open(path).map_err(|source| ColorImageError::Io { path: path.into(), source })?;
    let mut decoder = png::Decoder::new(BufReader::new(file));
    decoder.set_transformations(png::Transformations::EXPAND);
    decoder.read_info().map_err(|e| png_message(path, e.to_string()))
}

/// The file's bytes, refusing files larger than [`MAX_COLOR_FILE_BYTES`].
fn read_limited(path: &Path) -> Result<Vec<u8>, ColorImageError> {
    let io = |source| ColorImageError::Io { path: path.into(), source };
    let bytes = std::fs::metadata(path).map_err(io)?.len();
    if bytes > MAX_COLOR_FILE_BYTES {
        return Err(ColorImageError::FileTooLarge { path: path.into(), bytes, max: MAX_COLOR_FILE_BYTES });
    }
    std::fs::read(path).map_err(io)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn transfer_function_round_trips_and_matches_the_standard() {
        for i in 0..=255 {
            let c = i as f32 / 255.0;
            assert!((linear_to_srgb(srgb_to_linear(c)) - c).abs() < 1e-5);
        }
        // Values from IEC 61966-2-1: mid grey 0.5 encoded is 0.214 linear; 0.04045 is the knee.
        assert!((srgb_to_linear(0.5) - 0.214_041).abs() < 1e-5);
        assert!((srgb_to_linear(0.04045) - 0.04045 / 12.92).abs() < 1e-7);
        assert_eq!(srgb_table()[255], 1.0);
    }

    #[test]
    fn bilinear_sampling_interpolates_linear_values() {
        let mut im = ColorImage::black(2, 1);
        im.rgb[1] = [255, 255, 255];
        let mid = im.sample_linear(0.5, 0.0).expect("inside");
        assert!((mid[0] - 0.5).abs() < 1e-6, "{mid:?}");
        assert!(im.sample_linear(1.5, 0.0).is_none());
        assert!(im.sample_linear(-0.1, 0.0).is_none());
    }
}
