//! Rules applied after the network that keep its completion only where it fills what the
//! cameras missed, never where it would continue past what they saw.
//!
//! The gap and reach tests look along the 13 line directions of the voxel grid (3 axes, 6 face
//! diagonals, 4 body diagonals) through a predicted voxel for which the input holds nothing, the
//! rise test along the vertical one:
//!
//! - **gap** (`gap:M`): the voxel is kept if, along some line, the first voxels on both sides
//!   that the input observed (near a surface or as free space, [`KnownState`](crate::fusion::KnownState); the band just
//!   behind a surface does not count, it is passed through) are at most `M` apart. The floor under
//!   a table is bridged (observed floor on both sides), a hole in a wall behind a chair is; a
//!   floor sheet continued past the walls or a shell behind an observed wall is not (for a convex
//!   observed region no line through an outside point enters it on both sides; the behind-band
//!   of a wall meeting a corner does not bridge the space behind the other wall).
//! - **reach** (`reach:M`): the voxel is kept if, along some half-line, the first observed voxel
//!   the input holds is seen free space (carved, or a distance above 1 voxel) at most `M` away
//!   (a surface or the band behind it ends the half-line): it could have
//!   been seen from where the cameras saw empty space, nothing observed in between. Space behind
//!   an observed surface (shells behind walls, floors past them, the inside of furniture) is
//!   not reachable, since every line from it to the room crosses the surface; an unseen room
//!   corner or the floor under a table is.
//!
//! - **rise** (`rise:M`): the voxel is kept if straight below it (along −z, the grid's down)
//!   the first voxel the input holds is near a surface, at most `M` away, nothing observed in
//!   between: it continues upwards a surface the cameras saw, as a wall seen only up to eye
//!   height continues to the ceiling. Seen free space or the band behind a surface below it ends
//!   the test, so a shell above the band behind a wall, a ceiling sheet over seen air or a floor
//!   past the walls is not kept; neither is a horizontal surface, but for its edge above a wall.
//!
//! - **conf** (`conf:P`): the voxel is kept if the network's occupancy probability there (the
//!   sigmoid of the finest level's logit) is at least `P`: the learnt prior's own certainty, for
//!   completions no line of observations bridges (a ceiling above walls seen only low down).
//!
//! A rule is a choice of terms, each one test or several that must all pass: `gap:4,reach:1`
//! keeps a voxel if it passes both, `gap:4|reach:0.25` if it passes either (the gap rule's fills
//! plus a short reach past what the cameras saw as empty), `gap:4|reach:0.5,conf:0.8` if it is
//! bridged, or reachable and likely. The rules only remove, and only in unobserved space; they
//! are switchable (`sgnn-infer complete --keep`), and `sgnn eval --rule` measures them beside
//! the raw network.
//!
//! # Grid
//! Voxel indices are the input's (`index · voxel_size` metres); lines run inside a box (the
//! network's grid for a rule that pruned the network, [`CompletionRule::swept`], else the
//! bounding box of the predicted voxels), and a line that leaves the box ends without an
//! observation.

use super::line_sweep::{Bits, BoxGrid, passes};
use crate::fusion::{BLOCK_VOXELS, TsdfVolume, VoxelValue, voxel_of};

/// The 13 line directions of the voxel grid (`[dx, dy, dz]`), each the lexicographically positive
/// one of its ± pair in `(z, y, x)` order, so a sweep in increasing `(z, y, x)` meets `v − d`
/// before `v`.
pub const LINE_DIRECTIONS: [[i32; 3]; 13] = [
    [1, 0, 0],
    [-1, 1, 0],
    [0, 1, 0],
    [1, 1, 0],
    [-1, -1, 1],
    [0, -1, 1],
    [1, -1, 1],
    [-1, 0, 1],
    [0, 0, 1],
    [1, 0, 1],
    [-1, 1, 1],
    [0, 1, 1],
    [1, 1, 1],
];

/// Bytes per voxel of the bounding box the sweeps take on one thread (two `u16` run lengths, the
/// input's state and the kept flag); each further thread sweeping lines at once takes
/// [`RULE_BYTES_PER_THREAD_VOXEL`] more.
pub const RULE_BYTES_PER_VOXEL: u64 = 6;

/// Bytes per voxel of the box for each thread beyond the first (its own run lengths and flags).
pub const RULE_BYTES_PER_THREAD_VOXEL: u64 = 5;

/// The rule `sgnn-infer complete` applies unless told otherwise (`--keep`): the network's
/// completion where it fills a gap between observations at most 4 m apart, where seen free space
/// lies within 0.5 m and the network is at least 80 % sure, or where it continues an observed
/// surface at most 1 m straight up (walls seen to eye height, up to the ceiling). (Chosen on
/// validation rooms and the kitchen with the 3-level model, the rise term added 2026-12-22:
/// against the same rule without it +0.025 of the true surface recovered on the test rooms at
/// +0.2 points invented, +1.7 points unverifiable on the kitchen, within the goal:
/// docs/completion-rules.md.)
pub const DEFAULT_RULE: &str = "gap:4|reach:0.5,conf:0.8|rise:1";

/// The longest distance a rule accepts, voxels (run lengths are stored as `u16`).
pub const MAX_RULE_VOXELS: f32 = 4096.0;

/// Why a completion rule could not run.
#[derive(Debug, thiserror::Error)]
pub enum CompletionRuleError {
    /// The text is not a rule.
    #[error(
        "expected `all`, or terms joined by `|` (pass any), each of `gap:METRES`, `reach:METRES`, `rise:METRES`, `conf:PROBABILITY` (0 < P < 1) joined by `,` (pass all), got `{0}`"
    )]
    Parse(String),
    /// A `conf` test without the network's probabilities.
    #[error("the rule's `conf` test needs the network's occupancy probabilities, and none were given")]
    NoProbabilities,
    /// The distance is not a usable length.
    #[error("the rule's distance must be a positive length of 1 to {MAX_RULE_VOXELS} voxels, got {0} voxels")]
    Limit(f32),
    /// The two volumes are on different grids.
    #[error("the prediction has {0} m voxels, the input {1} m")]
    Grids(f32, f32),
    /// The bounding box does not fit the memory budget.
    #[error(transparent)]
    Budget(#[from] crate::BudgetError),
}

/// What a completion rule removed.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub struct RuleStats {
    /// Predicted voxels in space the input did not observe.
    pub unobserved_predicted: usize,
    /// Of those, the voxels removed.
    pub removed: usize,
}

/// The geometric tests a rule may combine (see the module documentation).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RuleKind {
    /// Between two observations at most the distance apart along a line.
    Gap,
    /// Within the distance of seen free space along a half-line through unobserved voxels.
    Reach,
    /// Within the distance straight above an observed surface, through unobserved voxels.
    Rise,
}

/// One alternative of a rule: the tests a voxel must all pass (distances in metres), written
/// `gap:M,reach:R,rise:U,conf:P` (any of them may be left out, not all).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct RuleTerm {
    /// The gap test's distance, metres.
    pub gap_m: Option<f32>,
    /// The reach test's distance, metres.
    pub reach_m: Option<f32>,
    /// The rise test's distance, metres.
    pub rise_m: Option<f32>,
    /// The conf test's least occupancy probability (0 < P < 1).
    pub conf: Option<f32>,
}

impl RuleTerm {
    /// The geometric tests with their distances in voxels of `voxel_size` metres, checked.
    fn tests(&self, voxel_size: f32) -> Result<Vec<(RuleKind, f32)>, CompletionRuleError> {
        let mut tests = Vec::new();
        for (kind, m) in [(RuleKind::Gap, self.gap_m), (RuleKind::Reach, self.reach_m), (RuleKind::Rise, self.rise_m)] {
            let Some(m) = m else { continue };
            let v = m / voxel_size;
            if !(v.is_finite() && (1.0..=MAX_RULE_VOXELS).contains(&v)) {
                return Err(CompletionRuleError::Limit(v));
            }
            tests.push((kind, v));
        }
        Ok(tests)
    }
}

/// A rule: a voxel the input did not observe is kept if it passes every test of at least one of
/// the terms. Written as the terms joined by `|`, e.g. `gap:4` (one term, one test),
/// `gap:4,reach:1` (one term, both tests), `gap:4|reach:0.25` (either test),
/// `gap:4|reach:0.5,conf:0.8` (bridged, or both reachable and likely).
#[derive(Clone, Debug, PartialEq)]
pub struct CompletionRule {
    /// The alternatives (at least one).
    pub terms: Vec<RuleTerm>,
}

impl std::fmt::Display for CompletionRule {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let terms: Vec<String> = self
            .terms
            .iter()
            .map(|t| {
                let parts: Vec<String> = [("gap", t.gap_m), ("reach", t.reach_m), ("rise", t.rise_m), ("conf", t.conf)]
                    .iter()
                    .filter_map(|(k, m)| m.map(|m| format!("{k}:{m}")))
                    .collect();
                parts.join(",")
            })
            .collect();
        f.write_str(&terms.join("|"))
    }
}

impl CompletionRule {
    /// One test.
    pub fn single(kind: RuleKind, metres: f32) -> CompletionRule {
        let term = match kind {
            RuleKind::Gap => RuleTerm { gap_m: Some(metres), ..Default::default() },
            RuleKind::Reach => RuleTerm { reach_m: Some(metres), ..Default::default() },
            RuleKind::Rise => RuleTerm { rise_m: Some(metres), ..Default::default() },
        };
        CompletionRule { terms: vec![term] }
    }

    /// Parses terms joined by `|` (pass any), each `gap:M`, `reach:M`, `rise:M` (metres) and `conf:P` (a
    /// probability) joined by `,` (pass all), each test at most once per term; `all` (no rule)
    /// is `None`.
    pub fn parse(text: &str) -> Result<Option<CompletionRule>, CompletionRuleError> {
        if text == "all" {
            return Ok(None);
        }
        let bad = || CompletionRuleError::Parse(text.into());
        let mut terms = Vec::new();
        for term_text in text.split('|') {
            let mut term = RuleTerm::default();
            for part in term_text.split(',') {
                let (k, m) = part.split_once(':').ok_or_else(bad)?;
                let value: f32 = m.parse().map_err(|_| bad())?;
                if !(value.is_finite() && value > 0.0) || (k == "conf" && value >= 1.0) {
                    return Err(bad());
                }
                let slot = match k {
                    "gap" => &mut term.gap_m,
                    "reach" => &mut term.reach_m,
                    "rise" => &mut term.rise_m,
                    "conf" => &mut term.conf,
                    _ => return Err(bad()),
                };
                if slot.replace(value).is_some() {
                    return Err(bad());
                }
            }
            terms.push(term);
        }
        Ok(Some(CompletionRule { terms }))
    }

    /// Every term's geometric tests in voxels of `voxel_size` metres, checked.
    fn term_tests(&self, voxel_size: f32) -> Result<Vec<Vec<(RuleKind, f32)>>, CompletionRuleError> {
        if self.terms.is_empty() {
            return Err(CompletionRuleError::Parse(String::new()));
        }
        self.terms.iter().map(|t| t.tests(voxel_size)).collect()
    }

    /// True if a `conf` test occurs (the rule needs the network's probabilities).
    pub fn uses_conf(&self) -> bool {
        self.terms.iter().any(|t| t.conf.is_some())
    }

    /// True if the rule decides from the input alone which voxels it may keep, so the network can
    /// skip the rest ([`CompletionRule::region`]): every term has a geometric test (a term of
    /// `conf` alone can keep any voxel).
    pub fn prunes(&self) -> bool {
        self.terms.iter().all(|t| t.gap_m.is_some() || t.reach_m.is_some() || t.rise_m.is_some())
    }

    /// The region this rule keeps over the box of `dims` voxels from `lo` (x fastest): every
    /// voxel the input holds a value for, and every unobserved voxel that passes the geometric
    /// tests of some term, with lines ending at the box's faces. [`CompletionRule::apply`] keeps
    /// a subset of it (`conf` tests only remove), so the network may skip everything outside it
    /// (see [`super::KeepMask`]). A rule that does not [prune](CompletionRule::prunes) keeps the
    /// whole box.
    pub fn region(
        &self,
        input: &TsdfVolume,
        lo: [i32; 3],
        dims: [usize; 3],
        budget: &crate::MemoryBudget,
    ) -> Result<Vec<bool>, CompletionRuleError> {
        Ok(match self.swept(input, lo, dims, budget)? {
            Some(region) => region.kept(),
            None => vec![true; dims.iter().product()],
        })
    }

    /// The geometric tests of every term swept over the box of `dims` voxels from `lo`, once:
    /// [`RuleRegion::kept`] is [`CompletionRule::region`], and [`CompletionRule::apply_with`]
    /// given it tests the predicted voxels inside the box without sweeping again. `None` for a
    /// rule that does not [prune](CompletionRule::prunes).
    pub fn swept(
        &self,
        input: &TsdfVolume,
        lo: [i32; 3],
        dims: [usize; 3],
        budget: &crate::MemoryBudget,
    ) -> Result<Option<RuleRegion>, CompletionRuleError> {
        let tests = self.term_tests(input.grid().voxel_size)?;
        let grid = BoxGrid { lo, dims };
        grid.check_budget(budget, tests.len())?;
        if !self.prunes() {
            return Ok(None);
        }
        let states = grid.states(input);
        let per_term = passes(&tests, &states, &grid);
        Ok(Some(RuleRegion { tests, grid, per_term: per_term.iter().map(|t| Bits::of(t)).collect() }))
    }

    /// `prediction` with every voxel removed that the input did not observe and the rule does
    /// not keep, and what was removed; lines end at the faces of the predicted voxels' bounding
    /// box. A rule with a `conf` test needs [`CompletionRule::apply_to`] or
    /// [`CompletionRule::apply_with`].
    pub fn apply(
        &self,
        prediction: &TsdfVolume,
        input: &TsdfVolume,
        budget: &crate::MemoryBudget,
    ) -> Result<(TsdfVolume, RuleStats), CompletionRuleError> {
        self.apply_with(prediction, input, budget, None, None)
    }

    /// [`CompletionRule::apply_with`] on a network's completion `done` of `input`, with the
    /// occupancy probabilities of its finest level for the `conf` tests and, if given, the
    /// rule's sweeps over the network's grid (`region`, from [`CompletionRule::swept`]).
    pub fn apply_to(
        &self,
        done: &super::Completion,
        input: &TsdfVolume,
        budget: &crate::MemoryBudget,
        region: Option<&RuleRegion>,
    ) -> Result<(TsdfVolume, RuleStats), CompletionRuleError> {
        let prob = super::completion::occupancy_probabilities(done);
        self.apply_with(
            &done.volume,
            input,
            budget,
            self.uses_conf().then_some(&prob as &dyn Fn([i32; 3]) -> Option<f32>),
            region,
        )
    }

    /// [`CompletionRule::apply`] with the network's occupancy probability per voxel for the
    /// `conf` tests (`None` from it: probability 0, as for a voxel the finest level never had),
    /// and this rule's sweeps over a box of the same input (`region`, [`CompletionRule::swept`]): if its box holds
    /// every predicted voxel, the geometric tests are read from it (lines end at its faces),
    /// else they are swept over the predicted voxels' bounding box.
    pub fn apply_with(
        &self,
        prediction: &TsdfVolume,
        input: &TsdfVolume,
        budget: &crate::MemoryBudget,
        probability: Option<&dyn Fn([i32; 3]) -> Option<f32>>,
        region: Option<&RuleRegion>,
    ) -> Result<(TsdfVolume, RuleStats), CompletionRuleError> {
        let (vp, vi) = (prediction.grid().voxel_size, input.grid().voxel_size);
        if (vp - vi).abs() > 1e-6 * vp.max(vi) {
            return Err(CompletionRuleError::Grids(vp, vi));
        }
        let tests = self.term_tests(vp)?;
        let none = |_: [i32; 3]| None;
        let probability: &dyn Fn([i32; 3]) -> Option<f32> = match probability {
            Some(p) => p,
            None if self.uses_conf() => return Err(CompletionRuleError::NoProbabilities),
            None => &none,
        };
        let mut stats = RuleStats::default();
        // Every predicted voxel, in the volume's block order (read twice rather than listed: the
        // scene's largest list would be this one).
        let predicted = || {
            prediction
                .blocks()
                .iter()
                .flat_map(|b| (0..BLOCK_VOXELS).filter_map(move |i| b.sample(i).map(|(s, w)| (voxel_of(b.coord, i), s, w))))
        };
        let unobserved = |v: [i32; 3]| input.get(v) == VoxelValue::Unobserved;
        stats.unobserved_predicted = predicted().filter(|p| unobserved(p.0)).count();
        if stats.unobserved_predicted == 0 {
            return Ok((prediction.clone(), stats));
        }
        let around = BoxGrid::around(predicted().map(|p| p.0));
        let swept;
        let (grid, per_term) = match region.filter(|r| r.grid.contains(&around) && r.tests == tests) {
            Some(r) => (&r.grid, &r.per_term),
            None => {
                around.check_budget(budget, tests.len())?;
                let states = around.states(input);
                swept = passes(&tests, &states, &around).iter().map(|t| Bits::of(t)).collect::<Vec<_>>();
                (&around, &swept)
            }
        };
        // Whether the rule keeps an unobserved predicted voxel (observed ones always are).
        let keeps = |v: [i32; 3]| {
            let i = grid.index(v);
            let likely = |conf: Option<f32>| conf.is_none_or(|c| probability(v).is_some_and(|q| q >= c));
            self.terms.iter().zip(per_term).any(|(t, pass)| pass.get(i) && likely(t.conf))
        };
        // A kept completion voxel's surface must stay closed: a removed voxel next to a kept
        // completion voxel of the other sign (a zero crossing between them) is kept too, so the
        // rule trims at most one voxel past the surfaces it keeps instead of opening them (the
        // floor under a table whose crossing lies just below the observed floor's band).
        let closes = |v: [i32; 3], sdf: f32| {
            (0..6).any(|n| {
                let mut w = v;
                w[n / 2] += if n % 2 == 0 { 1 } else { -1 };
                matches!(prediction.get(w), VoxelValue::Fused { sdf: t, .. } if (t > 0.0) != (sdf > 0.0))
                    && unobserved(w)
                    && keeps(w)
            })
        };
        let mut out = TsdfVolume::new(*prediction.grid(), prediction.truncation());
        for (v, sdf, weight) in predicted() {
            if !unobserved(v) || keeps(v) || closes(v, sdf) {
                out.set_fused(v, sdf, weight).map_err(|_| CompletionRuleError::Grids(vp, vi))?;
            } else {
                stats.removed += 1;
            }
        }
        Ok((out, stats))
    }
}

/// A rule's geometric tests swept over a box of voxels, per term ([`CompletionRule::swept`]).
#[derive(Debug)]
pub struct RuleRegion {
    /// The rule's tests at the input's voxel size, per term (a region is only reused by the same).
    tests: Vec<Vec<(RuleKind, f32)>>,
    grid: BoxGrid,
    per_term: Vec<Bits>,
}

impl RuleRegion {
    /// Per voxel of the box (x fastest): observed by the input, or passing the geometric tests
    /// of some term (every term's flags start as the observed voxels).
    pub fn kept(&self) -> Vec<bool> {
        (0..self.grid.len()).map(|i| self.per_term.iter().any(|t| t.get(i))).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::super::line_sweep::max_steps;
    use super::*;
    use crate::fusion::KnownState;
    use crate::fusion::{VoxelGrid, split_voxel};

    /// The rule voxel by voxel: walk both ways along every direction to the first voxel the input
    /// holds.
    fn reference(rule: &CompletionRule, prediction: &TsdfVolume, input: &TsdfVolume) -> Vec<[i32; 3]> {
        reference_with(rule, prediction, input, &rustc_hash::FxHashMap::default())
    }

    /// [`reference`] with occupancy probabilities for the `conf` test.
    fn reference_with(
        rule: &CompletionRule,
        prediction: &TsdfVolume,
        input: &TsdfVolume,
        probability: &rustc_hash::FxHashMap<[i32; 3], f32>,
    ) -> Vec<[i32; 3]> {
        let predicted: Vec<[i32; 3]> = prediction.observed_voxels();
        let (lo, hi) = predicted.iter().fold(([i32::MAX; 3], [i32::MIN; 3]), |(lo, hi), v| {
            ([0, 1, 2].map(|k| lo[k].min(v[k])), [0, 1, 2].map(|k| hi[k].max(v[k])))
        });
        let inside = |v: [i32; 3]| (0..3).all(|k| v[k] >= lo[k] && v[k] <= hi[k]);
        let vs = prediction.grid().voxel_size;
        // Steps along `s · d` to the first voxel for which `stop(value)`, and that value.
        let walk = |v: [i32; 3], d: [i32; 3], s: i32, stop: &dyn Fn(VoxelValue) -> bool| -> Option<(u16, VoxelValue)> {
            let mut p = v;
            for step in 1u16.. {
                p = [0, 1, 2].map(|k| p[k] + s * d[k]);
                if !inside(p) {
                    return None;
                }
                if stop(input.get(p)) {
                    return Some((step, input.get(p)));
                }
            }
            None
        };
        let observed = |x: VoxelValue| x.known_state() != KnownState::Unobserved;
        let held = |x: VoxelValue| x != VoxelValue::Unobserved;
        let first: Vec<[i32; 3]> = predicted
            .iter()
            .copied()
            .filter(|&v| {
                let passes = |kind: RuleKind, limit: f32| {
                    LINE_DIRECTIONS.iter().any(|&d| {
                        let cap = max_steps(limit, d);
                        match kind {
                            RuleKind::Gap => {
                                let (a, b) = (walk(v, d, 1, &observed), walk(v, d, -1, &observed));
                                a.zip(b).is_some_and(|(a, b)| a.0 + b.0 <= cap)
                            }
                            RuleKind::Reach => [walk(v, d, 1, &held), walk(v, d, -1, &held)]
                                .iter()
                                .flatten()
                                .any(|&(n, x)| x.known_state() == KnownState::KnownEmpty && n <= cap),
                            // Only straight down.
                            RuleKind::Rise => {
                                d == [0, 0, 1]
                                    && walk(v, d, -1, &held)
                                        .is_some_and(|(n, x)| x.known_state() == KnownState::NearSurface && n <= cap)
                            }
                        }
                    })
                };
                input.get(v) != VoxelValue::Unobserved
                    || rule.terms.iter().any(|t| {
                        t.gap_m.is_none_or(|m| passes(RuleKind::Gap, m / vs))
                            && t.reach_m.is_none_or(|m| passes(RuleKind::Reach, m / vs))
                            && t.rise_m.is_none_or(|m| passes(RuleKind::Rise, m / vs))
                            && t.conf.is_none_or(|p| probability.get(&v).is_some_and(|&q| q >= p))
                    })
            })
            .collect();
        // Then the voxels that close a kept completion voxel's surface.
        let kept: std::collections::HashSet<[i32; 3]> = first.iter().copied().collect();
        let sdf = |v: [i32; 3]| prediction.sdf(v).unwrap_or(0.0);
        predicted
            .into_iter()
            .filter(|&v| {
                kept.contains(&v)
                    || [[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]].iter().any(|d| {
                        let w = [v[0] + d[0], v[1] + d[1], v[2] + d[2]];
                        kept.contains(&w) && input.get(w) == VoxelValue::Unobserved && (sdf(w) > 0.0) != (sdf(v) > 0.0)
                    })
            })
            .collect()
    }

    fn volume() -> TsdfVolume {
        TsdfVolume::new(VoxelGrid { voxel_size: 0.04, alignment: crate::geometry::UpAlignment::NONE }, 3.0)
    }

    fn rule(kind: RuleKind, voxels: f32) -> CompletionRule {
        CompletionRule::single(kind, voxels * 0.04)
    }

    #[test]
    fn sweeps_match_the_voxel_by_voxel_walk() {
        let mut rng = crate::rng::SplitMix64::new(7);
        let (mut removed, mut kept_unobserved) = ([0; 10], [0; 10]);
        for case in 0..16 {
            let (mut input, mut pred) = (volume(), volume());
            let size = 6 + (case % 5) as i32 * 3;
            let density = [0.05, 0.15, 0.3][case % 3];
            for z in -2..size {
                for y in -1..size {
                    for x in 0..size {
                        let r = rng.unit_f64();
                        if r < density / 3.0 {
                            let (b, i) = split_voxel([x, y, z]);
                            let mut mask = [0u64; 8];
                            mask[i >> 6] |= 1 << (i & 63);
                            input.set_free_mask(b, mask).unwrap();
                        } else if r < density {
                            input.set_fused([x, y, z], [2.5, 0.5, -2.0][(r * 1e4) as usize % 3], 1.0).unwrap();
                        }
                        if rng.unit_f64() < 0.7 {
                            pred.set_fused([x, y, z], r as f32 - 0.5, 1.0).unwrap();
                        }
                    }
                }
            }
            let (g, r) = (rule(RuleKind::Gap, 1.5 + case as f32 * 0.7), rule(RuleKind::Reach, 1.2 + case as f32 * 0.5));
            let both = CompletionRule { terms: vec![RuleTerm { reach_m: r.terms[0].reach_m, ..g.terms[0] }] };
            let either = CompletionRule { terms: vec![g.terms[0], r.terms[0]] };
            // Occupancy probabilities for the conf test, on most predicted voxels.
            let prob: rustc_hash::FxHashMap<[i32; 3], f32> = pred
                .observed_voxels()
                .into_iter()
                .filter_map(|v| {
                    let q = rng.unit_f64();
                    (q < 0.9).then_some((v, (q / 0.9) as f32))
                })
                .collect();
            let conf = RuleTerm { conf: Some(0.7), ..Default::default() };
            let gap_or_conf = CompletionRule { terms: vec![g.terms[0], conf] };
            let gap_and_conf = CompletionRule { terms: vec![RuleTerm { conf: Some(0.3), ..g.terms[0] }] };
            // Bridged, or reachable and likely.
            let mixed = CompletionRule { terms: vec![g.terms[0], RuleTerm { conf: Some(0.5), ..r.terms[0] }] };
            let up = rule(RuleKind::Rise, 1.5 + case as f32 * 0.6);
            let gap_or_up = CompletionRule { terms: vec![g.terms[0], RuleTerm { conf: Some(0.4), ..up.terms[0] }] };
            let rules =
                [g, r, both, either, CompletionRule { terms: vec![conf] }, gap_or_conf, gap_and_conf, mixed, up, gap_or_up];
            // The predicted voxels' box, and one 2 voxels wider on every side.
            let box_of = |pad: i32| {
                let (lo, hi) = pred.observed_voxels().iter().fold(([i32::MAX; 3], [i32::MIN; 3]), |(lo, hi), v| {
                    ([0, 1, 2].map(|k| lo[k].min(v[k])), [0, 1, 2].map(|k| hi[k].max(v[k])))
                });
                ([0, 1, 2].map(|k| lo[k] - pad), [0, 1, 2].map(|k| (hi[k] - lo[k] + 1 + 2 * pad) as usize))
            };
            let ((lo, dims), (wide_lo, wide_dims)) = (box_of(0), box_of(2));
            let p = |v: [i32; 3]| prob.get(&v).copied();
            let mut other: Option<RuleRegion> = None;
            for (k, rule) in rules.into_iter().enumerate() {
                let (kept, stats) = rule.apply_with(&pred, &input, &Default::default(), Some(&p), None).unwrap();
                let want = reference_with(&rule, &pred, &input, &prob);
                assert_eq!(kept.observed_voxels(), want, "case {case} {rule}");
                assert_eq!(stats.removed, pred.observed_voxels().len() - want.len());
                removed[k] += stats.removed;
                kept_unobserved[k] += stats.unobserved_predicted - stats.removed;
                // Its sweeps over the same box, done before, give the same; another rule's are
                // not used; over a wider box, lines end later: a superset within the region.
                if let Some(same) = rule.swept(&input, lo, dims, &Default::default()).unwrap() {
                    let (again, _) = rule.apply_with(&pred, &input, &Default::default(), Some(&p), Some(&same)).unwrap();
                    assert_eq!(again.observed_voxels(), want, "case {case} {rule}: swept before");
                    if let Some(o) = &other {
                        let (again, _) = rule.apply_with(&pred, &input, &Default::default(), Some(&p), Some(o)).unwrap();
                        assert_eq!(again.observed_voxels(), want, "case {case} {rule}: another rule's sweeps");
                    }
                    let wide = rule.swept(&input, wide_lo, wide_dims, &Default::default()).unwrap().expect("prunes");
                    let region = wide.kept();
                    let (wider, _) = rule.apply_with(&pred, &input, &Default::default(), Some(&p), Some(&wide)).unwrap();
                    let wider: std::collections::HashSet<[i32; 3]> = wider.observed_voxels().into_iter().collect();
                    let narrow: std::collections::HashSet<[i32; 3]> = want.iter().copied().collect();
                    let at = |v: &[i32; 3]| region[wide.grid.index(*v)];
                    assert!(narrow.is_subset(&wider), "case {case} {rule}: a wider box keeps more");
                    assert!(wider.iter().all(|v| narrow.contains(v) || at(v)), "case {case} {rule}: within its region");
                    other = Some(same);
                }
            }
            // Limits of 255 steps and more sweep with `u16` run lengths instead of `u8`.
            let long = CompletionRule {
                terms: vec![
                    rule(RuleKind::Gap, 300.0 + case as f32).terms[0],
                    rule(RuleKind::Reach, 256.0).terms[0],
                    rule(RuleKind::Rise, 270.0).terms[0],
                ],
            };
            let (kept, _) = long.apply(&pred, &input, &Default::default()).unwrap();
            assert_eq!(kept.observed_voxels(), reference(&long, &pred, &input), "case {case} {long}");
        }
        // Both outcomes occur for both rules.
        assert!(removed.iter().chain(&kept_unobserved).all(|&n| n > 100), "{removed:?} {kept_unobserved:?}");
        // `|` keeps a superset of the gap rule's voxels, `,` a subset.
        assert!(kept_unobserved[5] > kept_unobserved[0] && kept_unobserved[6] < kept_unobserved[0]);
        assert!(kept_unobserved[7] > kept_unobserved[0] && kept_unobserved[7] < kept_unobserved[3]);
    }

    #[test]
    fn conf_needs_probabilities_and_only_a_joined_or_stops_pruning() {
        let (input, pred) = floor_scene();
        let either = CompletionRule::parse("gap:4|conf:0.9").unwrap().expect("a rule");
        assert!(matches!(either.apply(&pred, &input, &Default::default()), Err(CompletionRuleError::NoProbabilities)));
        assert!(!either.prunes() && !CompletionRule::parse("conf:0.5").unwrap().unwrap().prunes());
        assert!(CompletionRule::parse("gap:4,conf:0.5").unwrap().unwrap().prunes());
        assert!(CompletionRule::parse("gap:4|reach:1").unwrap().unwrap().prunes());
        // Everything the network is sure of survives `|`, even past the wall.
        let sure: rustc_hash::FxHashMap<[i32; 3], f32> = pred.observed_voxels().into_iter().map(|v| (v, 0.95)).collect();
        let (_, stats) = either.apply_with(&pred, &input, &Default::default(), Some(&|v| sure.get(&v).copied()), None).unwrap();
        assert!(stats.unobserved_predicted > 0 && stats.removed == 0, "{stats:?}");
        let region = either.region(&input, [0; 3], [8; 3], &Default::default()).unwrap();
        assert!(region.iter().all(|&k| k));
    }

    /// An observed floor z = 0 over x, y in 0..20 with a 6 × 6 hole, carved air above it, a wall
    /// at x = 20 (with its band behind at x = 21); the prediction is the wall and the floor over x in
    /// 0..30 (8 unobserved voxels past the wall).
    fn floor_scene() -> (TsdfVolume, TsdfVolume) {
        let (mut input, mut pred) = (volume(), volume());
        for y in 0..20 {
            for x in 0..30 {
                pred.set_fused([x, y, 0], 0.0, 1.0).unwrap();
                let hole = (7..13).contains(&x) && (7..13).contains(&y);
                if x < 20 && !hole {
                    input.set_fused([x, y, 0], 0.0, 1.0).unwrap();
                }
                if x < 20 {
                    for z in 4..8 {
                        input.set_fused([x, y, z], 3.0, 1.0).unwrap();
                    }
                }
            }
            for z in 0..8 {
                pred.set_fused([20, y, z], 0.0, 1.0).unwrap();
                input.set_fused([20, y, z], 0.0, 1.0).unwrap();
                input.set_fused([21, y, z], -1.5, 1.0).unwrap();
            }
        }
        (input, pred)
    }

    #[test]
    fn fill_the_hole_in_a_floor_and_drop_the_floor_past_the_wall() {
        let (input, pred) = floor_scene();
        for kind in [RuleKind::Gap, RuleKind::Reach] {
            let (kept, stats) = rule(kind, 12.5).apply(&pred, &input, &Default::default()).unwrap();
            assert_eq!(stats.unobserved_predicted, 36 + 8 * 20, "{kind:?}");
            assert_eq!(stats.removed, 8 * 20, "{kind:?}");
            assert!(kept.sdf([9, 9, 0]).is_some() && kept.sdf([25, 5, 0]).is_none(), "{kind:?}");
        }
        // A gap wider than the limit stays open: only the hole's four corner voxels are bridged
        // (a diagonal of two steps, 2.8 voxels).
        let (_, narrow) = rule(RuleKind::Gap, 4.0).apply(&pred, &input, &Default::default()).unwrap();
        assert_eq!(narrow.removed, 8 * 20 + 36 - 4);
        // The hole lies 4 voxels below the carved air: reachable straight up, not within 3 voxels.
        let (_, short) = rule(RuleKind::Reach, 3.5).apply(&pred, &input, &Default::default()).unwrap();
        assert_eq!(short.removed, 8 * 20 + 36);
    }

    /// A wall at x = 20 observed up to z = 9 (its band behind at x = 21, seen air in front of it
    /// over x in 10..20, z in 1..10); the prediction continues the wall and its band to z = 29, puts
    /// a ceiling at z = 30 over x in 10..=20 and a floor past the wall over x in 23..31.
    fn wall_scene() -> (TsdfVolume, TsdfVolume) {
        let (mut input, mut pred) = (volume(), volume());
        for y in 0..6 {
            for z in 0..30 {
                for (x, s) in [(20, 0.0), (21, -1.5)] {
                    pred.set_fused([x, y, z], 0.0, 1.0).unwrap();
                    if z < 10 {
                        input.set_fused([x, y, z], s, 1.0).unwrap();
                    }
                }
            }
            for x in 10..20 {
                for z in 1..10 {
                    input.set_fused([x, y, z], 3.0, 1.0).unwrap();
                }
            }
            for x in 10..=20 {
                pred.set_fused([x, y, 30], 0.0, 1.0).unwrap();
            }
            for x in 23..31 {
                pred.set_fused([x, y, 0], 0.0, 1.0).unwrap();
            }
        }
        (input, pred)
    }

    #[test]
    fn a_wall_seen_low_rises_to_the_ceiling_and_nothing_past_it_does() {
        let (input, pred) = wall_scene();
        // Unobserved: the wall and its band above z = 9 (2 × 20 × 6), the ceiling, the floor.
        let unobserved = 2 * 20 * 6 + 11 * 6 + 8 * 6;
        let up = rule(RuleKind::Rise, 25.0);
        let (kept, stats) = up.apply(&pred, &input, &Default::default()).unwrap();
        assert_eq!(kept.observed_voxels(), reference(&up, &pred, &input));
        // Kept: the wall to z = 29 and its top under the ceiling (21 steps above the surface at
        // z = 9); the band behind rises from what is behind a surface, the ceiling from seen air.
        assert_eq!((stats.unobserved_predicted, stats.removed), (unobserved, unobserved - 20 * 6 - 6));
        assert!(kept.sdf([20, 3, 29]).is_some() && kept.sdf([20, 3, 30]).is_some());
        assert!(kept.sdf([21, 3, 12]).is_none() && kept.sdf([15, 3, 30]).is_none() && kept.sdf([25, 3, 0]).is_none());
        // Within 10 voxels: the wall to z = 19.
        let (kept, stats) = rule(RuleKind::Rise, 10.0).apply(&pred, &input, &Default::default()).unwrap();
        assert_eq!(stats.removed, unobserved - 10 * 6);
        assert!(kept.sdf([20, 3, 19]).is_some() && kept.sdf([20, 3, 20]).is_none());
        // The gap and reach rules keep nothing of the wall's top 5 voxels (no observation bridges
        // them, seen air lies more than 12 voxels away); joined with rise they do.
        for kind in [RuleKind::Gap, RuleKind::Reach] {
            let (kept, _) = rule(kind, 12.0).apply(&pred, &input, &Default::default()).unwrap();
            assert!(kept.sdf([20, 3, 25]).is_none(), "{kind:?}");
            let either = CompletionRule { terms: vec![rule(kind, 12.0).terms[0], up.terms[0]] };
            let (kept, _) = either.apply(&pred, &input, &Default::default()).unwrap();
            assert!(kept.sdf([20, 3, 25]).is_some(), "{kind:?}");
            assert_eq!(kept.observed_voxels(), reference(&either, &pred, &input), "{kind:?}");
        }
    }

    #[test]
    fn a_kept_surface_stays_closed_below_the_observed_band() {
        // An observed floor (z = 0 near the surface, z = −1 within a voxel, z = −2 behind it) with
        // a 4 × 4 hole; the prediction's floor in the hole crosses zero between z = −1 and z = −2.
        let (mut input, mut pred) = (volume(), volume());
        for y in 0..12 {
            for x in 0..12 {
                let hole = (4..8).contains(&x) && (4..8).contains(&y);
                for (z, s) in [(1, 1.2), (0, 0.2), (-1, -0.8), (-2, -1.8)] {
                    if !hole {
                        input.set_fused([x, y, z], s, 1.0).unwrap();
                    }
                    pred.set_fused([x, y, z], s + 0.9, 1.0).unwrap();
                }
            }
        }
        let (kept, stats) = rule(RuleKind::Gap, 10.0).apply(&pred, &input, &Default::default()).unwrap();
        // z = −2 in the hole is bridged by nothing (the band behind the floor is not an
        // observation) but closes the kept surface between z = −1 and z = −2.
        assert_eq!((stats.unobserved_predicted, stats.removed), (64, 0));
        assert!(kept.sdf([5, 5, -2]).is_some());
        assert_eq!(kept.observed_voxels(), reference(&rule(RuleKind::Gap, 10.0), &pred, &input));
    }

    #[test]
    fn parses_and_rejects() {
        assert_eq!(CompletionRule::parse("all").unwrap(), None);
        assert_eq!(CompletionRule::parse("gap:2").unwrap(), Some(CompletionRule::single(RuleKind::Gap, 2.0)));
        assert_eq!(CompletionRule::parse("gap:4,reach:1").unwrap().map(|r| r.to_string()), Some("gap:4,reach:1".into()));
        assert_eq!(CompletionRule::parse("reach:0.5").unwrap().map(|r| r.to_string()), Some("reach:0.5".into()));
        assert_eq!(CompletionRule::parse("gap:4|conf:0.95").unwrap().map(|r| r.to_string()), Some("gap:4|conf:0.95".into()));
        let either = CompletionRule::parse("gap:4|reach:0.25").unwrap().expect("a rule");
        assert!(either.terms.len() == 2 && either.to_string() == "gap:4|reach:0.25", "{either:?}");
        let mixed = CompletionRule::parse("gap:4|reach:0.5,conf:0.8").unwrap().expect("a rule");
        assert_eq!(mixed.terms[1], RuleTerm { gap_m: None, reach_m: Some(0.5), rise_m: None, conf: Some(0.8) });
        let risen = CompletionRule::parse("gap:4|rise:1.2,conf:0.5").unwrap().expect("a rule");
        assert_eq!(risen.terms[1], RuleTerm { rise_m: Some(1.2), conf: Some(0.5), ..Default::default() });
        assert!(risen.prunes() && risen.to_string() == "gap:4|rise:1.2,conf:0.5");
        assert_eq!(mixed.to_string(), "gap:4|reach:0.5,conf:0.8");
        assert!(mixed.uses_conf() && mixed.prunes());
        for bad in [
            "",
            "gap",
            "gap:",
            "gap:-1",
            "gap:nan",
            "gap:inf",
            "hull:2",
            "reach:x",
            "gap:1,gap:2",
            "gap:1,",
            "gap:1,gap:2|reach:2",
            "gap:1||reach:2",
            "gap:1|",
            "conf:1",
            "conf:1.5",
            "conf:0",
            "gap:4|conf:0.5,conf:0.6",
            "rise:0",
            "rise:1,rise:2",
        ] {
            assert!(CompletionRule::parse(bad).is_err(), "{bad}");
        }
        let (input, pred) = floor_scene();
        for m in [0.01, 1000.0] {
            let r = CompletionRule::single(RuleKind::Gap, m);
            assert!(matches!(r.apply(&pred, &input, &Default::default()), Err(CompletionRuleError::Limit(_))), "{m}");
        }
        let tiny = crate::MemoryBudget::parse("1K").unwrap();
        assert!(matches!(rule(RuleKind::Gap, 4.0).apply(&pred, &input, &tiny), Err(CompletionRuleError::Budget(_))));
    }
}
