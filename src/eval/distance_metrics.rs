//! The paper's four ℓ1 metrics on distance fields, in our reading of its protocol
//! (`../shared/reference/sgnn-reference.md` §9, after 3D-EPN's evaluation): unsigned
//! distances in voxel units truncated at τ = 3; a predicted field is densified with τ where the
//! prediction has no voxel; voxels the reference never observed are excluded everywhere.

use sgnn_runtime::fusion::{KnownState, TsdfVolume};

/// Mean absolute differences over the four regions (`None` where a region is empty).
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct DistanceMetrics {
    /// Every evaluated voxel.
    pub entire: Option<f64>,
    /// Voxels unobserved in the input.
    pub unobserved: Option<f64>,
    /// Voxels within 1 voxel of the reference surface.
    pub near_reference: Option<f64>,
    /// Voxels within 1 voxel of the predicted surface.
    pub near_predicted: Option<f64>,
    /// Voxels within 1 voxel of the *input's* surface (its known state "near surface"): how
    /// closely a method keeps what the scan measured. Output that keeps the scan's own values
    /// where it observed equals the input here.
    #[serde(default)]
    pub near_input: Option<f64>,
    /// Evaluated voxels.
    pub voxels: usize,
}

#[derive(Default)]
struct Acc {
    sum: [f64; 5],
    n: [usize; 5],
}

impl Acc {
    fn add(&mut self, region: usize, v: f64) {
        self.sum[region] += v;
        self.n[region] += 1;
    }

    fn mean(&self, region: usize) -> Option<f64> {
        (self.n[region] > 0).then(|| self.sum[region] / self.n[region] as f64)
    }
}

/// What a volume says at a voxel, as an unsigned truncated distance (`None`: unobserved).
pub fn unsigned_distance(v: &TsdfVolume, p: [i32; 3], tau: f32) -> Option<f32> {
    v.sdf(p).map(|s| s.abs().min(tau))
}

/// The reference field at a voxel: a scan target (masked where unobserved) or the complete
/// ground truth (known everywhere in its box; `−τ` deep inside solids).
#[derive(Clone, Copy)]
pub enum Reference<'a> {
    /// A scan: voxels in `KnownState::Unobserved` are excluded.
    Scan(&'a TsdfVolume),
    /// Complete ground truth, at every voxel of the box (the paper's synthetic protocol: nothing
    /// to ignore, including space no scan can see, such as the inside and back of walls).
    GroundTruth(&'a TsdfVolume),
    /// Complete ground truth at the voxels the scan target observed (the real-data protocol's
    /// mask — unobserved target space excluded from every metric — with a noise-free reference).
    GroundTruthWhereObserved(&'a TsdfVolume, &'a TsdfVolume),
}

impl Reference<'_> {
    fn distance(&self, p: [i32; 3], tau: f32) -> Option<f32> {
        match self {
            Reference::Scan(v) => match v.get(p).known_state() {
                KnownState::Unobserved => None,
                _ => unsigned_distance(v, p, tau),
            },
            Reference::GroundTruth(v) => Some(unsigned_distance(v, p, tau).unwrap_or(tau)),
            Reference::GroundTruthWhereObserved(v, target) => match target.get(p).known_state() {
                KnownState::Unobserved => None,
                _ => Some(unsigned_distance(v, p, tau).unwrap_or(tau)),
            },
        }
    }
}

/// The metrics of `predicted` (a distance per voxel; `None` = no prediction there, read as τ)
/// against `reference`, over the box `[lo, hi)`; `input` decides "unobserved".
pub fn distance_metrics(
    reference: Reference<'_>,
    input: &TsdfVolume,
    predicted: &dyn Fn([i32; 3]) -> Option<f32>,
    lo: [i32; 3],
    hi: [i32; 3],
    tau: f32,
) -> DistanceMetrics {
    let mut acc = Acc::default();
    for x in lo[0]..hi[0] {
        for y in lo[1]..hi[1] {
            for z in lo[2]..hi[2] {
                let p = [x, y, z];
                let Some(r) = reference.distance(p, tau) else { continue };
                let d = predicted(p).map_or(tau, |s| s.abs().min(tau));
                let e = (d - r).abs() as f64;
                acc.add(0, e);
                match input.get(p).known_state() {
                    KnownState::Unobserved => acc.add(1, e),
                    KnownState::NearSurface => acc.add(4, e),
                    KnownState::KnownEmpty => {}
                }
                if r <= 1.0 {
                    acc.add(2, e);
                }
                if d <= 1.0 {
                    acc.add(3, e);
                }
            }
        }
    }
    DistanceMetrics {
        entire: acc.mean(0),
        unobserved: acc.mean(1),
        near_reference: acc.mean(2),
        near_predicted: acc.mean(3),
        near_input: acc.mean(4),
        voxels: acc.n[0],
    }
}
