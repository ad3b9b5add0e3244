//! The whole network of a bundle on one scene through the runtime, timed per stage; the peer is
//! `scripts/sparse_plan_torch.py`, the same plan in PyTorch (gather → mm → index_add_) on the
//! same input sites. Driven by `scripts/bench_sparse_stages.sh`.
//!
//! `cargo bench -p sgnn-runtime --bench sparse_stages -- BUNDLE SCENE.tsdf OUT_DIR`
//!
//! Writes the network input (`input_sites.i32` `[N, 3]` local x y z, `input_tsdf.f32`,
//! `input.json` with the grid) and the runtime's outputs (`level{h}_coords.i32`, `level{h}_occ.f32`,
//! `level{h}_sdf.f32`, `surface_coords.i32`, `surface_sdf.f32`; little-endian) for the peer to
//! compare with, and prints one JSON line: threads, median seconds per stage over `REPS` runs
//! (default 3, after one warm-up), kernel maps, sites per level. Threads: `RAYON_NUM_THREADS`.

use std::path::Path;
use std::process::ExitCode;
use std::time::Instant;

use sgnn_runtime::bundle::Bundle;
use sgnn_runtime::sparse::Coord;
use sgnn_runtime::tsdf::read_tsdf;

fn write<T: Copy>(path: &Path, data: &[T], bytes: impl Fn(T) -> [u8; 4]) -> Result<(), String> {
    let out: Vec<u8> = data.iter().flat_map(|&v| bytes(v)).collect();
    std::fs::write(path, out).map_err(|e| format!("{}: {e}", path.display()))
}

fn coords(c: &[Coord]) -> Vec<i32> {
    c.iter().flat_map(|c| [c.x, c.y, c.z]).collect()
}

fn run() -> Result<(), String> {
    let args: Vec<String> = std::env::args().skip(1).filter(|a| !a.starts_with("--")).collect();
    let [bundle, scene, out] = &args[..] else {
        return Err("usage: sparse_stages BUNDLE SCENE.tsdf OUT_DIR".into());
    };
    let bundle = Bundle::load(Path::new(bundle)).map_err(|e| format!("{bundle}: {e}"))?;
    let volume = read_tsdf(Path::new(scene)).map_err(|e| format!("{scene}: {e}"))?.volume;
    let out = Path::new(out);
    std::fs::create_dir_all(out).map_err(|e| format!("{}: {e}", out.display()))?;
    let input = bundle.scene_input(&volume).map_err(|e| e.to_string())?;
    let i32le = |v: i32| v.to_le_bytes();
    let f32le = |v: f32| v.to_le_bytes();
    write(&out.join("input_sites.i32"), &coords(&input.sites), i32le)?;
    write(&out.join("input_tsdf.f32"), &input.tsdf, f32le)?;
    let meta = format!("{{\"dims\":[{},{},{}],\"sites\":{}}}", input.dims[0], input.dims[1], input.dims[2], input.sites.len());
    std::fs::write(out.join("input.json"), meta).map_err(|e| e.to_string())?;
    let reps: usize = std::env::var("REPS").ok().and_then(|v| v.parse().ok()).unwrap_or(3).max(1);
    let mut runs = Vec::new();
    let mut total = Vec::new();
    for i in 0..=reps {
        let t = Instant::now();
        let r = bundle.execute(input.clone()).map_err(|e| e.to_string())?;
        if i > 0 {
            total.push(t.elapsed().as_secs_f64());
        }
        runs.push(r);
    }
    let last = runs.pop().ok_or("no run")?;
    for l in &last.levels {
        write(&out.join(format!("level{}_coords.i32", l.level)), &coords(l.set.coords()), i32le)?;
        write(&out.join(format!("level{}_occ.f32", l.level)), &l.occ, f32le)?;
        write(&out.join(format!("level{}_sdf.f32", l.level)), &l.sdf, f32le)?;
    }
    if let Some((set, sdf)) = &last.surface {
        write(&out.join("surface_coords.i32"), &coords(set.coords()), i32le)?;
        write(&out.join("surface_sdf.f32"), sdf, f32le)?;
    }
    runs.push(last);
    let timed = &runs[1..];
    let median = |mut v: Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    let stages: Vec<String> = runs[0]
        .stages
        .iter()
        .enumerate()
        .map(|(k, (name, _))| {
            format!("{{\"stage\":\"{name}\",\"seconds\":{:.4}}}", median(timed.iter().map(|r| r.stages[k].1).collect()))
        })
        .collect();
    let levels: Vec<String> =
        runs[0].levels.iter().map(|l| format!("{{\"level\":{},\"sites\":{}}}", l.level, l.set.len())).collect();
    let k = &runs[0].kernel_maps;
    println!(
        "{{\"runtime\":\"sgnn-runtime\",\"threads\":{},\"input_sites\":{},\"dims\":[{},{},{}],\"total_seconds\":{:.4},\"stages\":[{}],\"kernel_maps\":{{\"built\":{},\"reused\":{},\"build_seconds\":{:.4}}},\"levels\":[{}],\"surface_sites\":{},\"reps\":{reps}}}",
        rayon::current_num_threads(),
        input.sites.len(),
        input.dims[0],
        input.dims[1],
        input.dims[2],
        median(total),
        stages.join(","),
        k.builds,
        k.hits,
        k.build_seconds,
        levels.join(","),
        runs[0].surface.as_ref().map_or(0, |(s, _)| s.len()),
    );
    Ok(())
}

fn main() -> ExitCode {
    match run() {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("sparse_stages: {e}");
            ExitCode::FAILURE
        }
    }
}
