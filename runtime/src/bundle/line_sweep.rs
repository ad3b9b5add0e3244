//! The line sweeps behind the completion rules' geometric tests ([`super::CompletionRule`]):
//! per voxel of a dense box, the input's state, and for each test a run length along every line
//! direction (or the one vertical line, for `rise`), swept row by row.

use super::completion_rule::{CompletionRuleError, LINE_DIRECTIONS, RULE_BYTES_PER_THREAD_VOXEL, RULE_BYTES_PER_VOXEL, RuleKind};
use crate::fusion::{BLOCK_SIZE, BLOCK_VOXELS, KnownState, TsdfVolume, voxel_of};

/// Per term, per voxel of `grid`: true if it passes every one of the term's geometric tests (all
/// true for a term without one). Each distinct test is swept once.
pub(super) fn passes(terms: &[Vec<(RuleKind, f32)>], states: &[u8], grid: &BoxGrid) -> Vec<Vec<bool>> {
    let mut swept: Vec<((RuleKind, u32), Vec<bool>)> = Vec::new();
    let mut out = Vec::with_capacity(terms.len());
    for tests in terms {
        let mut kept = vec![true; grid.len()];
        for &(kind, limit) in tests {
            let key = (kind, limit.to_bits());
            let at = match swept.iter().position(|(k, _)| *k == key) {
                Some(at) => at,
                None => {
                    // `u8` run lengths when every line's limit fits them.
                    let narrow = longest_steps(limit) < u16::from(u8::MAX);
                    let pass = match (kind, narrow) {
                        (RuleKind::Gap, true) => bridged::<u8>(states, grid, limit),
                        (RuleKind::Gap, false) => bridged::<u16>(states, grid, limit),
                        (RuleKind::Reach, true) => reachable::<u8>(states, grid, limit),
                        (RuleKind::Reach, false) => reachable::<u16>(states, grid, limit),
                        (RuleKind::Rise, true) => risen::<u8>(states, grid, limit),
                        (RuleKind::Rise, false) => risen::<u16>(states, grid, limit),
                    };
                    swept.push((key, pass));
                    swept.len() - 1
                }
            };
            for (k, &p) in kept.iter_mut().zip(&swept[at].1) {
                *k &= p;
            }
        }
        out.push(kept);
    }
    out
}

/// Steps along `d` that fit in `limit` voxels.
pub(super) fn max_steps(limit: f32, d: [i32; 3]) -> u16 {
    let len = ((d[0] * d[0] + d[1] * d[1] + d[2] * d[2]) as f32).sqrt();
    (limit / len + 1e-4).floor().min(f32::from(u16::MAX - 1)) as u16
}

/// What the input holds at a voxel of the box.
pub(super) const UNOBSERVED: u8 = 0;
/// Seen free space (carved, or a distance above 1 voxel).
pub(super) const FREE: u8 = 1;
/// Near a surface (a distance within ±1 voxel).
const SURFACE: u8 = 2;
/// Behind a surface (a distance below −1 voxel): unobserved for the gap rule, a wall for reach.
const BEHIND: u8 = 3;

/// A run length as the sweeps store it: `u8` when every line's limit is below 255 steps (half
/// the memory traffic), else `u16`; [`RunLength::OPEN`] for a run not within the limit (every
/// limit is below it, so `steps() < cap` is false for it).
trait RunLength: Copy + PartialEq + Send + Sync + 'static {
    /// Run lengths that are not within the limit.
    const OPEN: Self;
    fn of(steps: u16) -> Self;
    fn steps(self) -> u16;
}

impl RunLength for u8 {
    const OPEN: u8 = u8::MAX;
    fn of(steps: u16) -> u8 {
        steps as u8
    }
    fn steps(self) -> u16 {
        u16::from(self)
    }
}

impl RunLength for u16 {
    const OPEN: u16 = u16::MAX;
    fn of(steps: u16) -> u16 {
        steps
    }
    fn steps(self) -> u16 {
        self
    }
}

/// The longest line limit of a test, steps (along an axis; diagonal lines take fewer).
fn longest_steps(limit: f32) -> u16 {
    LINE_DIRECTIONS.iter().map(|&d| max_steps(limit, d)).max().unwrap_or(0)
}

/// One sweep along `d` (`forward`: increasing `(z, y, x)`, the run back along `−d`; else the
/// reverse), with `step(state, previous run)` giving each voxel's run, and `visit(start, runs)`
/// after each row of the box (`start`: the row's first voxel index). Row by row: whether the
/// previous voxel `v ∓ d` lies in the box is decided once per row and for the row's ends, and a
/// row whose previous voxels lie in another row runs as one loop over slices (vectorisable).
fn sweep<R: RunLength>(
    grid: &BoxGrid,
    d: [i32; 3],
    forward: bool,
    runs: &mut [R],
    step: impl Fn(u8, Option<R>) -> R,
    states: &[u8],
    mut visit: impl FnMut(usize, &[R]),
) {
    let [nx, ny, nz] = grid.dims.map(|n| n as i32);
    let n = nx as usize;
    let s = if forward { -1 } else { 1 };
    let p = [s * d[0], s * d[1], s * d[2]];
    let offset = (p[0] + nx * (p[1] + ny * p[2])) as isize;
    // Columns whose previous voxel's x lies in the box.
    let (xa, xb) = ((-p[0]).clamp(0, nx) as usize, (nx - p[0]).clamp(0, nx) as usize);
    let mut row = |y: i32, z: i32| {
        let base = (nx * (y + ny * z)) as usize;
        let st = &states[base..base + n];
        if p[1] == 0 && p[2] == 0 {
            // Along x: each voxel's previous one is its neighbour in the row, a serial chain.
            let r = &mut runs[base..base + n];
            if p[0] < 0 {
                for x in 0..n {
                    r[x] = step(st[x], x.checked_sub(1).map(|w| r[w]));
                }
            } else {
                for x in (0..n).rev() {
                    r[x] = step(st[x], r.get(x + 1).copied());
                }
            }
        } else if !((0..ny).contains(&(y + p[1])) && (0..nz).contains(&(z + p[2]))) {
            for (r, &q) in runs[base..base + n].iter_mut().zip(st) {
                *r = step(q, None);
            }
        } else {
            // The previous row lies before this one (offset < 0) or after it, disjoint from it.
            let (cur, prev): (&mut [R], &[R]) = if offset < 0 {
                let (before, from) = runs.split_at_mut(base);
                (&mut from[..n], &before[((base + xa) as isize + offset) as usize..][..xb - xa])
            } else {
                let (upto, after) = runs.split_at_mut(base + n);
                (&mut upto[base..], &after[offset as usize + xa - n..][..xb - xa])
            };
            for x in (0..xa).chain(xb..n) {
                cur[x] = step(st[x], None);
            }
            for ((r, &q), &before) in cur[xa..xb].iter_mut().zip(&st[xa..xb]).zip(prev) {
                *r = step(q, Some(before));
            }
        }
        visit(base, &runs[base..base + n]);
    };
    if forward {
        for z in 0..nz {
            for y in 0..ny {
                row(y, z);
            }
        }
    } else {
        for z in (0..nz).rev() {
            for y in (0..ny).rev() {
                row(y, z);
            }
        }
    }
}

/// `f(direction, kept, runs)` for every line direction, the directions shared out over the
/// rayon pool's threads (each with its own flags, started as the voxels the input observed, and
/// `buffers` run-length buffers over the box), the flags then or-ed: the same flags at any
/// thread count.
fn over_directions<R: RunLength>(
    states: &[u8],
    buffers: usize,
    f: impl Fn([i32; 3], &mut [bool], &mut [Vec<R>]) + Sync,
) -> Vec<bool> {
    use rayon::prelude::*;
    let init: Vec<bool> = states.iter().map(|&s| s != UNOBSERVED).collect();
    let init = init.as_slice();
    let groups = sweep_threads();
    let per_group: Vec<Vec<bool>> = (0..groups)
        .into_par_iter()
        .map(|g| {
            let mut kept = init.to_vec();
            // Every sweep writes every voxel's run, so the buffers need no reset between lines.
            let mut runs = vec![vec![R::OPEN; init.len()]; buffers];
            for d in LINE_DIRECTIONS.iter().skip(g).step_by(groups) {
                f(*d, &mut kept, &mut runs);
            }
            kept
        })
        .collect();
    let mut groups = per_group.into_iter();
    let mut kept = groups.next().unwrap_or_else(|| init.to_vec());
    for other in groups {
        for (k, o) in kept.iter_mut().zip(other) {
            *k |= o;
        }
    }
    kept
}

/// How many groups of line directions sweep at once: one per thread of the rayon pool.
fn sweep_threads() -> usize {
    rayon::current_num_threads().clamp(1, LINE_DIRECTIONS.len())
}

/// Per voxel of `grid`: bridged (or observed) under the gap rule.
fn bridged<R: RunLength>(states: &[u8], grid: &BoxGrid, limit: f32) -> Vec<bool> {
    over_directions::<R>(states, 2, |d, kept, runs| {
        let [fwd, bwd] = runs else { unreachable!("two run buffers") };
        let cap = max_steps(limit, d);
        // Steps to the nearest observation behind (along −d), then ahead, within `cap` each.
        let step = |s: u8, prev: Option<R>| match (s, prev) {
            (FREE | SURFACE, _) => R::of(0),
            (_, Some(p)) if p.steps() < cap => R::of(p.steps() + 1),
            _ => R::OPEN,
        };
        sweep(grid, d, true, fwd, step, states, |_, _| {});
        sweep(grid, d, false, bwd, step, states, |start, row| {
            for ((k, &f), &b) in kept[start..start + row.len()].iter_mut().zip(&fwd[start..]).zip(row) {
                *k |= f != R::OPEN && b != R::OPEN && u32::from(f.steps()) + u32::from(b.steps()) <= u32::from(cap);
            }
        });
    })
}

/// Per voxel of `grid`: reachable (or observed) under the reach rule.
fn reachable<R: RunLength>(states: &[u8], grid: &BoxGrid, limit: f32) -> Vec<bool> {
    over_directions::<R>(states, 1, |d, kept, runs| {
        let cap = max_steps(limit, d);
        // Steps through unobserved voxels to seen free space; OPEN past a surface or the cap.
        let step = |s: u8, prev: Option<R>| match (s, prev) {
            (FREE, _) => R::of(0),
            (UNOBSERVED, Some(p)) if p.steps() < cap => R::of(p.steps() + 1),
            _ => R::OPEN,
        };
        for forward in [true, false] {
            sweep(grid, d, forward, &mut runs[0], step, states, |start, row| {
                for (k, &r) in kept[start..start + row.len()].iter_mut().zip(row) {
                    *k |= r != R::OPEN;
                }
            });
        }
    })
}

/// Per voxel of `grid`: continuing an observed surface upwards (or observed) under the rise
/// rule. One line, along z (the grid's up), swept upwards.
fn risen<R: RunLength>(states: &[u8], grid: &BoxGrid, limit: f32) -> Vec<bool> {
    const UP: [i32; 3] = [0, 0, 1];
    let mut kept: Vec<bool> = states.iter().map(|&s| s != UNOBSERVED).collect();
    let mut runs = vec![R::OPEN; states.len()];
    let cap = max_steps(limit, UP);
    // Steps up through unobserved voxels from a surface; OPEN above free space, the band behind
    // a surface, or past the cap.
    let step = |s: u8, prev: Option<R>| match (s, prev) {
        (SURFACE, _) => R::of(0),
        (UNOBSERVED, Some(p)) if p.steps() < cap => R::of(p.steps() + 1),
        _ => R::OPEN,
    };
    sweep(grid, UP, true, &mut runs, step, states, |start, row| {
        for (k, &r) in kept[start..start + row.len()].iter_mut().zip(row) {
            *k |= r != R::OPEN;
        }
    });
    kept
}

/// A flag per voxel, packed (a region held while the network runs takes 1 bit per voxel per term).
#[derive(Debug)]
pub(super) struct Bits(Vec<u64>);

impl Bits {
    pub(super) fn of(flags: &[bool]) -> Bits {
        Bits(flags.chunks(64).map(|c| c.iter().enumerate().fold(0u64, |w, (b, &f)| w | (u64::from(f) << b))).collect())
    }

    pub(super) fn get(&self, i: usize) -> bool {
        self.0.get(i / 64).is_some_and(|w| (w >> (i % 64)) & 1 == 1)
    }
}

/// A dense box of voxels, x fastest.
#[derive(Debug)]
pub(super) struct BoxGrid {
    pub(super) lo: [i32; 3],
    pub(super) dims: [usize; 3],
}

impl BoxGrid {
    pub(super) fn around(voxels: impl Iterator<Item = [i32; 3]>) -> BoxGrid {
        let mut lo = [i32::MAX; 3];
        let mut hi = [i32::MIN; 3];
        for v in voxels {
            for k in 0..3 {
                lo[k] = lo[k].min(v[k]);
                hi[k] = hi[k].max(v[k]);
            }
        }
        BoxGrid { lo, dims: [0, 1, 2].map(|k| (i64::from(hi[k]) - i64::from(lo[k]) + 1) as usize) }
    }

    pub(super) fn len(&self) -> usize {
        self.dims.iter().product()
    }

    /// True if `other` lies inside this box.
    pub(super) fn contains(&self, other: &BoxGrid) -> bool {
        (0..3).all(|k| {
            let (a, b) = (i64::from(self.lo[k]), i64::from(other.lo[k]));
            b >= a && b + other.dims[k] as i64 <= a + self.dims[k] as i64
        })
    }

    /// The sweeps' memory over this box, checked against `budget` before it is taken.
    /// (`terms` of the rule: each holds a flag per voxel beyond the one rule's
    /// [`RULE_BYTES_PER_VOXEL`], and each may sweep three more tests (gap, reach, rise); the lines are swept by
    /// [`sweep_threads`] threads at once).
    pub(super) fn check_budget(&self, budget: &crate::MemoryBudget, terms: usize) -> Result<(), CompletionRuleError> {
        let threads = sweep_threads().saturating_sub(1) as u64;
        let per_voxel = RULE_BYTES_PER_VOXEL + RULE_BYTES_PER_THREAD_VOXEL * threads + 4 * terms.saturating_sub(1) as u64;
        budget.check(
            format!("the completion rule's sweeps over {:?} voxels", self.dims),
            crate::MemoryBudget::bytes_of(self.len() as u64, per_voxel),
            "crop the scene, raise --max-memory, or keep all the network predicts (--keep all)",
        )?;
        Ok(())
    }

    pub(super) fn index(&self, v: [i32; 3]) -> usize {
        let l = [0, 1, 2].map(|k| (v[k] - self.lo[k]) as usize);
        l[0] + self.dims[0] * (l[1] + self.dims[1] * l[2])
    }

    /// Per voxel of the box, what `input` holds: [`UNOBSERVED`], [`FREE`], [`SURFACE`] or
    /// [`BEHIND`].
    pub(super) fn states(&self, input: &TsdfVolume) -> Vec<u8> {
        let mut states = vec![UNOBSERVED; self.len()];
        let hi = [0, 1, 2].map(|k| self.lo[k] + self.dims[k] as i32 - 1);
        for b in input.blocks() {
            let base = b.coord.map(|c| c * BLOCK_SIZE);
            if (0..3).any(|k| base[k] + BLOCK_SIZE - 1 < self.lo[k] || base[k] > hi[k]) {
                continue;
            }
            for i in 0..BLOCK_VOXELS {
                let v = voxel_of(b.coord, i);
                if !(0..3).all(|k| v[k] >= self.lo[k] && v[k] <= hi[k]) {
                    continue;
                }
                let s = match b.sample(i).map(|(sdf, _)| KnownState::from_sdf(sdf)) {
                    Some(KnownState::KnownEmpty) => FREE,
                    Some(KnownState::NearSurface) => SURFACE,
                    Some(KnownState::Unobserved) => BEHIND,
                    None if b.is_free(i) => FREE,
                    None => continue,
                };
                states[self.index(v)] = s;
            }
        }
        states
    }
}
