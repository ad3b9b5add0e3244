//! The exported dense stage through three runtimes — burn's forward pass, tract (the portable
//! runtime's) and onnxruntime (the `ort` crate, library from the PyPI wheel) — and the ONNX
//! file through `onnx.checker` (full check).
//!
//! `scripts/test.sh` installs `onnxruntime==1.31.1` and `onnx` into `.venv-onnx` and sets
//! `ORT_DYLIB_PATH`, `SGNN_ONNX_PYTHON` and `SGNN_REQUIRE_ONNX=1`; without them (a plain
//! `cargo test`) these tests say so and pass.

use std::path::PathBuf;
use std::sync::OnceLock;

use burn::tensor::{Device, Tensor, TensorData};
use sgnn::export::{DENSE_INPUT, DENSE_OUTPUTS, dense_onnx};
use sgnn::runtime::SplitMix64;
use sgnn::runtime::bundle::DenseStage;
use sgnn::train::{TrainOptions, TrainingData, train};

use crate::training::{scene, tiny};

struct Scratch(PathBuf);

impl Drop for Scratch {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

fn required() -> bool {
    std::env::var("SGNN_REQUIRE_ONNX").is_ok_and(|v| v == "1")
}

fn ort_env() -> Option<&'static ort::environment::Environment> {
    static ENV: OnceLock<Option<ort::environment::Environment>> = OnceLock::new();
    ENV.get_or_init(|| {
        let path = std::env::var("ORT_DYLIB_PATH").ok()?;
        let env = ort::init_from(&path).ok()?.with_name("sgnn-tests").build();
        match env {
            Ok(e) => Some(e),
            Err(e) => panic!("onnxruntime from {path}: {e}"),
        }
    })
    .as_ref()
}

fn max_diff(a: &[f32], b: &[f32]) -> f32 {
    assert_eq!(a.len(), b.len());
    a.iter().zip(b).map(|(x, y)| (x - y).abs()).fold(0.0, f32::max)
}

#[test]
fn dense_stage_agrees_in_burn_tract_and_onnxruntime() {
    let dir = Scratch(std::env::temp_dir().join(format!("sgnn-test-{}-onnx", std::process::id())));
    let config = tiny();
    let data = TrainingData { train: vec![scene(&dir.0)], val: vec![], sources: vec![] };
    let run = dir.0.join("run");
    train(&config, &data, &run, &TrainOptions::default(), &indicatif::ProgressBar::hidden()).expect("train");
    let (model, _, _, _) = sgnn::export::load_trained(&run).expect("load");
    let c_in = *config.model.encoder_widths().last().expect("widths");
    let onnx = dense_onnx(model.dense_unet(), c_in, config.model.dense.c_out);
    let path = dir.0.join("dense.onnx");
    std::fs::write(&path, &onnx).expect("write onnx");

    // onnx.checker, full check.
    match std::env::var("SGNN_ONNX_PYTHON") {
        Ok(py) => {
            let code = "import onnx, sys; m = onnx.load(sys.argv[1]); onnx.checker.check_model(m, full_check=True); print(m.opset_import[0].version)";
            let o = std::process::Command::new(&py).args(["-c", code, path.to_str().unwrap()]).output().expect("run python");
            assert!(o.status.success(), "onnx.checker rejects dense.onnx: {}", String::from_utf8_lossy(&o.stderr));
            assert_eq!(String::from_utf8_lossy(&o.stdout).trim(), "17");
        }
        Err(_) if required() => panic!("SGNN_ONNX_PYTHON is not set"),
        Err(_) => eprintln!("skipped onnx.checker: SGNN_ONNX_PYTHON is not set (scripts/test.sh sets it)"),
    }

    let mut rng = SplitMix64::new(17);
    for dims in [[4usize, 4, 8], [8, 4, 4]] {
        let shape = [1, c_in, dims[0], dims[1], dims[2]];
        let n: usize = shape.iter().product();
        let x: Vec<f32> = (0..n).map(|_| (rng.normal() as f32).max(0.0)).collect();
        // burn (inference mode: running statistics).
        let dev = Device::flex();
        let out = model.dense_unet().forward(Tensor::<5>::from_data(TensorData::new(x.clone(), shape), &dev));
        let v = |t: Tensor<5>| t.into_data().convert::<f32>().try_into_vec::<f32>().expect("f32");
        let burn = [v(out.occ), v(out.sdf), v(out.features)];
        // tract.
        let stage = DenseStage::parse(&onnx).expect("tract parses the export");
        let tract: Vec<Vec<f32>> = stage.run(shape, x.clone()).expect("tract runs").into_iter().map(|(_, d)| d).collect();
        for (i, name) in DENSE_OUTPUTS.iter().enumerate() {
            let d = max_diff(&burn[i], &tract[i]);
            assert!(d <= 1e-4, "{name} at {dims:?}: burn vs tract |Δ| {d}");
        }
        // onnxruntime.
        let Some(env) = ort_env() else {
            assert!(!required(), "ORT_DYLIB_PATH is not set");
            eprintln!("skipped onnxruntime: ORT_DYLIB_PATH is not set (scripts/test.sh sets it)");
            continue;
        };
        let mut session =
            ort::session::Session::builder(env).expect("builder").commit_from_memory(&onnx).expect("ORT loads the export");
        let input = ort::value::Tensor::from_array((shape.to_vec(), x.clone())).expect("tensor");
        let outputs = session.run(ort::inputs![DENSE_INPUT => input]).expect("ORT runs");
        for (i, name) in DENSE_OUTPUTS.iter().enumerate() {
            let (_, values) = outputs[*name].try_extract_tensor::<f32>().expect("f32 output");
            let (db, dt) = (max_diff(&burn[i], values), max_diff(&tract[i], values));
            assert!(db <= 1e-4 && dt <= 1e-4, "{name} at {dims:?}: onnxruntime vs burn |Δ| {db}, vs tract {dt}");
            eprintln!("{name} {dims:?}: burn–tract {:.1e}, burn–ORT {db:.1e}, tract–ORT {dt:.1e}", max_diff(&burn[i], &tract[i]));
        }
    }
}
