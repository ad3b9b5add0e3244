//! The same inputs through burn's forward pass and the portable runtime (the exported bundle:
//! layer plan over the runtime's kernels, dense stage through tract) agree per level.

use std::collections::BTreeMap;
use std::path::PathBuf;

use burn::tensor::{Device, Tensor};
use sgnn::data::CropSampler;
use sgnn::export::{export_bundle, load_trained};
use sgnn::model::Sgnn;
use sgnn::runtime::SplitMix64;
use sgnn::runtime::bundle::{Bundle, SceneInput};
use sgnn::runtime::sparse::KernelMapCache;
use sgnn::train::{TrainOptions, TrainingData, train};

use crate::training::{scene, tiny};

struct Scratch(PathBuf);

impl Drop for Scratch {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

fn values<const D: usize>(t: &Tensor<D>) -> Vec<f32> {
    t.clone().into_data().convert::<f32>().try_into_vec::<f32>().expect("f32")
}

fn max_diff(a: &[f32], b: &[f32]) -> f32 {
    assert_eq!(a.len(), b.len(), "lengths differ");
    a.iter().zip(b).map(|(x, y)| (x - y).abs()).fold(0.0, f32::max)
}

#[test]
fn runtime_matches_burn_on_every_level() {
    runtime_matches_burn(tiny(), "conformance");
}

#[test]
fn runtime_matches_burn_with_free_space_input() {
    let mut config = tiny();
    config.model.free_space_input = true;
    runtime_matches_burn(config, "conformance-free");
}

fn runtime_matches_burn(config: sgnn::train::TrainConfig, tag: &str) {
    let dir = Scratch(std::env::temp_dir().join(format!("sgnn-test-{}-{tag}", std::process::id())));
    let scene = scene(&dir.0);
    let data = TrainingData { train: vec![scene.clone()], val: vec![], sources: vec![] };
    let run = dir.0.join("run");
    train(&config, &data, &run, &TrainOptions::default(), &indicatif::ProgressBar::hidden()).expect("train");
    let (model, cfg, state, _) = load_trained(&run).expect("load trained");
    assert_eq!((cfg, state.step), (config.clone(), 8));
    let bundle_dir = dir.0.join("bundle");
    export_bundle(&model, &config, BTreeMap::new(), &[], &bundle_dir).expect("export");
    let bundle = Bundle::load(&bundle_dir).expect("load bundle");

    let sampler = CropSampler::new(vec![scene], config.crop.clone()).expect("sampler");
    let mut rng = SplitMix64::new(99);
    let mut levels_compared = 0;
    for _ in 0..3 {
        let batch = sampler.sample(1, &mut rng);
        let dev = Device::flex();
        let input = Sgnn::input(batch.input_coords.clone(), batch.input_sdf.clone(), &batch.free_space, &dev).expect("input");
        let maps = KernelMapCache::new();
        let run_all = vec![true; config.model.levels + 1];
        let ours = model.forward(&input, 1, batch.dims, &run_all, &maps).expect("burn forward");
        let scene = SceneInput {
            origin: [0; 3],
            dims: batch.dims,
            sites: batch.input_coords.clone(),
            tsdf: batch.input_sdf.clone(),
            free_space: batch.free_space[0].clone(),
            keep: None,
        };
        if bundle.uses_free_space() {
            // The channels reach the dense stage: without them its prediction changes.
            let mut blind = scene.clone();
            blind.free_space.data.iter_mut().for_each(|v| *v = 0.0);
            let b = bundle.execute(blind).expect("runtime");
            let rt = bundle.execute(scene.clone()).expect("runtime");
            assert!(max_diff(&b.dense_occ, &rt.dense_occ) > 1e-3, "the free-space channels change nothing");
        }
        let rt = bundle.execute(scene).expect("runtime");
        let d_occ = max_diff(&values(&ours.dense.occ), &rt.dense_occ);
        let d_sdf = max_diff(&values(&ours.dense.sdf), &rt.dense_sdf);
        assert!(d_occ <= 1e-4 && d_sdf <= 1e-4, "dense stage: occupancy |Δ| {d_occ}, distance |Δ| {d_sdf}");
        eprintln!("dense: occupancy |Δ| {d_occ:.2e}, distance |Δ| {d_sdf:.2e}; stages {:?}", rt.stages);
        assert_eq!(ours.levels.len(), rt.levels.len(), "levels that ran");
        for (a, b) in ours.levels.iter().zip(&rt.levels) {
            assert_eq!(a.set.coords(), b.set.coords(), "level {} candidate sites", b.level);
            let (o, s) = (max_diff(&values(&a.occ), &b.occ), max_diff(&values(&a.sdf), &b.sdf));
            assert!(o <= 1e-4 && s <= 1e-4, "level {}: occupancy |Δ| {o}, distance |Δ| {s}", b.level);
            eprintln!("level {}: {} sites, occupancy |Δ| {o:.2e}, distance |Δ| {s:.2e}", b.level, b.set.len());
            levels_compared += 1;
        }
        match (&ours.surface, &rt.surface) {
            (Some((sa, va)), Some((sb, vb))) => {
                assert_eq!(sa.coords(), sb.coords());
                let d = max_diff(&values(va), vb);
                assert!(d <= 1e-4, "surface |Δ| {d}");
                eprintln!("surface: {} sites, |Δ| {d:.2e}", sb.len());
            }
            (None, None) => {}
            _ => panic!("the surface stage ran in one implementation only"),
        }
    }
    assert!(levels_compared > 0, "no sparse level ran in any crop");
}

#[test]
fn damaged_bundles_are_rejected_with_the_file_named() {
    let dir = Scratch(std::env::temp_dir().join(format!("sgnn-test-{}-badbundle", std::process::id())));
    let config = tiny();
    let model = config.model.init(1, &Device::flex());
    let good = dir.0.join("good");
    export_bundle(&model, &config, BTreeMap::new(), &[], &good).expect("export");
    Bundle::load(&good).expect("a fresh export loads");
    let copy = |name: &str| {
        let d = dir.0.join(name);
        std::fs::create_dir_all(&d).expect("dir");
        for f in ["manifest.json", "dense.onnx", "sparse.safetensors"] {
            std::fs::copy(good.join(f), d.join(f)).expect("copy");
        }
        d
    };
    let expect_err = |d: &std::path::Path, file: &str, what: &str| {
        let e = Bundle::load(d).expect_err("damaged bundle loads").to_string();
        assert!(e.contains(file) && e.contains(what), "{e}");
    };
    // A flipped byte in the weights.
    let d = copy("flipped");
    let mut w = std::fs::read(d.join("sparse.safetensors")).expect("read");
    let n = w.len() - 3;
    w[n] ^= 0x40;
    std::fs::write(d.join("sparse.safetensors"), w).expect("write");
    expect_err(&d, "sparse.safetensors", "checksum");
    // Truncated ONNX.
    let d = copy("truncated");
    let o = std::fs::read(d.join("dense.onnx")).expect("read");
    std::fs::write(d.join("dense.onnx"), &o[..o.len() / 2]).expect("write");
    expect_err(&d, "dense.onnx", "bytes");
    // A future version, and a plan that reads an unknown tensor.
    let d = copy("version");
    let m = std::fs::read_to_string(d.join("manifest.json")).expect("read");
    std::fs::write(d.join("manifest.json"), m.replace("\"version\": 1", "\"version\": 7")).expect("write");
    expect_err(&d, "manifest.json", "version 7");
    let d = copy("plan");
    std::fs::write(d.join("manifest.json"), m.replacen("level1.occ.weight", "level1.occ.wieght", 1)).expect("write");
    expect_err(&d, "manifest.json", "missing");
    let d = copy("missing");
    std::fs::remove_file(d.join("dense.onnx")).expect("rm");
    expect_err(&d, "dense.onnx", "");
    // Files are plain names the format defines: never a path, a device or a symlink.
    for (tag, name) in [("devzero", "/dev/zero"), ("dotdot", "../good/dense.onnx"), ("other", "model.bin")] {
        let d = copy(tag);
        std::fs::write(d.join("manifest.json"), m.replacen("\"dense.onnx\"", &format!("{name:?}"), 1)).expect("write");
        expect_err(&d, "manifest.json", "a bundle holds only dense.onnx and sparse.safetensors");
    }
    let d = copy("twice");
    std::fs::write(d.join("manifest.json"), m.replacen("\"sparse.safetensors\"", "\"dense.onnx\"", 1)).expect("write");
    expect_err(&d, "manifest.json", "appears twice");
    #[cfg(unix)]
    {
        let d = copy("symlink");
        std::fs::remove_file(d.join("dense.onnx")).expect("rm");
        std::os::unix::fs::symlink(good.join("dense.onnx"), d.join("dense.onnx")).expect("symlink");
        expect_err(&d, "dense.onnx", "not a regular file");
    }
    // Plans that load are plans that run: the compiler refuses inconsistent ones.
    let plan_case = |tag: &str, edit: &dyn Fn(&mut Vec<serde_json::Value>), what: &str| {
        let d = copy(tag);
        let mut v: serde_json::Value = serde_json::from_str(&m).expect("manifest json");
        edit(v["plan"].as_array_mut().expect("plan"));
        std::fs::write(d.join("manifest.json"), serde_json::to_string(&v).expect("json")).expect("write");
        expect_err(&d, "manifest.json", what);
    };
    let first = |plan: &mut Vec<serde_json::Value>, op: &str| plan.iter().position(|o| o["op"] == op).expect("op in plan");
    plan_case(
        "stride0",
        &|p| {
            let i = first(p, "to_dense");
            p[i]["stride"] = 0.into();
        },
        "stride 0",
    );
    plan_case(
        "emptycat",
        &|p| {
            let i = first(p, "concat");
            p[i]["inputs"] = serde_json::json!([]);
        },
        "a concatenation of nothing",
    );
    plan_case(
        "addsets",
        &|p| {
            // The last residual add (a coarse scale) reads the first convolution (stride 1).
            let i = p.iter().rposition(|o| o["op"] == "add").expect("an add");
            let j = first(p, "conv");
            p[i]["b"] = p[j]["output"].clone();
        },
        "site sets",
    );
    plan_case(
        "expand1",
        &|p| {
            let i = first(p, "surface_output");
            let sdf = p[i]["sdf"].clone();
            p.push(serde_json::json!({ "op": "expand", "input": sdf, "output": "r9999.expand" }));
        },
        "stride 1",
    );
    plan_case(
        "input2",
        &|p| {
            let i = first(p, "input");
            let o = p[i].clone();
            p.insert(i + 1, o);
        },
        "a second input",
    );
    // An absurd level count is refused before anything is sized by it.
    let d = copy("levels");
    let levels = m.lines().find(|l| l.trim_start().starts_with("\"levels\"")).expect("levels line").to_string();
    std::fs::write(d.join("manifest.json"), m.replacen(&levels, "  \"levels\": 1000000000000,", 1)).expect("write");
    expect_err(&d, "manifest.json", "levels 1000000000000");
}
