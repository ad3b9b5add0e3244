//! Is this scan a room? The shipped models learnt rooms (a floor at the bottom, walls metres
//! away), and on a scan of a tabletop or an object they lay a room's floor under it. This module
//! tells the two apart from what the scan itself shows, so that `complete` can say so and
//! complete such a scan conservatively.
//!
//! Three signals, each measured on the fused input (z up, the grid's axes):
//!
//! - **depth**: the median depth of the frames' valid pixels ([`DepthProfile`]) is below
//!   [`ROOM_MIN_MEDIAN_DEPTH_M`] (handheld room scans look at walls and furniture 1.5–3 m away;
//!   an object is scanned from arm's length). Unknown for a `.tsdf` input.
//! - **extent**: the observed surface spans less than [`ROOM_MIN_EXTENT_M`] horizontally on its
//!   longer side (1st to 99th percentile of its voxels, so a few stray voxels do not count).
//! - **floor**: no upward-facing horizontal surface of at least [`FLOOR_MIN_AREA_M2`] spanning
//!   [`FLOOR_MIN_SPAN_M`] on both horizontal axes was observed.
//!
//! A scan is object-scale when at least two of the signals that could be measured fire (both,
//! when the depth is unknown): one alone is common in real rooms (a scan of walls that never
//! looks down, a close look at a shelf of a room).

use crate::fusion::{BLOCK_VOXELS, TsdfVolume, voxel_of};
use crate::scan::DepthProfile;
use rustc_hash::{FxHashMap, FxHashSet};

/// Below this median frame depth (metres) a scan looks object-scale.
pub const ROOM_MIN_MEDIAN_DEPTH_M: f32 = 1.0;

/// Below this horizontal extent of the observed surface on its longer side (metres) a scan looks
/// object-scale.
pub const ROOM_MIN_EXTENT_M: f32 = 2.0;

/// The least area (m²) of an upward-facing horizontal surface that counts as a seen floor.
pub const FLOOR_MIN_AREA_M2: f32 = 1.0;

/// The least span (metres, on both horizontal axes) of a surface that counts as a seen floor.
pub const FLOOR_MIN_SPAN_M: f32 = 0.8;

/// The completion rule applied to object-scale scans unless the user gives one (`--keep`): only
/// holes bridged by observations at most 30 cm apart are filled, nothing continues past what the
/// cameras saw (no floor sheet, no walls).
pub const OBJECT_RULE: &str = "gap:0.3";

/// What kind of scene a scan shows.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum SceneKind {
    /// A room or a part of one: what the models were trained on.
    Room,
    /// An object or a tabletop: outside the models' domain.
    ObjectScale,
}

/// One reason a scan looks object-scale.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
#[serde(tag = "signal", rename_all = "kebab-case")]
pub enum DomainSignal {
    /// The frames' median depth is below [`ROOM_MIN_MEDIAN_DEPTH_M`].
    CloseDepth {
        /// The median depth, metres.
        median_m: f32,
    },
    /// The observed surface spans less than [`ROOM_MIN_EXTENT_M`] horizontally.
    SmallExtent {
        /// Its longer horizontal side, metres.
        longest_m: f32,
    },
    /// No floor was seen.
    NoFloor {
        /// The largest upward-facing horizontal surface, m².
        largest_m2: f32,
    },
}

impl std::fmt::Display for DomainSignal {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match *self {
            DomainSignal::CloseDepth { median_m } => {
                write!(f, "median depth {median_m:.2} m (rooms: ≥ {ROOM_MIN_MEDIAN_DEPTH_M} m)")
            }
            DomainSignal::SmallExtent { longest_m } => {
                write!(f, "observed surface {longest_m:.2} m across (rooms: ≥ {ROOM_MIN_EXTENT_M} m)")
            }
            DomainSignal::NoFloor { largest_m2 } => {
                write!(f, "no floor seen (largest upward-facing surface {largest_m2:.2} m², a floor: ≥ {FLOOR_MIN_AREA_M2} m²)")
            }
        }
    }
}

/// An upward-facing horizontal surface of the input: a layer of voxels 3 voxels thick.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct HorizontalSurface {
    /// Its height (the layer's centre), metres in the grid's frame.
    pub height_m: f32,
    /// Its area (voxel columns × voxel area), m².
    pub area_m2: f32,
    /// Its span along x and y (5th to 95th percentile of its columns), metres.
    pub span_m: [f32; 2],
}

/// What [`SceneDomain::assess`] found.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct SceneDomain {
    /// The verdict.
    pub kind: SceneKind,
    /// The signals that fired (empty for a clear room).
    pub signals: Vec<DomainSignal>,
    /// The observed surface's extent along x, y, z (1st to 99th percentile), metres.
    pub extent_m: [f32; 3],
    /// The largest upward-facing horizontal surface, if any.
    pub largest_horizontal: Option<HorizontalSurface>,
    /// The frames' depths, when the input was a scan.
    pub depth: Option<DepthProfile>,
}

impl SceneDomain {
    /// Assesses a fused volume (z up) and, for a scan, its frames' depth profile.
    pub fn assess(input: &TsdfVolume, depth: Option<DepthProfile>) -> SceneDomain {
        let vs = input.grid().voxel_size;
        let mut axes: [Vec<i32>; 3] = Default::default();
        let mut layers: FxHashMap<i32, FxHashSet<(i32, i32)>> = FxHashMap::default();
        let sdf = |v: [i32; 3]| input.sdf(v);
        for b in input.blocks() {
            for i in 0..BLOCK_VOXELS {
                let Some((d, _)) = b.sample(i) else { continue };
                if d.abs() > 1.0 {
                    continue;
                }
                let v = voxel_of(b.coord, i);
                for k in 0..3 {
                    axes[k].push(v[k]);
                }
                if is_up_facing(v, &sdf) {
                    layers.entry(v[2]).or_default().insert((v[0], v[1]));
                }
            }
        }
        let extent_m = axes.map(|mut a| {
            if a.is_empty() {
                return 0.0;
            }
            a.sort_unstable();
            let q = |p: f64| a[((a.len() - 1) as f64 * p).round() as usize];
            (q(0.99) - q(0.01) + 1) as f32 * vs
        });
        let largest_horizontal = largest_layer(&layers, vs);
        SceneDomain::judge(extent_m, largest_horizontal, depth)
    }

    /// The verdict from the three measurements (see the module documentation).
    pub fn judge(extent_m: [f32; 3], largest: Option<HorizontalSurface>, depth: Option<DepthProfile>) -> SceneDomain {
        let mut signals = Vec::new();
        if let Some(d) = depth
            && d.median_m < ROOM_MIN_MEDIAN_DEPTH_M
        {
            signals.push(DomainSignal::CloseDepth { median_m: d.median_m });
        }
        let longest_m = extent_m[0].max(extent_m[1]);
        if longest_m < ROOM_MIN_EXTENT_M {
            signals.push(DomainSignal::SmallExtent { longest_m });
        }
        let floor = largest.is_some_and(|s| s.area_m2 >= FLOOR_MIN_AREA_M2 && s.span_m.iter().all(|&w| w >= FLOOR_MIN_SPAN_M));
        if !floor {
            signals.push(DomainSignal::NoFloor { largest_m2: largest.map_or(0.0, |s| s.area_m2) });
        }
        let kind = if signals.len() >= 2 { SceneKind::ObjectScale } else { SceneKind::Room };
        SceneDomain { kind, signals, extent_m, largest_horizontal: largest, depth }
    }

    /// One line for a summary.
    pub fn text(&self) -> String {
        let reasons = self.signals.iter().map(ToString::to_string).collect::<Vec<_>>().join("; ");
        match self.kind {
            SceneKind::Room if reasons.is_empty() => format!(
                "a room ({:.1} × {:.1} m observed{})",
                self.extent_m[0],
                self.extent_m[1],
                self.depth.map_or(String::new(), |d| format!(", median depth {:.2} m", d.median_m))
            ),
            SceneKind::Room => format!("a room ({:.1} × {:.1} m observed; {reasons})", self.extent_m[0], self.extent_m[1]),
            SceneKind::ObjectScale => format!("not a room: {reasons}"),
        }
    }
}

/// Whether the near-surface voxel `v` lies on an upward-facing, nearly horizontal surface: the
/// distance grows upwards (central difference ≥ 1.2 of an ideal 2 voxels) at least twice as fast
/// as along x or y (a normal within 27° of +z). Neighbours in free space count as +τ, unobserved
/// ones end the test along their axis (vertical) or are ignored (horizontal).
fn is_up_facing(v: [i32; 3], sdf: &impl Fn([i32; 3]) -> Option<f32>) -> bool {
    let diff = |k: usize| {
        let (mut a, mut b) = (v, v);
        a[k] += 1;
        b[k] -= 1;
        Some(sdf(a)? - sdf(b)?)
    };
    let Some(gz) = diff(2) else { return false };
    let g = [0, 1].map(|k| diff(k).map_or(0.0, f32::abs));
    gz >= 1.2 && gz >= 2.0 * g[0].max(g[1])
}

/// The largest upward-facing surface over layers 3 voxels thick.
fn largest_layer(layers: &FxHashMap<i32, FxHashSet<(i32, i32)>>, vs: f32) -> Option<HorizontalSurface> {
    let mut heights: Vec<i32> = layers.keys().copied().collect();
    heights.sort_unstable();
    let mut best: Option<(usize, i32)> = None;
    for &z in &heights {
        let n = window(layers, z).len();
        if best.is_none_or(|(m, _)| n > m) {
            best = Some((n, z));
        }
    }
    let (n, z) = best?;
    let cols = window(layers, z);
    let span = |k: usize| {
        let mut a: Vec<i32> = cols.iter().map(|c| if k == 0 { c.0 } else { c.1 }).collect();
        a.sort_unstable();
        let q = |p: f64| a[((a.len() - 1) as f64 * p).round() as usize];
        (q(0.95) - q(0.05) + 1) as f32 * vs
    };
    Some(HorizontalSurface { height_m: z as f32 * vs, area_m2: n as f32 * vs * vs, span_m: [span(0), span(1)] })
}

/// The columns with an upward-facing voxel in layers `z − 1 ..= z + 1`.
fn window(layers: &FxHashMap<i32, FxHashSet<(i32, i32)>>, z: i32) -> FxHashSet<(i32, i32)> {
    let mut all = FxHashSet::default();
    for k in z - 1..=z + 1 {
        if let Some(l) = layers.get(&k) {
            all.extend(l.iter().copied());
        }
    }
    all
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fusion::{TsdfVolume, VoxelGrid};
    use crate::geometry::{UpAlignment, Vec3};

    /// A horizontal slab's top face `w × d` metres at height 0, as a TSDF band (±3 voxels).
    fn slab(w: f32, d: f32, vs: f32) -> TsdfVolume {
        let grid = VoxelGrid { voxel_size: vs, alignment: UpAlignment::from_up(Vec3::Z).expect("up") };
        let mut v = TsdfVolume::new(grid, 3.0);
        let (nx, ny) = ((w / vs) as i32, (d / vs) as i32);
        for i in 0..nx {
            for j in 0..ny {
                for k in -3..=3 {
                    v.set_fused([i, j, k], k as f32, 1.0).expect("in range");
                }
            }
        }
        v
    }

    #[test]
    fn a_floor_of_a_room_is_seen_and_a_shelf_is_not() {
        let room = SceneDomain::assess(&slab(3.0, 2.5, 0.04), None);
        let s = room.largest_horizontal.expect("a horizontal surface");
        assert!((s.area_m2 - 3.0 * 2.5).abs() < 0.2 && s.height_m.abs() < 0.05, "{s:?}");
        assert_eq!(room.kind, SceneKind::Room, "{room:?}");
        assert!(room.signals.is_empty(), "{:?}", room.signals);
        let shelf = SceneDomain::assess(&slab(1.0, 0.6, 0.04), None);
        assert_eq!(shelf.kind, SceneKind::ObjectScale, "{shelf:?}");
        assert_eq!(shelf.signals.len(), 2, "{:?}", shelf.signals);
    }

    #[test]
    fn one_signal_alone_keeps_a_room() {
        let far = DepthProfile { frames: 4, pixels: 100, p10_m: 1.0, median_m: 2.0, p90_m: 3.0 };
        let close = DepthProfile { median_m: 0.6, ..far };
        let floor = HorizontalSurface { height_m: 0.0, area_m2: 4.0, span_m: [2.0, 2.0] };
        // Close depth only: a close look at part of a room.
        assert_eq!(SceneDomain::judge([3.0, 3.0, 2.0], Some(floor), Some(close)).kind, SceneKind::Room);
        // No floor only: walls of a room.
        assert_eq!(SceneDomain::judge([3.0, 3.0, 2.0], None, Some(far)).kind, SceneKind::Room);
        // Close and small: a tabletop, whatever its horizontal surfaces.
        let d = SceneDomain::judge([1.2, 0.8, 0.5], Some(floor), Some(close));
        assert_eq!(d.kind, SceneKind::ObjectScale);
        assert!(d.text().starts_with("not a room: median depth 0.60 m"), "{}", d.text());
    }
}
