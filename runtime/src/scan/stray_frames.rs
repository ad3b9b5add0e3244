//! Stray frames: a tracker that loses the camera can place a frame hundreds of metres from the
//! rest of the scan, and fusing it would stretch the scene's bounding box (and the network's
//! dense grid over it) across the empty space between.
//!
//! Cameras are grouped by single linkage: two cameras closer than [`STRAY_LINK_M`] are in one
//! group. The group with the most frames is the scan; a frame in any other group is stray.

use rustc_hash::FxHashMap;

use super::{Frame, SkippedFrame};

/// Cameras closer than this (metres) belong to one part of a scan. Consecutive frames of a
/// handheld or robot scan are centimetres apart, and even sparse frame subsets rarely step
/// more than a metre; a tracking jump moves the camera much farther.
pub const STRAY_LINK_M: f64 = 5.0;

/// How a stray frame's [`SkippedFrame::reason`] starts.
pub const STRAY_REASON: &str = "stray pose";

impl SkippedFrame {
    /// True if the frame was skipped as a stray pose (not for an invalid or missing one).
    pub fn is_stray(&self) -> bool {
        self.reason.starts_with(STRAY_REASON)
    }
}

fn find(parent: &mut [usize], mut i: usize) -> usize {
    while parent[i] != i {
        parent[i] = parent[parent[i]];
        i = parent[i];
    }
    i
}

/// Splits `frames` into the main part of the scan and the stray frames (each with the distance
/// from its camera to the nearest camera of the main part), keeping capture order.
pub fn split_stray_frames(frames: Vec<Frame>) -> (Vec<Frame>, Vec<SkippedFrame>) {
    let n = frames.len();
    if n < 2 {
        return (frames, Vec::new());
    }
    let centres: Vec<[f64; 3]> = frames.iter().map(|f| f.pose.centre()).map(|c| [c.x, c.y, c.z]).collect();
    // Clamped so that far-away cameras (any finite pose) keep the neighbour arithmetic in range.
    let cell = |p: [f64; 3]| p.map(|v| (v / STRAY_LINK_M).floor().clamp(-1e15, 1e15) as i64);
    let mut grid: FxHashMap<[i64; 3], Vec<usize>> = FxHashMap::default();
    for (i, &c) in centres.iter().enumerate() {
        grid.entry(cell(c)).or_default().push(i);
    }
    let mut parent: Vec<usize> = (0..n).collect();
    let d2 = |a: [f64; 3], b: [f64; 3]| (0..3).map(|k| (a[k] - b[k]).powi(2)).sum::<f64>();
    for (i, &c) in centres.iter().enumerate() {
        let k = cell(c);
        for o in 0..27i64 {
            let key = [k[0] + o % 3 - 1, k[1] + (o / 3) % 3 - 1, k[2] + o / 9 - 1];
            for &j in grid.get(&key).map(Vec::as_slice).unwrap_or(&[]) {
                if j > i && d2(c, centres[j]) < STRAY_LINK_M * STRAY_LINK_M {
                    let (a, b) = (find(&mut parent, i), find(&mut parent, j));
                    parent[a.max(b)] = a.min(b);
                }
            }
        }
    }
    let roots: Vec<usize> = (0..n).map(|i| find(&mut parent, i)).collect();
    let mut sizes: FxHashMap<usize, usize> = FxHashMap::default();
    for &r in &roots {
        *sizes.entry(r).or_default() += 1;
    }
    // The largest group; ties go to the one that starts first.
    let main = roots.iter().copied().max_by_key(|r| (sizes[r], std::cmp::Reverse(*r))).unwrap_or(0);
    if sizes[&main] == n {
        return (frames, Vec::new());
    }
    let main_centres: Vec<[f64; 3]> = (0..n).filter(|&i| roots[i] == main).map(|i| centres[i]).collect();
    let (mut kept, mut stray) = (Vec::new(), Vec::new());
    for (i, f) in frames.into_iter().enumerate() {
        if roots[i] == main {
            kept.push(f);
        } else {
            let d = main_centres.iter().map(|&m| d2(centres[i], m)).fold(f64::INFINITY, f64::min).sqrt();
            let reason = format!(
                "{STRAY_REASON}: the camera is {d:.1} m from the rest of the scan (a tracking jump?); --keep-stray fuses it anyway"
            );
            stray.push(SkippedFrame { name: f.name, reason });
        }
    }
    (kept, stray)
}
