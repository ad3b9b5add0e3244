//! Scenes whose surfaces lie far apart are completed part by part, each on its own grid: the
//! split on analytic volumes, and the completion of two copies of the golden input far apart
//! against the completion of one.

use sgnn_runtime::bundle::{Bundle, CompletionRule, DEFAULT_RULE, PART_GAP_M, complete_parts, complete_volume, split_parts};
use sgnn_runtime::fusion::{BLOCK_SIZE, TsdfVolume, VoxelGrid, VoxelValue, split_voxel};
use sgnn_runtime::geometry::UpAlignment;
use sgnn_runtime::tsdf::read_tsdf;

const VS: f32 = 0.04;

/// A 1 m × 1 m floor patch at voxel `(x0, y0, 0)`: distances in the band, free space above.
fn patch(v: &mut TsdfVolume, x0: i32, y0: i32) {
    let n = (1.0 / VS) as i32;
    for x in x0..x0 + n {
        for y in y0..y0 + n {
            for z in -2..=2 {
                v.set_fused([x, y, z], z as f32 - 0.3, 1.0).expect("in range");
            }
            let (b, i) = split_voxel([x, y, 6]);
            let mut m = [0u64; 8];
            m[i >> 6] |= 1 << (i & 63);
            v.set_free_mask(b, m).expect("in range");
        }
    }
}

fn volume() -> TsdfVolume {
    TsdfVolume::new(VoxelGrid { voxel_size: VS, alignment: UpAlignment::NONE }, 3.0)
}

#[test]
fn surfaces_far_apart_split_into_parts_and_near_ones_do_not() {
    let metres = |m: f32| (m / VS) as i32;
    // 3 m apart: one part (closer than the gap).
    let mut near = volume();
    patch(&mut near, 0, 0);
    patch(&mut near, metres(4.0), 0);
    assert!(split_parts(&near, PART_GAP_M, 32).is_none(), "surfaces 3 m apart are one part");
    // 11 m apart along x and 9 m along y: two parts, every block in exactly one of them.
    let mut far = volume();
    patch(&mut far, 0, 0);
    patch(&mut far, metres(12.0), metres(10.0));
    let parts = split_parts(&far, PART_GAP_M, 32).expect("two parts");
    assert_eq!(parts.len(), 2);
    let mut seen = 0;
    for b in far.blocks() {
        let holders: Vec<usize> = (0..2).filter(|&p| parts[p].block(b.coord).is_some()).collect();
        assert_eq!(holders.len(), 1, "block {:?} in parts {holders:?}", b.coord);
        assert_eq!(parts[holders[0]].block(b.coord), Some(b), "a part holds the input's block as it is");
        seen += 1;
    }
    assert_eq!(parts.iter().map(|p| p.blocks().len()).sum::<usize>(), seen, "no block is added");
    // Each part is one patch: its band lies within 1 m.
    for p in &parts {
        let xs: Vec<i32> = p.blocks().iter().filter(|b| b.band.is_some()).map(|b| b.coord[0] * BLOCK_SIZE).collect();
        let (lo, hi) = (xs.iter().min().expect("band"), xs.iter().max().expect("band"));
        assert!(hi - lo < metres(1.0) + BLOCK_SIZE, "{lo}..{hi}");
    }
    // A third patch between them, 3 m from each along a line: one part again.
    patch(&mut far, metres(6.0), metres(5.0));
    assert!(split_parts(&far, PART_GAP_M, 32).is_none(), "a chain of surfaces closer than the gap is one part");
}

/// Adds every voxel of `src` (distances and free space), moved by `offset` voxels, to `dst`.
fn add_moved(dst: &mut TsdfVolume, src: &TsdfVolume, offset: [i32; 3]) {
    for p in src.observed_voxels() {
        let q = [0, 1, 2].map(|k| p[k] + offset[k]);
        match src.get(p) {
            VoxelValue::Fused { sdf, weight } => dst.set_fused(q, sdf, weight).expect("in range"),
            VoxelValue::Free => {
                let (b, i) = split_voxel(q);
                let mut m = [0u64; 8];
                m[i >> 6] |= 1 << (i & 63);
                dst.set_free_mask(b, m).expect("in range");
            }
            VoxelValue::Unobserved => {}
        }
    }
}

/// `v` moved by `offset` voxels, value for value.
fn moved(v: &TsdfVolume, offset: [i32; 3]) -> TsdfVolume {
    let mut out = TsdfVolume::new(*v.grid(), v.truncation());
    add_moved(&mut out, v, offset);
    out
}

#[test]
fn two_copies_far_apart_complete_exactly_as_one_does() {
    let dir = crate::support::root().join("runtime/tests/golden/tiny");
    let bundle = Bundle::load(&dir.join("bundle")).expect("golden bundle");
    let one = read_tsdf(&dir.join("input.tsdf")).expect("input").volume;
    // The copy 160 voxels (16 m at 0.1 m) along x and 16 along y: a multiple of the network's size
    // multiple and of the block size, so the copy sees the same lattices as the original.
    let step = bundle.size_multiple().max(BLOCK_SIZE as usize) as i32;
    let up = |v: i32| (v + step - 1) / step * step;
    let offset = [up(160), up(16), 0];
    let mut two = moved(&one, [0; 3]);
    add_moved(&mut two, &one, offset);
    assert_eq!(split_parts(&two, PART_GAP_M, bundle.size_multiple()).map(|p| p.len()), Some(2), "two parts");
    let rule = CompletionRule::parse(DEFAULT_RULE).expect("rule");
    for rule in [None, rule.as_ref()] {
        // One copy alone (one part: as `complete` runs it, pruned to the rule's region if any).
        let alone = complete_parts(&bundle, &one, None, rule).expect("one copy");
        assert_eq!(alone.parts.len(), 1);
        if rule.is_none() {
            assert_eq!(
                alone.completion.volume.observed_voxels(),
                complete_volume(&bundle, &one).expect("one").volume.observed_voxels()
            );
        }
        let alone = alone.completion.volume;
        let both = complete_parts(&bundle, &two, None, rule).expect("two copies");
        assert_eq!(both.parts.len(), 2);
        assert_eq!(both.parts[0].2 + both.parts[1].2, both.completion.input_sites);
        let out = &both.completion.volume;
        let predicted = alone.observed_voxels();
        assert!(!predicted.is_empty());
        for p in &predicted {
            let q = [0, 1, 2].map(|k| p[k] + offset[k]);
            assert_eq!(out.get(*p), alone.get(*p), "voxel {p:?} of the original");
            assert_eq!(out.get(q), alone.get(*p), "voxel {q:?} of the copy");
        }
        assert_eq!(out.observed_voxels().len(), 2 * predicted.len(), "nothing else is predicted");
        // The merged plan outputs hold both parts' candidates.
        let last = both.completion.result.levels.last().expect("levels");
        let single = complete_parts(&bundle, &one, None, rule).expect("one").completion.result;
        let single = single.levels.last().map_or(0, |l| l.set.len());
        assert_eq!(last.set.len(), 2 * single, "finest level candidates of both parts");
    }
    // A copy off the network's lattice (163, 21 voxels): the copy's grid is anchored to the
    // original's lattice, and the merged plan outputs stay consistent with the merged volume at
    // every level (each level's sites, at its stride, lie inside one part's grid; every predicted
    // voxel is a candidate of the finest level).
    let mut odd = moved(&one, [0; 3]);
    let shifted = moved(&one, [160, 16, 0]);
    for p in shifted.observed_voxels() {
        let q = [p[0] + 3, p[1] + 5, p[2]];
        if let VoxelValue::Fused { sdf, weight } = shifted.get(p) {
            odd.set_fused(q, sdf, weight).expect("in range");
        }
    }
    let both = complete_parts(&bundle, &odd, None, None).expect("two copies off the lattice");
    assert_eq!(both.parts.len(), 2);
    let m = bundle.size_multiple() as i32;
    let (o0, o1) = (both.parts[0].0, both.parts[1].0);
    assert!((0..3).all(|k| (o0[k] - o1[k]).rem_euclid(m) == 0), "origins {o0:?} and {o1:?} on one lattice");
    let origin = both.completion.origin;
    for l in &both.completion.result.levels {
        let s = l.set.stride() as i32;
        for c in l.set.coords() {
            let g = [c.x * s + origin[0], c.y * s + origin[1], c.z * s + origin[2]];
            let inside = both.parts.iter().any(|(o, d, _)| (0..3).all(|k| g[k] >= o[k] && g[k] < o[k] + d[k] as i32));
            assert!(inside, "level {} site {g:?} outside every part's grid", l.level);
        }
    }
    let last = both.completion.result.levels.last().expect("levels");
    for v in both.completion.volume.observed_voxels() {
        let c = sgnn_runtime::sparse::Coord::new(0, v[0] - origin[0], v[1] - origin[1], v[2] - origin[2]);
        assert!(last.set.find(c).is_some(), "predicted voxel {v:?} is no finest-level candidate");
    }

    // Chunked, part by part: the same voxels as whole-part runs (chunks reproduce them to ±3),
    // with and without pruning to the rule's region (chunks look the mask up at their origin).
    let rule = CompletionRule::parse(DEFAULT_RULE).expect("rule");
    for rule in [None, rule.as_ref()] {
        let chunked = complete_parts(&bundle, &two, Some(4 * bundle.size_multiple()), rule).expect("chunked");
        let whole = complete_parts(&bundle, &two, None, rule).expect("whole");
        let (a, b) = (chunked.completion.volume.observed_voxels().len(), whole.completion.volume.observed_voxels().len());
        assert!(a.abs_diff(b) <= 6, "{a} vs {b} (rule {rule:?})");
        // Both parts' streamed finest stages merged: every surface site of either is predicted.
        let t = chunked.completion.streamed.as_ref().expect("chunked parts stream their finest stages");
        if rule.is_none() {
            assert_eq!(t.counts.surface_sites, a, "surface sites of both parts");
        }
        let funnel = sgnn_runtime::bundle::SiteFunnel::of_completion(&chunked.completion);
        assert_eq!(funnel.stages.len(), sgnn_runtime::bundle::SiteFunnel::of(&whole.completion.result).stages.len());
    }
}

#[test]
fn complete_runs_scans_kilometres_apart_part_by_part() {
    // The golden input and a copy 5 km away (50 000 voxels at 0.1 m): one grid over both would
    // be refused by the memory budget; part by part it completes, and the summary names the parts.
    let scratch = crate::support::Scratch::new("parts-cli");
    let dir = crate::support::root().join("runtime/tests/golden/tiny");
    let one = read_tsdf(&dir.join("input.tsdf")).expect("input").volume;
    let mut two = moved(&one, [0; 3]);
    let copy = moved(&one, [50_000, 0, 0]);
    for p in copy.observed_voxels() {
        if let VoxelValue::Fused { sdf, weight } = copy.get(p) {
            two.set_fused(p, sdf, weight).expect("in range");
        }
    }
    let input = scratch.path("two.tsdf");
    sgnn_runtime::tsdf::write_tsdf(&input, &two, serde_json::json!({})).expect("write");
    let (glb, json) = (scratch.path("two.glb"), scratch.path("two.json"));
    let bundle = dir.join("bundle");
    let o = crate::support::run_infer(&[
        "complete",
        input.to_str().unwrap(),
        "-m",
        bundle.to_str().unwrap(),
        "-o",
        glb.to_str().unwrap(),
        "--summary-json",
        json.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", crate::support::stderr(&o));
    assert!(crate::support::stdout(&o).contains("2 parts at least 4 m apart"), "{}", crate::support::stdout(&o));
    crate::support::assert_valid_gltf(&glb);
    let v: serde_json::Value = serde_json::from_slice(&std::fs::read(&json).expect("summary")).expect("json");
    let parts = v["parts"].as_array().expect("parts");
    assert_eq!(parts.len(), 2, "{v}");
    assert_eq!(parts[0]["dims"], parts[1]["dims"], "the same grid for both copies");
    let x0 = [0, 1].map(|i| parts[i]["origin"][0].as_i64().expect("origin"));
    assert_eq!(x0[1] - x0[0], 50_000, "the copy's grid lies 50 000 voxels along x: {v}");
}
