//! Plain-text matrices as datasets store them: poses (4×4) and intrinsics (3×3 or 4×4).

use std::path::{Path, PathBuf};

use super::ScanError;
use crate::geometry::{UpAlignment, Vec3};

/// Reads all whitespace-separated numbers of a text file. `inf`/`-inf` parse (ScanNet marks
/// lost tracking with them); anything else that is not a number is an error naming the file.
pub fn read_numbers(path: &Path) -> Result<Vec<f64>, ScanError> {
    let text = std::fs::read_to_string(path).map_err(|source| ScanError::Io { path: path.into(), source })?;
    text.split_whitespace()
        .enumerate()
        .map(|(i, tok)| {
            tok.parse::<f64>()
                .map_err(|_| ScanError::Parse { path: path.into(), message: format!("value {} is {tok:?}, not a number", i + 1) })
        })
        .collect()
}

/// Reads a row-major 4×4 matrix (16 numbers).
pub(crate) fn read_matrix4(path: &Path) -> Result<[[f64; 4]; 4], ScanError> {
    let v = read_numbers(path)?;
    if v.len() != 16 {
        return Err(ScanError::Parse {
            path: path.into(),
            message: format!("expected 16 numbers (4×4 matrix), found {}", v.len()),
        });
    }
    let mut m = [[0.0; 4]; 4];
    for (i, x) in v.into_iter().enumerate() {
        m[i / 4][i % 4] = x;
    }
    Ok(m)
}

/// Reads a camera matrix K from a 3×3 or 4×4 (ScanNet) row-major text file: `(fx, fy, cx, cy)`.
pub fn read_camera_matrix(path: &Path) -> Result<[f64; 4], ScanError> {
    let v = read_numbers(path)?;
    let (fx, fy, cx, cy, skew) = match v.len() {
        9 => (v[0], v[4], v[2], v[5], v[1]),
        16 => (v[0], v[5], v[2], v[6], v[1]),
        n => {
            return Err(ScanError::Parse {
                path: path.into(),
                message: format!("expected a 3×3 or 4×4 camera matrix (9 or 16 numbers), found {n}"),
            });
        }
    };
    if skew != 0.0 {
        return Err(ScanError::Parse {
            path: path.into(),
            message: format!("camera matrix has skew {skew}; only pinhole without skew is supported"),
        });
    }
    Ok([fx, fy, cx, cy])
}

/// Reads a gravity direction (3 numbers, pointing *down*, as 7-Scenes' `gravity-direction.txt`)
/// and returns the alignment that rotates the world so that up is +z.
pub fn read_gravity(path: &Path) -> Result<UpAlignment, ScanError> {
    let v = read_numbers(path)?;
    let bad = |message: String| ScanError::Parse { path: path.into(), message };
    if v.len() != 3 {
        return Err(bad(format!("a gravity direction needs 3 numbers, found {}", v.len())));
    }
    UpAlignment::from_gravity(Vec3::new(v[0], v[1], v[2]))
        .ok_or_else(|| bad(format!("gravity direction {v:?} is zero or not finite")))
}

/// The path with a message, for the error of a missing required file.
pub(crate) fn missing(path: PathBuf, what: &str) -> ScanError {
    ScanError::Missing { path, what: what.to_string() }
}
