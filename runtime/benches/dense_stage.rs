//! The dense coarse stage of a bundle through tract (what `sgnn-infer` runs), timed per grid
//! size; the peer run on the same ONNX and inputs is `scripts/bench_dense_stage.py`
//! (onnxruntime). Driven by `scripts/bench_dense_stage.sh`.
//!
//! `cargo bench -p sgnn-runtime --bench dense_stage -- BUNDLE OUT_DIR [X,Y,Z ...]`
//!
//! For every grid it writes `OUT_DIR/input_X_Y_Z.f32` (the input, little-endian f32, a fixed
//! seed), `OUT_DIR/tract_X_Y_Z_<output>.f32` (tract's outputs, for the peer to compare with) and
//! one JSON line per thread count (1 and 2: tract's matrix products run on the calling rayon pool)
//! on standard output: grid, channels, plan-optimisation seconds, median and minimum milliseconds
//! per run.

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

use sgnn_runtime::SplitMix64;
use sgnn_runtime::bundle::Bundle;

fn write_f32(path: &Path, data: &[f32]) -> std::io::Result<()> {
    let bytes: Vec<u8> = data.iter().flat_map(|v| v.to_le_bytes()).collect();
    std::fs::write(path, bytes)
}

/// `dense_stage MODEL.onnx C X,Y,Z`: one ONNX graph with a `[1, C, X, Y, Z]` input (e.g. a single
/// layer of the dense stage, from `scripts/tract_layer_repro.py`), timed the same way.
fn run_onnx(path: &str, c: &str, grid: &str) -> Result<(), String> {
    let bytes = std::fs::read(path).map_err(|e| format!("{path}: {e}"))?;
    let stage = sgnn_runtime::bundle::DenseStage::parse(&bytes)?;
    let c: usize = c.parse().map_err(|_| format!("channels {c:?}"))?;
    let g: Vec<usize> = grid.split(',').filter_map(|t| t.parse().ok()).collect();
    let [x, y, z] = g[..] else { return Err(format!("grid {grid:?}: expected X,Y,Z")) };
    let shape = [1, c, x, y, z];
    let n: usize = shape.iter().product();
    let mut rng = SplitMix64::new(7);
    let data: Vec<f32> = (0..n).map(|_| (rng.normal() as f32).max(0.0)).collect();
    let t = Instant::now();
    stage.run(shape, data.clone())?;
    let first = t.elapsed().as_secs_f64();
    let reps: usize = std::env::var("REPS").ok().and_then(|v| v.parse().ok()).unwrap_or(7);
    let mut ms: Vec<f64> = (0..reps)
        .map(|_| {
            let t = Instant::now();
            stage.run(shape, data.clone()).map(|_| t.elapsed().as_secs_f64() * 1e3)
        })
        .collect::<Result<_, _>>()?;
    ms.sort_by(f64::total_cmp);
    println!(
        "{{\"runtime\":\"tract\",\"model\":{path:?},\"first_run_s\":{first:.4},\"median_ms\":{:.3},\"min_ms\":{:.3}}}",
        ms[ms.len() / 2],
        ms[0]
    );
    Ok(())
}

fn run() -> Result<(), String> {
    // `cargo bench` appends `--bench`; every other argument is ours.
    let args: Vec<String> = std::env::args().skip(1).filter(|a| !a.starts_with("--")).collect();
    if let [model, c, grid] = &args[..]
        && model.ends_with(".onnx")
    {
        return run_onnx(model, c, grid);
    }
    let [bundle, out, grids @ ..] = &args[..] else {
        return Err("usage: dense_stage BUNDLE OUT_DIR [X,Y,Z ...]".into());
    };
    let bundle = Bundle::load(Path::new(bundle)).map_err(|e| format!("{bundle}: {e}"))?;
    let out = PathBuf::from(out);
    std::fs::create_dir_all(&out).map_err(|e| format!("{}: {e}", out.display()))?;
    let reps: usize = std::env::var("REPS").ok().and_then(|v| v.parse().ok()).unwrap_or(10);
    let interface = &bundle.manifest.dense;
    let c = interface.input_channels;
    let grids: Vec<[usize; 3]> = if grids.is_empty() {
        vec![[8, 8, 16], [28, 12, 8], [32, 32, 64]]
    } else {
        grids
            .iter()
            .map(|g| {
                let v: Vec<usize> = g.split(',').filter_map(|t| t.parse().ok()).collect();
                match v[..] {
                    [x, y, z] if [x, y, z].iter().all(|&d| d > 0 && d % interface.size_multiple == 0) => Ok([x, y, z]),
                    _ => Err(format!("grid {g:?}: expected X,Y,Z, multiples of {}", interface.size_multiple)),
                }
            })
            .collect::<Result<_, _>>()?
    };
    for g in grids {
        let shape = [1, c, g[0], g[1], g[2]];
        let n: usize = shape.iter().product();
        let mut rng = SplitMix64::new(7);
        // Encoder features are ReLU outputs: non-negative, about half zero.
        let x: Vec<f32> = (0..n).map(|_| (rng.normal() as f32).max(0.0)).collect();
        let tag = format!("{}_{}_{}", g[0], g[1], g[2]);
        write_f32(&out.join(format!("input_{tag}.f32")), &x).map_err(|e| e.to_string())?;
        let t = Instant::now();
        let first = bundle.dense.run(shape, x.clone())?;
        let first_seconds = t.elapsed().as_secs_f64();
        for (name, (_, values)) in interface.outputs.iter().zip(&first) {
            write_f32(&out.join(format!("tract_{tag}_{name}.f32")), values).map_err(|e| e.to_string())?;
        }
        // tract's matrix products run on the calling rayon pool: timed on 1 and on 2 threads.
        for threads in [1, 2] {
            let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().map_err(|e| e.to_string())?;
            let mut ms: Vec<f64> = pool.install(|| {
                (0..reps)
                    .map(|_| {
                        let t = Instant::now();
                        bundle.dense.run(shape, x.clone()).map(|_| t.elapsed().as_secs_f64() * 1e3)
                    })
                    .collect::<Result<_, _>>()
            })?;
            ms.sort_by(f64::total_cmp);
            println!(
                "{{\"runtime\":\"tract\",\"threads\":{threads},\"grid\":[{},{},{}],\"channels\":{c},\"first_run_s\":{first_seconds:.4},\"median_ms\":{:.3},\"min_ms\":{:.3},\"reps\":{reps}}}",
                g[0],
                g[1],
                g[2],
                ms[ms.len() / 2],
                ms[0]
            );
        }
    }
    Ok(())
}

fn main() -> ExitCode {
    match run() {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("dense_stage: {e}");
            ExitCode::FAILURE
        }
    }
}
