//! Sparse convolution benchmark (criterion): kernel-map build, forward and forward+backward of
//! a 3×3×3 submanifold convolution on a real fused room, at 1 and 2 threads, for C = 16…64, next
//! to this machine's sgemm rate for the same GEMM crate.
//!
//! The voxel set is the SG-NN input of the 7-Scenes kitchen (fused voxels with |sdf| < 3 voxels,
//! 2 cm), found in `$SGNN_DATA`, `../shared/data` or `/work/shared/data`; without it, the
//! built-in demo room. `SGNN_BENCH_COORDS=FILE.npy` also writes the coordinates (int32 [N, 3],
//! x y z) so that peers can run on the same set (`scripts/bench_sparse_conv.sh`).
//!
//! Run: `cargo bench -p sgnn-runtime --bench sparse_conv`; effective GFLOP/s are printed as the
//! throughput (`elem/s` = FLOP/s counted as 2·pairs·C_in·C_out per pass; forward+backward counts
//! three passes).

use std::hint::black_box;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use criterion::{Criterion, Throughput};
use sgnn_runtime::SplitMix64;
use sgnn_runtime::fusion::{FusionParams, Integrator, TsdfVolume, VoxelValue, fuse_scan};
use sgnn_runtime::geometry::UpAlignment;
use sgnn_runtime::scan::{FrameSelection, Scan, ScanOptions};
use sgnn_runtime::scene::{demo_camera, demo_room, demo_trajectory};
use sgnn_runtime::sparse::{ConvWeights, Coord, CoordSet, KernelMap, conv_backward, conv_forward, sort_for_locality};

fn kitchen() -> Option<PathBuf> {
    let mut dirs: Vec<PathBuf> = std::env::var_os("SGNN_DATA").map(PathBuf::from).into_iter().collect();
    dirs.push(Path::new(env!("CARGO_MANIFEST_DIR")).join("../../shared/data"));
    dirs.push(PathBuf::from("/work/shared/data"));
    dirs.into_iter().map(|d| d.join("7scenes-redkitchen")).find(|d| d.join("depth").is_dir())
}

/// The voxels SG-NN feeds its first layer: fused, |sdf| < 3 voxels.
fn input_set(volume: &TsdfVolume) -> CoordSet {
    let mut coords: Vec<Coord> = volume
        .observed_voxels()
        .into_iter()
        .filter(|&v| matches!(volume.get(v), VoxelValue::Fused { sdf, .. } if sdf.abs() < 3.0))
        .map(|v| Coord::new(0, v[0], v[1], v[2]))
        .collect();
    sort_for_locality(&mut coords);
    CoordSet::new(coords, 1).expect("fused voxels are unique")
}

fn voxel_set() -> (CoordSet, String) {
    let params = FusionParams::default();
    if let Some(dir) = kitchen() {
        let scan = Scan::open(&dir, &ScanOptions::default()).expect("kitchen");
        let up = sgnn_runtime::scan::read_gravity(&dir.join("gravity-direction.txt")).expect("gravity");
        let (volume, _) = fuse_scan(&scan, &FrameSelection::All, params, up, &indicatif::ProgressBar::hidden()).expect("fuse");
        return (input_set(&volume), "7-Scenes kitchen, 500 frames, 2 cm, |sdf| < 3".into());
    }
    let (scene, k) = (demo_room(), demo_camera());
    let mut fusion = Integrator::new(params, UpAlignment::NONE).expect("params");
    for p in demo_trajectory(120) {
        fusion.integrate(&scene.render_depth(&k, &p, 8.0), &k, &p);
    }
    (input_set(fusion.volume()), "built-in demo room, 120 frames, 2 cm, |sdf| < 3".into())
}

/// Writes int32 [N, 3] coordinates as a NumPy `.npy` file.
fn write_npy(path: &Path, set: &CoordSet) {
    let header = format!("{{'descr': '<i4', 'fortran_order': False, 'shape': ({}, 3), }}", set.len());
    let mut h = header.into_bytes();
    while (10 + h.len() + 1) % 64 != 0 {
        h.push(b' ');
    }
    h.push(b'\n');
    let mut out = b"\x93NUMPY\x01\x00".to_vec();
    out.extend_from_slice(&(h.len() as u16).to_le_bytes());
    out.extend_from_slice(&h);
    for c in set.coords() {
        for v in c.xyz() {
            out.extend_from_slice(&v.to_le_bytes());
        }
    }
    std::fs::write(path, out).expect("write npy");
}

fn random(rng: &mut SplitMix64, n: usize) -> Vec<f32> {
    (0..n).map(|_| (rng.unit_f64() * 2.0 - 1.0) as f32).collect()
}

fn pool(threads: usize) -> rayon::ThreadPool {
    rayon::ThreadPoolBuilder::new().num_threads(threads).build().expect("thread pool")
}

/// `c = a·b` for row-major `m×k` and `k×n` through `matrixmultiply` (what the kernels use).
fn sgemm(m: usize, k: usize, n: usize, a: &[f32], b: &[f32], c: &mut [f32]) {
    // SAFETY: the slices hold m×k, k×n and m×n elements, row-major and contiguous.
    unsafe {
        matrixmultiply::sgemm(
            m,
            k,
            n,
            1.0,
            a.as_ptr(),
            k as isize,
            1,
            b.as_ptr(),
            n as isize,
            1,
            0.0,
            c.as_mut_ptr(),
            n as isize,
            1,
        );
    }
}

fn main() {
    let mut criterion = Criterion::default()
        .sample_size(10)
        .warm_up_time(Duration::from_secs(1))
        .measurement_time(Duration::from_secs(6))
        .configure_from_args();
    let (set, source) = voxel_set();
    if let Some(p) = std::env::var_os("SGNN_BENCH_COORDS") {
        write_npy(Path::new(&p), &set);
    }
    let t = Instant::now();
    let map = KernelMap::submanifold(&set, 3).expect("map");
    let build_1 = t.elapsed();
    eprintln!(
        "voxel set: {source}: N = {}, pairs = {} ({:.1} per voxel), map build {:.0} ms",
        set.len(),
        map.pairs(),
        map.pairs() as f64 / set.len() as f64,
        build_1.as_secs_f64() * 1e3
    );

    let mut group = criterion.benchmark_group("kernel_map");
    group.throughput(Throughput::Elements(set.len() as u64));
    for threads in [1, 2] {
        let p = pool(threads);
        group
            .bench_function(format!("build/t{threads}"), |b| b.iter(|| p.install(|| black_box(KernelMap::submanifold(&set, 3)))));
    }
    group.finish();

    let mut rng = SplitMix64::new(1);
    for threads in [1, 2] {
        let p = pool(threads);
        let mut group = criterion.benchmark_group(format!("subm3_t{threads}"));
        for c in [16usize, 32, 48, 64] {
            let mut w = ConvWeights::zeros(27, c, c, false);
            w.w = random(&mut rng, 27 * c * c);
            let x = random(&mut rng, set.len() * c);
            let dy = random(&mut rng, set.len() * c);
            let flops = 2 * map.pairs() as u64 * (c * c) as u64;
            group.throughput(Throughput::Elements(flops));
            group.bench_function(format!("fwd/c{c}"), |b| {
                b.iter(|| p.install(|| black_box(conv_forward(&x, &map, &w, false).expect("fwd"))))
            });
            group.throughput(Throughput::Elements(3 * flops));
            group.bench_function(format!("fwd_bwd/c{c}"), |b| {
                b.iter(|| {
                    p.install(|| {
                        let y = conv_forward(&x, &map, &w, false).expect("fwd");
                        black_box((y, conv_backward(&x, &dy, &map, &w, true).expect("bwd")))
                    })
                })
            });
        }
        group.finish();
    }

    // This machine's sgemm rate with the same crate: a large square product, and the skinny
    // [100000 × C]·[C × C] the convolution is made of (one call, and in the kernels' 128-row chunks).
    let mut group = criterion.benchmark_group("sgemm");
    let n = 1024;
    let (a, b) = (random(&mut rng, n * n), random(&mut rng, n * n));
    let mut cbuf = vec![0.0f32; n * n];
    group.throughput(Throughput::Elements(2 * (n * n * n) as u64));
    group.bench_function("square1024", |bch| bch.iter(|| sgemm(n, n, n, &a, &b, &mut cbuf)));
    for c in [16usize, 32, 48, 64] {
        let m = 100_000;
        let (a, b) = (random(&mut rng, m * c), random(&mut rng, c * c));
        let mut out = vec![0.0f32; m * c];
        group.throughput(Throughput::Elements(2 * (m * c * c) as u64));
        group.bench_function(format!("skinny/c{c}"), |bch| bch.iter(|| sgemm(m, c, c, &a, &b, &mut out)));
        group.bench_function(format!("skinny_chunked128/c{c}"), |bch| {
            bch.iter(|| {
                for (ac, oc) in a.chunks(128 * c).zip(out.chunks_mut(128 * c)) {
                    sgemm(ac.len() / c, c, c, ac, &b, oc);
                }
            })
        });
    }
    group.finish();
    criterion.final_summary();
    let info = serde_json::json!({ "source": source, "voxels": set.len(), "pairs": map.pairs(), "map_build_ms_first": build_1.as_secs_f64() * 1e3 });
    let dir = std::env::var_os("CARGO_TARGET_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| Path::new(env!("CARGO_MANIFEST_DIR")).join("../target"));
    let _ = std::fs::create_dir_all(dir.join("criterion"));
    let _ = std::fs::write(dir.join("criterion/sparse_conv_set.json"), format!("{info:#}\n"));
}
