//! How many sites each stage of the hierarchy computes, keeps, and keeps in vain.
//!
//! A stage computes its candidates (the dense grid's cells; a level's children of the sites the
//! stage before kept) and keeps those whose occupancy logit passes the threshold (and the
//! completion rule's region). A kept site whose eight children are all dropped by the next
//! level is a *dead end*: the next level computed eight candidates for nothing. The surface
//! stage computes a distance for every site the last level kept; a site whose predicted
//! distance is a voxel or more from the surface holds no zero crossing of its own (it only
//! fixes the sign next to one).
//!
//! Everything is read off a [`PlanResult`], in the sites of the plan's own grid.

use super::{Completion, PlanResult, TailCounts};

/// One stage's sites.
#[derive(Clone, Debug, PartialEq, Eq, serde::Serialize)]
pub struct StageSites {
    /// `"dense"`, `"level1"`, … (the plan's stage names).
    pub stage: String,
    /// The sparse level's index (`None` for the dense stage).
    pub level: Option<usize>,
    /// Site edge in level-0 voxels.
    pub stride: u32,
    /// Sites the stage computed an occupancy for.
    pub candidates: usize,
    /// Sites it kept (the next stage's parents).
    pub kept: usize,
    /// Kept sites none of whose children the next stage kept (`None` for the last level, whose
    /// kept sites go to the surface stage).
    pub dead_ends: Option<usize>,
}

/// The funnel of a plan's run (see the module docs).
#[derive(Clone, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub struct SiteFunnel {
    /// The dense stage and the sparse levels, coarse to fine.
    pub stages: Vec<StageSites>,
    /// Sites of the surface stage (the last level's kept sites).
    pub surface_sites: usize,
    /// Those whose predicted distance is under one voxel.
    pub surface_near: usize,
}

impl SiteFunnel {
    /// The funnel of `r` (an empty funnel if the hierarchy did not run).
    pub fn of(r: &PlanResult) -> SiteFunnel {
        SiteFunnel::of_parts(r, None)
    }

    /// The funnel of a completion, whether its finest stages were kept or streamed.
    pub fn of_completion(done: &Completion) -> SiteFunnel {
        SiteFunnel::of_parts(&done.result, done.streamed.as_ref().map(|t| &t.counts))
    }

    /// The funnel of `r`'s levels followed by the streamed stages' counts `tail`, if any.
    fn of_parts(r: &PlanResult, tail: Option<&TailCounts>) -> SiteFunnel {
        let mut out = SiteFunnel::default();
        // Per level: index, stride, candidates, and (lazily) the distinct grandparents of its
        // candidates; then the surface stage's sites and their distinct parents.
        let mut levels: Vec<(usize, u32, usize, Option<usize>)> =
            r.levels.iter().map(|l| (l.level, l.set.stride(), l.set.len(), None)).collect();
        let mut surface_parents = None;
        if let Some((set, sdf)) = &r.surface {
            out.surface_sites = set.len();
            out.surface_near = sdf.iter().filter(|s| s.abs() < 1.0).count();
        }
        if let Some(t) = tail {
            levels.push((t.level, 1, t.candidates, Some(t.candidate_grandparents)));
            out.surface_sites = t.surface_sites;
            out.surface_near = t.surface_near;
            surface_parents = Some(t.surface_parents);
        }
        let cells: usize = r.dense_dims.iter().product();
        if cells == 0 {
            return out;
        }
        let has_surface = r.surface.is_some() || tail.is_some_and(|t| t.surface_sites > 0);
        let (n, surface_sites) = (levels.len(), out.surface_sites);
        let kept_len = |k: usize| levels.get(k).map_or(surface_sites, |next| next.2 / 8);
        // A kept site of stage k is alive if stage k+1 keeps one of its children: the live sites
        // are the parents of stage k+1's kept sites.
        let dead_ends = |k: usize| {
            (k < n).then(|| {
                let live = match (levels.get(k + 1), &r.surface) {
                    (Some(&(_, _, _, Some(g))), _) => g,
                    (Some(_), _) => r.levels[k + 1].set.downsample().downsample().len(),
                    (None, Some((s, _))) => s.downsample().len(),
                    (None, None) if has_surface => surface_parents.unwrap_or(0),
                    (None, None) => 0,
                };
                kept_len(k).saturating_sub(live)
            })
        };
        let dense_stride = levels.first().map_or(1, |l| l.1 * 2);
        out.stages.push(StageSites {
            stage: "dense".into(),
            level: None,
            stride: dense_stride,
            candidates: cells,
            kept: kept_len(0),
            dead_ends: dead_ends(0),
        });
        for (i, l) in levels.iter().enumerate() {
            out.stages.push(StageSites {
                stage: format!("level{}", l.0),
                level: Some(l.0),
                stride: l.1,
                candidates: l.2,
                kept: kept_len(i + 1),
                dead_ends: dead_ends(i + 1),
            });
        }
        out
    }
}
