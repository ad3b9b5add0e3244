//! Sparse ↔ dense: scattering site features into a dense grid (the input of the dense coarse
//! stage) and reading a dense grid back at sites, or where a channel is positive (pruning).

use super::{Coord, CoordSet};

/// A dense feature grid over a box of one level.
///
/// # Shapes
/// * `data`: `[batch, channels, dims[0], dims[1], dims[2]]` row-major — ONNX/burn `NCDHW` with
///   `D = x`, `H = y`, `W = z`; cell `(x, y, z)` holds site `origin + (x, y, z)`.
#[derive(Clone, Debug, PartialEq)]
pub struct DenseGrid {
    /// Site coordinates of cell `(0, 0, 0)`.
    pub origin: [i32; 3],
    /// Cells along x, y, z.
    pub dims: [usize; 3],
    /// Channels.
    pub channels: usize,
    /// Batch size.
    pub batch: usize,
    /// `[batch, channels, x, y, z]`.
    pub data: Vec<f32>,
}

/// A site outside the grid, or a shape mismatch.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum DenseGridError {
    /// The site lies outside the box.
    #[error("site {0:?} lies outside the dense grid")]
    Outside(Coord),
    /// Feature length mismatch.
    #[error("features have {found} values, expected {expected}")]
    Shape {
        /// Expected.
        expected: usize,
        /// Found.
        found: usize,
    },
}

impl DenseGrid {
    /// A grid filled with `fill`.
    pub fn filled(origin: [i32; 3], dims: [usize; 3], channels: usize, batch: usize, fill: f32) -> DenseGrid {
        DenseGrid { origin, dims, channels, batch, data: vec![fill; batch * channels * dims[0] * dims[1] * dims[2]] }
    }

    /// The smallest box holding every site of `set`: `(min, max)` inclusive, `None` if empty.
    pub fn bounds(set: &CoordSet) -> Option<([i32; 3], [i32; 3])> {
        let first = set.coords().first()?.xyz();
        Some(set.coords().iter().fold((first, first), |(lo, hi), c| {
            let p = c.xyz();
            (std::array::from_fn(|k| lo[k].min(p[k])), std::array::from_fn(|k| hi[k].max(p[k])))
        }))
    }

    fn cell(&self, c: Coord) -> Option<usize> {
        let p = c.xyz();
        let mut idx = [0usize; 3];
        for k in 0..3 {
            let d = p[k] as i64 - self.origin[k] as i64;
            if d < 0 || d >= self.dims[k] as i64 {
                return None;
            }
            idx[k] = d as usize;
        }
        if c.batch as usize >= self.batch {
            return None;
        }
        Some((idx[0] * self.dims[1] + idx[1]) * self.dims[2] + idx[2])
    }

    fn volume(&self) -> usize {
        self.dims[0] * self.dims[1] * self.dims[2]
    }

    /// Writes the `[set.len(), channels]` features of `set` into their cells.
    pub fn scatter(&mut self, set: &CoordSet, features: &[f32]) -> Result<(), DenseGridError> {
        let c = self.channels;
        if features.len() != set.len() * c {
            return Err(DenseGridError::Shape { expected: set.len() * c, found: features.len() });
        }
        let vol = self.volume();
        for (r, &site) in set.coords().iter().enumerate() {
            let cell = self.cell(site).ok_or(DenseGridError::Outside(site))?;
            let base = site.batch as usize * c * vol + cell;
            for ch in 0..c {
                self.data[base + ch * vol] = features[r * c + ch];
            }
        }
        Ok(())
    }

    /// The `[set.len(), channels]` features at the sites of `set`.
    pub fn gather(&self, set: &CoordSet) -> Result<Vec<f32>, DenseGridError> {
        let c = self.channels;
        let vol = self.volume();
        let mut out = vec![0.0; set.len() * c];
        for (r, &site) in set.coords().iter().enumerate() {
            let cell = self.cell(site).ok_or(DenseGridError::Outside(site))?;
            let base = site.batch as usize * c * vol + cell;
            for ch in 0..c {
                out[r * c + ch] = self.data[base + ch * vol];
            }
        }
        Ok(out)
    }

    /// The sites whose `channel` value is `> threshold` (SG-NN: occupancy logit > 0), in
    /// batch, x, y, z order.
    pub fn sites_above(&self, channel: usize, threshold: f32) -> Vec<Coord> {
        let vol = self.volume();
        let [_, dy, dz] = self.dims;
        let mut out = Vec::new();
        for b in 0..self.batch {
            let plane = &self.data[(b * self.channels + channel) * vol..][..vol];
            for (cell, &v) in plane.iter().enumerate() {
                if v > threshold {
                    let (x, y, z) = (cell / (dy * dz), (cell / dz) % dy, cell % dz);
                    let o = self.origin;
                    out.push(Coord::new(b as u32, o[0] + x as i32, o[1] + y as i32, o[2] + z as i32));
                }
            }
        }
        out
    }
}
