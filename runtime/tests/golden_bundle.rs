//! The committed tiny bundle (`tests/golden/tiny`, made by `scripts/gen_golden_bundle.sh`):
//! the runtime reproduces burn's outputs on its input, and `sgnn-infer complete` runs it.

use std::path::PathBuf;

use sgnn_runtime::bundle::{Bundle, Golden, scene_input};
use sgnn_runtime::tsdf::read_tsdf;

use crate::support::{Scratch, assert_valid_gltf, run_infer, stderr, stdout};

fn golden_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/golden/tiny")
}

#[test]
fn runtime_reproduces_the_golden_outputs() {
    let dir = golden_dir();
    let bundle = Bundle::load(&dir.join("bundle")).expect("golden bundle");
    let expected: Golden =
        serde_json::from_str(&std::fs::read_to_string(dir.join("expected.json")).expect("expected.json")).expect("golden json");
    let volume = read_tsdf(&dir.join("input.tsdf")).expect("input").volume;
    let m = &bundle.manifest;
    let scene = scene_input(&volume, m.voxel_size_m, m.truncation_voxels, bundle.size_multiple()).expect("scene");
    let result = bundle.execute(scene.sites, scene.tsdf, scene.dims).expect("execute");
    let ours = Golden::of(&result, scene.dims, scene.origin);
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
}
