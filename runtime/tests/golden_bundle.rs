//! The committed tiny bundle (`tests/golden/tiny`, made by `scripts/gen_golden_bundle.sh`):
//! the runtime reproduces burn's outputs on its input, and `sgnn-infer complete` runs it.

use std::path::PathBuf;

use sgnn_runtime::bundle::{Bundle, Golden};
use sgnn_runtime::tsdf::read_tsdf;

use crate::support::{Scratch, assert_valid_gltf, run_infer, stderr, stdout};

fn golden_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/golden/tiny")
}

/// The golden bundle and its input volume.
fn golden_scene() -> (Bundle, sgnn_runtime::fusion::TsdfVolume) {
    let dir = golden_dir();
    let bundle = Bundle::load(&dir.join("bundle")).expect("golden bundle");
    let volume = read_tsdf(&dir.join("input.tsdf")).expect("input").volume;
    (bundle, volume)
}

#[test]
fn runtime_reproduces_the_golden_outputs() {
    let dir = golden_dir();
    let bundle = Bundle::load(&dir.join("bundle")).expect("golden bundle");
    let expected: Golden =
        serde_json::from_str(&std::fs::read_to_string(dir.join("expected.json")).expect("expected.json")).expect("golden json");
    let volume = read_tsdf(&dir.join("input.tsdf")).expect("input").volume;
    let scene = bundle.scene_input(&volume).expect("scene");
    let (dims, origin) = (scene.dims, scene.origin);
    let result = bundle.execute(scene).expect("execute");
    let ours = Golden::of(&result, dims, origin);
    let worst = expected.compare(&ours, 1e-5).expect("the runtime must reproduce burn's golden outputs");
    assert!(!expected.levels.is_empty() && expected.surface.is_some(), "the golden run covers every level");
    assert!(worst <= 1e-5, "{worst}");
}

#[test]
fn sgnn_infer_complete_writes_a_valid_mesh_and_is_deterministic() {
    let scratch = Scratch::new("complete");
    let dir = golden_dir();
    let (bundle, input) = (dir.join("bundle"), dir.join("input.tsdf"));
    let mut glbs = Vec::new();
    for threads in ["1", "2"] {
        let out = scratch.path(&format!("out{threads}.glb"));
        let tsdf = scratch.path(&format!("out{threads}.tsdf"));
        let o = run_infer(&[
            "--threads",
            threads,
            "complete",
            input.to_str().unwrap(),
            "-m",
            bundle.to_str().unwrap(),
            "-o",
            out.to_str().unwrap(),
            "--save-tsdf",
            tsdf.to_str().unwrap(),
        ]);
        assert!(o.status.success(), "{}", stderr(&o));
        assert!(stdout(&o).contains("completed"), "{}", stdout(&o));
        assert_valid_gltf(&out);
        read_tsdf(&tsdf).expect("completed tsdf reads back");
        glbs.push(std::fs::read(&out).expect("glb"));
    }
    assert_eq!(glbs[0], glbs[1], "the GLB must not depend on the thread count");
    // The occupancy threshold reaches the pruning: a low one keeps more voxels than the bundle's
    // (0), an impossible one keeps none and says so, without writing a file.
    let voxels = |threshold: &str| {
        let (out, json) = (scratch.path(&format!("t{threshold}.glb")), scratch.path(&format!("t{threshold}.json")));
        let flag = format!("--occupancy-threshold={threshold}");
        let o = run_infer(&[
            "complete",
            input.to_str().unwrap(),
            "-m",
            bundle.to_str().unwrap(),
            "-o",
            out.to_str().unwrap(),
            &flag,
            "--summary-json",
            json.to_str().unwrap(),
        ]);
        if !o.status.success() {
            assert!(!out.exists(), "no output after a failure");
            return Err(stderr(&o));
        }
        let v: serde_json::Value = serde_json::from_slice(&std::fs::read(&json).expect("summary")).expect("json");
        assert_eq!(v["occupancy_logit_threshold"].as_f64(), Some(threshold.parse().expect("number")));
        Ok(v["predicted_voxels"].as_u64().expect("predicted_voxels"))
    };
    let (low, default) = (voxels("-3").expect("complete"), voxels("0").expect("complete"));
    assert!(low > default && default > 0, "{low} vs {default}");
    let e = voxels("1000").expect_err("nothing kept");
    assert!(e.contains("kept no voxel") && e.contains("--occupancy-threshold"), "{e}");
    let e = voxels("nan").expect_err("not a number");
    assert!(e.contains("finite"), "{e}");
    // Per-vertex confidence and observed flag, validator-clean.
    let out = scratch.path("attr.glb");
    let o = run_infer(&[
        "complete",
        input.to_str().unwrap(),
        "-m",
        bundle.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
        "--attributes",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_valid_gltf(&out);
    let doc = gltf::Gltf::from_slice(&std::fs::read(&out).expect("glb")).expect("read back");
    let prim = doc.meshes().next().expect("mesh").primitives().next().expect("primitive");
    let n = prim.get(&gltf::Semantic::Positions).expect("POSITION").count();
    let mut found = 0;
    for (sem, acc) in prim.attributes() {
        if let gltf::Semantic::Extras(name) = sem {
            assert!(name == "CONFIDENCE" || name == "OBSERVED", "{name}");
            assert_eq!(acc.count(), n);
            found += 1;
        }
    }
    assert_eq!(found, 2, "both custom attributes");
    // `info` on a bundle validates it and summarises it.
    let o = run_infer(&["info", bundle.to_str().unwrap()]);
    assert!(
        o.status.success() && stdout(&o).contains("3 levels") && stdout(&o).contains("validated"),
        "{}{}",
        stdout(&o),
        stderr(&o)
    );
    // Bad input: a bundle folder without a manifest, a wrong voxel size.
    let o = run_infer(&[
        "complete",
        input.to_str().unwrap(),
        "-m",
        scratch.0.to_str().unwrap(),
        "-o",
        scratch.path("x.glb").to_str().unwrap(),
    ]);
    assert!(!o.status.success() && stderr(&o).contains("manifest.json"), "{}", stderr(&o));
    let other = scratch.path("other.tsdf");
    let o =
        run_infer(&["demo", "--frames", "8", "-o", scratch.path("d.glb").to_str().unwrap(), "--tsdf", other.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let o = run_infer(&[
        "complete",
        other.to_str().unwrap(),
        "-m",
        bundle.to_str().unwrap(),
        "-o",
        scratch.path("y.glb").to_str().unwrap(),
    ]);
    assert!(!o.status.success() && stderr(&o).contains("voxel"), "{}", stderr(&o));
    assert!(!scratch.path("y.glb").exists());
    // The demo with a model: fused at the model's voxel size, completed, both meshes written.
    let (done, raw) = (scratch.path("demo-done.glb"), scratch.path("demo-raw.glb"));
    let o = run_infer(&[
        "demo",
        "--frames",
        "8",
        "-m",
        bundle.to_str().unwrap(),
        "-o",
        done.to_str().unwrap(),
        "--input-mesh",
        raw.to_str().unwrap(),
        "--attributes",
    ]);
    assert!(o.status.success() && stdout(&o).contains("completed"), "{}{}", stdout(&o), stderr(&o));
    assert!(std::fs::metadata(&done).map(|m| m.len()).unwrap_or(0) > 1000 && raw.exists());
    let glb = std::fs::read(&done).expect("demo glb");
    assert!(String::from_utf8_lossy(&glb).contains("_CONFIDENCE"), "attributes in the demo mesh");
    // --input-mesh needs a model; a missing bundle is named and nothing is written.
    let o = run_infer(&["demo", "--frames", "8", "-o", scratch.path("z.glb").to_str().unwrap(), "--input-mesh", "i.glb"]);
    assert!(!o.status.success() && stderr(&o).contains("--model"), "{}", stderr(&o));
    let o =
        run_infer(&["demo", "--frames", "8", "-m", scratch.0.to_str().unwrap(), "-o", scratch.path("z.glb").to_str().unwrap()]);
    assert!(!o.status.success() && stderr(&o).contains("manifest.json"), "{}", stderr(&o));
    assert!(!scratch.path("z.glb").exists());
}

#[test]
fn chunked_completion_tiles_without_seams_and_agrees_inside_cores() {
    use sgnn_runtime::bundle::{chunk_layout, complete_volume, complete_volume_chunked};
    let (bundle, volume) = golden_scene();
    let whole = complete_volume(&bundle, &volume).expect("whole");
    let m = bundle.size_multiple();
    assert!(chunk_layout(m * 2, m).is_err() && chunk_layout(m * 3 + 1, m).is_err());
    let chunk = 3 * m;
    let (margin, core) = chunk_layout(chunk, m).expect("layout");
    let parts = complete_volume_chunked(&bundle, &volume, chunk).expect("chunked");
    assert_eq!((parts.origin, parts.dims), (whole.origin, whole.dims));
    // The finest level and the surface stage are streamed, not gathered: the same volume,
    // probabilities and site counts as the gathered chunked run (whose CoordSets reject
    // duplicate sites), every coarser level present.
    let streamed = parts.streamed.as_ref().expect("a chunked completion streams its finest stages");
    assert_eq!(parts.result.levels.len() + 1, whole.result.levels.len());
    let gathered = bundle.execute_chunked(bundle.scene_input(&volume).expect("scene"), chunk).expect("gathered");
    assert_eq!(gathered.levels.len(), whole.result.levels.len());
    let m = &bundle.manifest;
    let gathered_volume = sgnn_runtime::bundle::predicted_volume(
        &volume,
        m.truncation_voxels,
        m.occupancy_logit_threshold,
        parts.origin,
        &gathered,
    )
    .expect("gathered volume");
    let mut want = gathered_volume.observed_voxels();
    want.sort_unstable();
    let mut got = parts.volume.observed_voxels();
    got.sort_unstable();
    assert_eq!(got, want, "streamed and gathered predict the same voxels");
    assert!(want.iter().all(|&v| parts.volume.sdf(v).map(f32::to_bits) == gathered_volume.sdf(v).map(f32::to_bits)));
    assert_eq!(
        sgnn_runtime::bundle::SiteFunnel::of_completion(&parts),
        sgnn_runtime::bundle::SiteFunnel::of(&gathered),
        "the streamed counts are the gathered sets' counts"
    );
    let finest = gathered.levels.last().expect("finest level");
    assert_eq!(streamed.counts.candidates, finest.set.len());
    for (c, &l) in finest.set.coords().iter().zip(&finest.occ) {
        let v = [c.x + parts.origin[0], c.y + parts.origin[1], c.z + parts.origin[2]];
        assert_eq!(streamed.probabilities.get(v).map(f32::to_bits), Some((1.0 / (1.0 + (-l).exp())).to_bits()), "{v:?}");
    }
    let a: std::collections::HashMap<[i32; 3], f32> =
        whole.volume.observed_voxels().into_iter().map(|v| (v, whole.volume.sdf(v).unwrap_or(0.0))).collect();
    let b: std::collections::HashMap<[i32; 3], f32> =
        parts.volume.observed_voxels().into_iter().map(|v| (v, parts.volume.sdf(v).unwrap_or(0.0))).collect();
    let union: std::collections::HashSet<_> = a.keys().chain(b.keys()).copied().collect();
    let both: Vec<_> = a.keys().filter(|k| b.contains_key(*k)).copied().collect();
    let iou = both.len() as f64 / union.len().max(1) as f64;
    let mean_diff = both.iter().map(|k| (a[k] - b[k]).abs() as f64).sum::<f64>() / both.len().max(1) as f64;
    eprintln!(
        "chunk {chunk} (margin {margin}, core {core}): {} vs {} voxels, IoU {iou:.3}, mean |Δ| {mean_diff:.3} voxels on {} shared",
        a.len(),
        b.len(),
        both.len()
    );
    assert!(!b.is_empty());
    // The encoder runs in chunks too, exactly: the levels computed on the whole scene from its
    // outputs (all but the last) are bit for bit the unchunked run's.
    assert!(bundle.encoder_chunk_layout(chunk).is_some(), "the tiny bundle's encoder is chunked at {chunk}");
    let (wl, pl) = (&whole.result.levels, &parts.result.levels);
    assert!(wl.len() >= 2, "a level before the chunked ones");
    for k in 0..wl.len() - 1 {
        assert_eq!(wl[k].set.coords(), pl[k].set.coords(), "level {} sites", wl[k].level);
        let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&wl[k].occ), bits(&pl[k].occ), "level {} occupancy", wl[k].level);
        assert_eq!(bits(&wl[k].sdf), bits(&pl[k].sdf), "level {} distances", wl[k].level);
    }
    // Agreement by distance from the nearest core border (scene-local coordinates).
    let border = |v: &[i32; 3]| {
        (0..3)
            .map(|k| {
                let l = (v[k] - whole.origin[k]).rem_euclid(core as i32);
                l.min(core as i32 - 1 - l)
            })
            .min()
            .unwrap_or(0)
    };
    for d in [0, 2, 4, 6] {
        let u: Vec<_> = union.iter().filter(|v| border(v) >= d).collect();
        let s: Vec<_> = both.iter().filter(|v| border(v) >= d).collect();
        let md = s.iter().map(|k| (a[*k] - b[*k]).abs() as f64).sum::<f64>() / s.len().max(1) as f64;
        let iou = s.len() as f64 / u.len().max(1) as f64;
        eprintln!("  ≥ {d} voxels from core borders: IoU {iou:.4}, mean |Δ| {md:.4} ({} voxels)", u.len());
        // The stated tolerance: the same voxels (IoU ≥ 0.99) everywhere, and away from core
        // borders (≥ 4 voxels) distances within 0.005 voxels on average.
        assert!(iou >= 0.99, "IoU {iou} at ≥ {d} voxels from core borders");
        if d >= 4 {
            assert!(md <= 0.005, "mean |Δ| {md} at ≥ {d} voxels from core borders");
        }
    }
}

/// One chunk over the whole scene: the chunked stages see every site the unchunked run does, in
/// coordinates shifted by a multiple of the grid multiple, so the result must be the unchunked
/// run's bit for bit (what changes with the chunk is only where its borders cut).
#[test]
fn a_chunk_as_large_as_the_scene_gives_the_unchunked_run_bit_for_bit() {
    use sgnn_runtime::bundle::{chunk_layout, complete_volume, complete_volume_chunked};
    let (bundle, volume) = golden_scene();
    let whole = complete_volume(&bundle, &volume).expect("whole");
    let m = bundle.size_multiple();
    let big = whole.dims.iter().copied().max().unwrap_or(m);
    let chunk = (3..)
        .map(|k| k * m)
        .find(|&c| chunk_layout(c, m).is_ok_and(|(_, core)| core >= big))
        .expect("a chunk with a core over the scene");
    assert!(bundle.encoder_chunk_layout(chunk).is_some(), "the encoder runs in chunks at {chunk}");
    let one = complete_volume_chunked(&bundle, &volume, chunk).expect("one chunk");
    let mut want = whole.volume.observed_voxels();
    want.sort_unstable();
    let mut got = one.volume.observed_voxels();
    got.sort_unstable();
    assert!(!want.is_empty());
    assert_eq!(got, want, "the same voxels");
    for v in &want {
        assert_eq!(one.volume.sdf(*v).map(f32::to_bits), whole.volume.sdf(*v).map(f32::to_bits), "{v:?}");
    }
}

#[test]
fn the_site_funnel_counts_what_each_stage_kept_and_maps_die_after_their_last_use() {
    use std::collections::HashSet;

    use sgnn_runtime::bundle::SiteFunnel;
    let (bundle, volume) = golden_scene();
    let result = bundle.execute(bundle.scene_input(&volume).expect("scene")).expect("execute");
    let funnel = SiteFunnel::of(&result);
    // By hand: the kept sites of each stage as sets of coordinates.
    let parents = |coords: &mut dyn Iterator<Item = [i32; 3]>| -> HashSet<[i32; 3]> {
        coords.map(|c| c.map(|v| v.div_euclid(2))).collect()
    };
    let (set_coords, n) = (
        |s: &sgnn_runtime::sparse::CoordSet| s.coords().iter().map(|c| [c.x, c.y, c.z]).collect::<Vec<_>>(),
        result.levels.len(),
    );
    let surface = result.surface.as_ref().expect("the golden run reaches the surface");
    let kept: Vec<HashSet<[i32; 3]>> = (0..=n)
        .map(|k| match result.levels.get(k) {
            Some(next) => parents(&mut set_coords(&next.set).into_iter()),
            None => set_coords(&surface.0).into_iter().collect(),
        })
        .collect();
    assert_eq!(funnel.stages.len(), n + 1, "the dense stage and every level");
    assert_eq!(funnel.stages[0].candidates, result.dense_dims.iter().product::<usize>());
    for k in 0..=n {
        let s = &funnel.stages[k];
        assert_eq!(s.kept, kept[k].len(), "stage {k} kept");
        if k > 0 {
            assert_eq!(s.candidates, result.levels[k - 1].set.len(), "stage {k} candidates");
        }
        let dead = (k < n).then(|| {
            let live = parents(&mut kept[k + 1].iter().copied());
            kept[k].iter().filter(|c| !live.contains(*c)).count()
        });
        assert_eq!(s.dead_ends, dead, "stage {k} dead ends");
    }
    assert_eq!(funnel.surface_sites, surface.0.len());
    assert_eq!(funnel.surface_near, surface.1.iter().filter(|d| d.abs() < 1.0).count());
    // Each stage's maps are dropped after their last convolution: fewer bytes held at once than
    // were built (the outputs are pinned by the golden test above).
    let maps = result.kernel_maps;
    assert!(maps.builds > 2 && maps.peak_bytes > 0, "{maps:?}");
    assert!(maps.peak_bytes < maps.built_bytes && maps.bytes == 0, "maps held at once: {maps:?}");
}

#[test]
fn a_vote_over_quarter_turns_is_the_plain_completion_for_one_turn_and_narrows_with_the_votes() {
    use std::collections::HashSet;

    use sgnn_runtime::bundle::{TurnEnsemble, complete_parts, complete_turned, turn_volume};
    let (bundle, volume) = golden_scene();
    let plain = complete_parts(&bundle, &volume, None, None).expect("plain").completion.volume;
    let one = complete_turned(&bundle, &volume, None, None, &TurnEnsemble::new(1, 1).expect("one")).expect("one turn");
    let one_vote = one.vote.expect("vote stats");
    assert_eq!((one_vote.turns, one_vote.min_votes, one_vote.kept), (1, 1, one_vote.candidates));
    let one = one.completion.volume;
    let voxels = |v: &sgnn_runtime::fusion::TsdfVolume| v.observed_voxels().into_iter().collect::<HashSet<_>>();
    assert_eq!(voxels(&one), voxels(&plain));
    assert!(plain.observed_voxels().iter().all(|&v| one.sdf(v) == plain.sdf(v)), "one turn: the plain completion's values");
    // The input turned a quarter and completed, turned back, is the ensemble's second guess:
    // with one vote of two the union of both, with two their intersection, values averaged.
    let turned = complete_parts(&bundle, &turn_volume(&volume, 1).expect("turn"), None, None).expect("turned").completion.volume;
    let back = voxels(&turn_volume(&turned, 3).expect("back"));
    let union = complete_turned(&bundle, &volume, None, None, &TurnEnsemble::new(2, 1).expect("2/1")).expect("union");
    let both = complete_turned(&bundle, &volume, None, None, &TurnEnsemble::majority(2).expect("2/2")).expect("both");
    let (uv, bv) = (union.vote.expect("union stats"), both.vote.expect("both stats"));
    // The unturned pass's plan outputs, two passes' stage seconds.
    assert_eq!(both.completion.origin, complete_parts(&bundle, &volume, None, None).expect("plain").completion.origin);
    let (union, both) = (union.completion.volume, both.completion.volume);
    let (p, u, b) = (voxels(&plain), voxels(&union), voxels(&both));
    assert_eq!((uv.candidates, uv.kept, bv.candidates, bv.kept), (u.len(), u.len(), u.len(), b.len()));
    assert_eq!(u, p.union(&back).copied().collect::<HashSet<_>>());
    assert_eq!(b, p.intersection(&back).copied().collect::<HashSet<_>>());
    assert!(b.len() < u.len(), "the two guesses differ: {} shared of {}", b.len(), u.len());
    let tb = turn_volume(&turned, 3).expect("back");
    for v in b.iter().take(200) {
        let want = (plain.sdf(*v).expect("plain") + tb.sdf(*v).expect("turned")) / 2.0;
        assert!((both.sdf(*v).expect("vote") - want).abs() < 1e-6, "{v:?}: the mean of both");
    }
}

#[test]
fn sgnn_infer_complete_votes_over_turns_as_the_library_does_and_rejects_bad_counts() {
    use sgnn_runtime::bundle::{TurnEnsemble, complete_turned};
    let scratch = Scratch::new("complete-turns");
    let dir = golden_dir();
    let (bundle_dir, input) = (dir.join("bundle"), dir.join("input.tsdf"));
    let (out, tsdf, json) = (scratch.path("t.glb"), scratch.path("t.tsdf"), scratch.path("t.json"));
    let args = |extra: &[&str]| {
        let mut a = vec!["complete", input.to_str().unwrap(), "-m", bundle_dir.to_str().unwrap(), "-o", out.to_str().unwrap()];
        a.extend_from_slice(extra);
        run_infer(&a)
    };
    let o = args(&[
        "--turns",
        "2",
        "--raw",
        "--keep",
        "all",
        "--save-tsdf",
        tsdf.to_str().unwrap(),
        "--summary-json",
        json.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stdout(&o).contains("2 quarter turns"), "{}", stdout(&o));
    let bundle = Bundle::load(&bundle_dir).expect("golden bundle");
    let volume = read_tsdf(&input).expect("input").volume;
    let want = complete_turned(&bundle, &volume, None, None, &TurnEnsemble::majority(2).expect("2/2")).expect("vote");
    let got = read_tsdf(&tsdf).expect("written tsdf").volume;
    let mut voxels = want.completion.volume.observed_voxels();
    voxels.sort_unstable();
    let mut written = got.observed_voxels();
    written.sort_unstable();
    assert_eq!(written, voxels, "the written volume is the vote");
    assert!(voxels.iter().all(|&v| got.sdf(v) == want.completion.volume.sdf(v)));
    let v: serde_json::Value = serde_json::from_slice(&std::fs::read(&json).expect("summary")).expect("json");
    let stats = want.vote.expect("stats");
    assert_eq!(v["vote"]["turns"].as_u64(), Some(2));
    assert_eq!(v["vote"]["min_votes"].as_u64(), Some(2));
    assert_eq!(v["vote"]["kept"].as_u64(), Some(stats.kept as u64));
    assert_eq!(v["vote"]["candidates"].as_u64(), Some(stats.candidates as u64));
    assert!(stats.kept < stats.candidates, "the two passes disagree somewhere");
    for bad in [["--turns", "5"], ["--votes", "3"], ["--turns", "0"]] {
        let _ = std::fs::remove_file(&out);
        let o = args(&bad);
        assert!(!o.status.success() && stderr(&o).contains("--turns"), "{bad:?}: {}", stderr(&o));
        assert!(!out.exists(), "{bad:?}: no output after a failure");
    }
}

#[test]
fn a_manifest_with_a_zero_or_huge_dense_size_multiple_is_rejected_when_loaded() {
    // Every completion divides by the size multiple: 0 (or a value whose shift by the levels
    // wraps to 0) must stop at load time with the field named, never reach a division.
    let scratch = Scratch::new("size-multiple");
    let src = golden_dir().join("bundle");
    let text = std::fs::read_to_string(src.join("manifest.json")).expect("golden manifest");
    let mut m: serde_json::Value = serde_json::from_str(&text).expect("json");
    assert_eq!(m["dense"]["size_multiple"].as_u64(), Some(4), "the golden bundle's multiple");
    for bad in [0u64, 65, 1 << 61] {
        let dir = scratch.path(&format!("b{bad}"));
        std::fs::create_dir_all(&dir).expect("mkdir");
        for f in ["dense.onnx", "sparse.safetensors"] {
            std::fs::copy(src.join(f), dir.join(f)).expect("copy");
        }
        m["dense"]["size_multiple"] = bad.into();
        std::fs::write(dir.join("manifest.json"), serde_json::to_string(&m).expect("json")).expect("write");
        let err = Bundle::load(&dir).err().map(|e| e.to_string()).unwrap_or_default();
        assert!(err.contains("manifest.json") && err.contains("size_multiple"), "{bad}: {err:?}");
    }
}
