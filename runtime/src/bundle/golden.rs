//! Golden outputs: a plan result written as JSON by the reference implementation (burn) and
//! compared against the runtime's.

use super::PlanResult;
use crate::sparse::Coord;

/// One level in a golden file.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct GoldenLevel {
    /// Level index (1 … L−1; L = the surface).
    pub level: usize,
    /// Site coordinates `[x, y, z]` in order.
    pub coords: Vec<[i32; 3]>,
    /// Occupancy logits (empty for the surface).
    pub occ: Vec<f32>,
    /// Distances.
    pub sdf: Vec<f32>,
}

/// A whole golden file.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Golden {
    /// Padded grid.
    pub dims: [usize; 3],
    /// Grid origin (voxel index).
    pub origin: [i32; 3],
    /// Dense occupancy logits.
    pub dense_occ: Vec<f32>,
    /// Dense distances.
    pub dense_sdf: Vec<f32>,
    /// Sparse levels.
    pub levels: Vec<GoldenLevel>,
    /// Final distances, if the surface stage ran.
    pub surface: Option<GoldenLevel>,
}

fn xyz(c: &Coord) -> [i32; 3] {
    [c.x, c.y, c.z]
}

impl Golden {
    /// The golden form of a plan result.
    pub fn of(result: &PlanResult, dims: [usize; 3], origin: [i32; 3]) -> Golden {
        Golden {
            dims,
            origin,
            dense_occ: result.dense_occ.clone(),
            dense_sdf: result.dense_sdf.clone(),
            levels: result
                .levels
                .iter()
                .map(|l| GoldenLevel {
                    level: l.level,
                    coords: l.set.coords().iter().map(xyz).collect(),
                    occ: l.occ.clone(),
                    sdf: l.sdf.clone(),
                })
                .collect(),
            surface: result.surface.as_ref().map(|(s, v)| GoldenLevel {
                level: result.levels.len() + 1,
                coords: s.coords().iter().map(xyz).collect(),
                occ: vec![],
                sdf: v.clone(),
            }),
        }
    }

    /// Compares `other` (e.g. the runtime's) against this reference: identical sites, values
    /// within `tol`. Returns the largest difference, or what differs.
    pub fn compare(&self, other: &Golden, tol: f32) -> Result<f32, String> {
        let diff = |what: &str, a: &[f32], b: &[f32]| -> Result<f32, String> {
            if a.len() != b.len() {
                return Err(format!("{what}: {} values, expected {}", b.len(), a.len()));
            }
            let d = a.iter().zip(b).map(|(x, y)| (x - y).abs()).fold(0.0f32, f32::max);
            if d > tol { Err(format!("{what}: max |Δ| {d} > {tol}")) } else { Ok(d) }
        };
        if (self.dims, self.origin) != (other.dims, other.origin) {
            return Err(format!("grid {:?} at {:?}, expected {:?} at {:?}", other.dims, other.origin, self.dims, self.origin));
        }
        let mut worst = diff("dense occupancy", &self.dense_occ, &other.dense_occ)?;
        worst = worst.max(diff("dense distance", &self.dense_sdf, &other.dense_sdf)?);
        if self.levels.len() != other.levels.len() {
            return Err(format!("{} levels ran, expected {}", other.levels.len(), self.levels.len()));
        }
        let pairs = self.levels.iter().zip(&other.levels).chain(self.surface.iter().zip(other.surface.iter()));
        for (a, b) in pairs {
            if a.coords != b.coords {
                return Err(format!("level {}: {} sites differ from the expected {}", a.level, b.coords.len(), a.coords.len()));
            }
            worst = worst.max(diff(&format!("level {} occupancy", a.level), &a.occ, &b.occ)?);
            worst = worst.max(diff(&format!("level {} distance", a.level), &a.sdf, &b.sdf)?);
        }
        if self.surface.is_some() != other.surface.is_some() {
            return Err("the surface stage ran in one result only".into());
        }
        Ok(worst)
    }
}
