//! Metrics that expose invented geometry: how much of a completed surface lies where no true
//! surface is, and where it lies relative to what the scans observed.
//!
//! Everything here is **area-weighted**: a surface is sampled at its triangles' centroids, each
//! weighted by the triangle's area (marching-cubes triangles are smaller than a voxel), and the
//! distance of a sample to another surface is the exact point-to-triangle distance, not the
//! distance to the nearest vertex. Distances are in voxel units of the evaluated grid.
//!
//! Where a sample lies is read from the scans' known states at the voxel nearest to it
//! ([`KnownState`]: near-surface and known-empty voxels are observed; unseen voxels and those
//! seen only behind a surface are not). A sample contradicts a scan only inside a cell whose
//! eight corner voxels the scan all saw as empty: the nearest voxel alone would count surface
//! lying between a voxel 0.9 and one 1.1 voxels in front of the scan's own surface.

use sgnn_runtime::fusion::{KnownState, TsdfVolume, VoxelValue};
use sgnn_runtime::mesh::{TriMesh, TriangleDistance};

/// Distances are searched out to this many voxels; farther counts as this far.
const SEARCH_VOXELS: f64 = 3.0;

/// Where a predicted surface sample lies, by the known states of the input and target scans.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Region {
    /// The input scan observed the sample's voxel (near a surface or as free space).
    InputObserved = 0,
    /// Only the target scan (more frames) observed it.
    TargetOnly = 1,
    /// Neither scan observed it.
    Neither = 2,
}

impl Region {
    /// The region of the voxel nearest to `p` (metres, aligned frame of `input`'s grid).
    pub fn of(p: [f32; 3], input: &TsdfVolume, target: &TsdfVolume) -> Region {
        let vs = input.grid().voxel_size;
        let v = p.map(|c| (c / vs).round() as i32);
        if input.get(v).known_state() != KnownState::Unobserved {
            Region::InputObserved
        } else if target.get(v).known_state() != KnownState::Unobserved {
            Region::TargetOnly
        } else {
            Region::Neither
        }
    }
}

/// Which way a piece of surface faces, by its outward normal (towards free space; z up): more
/// than 45° from the horizontal up or down, else sideways.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Facing {
    /// Facing up: floors, table and furniture tops.
    Up = 0,
    /// Facing down: ceilings, the undersides of tables and shelves.
    Down = 1,
    /// Facing sideways: walls and the sides of furniture.
    Side = 2,
}

impl Facing {
    /// The facing of a (not necessarily unit) outward normal; a degenerate one faces sideways.
    pub fn of(n: [f64; 3]) -> Facing {
        let len = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
        if len > 0.0 && n[2] >= std::f64::consts::FRAC_1_SQRT_2 * len {
            Facing::Up
        } else if len > 0.0 && n[2] <= -std::f64::consts::FRAC_1_SQRT_2 * len {
            Facing::Down
        } else {
            Facing::Side
        }
    }
}

/// Per region of the predicted surface: its share of the predicted area and how much of it is
/// near the true surface.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct RegionShare {
    /// Share of the predicted surface area in this region.
    pub area_share: f64,
    /// Of the predicted surface in this region, the share within 1 voxel of the ground truth
    /// (`None` if the region holds no predicted surface).
    pub precision_1: Option<f64>,
    /// The same within 2 voxels.
    pub precision_2: Option<f64>,
}

/// Per region of the ground-truth surface: its share of the GT area and how much of it the
/// evaluated surface recovers.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct RegionRecall {
    /// Share of the GT surface area in this region.
    pub area_share: f64,
    /// Of the GT surface in this region, the share within 1 voxel of the evaluated surface
    /// (`None` if the region holds no GT surface).
    pub recall_1: Option<f64>,
}

/// Invention against a ground-truth surface (synthetic rooms; real scenes with a GT mesh).
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct InventionMetrics {
    /// Area of the evaluated surface, square metres.
    pub area_m2: f64,
    /// Share of the evaluated surface area farther than 1 voxel from the GT surface.
    pub invented_1: f64,
    /// Share of the evaluated surface area farther than 2 voxels from the GT surface.
    pub invented_2: f64,
    /// Share of the GT surface area within 1 voxel of the evaluated surface.
    pub recall_1: f64,
    /// Share of the GT surface area within 2 voxels of the evaluated surface.
    pub recall_2: f64,
    /// Area F-score at 1 voxel (`precision = 1 − invented_1`).
    pub f_score_1: f64,
    /// Area F-score at 2 voxels.
    pub f_score_2: f64,
    /// Share of the evaluated surface farther than 2 voxels from the input's surface (what the
    /// method added).
    pub completed_share: f64,
    /// Of that added surface, the share within 2 voxels of the GT (`None` if nothing added).
    pub completion_precision: Option<f64>,
    /// Split by where the evaluated surface lies: input observed, target only, neither.
    pub regions: [RegionShare; 3],
    /// Recall split by where the GT surface lies (same regions): which of the true surface a
    /// method recovers, the observed part or the part no scan saw. Absent in summaries written
    /// before it existed.
    #[serde(default)]
    pub truth_regions: [RegionRecall; 3],
    /// The GT surface neither scan observed (region `neither` of [`Self::truth_regions`]) split by
    /// which way it faces ([`Facing`]: up, down, sideways): each part's share of that unseen
    /// area and its recall at 1 voxel. Where the true surface no camera saw is, and which of it a
    /// method brings back. Absent in summaries written before it existed.
    #[serde(default)]
    pub unseen_truth_facing: [RegionRecall; 3],
}

/// Agreement of a completed surface with the scans, without ground truth (real pairs).
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ScanAgreement {
    /// Share of the input's surface area within 1 voxel of the output surface.
    pub kept: f64,
    /// Share of the output surface area in space the target saw as empty: inside a cell whose
    /// eight corner voxels the target all saw as known-empty (more than 1 voxel in front of its
    /// surface, or carved), so that no surface of the target can pass through it.
    pub contradicted: f64,
    /// Share of the output surface area where the target observed nothing.
    pub unverifiable: f64,
    /// Output surface area over the target's (`None` if the target has no surface).
    pub area_ratio: Option<f64>,
    /// Output surface area, square metres.
    pub area_m2: f64,
    /// Share of the target's surface area within 1 voxel of the output surface: what a real pair
    /// offers in place of "GT surface recovered" (the target is all frames, so what it saw is
    /// real surface). Absent (0) in summaries written before it existed.
    #[serde(default)]
    pub target_recovered: f64,
    /// Of the target's surface farther than 1 voxel from the input's, the share within 1 voxel
    /// of the output: how much of what only the other frames saw the completion recovers (the
    /// input itself scores about 0). `None` if the input's surface covers all of the target's.
    #[serde(default)]
    pub target_recovered_beyond_input: Option<f64>,
    /// Counted over voxels instead of surface area ([`VoxelAgreement`]): the evaluated TSDF's
    /// near-surface voxels where the target holds nothing. Absent in summaries written before it
    /// existed, and for methods scored by their mesh alone.
    #[serde(default)]
    pub voxels: Option<VoxelAgreement>,
}

/// Agreement of a completed TSDF with the target scan counted over voxels (a view beside the
/// area-weighted [`ScanAgreement::unverifiable`], which samples the mesh): near-surface voxels
/// are those with a fused distance of at most 1 voxel.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct VoxelAgreement {
    /// Near-surface voxels of the evaluated TSDF.
    pub near_surface: usize,
    /// Share of them where the target has no voxel at all: no fused distance and no carved free
    /// space (what no frame of the target saw).
    pub unverifiable: f64,
    /// Share of them where the target saw free space (carved, or fused farther than 1 voxel in
    /// front of a surface).
    pub in_target_free_space: f64,
    /// Near-surface voxels over the target's (`None` if the target has none).
    pub near_surface_ratio: Option<f64>,
}

/// [`VoxelAgreement`] of `v` with `target` (the same grid). `None` if `v` has no near-surface voxel.
pub fn voxel_agreement(v: &TsdfVolume, target: &TsdfVolume) -> Option<VoxelAgreement> {
    let (mut near, mut unseen, mut free) = (0usize, 0usize, 0usize);
    for b in v.blocks() {
        for i in 0..sgnn_runtime::fusion::BLOCK_VOXELS {
            let Some((d, _)) = b.sample(i) else { continue };
            if d.abs() > 1.0 {
                continue;
            }
            near += 1;
            match target.get(sgnn_runtime::fusion::voxel_of(b.coord, i)) {
                VoxelValue::Unobserved => unseen += 1,
                t if t.known_state() == KnownState::KnownEmpty => free += 1,
                _ => {}
            }
        }
    }
    let target_near = target.stats().near_surface;
    (near > 0).then(|| VoxelAgreement {
        near_surface: near,
        unverifiable: unseen as f64 / near as f64,
        in_target_free_space: free as f64 / near as f64,
        near_surface_ratio: (target_near > 0).then(|| near as f64 / target_near as f64),
    })
}

/// Area-weighted samples of a surface: triangle centroids and areas (metres, m²).
struct Samples {
    points: Vec<[f32; 3]>,
    areas: Vec<f64>,
    total: f64,
}

impl Samples {
    fn of(mesh: &TriMesh) -> Samples {
        let mut points = Vec::with_capacity(mesh.triangles.len());
        let mut areas = Vec::with_capacity(mesh.triangles.len());
        for (t, tri) in mesh.triangles.iter().enumerate() {
            let [a, b, c] = tri.map(|i| mesh.positions[i as usize]);
            points.push([0, 1, 2].map(|k| (a[k] + b[k] + c[k]) / 3.0));
            let n = mesh.face_normal(t);
            areas.push(0.5 * (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt());
        }
        let total = areas.iter().sum();
        Samples { points, areas, total }
    }

    /// Area share of the samples for which `keep(i)` holds (0 for an empty surface).
    fn share(&self, keep: impl Fn(usize) -> bool) -> f64 {
        if self.total <= 0.0 {
            return 0.0;
        }
        // `+ 0.0`: an empty float sum is −0.0.
        (0..self.points.len()).filter(|&i| keep(i)).map(|i| self.areas[i]).sum::<f64>() / self.total + 0.0
    }
}

fn f_score(p: f64, r: f64) -> f64 {
    if p + r > 0.0 { 2.0 * p * r / (p + r) } else { 0.0 }
}

/// Invention of `mesh` against the ground-truth surface `gt`, with the input's surface
/// `input_mesh` and the scans' known states for the regions. `None` if `mesh` or `gt` is empty.
pub fn invention_metrics(
    mesh: &TriMesh,
    gt: &TriMesh,
    input_mesh: &TriMesh,
    input: &TsdfVolume,
    target: &TsdfVolume,
) -> Option<InventionMetrics> {
    let vs = input.grid().voxel_size;
    let (pred, truth) = (Samples::of(mesh), Samples::of(gt));
    if pred.total <= 0.0 || truth.total <= 0.0 {
        return None;
    }
    let max = SEARCH_VOXELS * f64::from(vs);
    let to_voxels = |d: f64| d / f64::from(vs);
    let (near_gt, near_pred, near_input) =
        (TriangleDistance::new(gt, vs), TriangleDistance::new(mesh, vs), TriangleDistance::new(input_mesh, vs));
    let to_gt: Vec<f64> = pred.points.iter().map(|&p| to_voxels(near_gt.nearest(p, max))).collect();
    let gt_to_pred: Vec<f64> = truth.points.iter().map(|&p| to_voxels(near_pred.nearest(p, max))).collect();
    let to_input: Vec<f64> = pred.points.iter().map(|&p| to_voxels(near_input.nearest(p, max))).collect();
    let region: Vec<Region> = pred.points.iter().map(|&p| Region::of(p, input, target)).collect();
    let invented_1 = pred.share(|i| to_gt[i] > 1.0);
    let invented_2 = pred.share(|i| to_gt[i] > 2.0);
    let recall_1 = truth.share(|i| gt_to_pred[i] <= 1.0);
    let recall_2 = truth.share(|i| gt_to_pred[i] <= 2.0);
    let completed_share = pred.share(|i| to_input[i] > 2.0);
    let completion_precision =
        (completed_share > 0.0).then(|| pred.share(|i| to_input[i] > 2.0 && to_gt[i] <= 2.0) / completed_share);
    let regions = [Region::InputObserved, Region::TargetOnly, Region::Neither].map(|r| {
        let area_share = pred.share(|i| region[i] == r);
        let within = |t: f64| (area_share > 0.0).then(|| pred.share(|i| region[i] == r && to_gt[i] <= t) / area_share);
        RegionShare { area_share, precision_1: within(1.0), precision_2: within(2.0) }
    });
    let truth_region: Vec<Region> = truth.points.iter().map(|&p| Region::of(p, input, target)).collect();
    // A part of the GT surface: its area share, and the share of it within 1 voxel of the prediction.
    let part_recall = |part: &dyn Fn(usize) -> bool| {
        let area = truth.share(part);
        (area, (area > 0.0).then(|| truth.share(|i| part(i) && gt_to_pred[i] <= 1.0) / area))
    };
    let truth_regions = [Region::InputObserved, Region::TargetOnly, Region::Neither].map(|r| {
        let (area_share, recall_1) = part_recall(&|i| truth_region[i] == r);
        RegionRecall { area_share, recall_1 }
    });
    let facing: Vec<Facing> = (0..gt.triangles.len()).map(|t| Facing::of(gt.face_normal(t))).collect();
    let unseen_area = truth.share(|i| truth_region[i] == Region::Neither);
    let unseen_truth_facing = [Facing::Up, Facing::Down, Facing::Side].map(|f| {
        let (area, recall_1) = part_recall(&|i| truth_region[i] == Region::Neither && facing[i] == f);
        RegionRecall { area_share: if unseen_area > 0.0 { area / unseen_area } else { 0.0 }, recall_1 }
    });
    Some(InventionMetrics {
        area_m2: pred.total,
        invented_1,
        invented_2,
        recall_1,
        recall_2,
        f_score_1: f_score(1.0 - invented_1, recall_1),
        f_score_2: f_score(1.0 - invented_2, recall_2),
        completed_share,
        completion_precision,
        regions,
        truth_regions,
        unseen_truth_facing,
    })
}

/// Agreement of `mesh` with the scans (no ground truth): what it keeps of `input_mesh`, how
/// much of it the target contradicts or cannot verify, and how much of `target_mesh` it
/// recovers (all of it, and the part beyond the input's surface). `None` if `mesh` or
/// `input_mesh` is empty.
pub fn scan_agreement(mesh: &TriMesh, input_mesh: &TriMesh, target_mesh: &TriMesh, target: &TsdfVolume) -> Option<ScanAgreement> {
    let vs = target.grid().voxel_size;
    let (out, input) = (Samples::of(mesh), Samples::of(input_mesh));
    if out.total <= 0.0 || input.total <= 0.0 {
        return None;
    }
    let near_out = TriangleDistance::new(mesh, vs);
    let max = SEARCH_VOXELS * f64::from(vs);
    let kept = input.share(|i| near_out.nearest(input.points[i], max) <= f64::from(vs));
    let state: Vec<KnownState> =
        out.points.iter().map(|p| target.get(p.map(|c| (c / vs).round() as i32)).known_state()).collect();
    let in_empty_cell = |p: [f32; 3]| {
        let f = p.map(|c| (c / vs).floor() as i32);
        (0..8)
            .all(|o| target.get([f[0] + (o & 1), f[1] + ((o >> 1) & 1), f[2] + (o >> 2)]).known_state() == KnownState::KnownEmpty)
    };
    let target_samples = Samples::of(target_mesh);
    let target_area = target_samples.total;
    let near_input = TriangleDistance::new(input_mesh, vs);
    let to_out: Vec<f64> = target_samples.points.iter().map(|&p| near_out.nearest(p, max)).collect();
    let beyond: Vec<bool> = target_samples.points.iter().map(|&p| near_input.nearest(p, max) > f64::from(vs)).collect();
    let beyond_share = target_samples.share(|i| beyond[i]);
    let recovered_beyond = target_samples.share(|i| beyond[i] && to_out[i] <= f64::from(vs));
    Some(ScanAgreement {
        target_recovered: target_samples.share(|i| to_out[i] <= f64::from(vs)),
        target_recovered_beyond_input: (beyond_share > 0.0).then(|| recovered_beyond / beyond_share),
        kept,
        contradicted: out.share(|i| in_empty_cell(out.points[i])),
        unverifiable: out.share(|i| state[i] == KnownState::Unobserved),
        area_ratio: (target_area > 0.0).then(|| out.total / target_area),
        area_m2: out.total,
        voxels: None,
    })
}
