//! The blend of a fine scan with a coarse completion, on an analytic floor with a hole, and
//! `complete` end to end at a finer voxel size than the model's.

use sgnn_runtime::bundle::{blend_completion, voxel_ratio};
use sgnn_runtime::fusion::{TsdfVolume, VoxelGrid, VoxelValue, split_voxel};
use sgnn_runtime::geometry::UpAlignment;
use sgnn_runtime::mesh::{TriMesh, marching_cubes};
use sgnn_runtime::tsdf::read_tsdf;

use crate::support::{Scratch, assert_valid_gltf, run_infer, stderr};

const FINE: f32 = 0.02;
/// Fine voxels per axis of the floor (x, y in 0..=N).
const N: i32 = 64;
/// Height of the true floor, metres (between voxel centres).
const FLOOR: f32 = 0.011;
/// The hole in the scan: fine voxels x, y in HOLE.0..HOLE.1 were never observed.
const HOLE: (i32, i32) = (20, 44);

fn grid(voxel_size: f32) -> VoxelGrid {
    VoxelGrid { voxel_size, alignment: UpAlignment::NONE }
}

/// The floor z = `height` scanned at `voxel_size` over x, y in 0..=`n` voxels: distances in the
/// band, carved free space above it, nothing where `hole(x, y)`.
fn floor_scan(voxel_size: f32, n: i32, height: f32, hole: impl Fn(i32, i32) -> bool) -> TsdfVolume {
    let mut v = TsdfVolume::new(grid(voxel_size), 3.0);
    let mut free: rustc_hash::FxHashMap<[i32; 3], [u64; 8]> = rustc_hash::FxHashMap::default();
    for x in 0..=n {
        for y in 0..=n {
            if hole(x, y) {
                continue;
            }
            for z in -4..=12 {
                let d = (z as f32 * voxel_size - height) / voxel_size;
                if d >= 3.0 {
                    let (b, i) = split_voxel([x, y, z]);
                    free.entry(b).or_default()[i >> 6] |= 1 << (i & 63);
                } else if d >= -3.0 {
                    v.set_fused([x, y, z], d, 2.0).expect("in range");
                }
            }
        }
    }
    for (b, m) in free {
        v.set_free_mask(b, m).expect("in range");
    }
    v
}

fn centroid(m: &TriMesh, t: usize) -> [f32; 3] {
    let [a, b, c] = m.triangles[t].map(|i| m.positions[i as usize]);
    [0, 1, 2].map(|k| (a[k] + b[k] + c[k]) / 3.0)
}

#[test]
fn a_floor_with_a_hole_blends_into_one_surface() {
    assert_eq!(voxel_ratio(0.04, 0.02), Some(2));
    assert_eq!(voxel_ratio(0.04, 0.03), None);
    let in_hole = |x: i32, y: i32| (HOLE.0..HOLE.1).contains(&x) && (HOLE.0..HOLE.1).contains(&y);
    let mut fine = floor_scan(FINE, N, FLOOR, in_hole);
    // The completion: the whole floor at 4 cm, 0.2 fine voxels higher than the truth (a model's
    // bias), so the seam has to join two slightly different surfaces.
    let completion = floor_scan(2.0 * FINE, N / 2, FLOOR + 0.2 * FINE, |_, _| false);
    let scan_only = marching_cubes(&fine).expect("mesh");
    // The network's input: the same scan (with its hole) at the completion's voxel size.
    let coarse_scan = floor_scan(2.0 * FINE, N / 2, FLOOR, |x, y| in_hole(2 * x, 2 * y));
    let stats = blend_completion(&mut fine, &completion, &coarse_scan).expect("blend");
    assert_eq!(stats.factor, 2);
    let mesh = marching_cubes(&fine).expect("mesh");

    // One connected floor with the area of the truth: N voxels of 2 cm each way.
    let truth = f64::from(N as f32 * FINE).powi(2);
    assert_eq!(mesh.component_sizes().len(), 1, "one connected floor: {:?}", mesh.component_sizes());
    assert!((mesh.area() - truth).abs() < 0.01 * truth, "area {} vs {truth}", mesh.area());
    assert!(scan_only.area() < 0.9 * truth, "the scan alone has the hole: {}", scan_only.area());
    let hole_area = f64::from((HOLE.1 - HOLE.0) as f32 * FINE).powi(2);
    let filled = mesh.area() - scan_only.area();
    assert!((filled - hole_area).abs() < 0.1 * hole_area, "filled {filled} m² for a {hole_area} m² hole");

    // No cracks or double layers: no two distinct vertices closer than 0.1 voxel, no two
    // triangles back to back (centres within 0.1 voxel, normals opposed).
    let cell = 0.1 * FINE;
    let key = |p: [f32; 3]| p.map(|c| (c / cell).floor() as i32);
    let mut vertices: rustc_hash::FxHashMap<[i32; 3], Vec<usize>> = rustc_hash::FxHashMap::default();
    for (i, p) in mesh.positions.iter().enumerate() {
        vertices.entry(key(*p)).or_default().push(i);
    }
    let near = |p: [f32; 3], q: [f32; 3]| (0..3).map(|k| (p[k] - q[k]).powi(2)).sum::<f32>().sqrt() < cell;
    for (i, p) in mesh.positions.iter().enumerate() {
        let k = key(*p);
        for d in 0..27 {
            let c = [k[0] + d % 3 - 1, k[1] + (d / 3) % 3 - 1, k[2] + d / 9 - 1];
            for &j in vertices.get(&c).map(Vec::as_slice).unwrap_or(&[]) {
                assert!(j == i || !near(*p, mesh.positions[j]), "vertices {i} and {j} closer than 0.1 voxel at {p:?}");
            }
        }
    }
    let mut faces: rustc_hash::FxHashMap<[i32; 3], Vec<usize>> = rustc_hash::FxHashMap::default();
    for t in 0..mesh.triangles.len() {
        faces.entry(key(centroid(&mesh, t))).or_default().push(t);
    }
    for t in 0..mesh.triangles.len() {
        let (c, n) = (centroid(&mesh, t), mesh.face_normal(t));
        let k = key(c);
        for d in 0..27 {
            let cc = [k[0] + d % 3 - 1, k[1] + (d / 3) % 3 - 1, k[2] + d / 9 - 1];
            for &u in faces.get(&cc).map(Vec::as_slice).unwrap_or(&[]) {
                let m = mesh.face_normal(u);
                let opposed = n[0] * m[0] + n[1] * m[1] + n[2] * m[2] < 0.0;
                assert!(u == t || !near(c, centroid(&mesh, u)) || !opposed, "triangles {t} and {u} back to back at {c:?}");
            }
        }
    }
    // The observed floor is the scan's own, exactly; only the hole was filled.
    let scan = floor_scan(FINE, N, FLOOR, in_hole);
    for x in 0..=N {
        for y in 0..=N {
            for z in -4..=12 {
                let v = [x, y, z];
                if scan.get(v) != VoxelValue::Unobserved {
                    assert_eq!(fine.get(v), scan.get(v), "observed voxel {v:?} changed");
                    assert!(stats.from_scan(&fine, v) && !stats.is_completed(v));
                } else if !in_hole(x, y) && stats.is_completed(v) {
                    // Outside the hole the completion only reaches below the scan's band, where it
                    // agrees that this is behind the floor: no second surface.
                    let sdf = fine.sdf(v).expect("completed");
                    assert!(z < 0 && sdf < -1.0, "{v:?} outside the hole completed with {sdf}");
                }
            }
        }
    }
    let centre = [(HOLE.0 + HOLE.1) / 2, (HOLE.0 + HOLE.1) / 2, 1];
    assert!(stats.is_completed(centre) && !stats.from_scan(&fine, centre));
    // Work and memory follow the completion's blocks (each covers 2³ fine blocks, plus a margin),
    // not the fine volume's extent.
    assert!(stats.blocks_visited <= 27 * completion.blocks().len(), "{} fine blocks", stats.blocks_visited);

    // Grids that do not fit are refused.
    let mut odd = floor_scan(0.03, 8, FLOOR, |_, _| false);
    let e = blend_completion(&mut odd, &completion, &coarse_scan).expect_err("0.04 is not a multiple of 0.03");
    assert!(e.to_string().contains("multiple"), "{e}");
    let e = blend_completion(&mut fine.clone(), &completion, &fine).expect_err("the input at the wrong voxel size");
    assert!(e.to_string().contains("network's input"), "{e}");
}

/// The floor scan without its carved free space (what `complete` fuses at the fine size).
fn without_free(v: &TsdfVolume) -> TsdfVolume {
    let mut out = TsdfVolume::new(*v.grid(), v.truncation());
    for p in v.observed_voxels() {
        if let VoxelValue::Fused { sdf, weight } = v.get(p) {
            out.set_fused(p, sdf, weight).expect("in range");
        }
    }
    out
}

#[test]
fn an_uncarved_fine_scan_takes_its_free_space_from_the_network_input() {
    let in_hole = |x: i32, y: i32| (HOLE.0..HOLE.1).contains(&x) && (HOLE.0..HOLE.1).contains(&y);
    let carved = floor_scan(FINE, N, FLOOR, in_hole);
    let coarse_scan = floor_scan(2.0 * FINE, N / 2, FLOOR, |x, y| in_hole(2 * x, 2 * y));
    // A completion that also puts a false surface into the space above the floor the scan saw
    // empty (a slab at z = 8 fine voxels, everywhere but over the hole and two coarse voxels
    // around it): it must not reach the output.
    let mut completion = floor_scan(2.0 * FINE, N / 2, FLOOR + 0.2 * FINE, |_, _| false);
    let near_hole = |c: i32| (HOLE.0 / 2 - 2..HOLE.1 / 2 + 2).contains(&c);
    for x in 0..=N / 2 {
        for y in 0..=N / 2 {
            if near_hole(x) && near_hole(y) {
                continue;
            }
            for z in 3..=5 {
                completion.set_fused([x, y, z], (z - 4) as f32, 1.0).expect("in range");
            }
        }
    }
    let (mut a, mut b) = (carved.clone(), without_free(&carved));
    let sa = blend_completion(&mut a, &completion, &coarse_scan).expect("blend");
    let sb = blend_completion(&mut b, &completion, &coarse_scan).expect("blend");
    assert!(sb.free_from_scan > 0 && sb.free_from_scan > sa.free_from_scan, "{} vs {}", sb.free_from_scan, sa.free_from_scan);
    // The same surface either way: the slab is refused where the scan saw empty space, the
    // hole is filled, and every fused distance is the scan's.
    let (ma, mb) = (marching_cubes(&a).expect("mesh"), marching_cubes(&b).expect("mesh"));
    let truth = f64::from(N as f32 * FINE).powi(2);
    for (name, m) in [("carved", &ma), ("uncarved", &mb)] {
        assert!((m.area() - truth).abs() < 0.01 * truth, "{name}: area {} vs {truth} (no slab above the floor)", m.area());
        assert!(m.positions.iter().all(|p| p[2] < 0.06), "{name}: a vertex above the floor band");
    }
    for p in carved.observed_voxels() {
        if let v @ VoxelValue::Fused { .. } = carved.get(p) {
            assert_eq!(b.get(p), v, "fused voxel {p:?}");
            assert!(!sb.is_completed(p));
        }
    }
    // Inside the hole nothing was seen, so nothing is marked free there.
    let centre = [(HOLE.0 + HOLE.1) / 2, (HOLE.0 + HOLE.1) / 2, 1];
    assert!(sb.is_completed(centre));
}

#[test]
fn complete_meshes_the_scan_at_its_own_voxel_size_where_it_observed() {
    let scratch = Scratch::new("blend-cli");
    let bundle = crate::support::root().join("runtime/tests/golden/tiny/bundle");
    let scan = scratch.path("scan");
    let o = run_infer(&[
        "demo",
        "--frames",
        "8",
        "--scan-dir",
        scan.to_str().unwrap(),
        "-o",
        scratch.path("d.glb").to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let mut glbs = Vec::new();
    for threads in ["1", "2"] {
        let (out, json) = (scratch.path(&format!("b{threads}.glb")), scratch.path(&format!("b{threads}.json")));
        let o = run_infer(&[
            "--threads",
            threads,
            "complete",
            scan.to_str().unwrap(),
            "-m",
            bundle.to_str().unwrap(),
            "--voxel-size",
            "0.05",
            "--up",
            "none",
            "--attributes",
            "-o",
            out.to_str().unwrap(),
            "--summary-json",
            json.to_str().unwrap(),
            "--save-tsdf",
            scratch.path(&format!("b{threads}.tsdf")).to_str().unwrap(),
        ]);
        assert!(o.status.success(), "{}", stderr(&o));
        assert_valid_gltf(&out);
        let v: serde_json::Value = serde_json::from_slice(&std::fs::read(&json).expect("summary")).expect("json");
        assert_eq!((v["voxel_size_m"].as_f64(), v["model_voxel_size_m"].as_f64()), (Some(0.05f32 as f64), Some(0.1f32 as f64)));
        let (observed, completed) =
            (v["observed_area_m2"].as_f64().expect("area"), v["completed_area_m2"].as_f64().expect("area"));
        assert!(observed > 0.0 && completed >= 0.0, "{v}");
        glbs.push(std::fs::read(&out).expect("glb"));
    }
    assert_eq!(glbs[0], glbs[1], "the blended GLB must not depend on the thread count");
    // Wherever the plain 5 cm fusion fused a distance, the output holds exactly its value; the
    // completion only adds voxels. The fine volume is not carved (its free space comes from the
    // model-size fusion), so of the plain fusion's carved free space the output keeps what lies
    // near the completion, and puts no surface into it.
    let fused = scratch.path("fused.tsdf");
    let o = run_infer(&["fuse", scan.to_str().unwrap(), "--voxel-size", "0.05", "-o", fused.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let (plain, blended) =
        (read_tsdf(&fused).expect("fused").volume, read_tsdf(&scratch.path("b1.tsdf")).expect("blended").volume);
    let observed = plain.observed_voxels();
    assert!(!observed.is_empty());
    let (mut free, mut kept_free, mut surface_in_free) = (0, 0, 0);
    for v in &observed {
        match plain.get(*v) {
            f @ VoxelValue::Fused { .. } => assert_eq!(blended.get(*v), f, "voxel {v:?}"),
            VoxelValue::Free => {
                free += 1;
                match blended.get(*v) {
                    VoxelValue::Free => kept_free += 1,
                    VoxelValue::Fused { sdf, .. } if sdf <= 1.0 => surface_in_free += 1,
                    _ => {}
                }
            }
            VoxelValue::Unobserved => unreachable!("observed"),
        }
    }
    // Carving is projective (along the rays), the model-size volume's distances are
    // point-to-plane, so a few fine voxels carved on grazing rays lie within the coarse band and
    // may be completed (2.1 % here; 19 % with no free space taken from the coarse volume).
    assert!(free > 0 && kept_free * 2 > free, "{kept_free} of {free} free voxels kept free");
    assert!(surface_in_free * 100 <= 3 * free, "{surface_in_free} of {free} free voxels completed with a surface");
    assert!(blended.stats().fused_voxels > plain.stats().fused_voxels, "the completion adds voxels");
    // A voxel size the model's is not a multiple of: refused before anything is written.
    let bad = scratch.path("bad.glb");
    let o = run_infer(&[
        "complete",
        scan.to_str().unwrap(),
        "-m",
        bundle.to_str().unwrap(),
        "--voxel-size",
        "0.03",
        "-o",
        bad.to_str().unwrap(),
    ]);
    assert!(!o.status.success() && stderr(&o).contains("--voxel-size") && stderr(&o).contains("multiple"), "{}", stderr(&o));
    assert!(!bad.exists());
    // A .tsdf keeps its own voxel size, which must be the model's: the 5 cm fusion is refused
    // with the way to a fine output.
    let o = run_infer(&["complete", fused.to_str().unwrap(), "-m", bundle.to_str().unwrap(), "-o", bad.to_str().unwrap()]);
    assert!(!o.status.success() && stderr(&o).contains("scan folder") && stderr(&o).contains("0.05 m voxels"), "{}", stderr(&o));
    assert!(!bad.exists());
}
