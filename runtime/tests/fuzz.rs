//! Mutation fuzzing of every reader, on stable Rust: seeds from real files (the shipped model,
//! a rendered scan in two layouts, a fused `.tsdf`, meshes), mutated by a seeded driver (bit
//! flips, interesting integers, deleted / duplicated / inserted ranges, truncation, and number
//! tokens swapped for extremes in text formats). A reader must return `Ok` or an error for every
//! input: a panic, an abort, a hang or an allocation beyond the address-space cap fails the test.
//!
//! The driver runs in a child process (this test binary again, one ignored test) under a 3 GiB
//! address-space cap, so an allocation that the process could not survive is caught as a crash
//! instead of taking the machine. `SGNN_FUZZ_SECONDS` sets the time per target (default 4 s: a
//! bounded run inside the test command); `scripts/fuzz.sh` runs long campaigns and writes the
//! report. Inputs that panic are saved under `SGNN_FUZZ_CRASHES` (default the system temp dir).

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use sgnn_runtime::SplitMix64;
use sgnn_runtime::bundle::{DenseStage, Manifest, Program, Weights};
use sgnn_runtime::fusion::{FusionParams, fuse_scan};
use sgnn_runtime::geometry::UpAlignment;
use sgnn_runtime::mesh::{TriMesh, encode_ply};
use sgnn_runtime::scan::{
    ColorImage, DepthEncoding, DepthImage, FrameSelection, Scan, ScanLayout, ScanOptions, ScanWriter, read_camera_matrix,
};
use sgnn_runtime::scene::MeshScene;
use sgnn_runtime::tsdf::{decode_tsdf, encode_tsdf};

use crate::readers::{demo_frames, write_fixture};
use crate::support::root;

/// Byte mutations of a seed.
struct Mutator {
    rng: SplitMix64,
}

const INTERESTING: [u64; 12] =
    [0, 1, 0x7F, 0x80, 0xFF, 0x7FFF, 0xFFFF, 0x7FFF_FFFF, 0x8000_0000, 0xFFFF_FFFF, 0x7FFF_FFFF_FFFF_FFFF, u64::MAX];
const EXTREMES: [&str; 14] = [
    "0",
    "-0",
    "1e308",
    "-1e308",
    "1e-320",
    "nan",
    "inf",
    "-inf",
    "4294967296",
    "18446744073709551616",
    "-1",
    "99999999999999999999999",
    "2147483647",
    "",
];

impl Mutator {
    fn below(&mut self, n: usize) -> usize {
        if n == 0 { 0 } else { self.rng.below(n) }
    }

    fn mutate(&mut self, seed: &[u8], text: bool) -> Vec<u8> {
        let mut v = seed.to_vec();
        let rounds = 1 + self.below(4);
        for _ in 0..rounds {
            let n = v.len();
            match self.below(if text { 9 } else { 8 }) {
                0 if n > 0 => {
                    let i = self.below(n);
                    v[i] ^= 1 << self.below(8);
                }
                1 if n > 0 => {
                    let i = self.below(n);
                    v[i] = INTERESTING[self.below(5)] as u8;
                }
                2 if n >= 8 => {
                    let width = [2, 4, 8][self.below(3)];
                    let i = self.below(n - width + 1);
                    let x = INTERESTING[self.below(INTERESTING.len())];
                    let bytes = if self.below(2) == 0 { x.to_le_bytes() } else { x.to_be_bytes() };
                    v[i..i + width].copy_from_slice(&bytes[8 - width..]);
                }
                3 if n > 0 => {
                    let i = self.below(n);
                    let len = 1 + self.below((n - i).min(64));
                    v.drain(i..i + len);
                }
                4 if n > 0 => {
                    let i = self.below(n);
                    let len = 1 + self.below((n - i).min(64));
                    let copy: Vec<u8> = v[i..i + len].to_vec();
                    let at = self.below(n + 1);
                    v.splice(at..at, copy);
                }
                5 => {
                    let at = self.below(n + 1);
                    let len = 1 + self.below(16);
                    let bytes: Vec<u8> = (0..len).map(|_| self.below(256) as u8).collect();
                    v.splice(at..at, bytes);
                }
                6 if n > 0 => v.truncate(self.below(n)),
                7 if n > 0 => {
                    // A byte repeated over a range (long runs of one value).
                    let i = self.below(n);
                    let len = 1 + self.below((n - i).min(256));
                    let b = INTERESTING[self.below(5)] as u8;
                    v[i..i + len].iter_mut().for_each(|x| *x = b);
                }
                8 => self.swap_number(&mut v),
                _ => {}
            }
        }
        v
    }

    /// Replaces one number token of a text with an extreme value.
    fn swap_number(&mut self, v: &mut Vec<u8>) {
        let starts: Vec<usize> = (0..v.len())
            .filter(|&i| (v[i].is_ascii_digit() || v[i] == b'-') && (i == 0 || !v[i - 1].is_ascii_alphanumeric()))
            .collect();
        if starts.is_empty() {
            return;
        }
        let s = starts[self.below(starts.len())];
        let mut e = s + 1;
        while e < v.len() && (v[e].is_ascii_digit() || b".eE+-".contains(&v[e])) {
            e += 1;
        }
        let with = EXTREMES[self.below(EXTREMES.len())].as_bytes().to_vec();
        v.splice(s..e, with);
    }
}

type Exec = Box<dyn Fn(&[u8]) -> Result<(), String>>;

/// One reader under test.
struct Target {
    name: &'static str,
    seeds: Vec<Vec<u8>>,
    text: bool,
    /// Applied after mutation to half the inputs (checksums made valid again, so that the
    /// parser behind the checksum is reached).
    fixup: Option<fn(&mut [u8])>,
    exec: Exec,
}

#[derive(Default)]
struct Tally {
    execs: u64,
    ok: u64,
    errors: u64,
    panics: u64,
    slowest: Duration,
}

fn write(path: &Path, bytes: &[u8]) -> Result<(), String> {
    std::fs::write(path, bytes).map_err(|e| format!("{}: {e}", path.display()))
}

/// The seeds and readers, built in `dir`.
fn targets(dir: &Path) -> Vec<Target> {
    let read = |p: PathBuf| std::fs::read(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
    let frames = demo_frames(3);
    // One scan folder per target, so that one target's last mutation cannot break another's.
    let fixture = |name: &str, layout| {
        let p = dir.join(name);
        write_fixture(&p, layout, &frames);
        p
    };
    let sgnn = fixture("scan-sgnn", ScanLayout::Sgnn);
    let (sgnn_b, tum, tum_b) =
        (fixture("scan-sgnn-b", ScanLayout::Sgnn), fixture("scan-tum", ScanLayout::Tum), fixture("scan-tum-b", ScanLayout::Tum));
    let scan = Scan::open(&sgnn, &ScanOptions::default()).expect("fixture scan");
    let params = FusionParams { voxel_size: 0.08, ..FusionParams::default() };
    let (volume, _) =
        fuse_scan(&scan, &FrameSelection::All, params, UpAlignment::NONE, &indicatif::ProgressBar::hidden()).expect("fuse");
    let model = root().join("models/default");
    let weights = Weights::from_safetensors(&read(model.join("sparse.safetensors"))).expect("shipped weights");
    let mut mesh = TriMesh::default();
    let quads = [[0u32, 2, 3, 1], [4, 5, 7, 6], [0, 1, 5, 4], [2, 6, 7, 3], [0, 4, 6, 2], [1, 3, 7, 5]];
    for i in 0..8 {
        let s = |b: u32| if i & b != 0 { 1.0 } else { -1.0 };
        mesh.positions.push([s(1), s(2), s(4)]);
        mesh.normals.push([0.0; 3]);
    }
    for q in quads {
        mesh.triangles.extend([[q[0], q[1], q[2]], [q[0], q[2], q[3]]]);
    }
    let obj = b"# a box\nv -1 -1 -1\nv 1 -1 -1\nv -1 1 -1\nv 1 1 -1\nv -1 -1 1\nv 1 -1 1\nv -1 1 1\nv 1 1 1\n\
f 1 3 4 2\nf 5 6 8 7\nf 1/1/1 2/2/2 6/3/3 5\nf 3 7 8 4\nf 1 5 7 3\nf 2 4 8 6\n"
        .to_vec();
    let file = |name: &str| dir.join(name);
    let (png_path, ply_path, obj_path, k_path) = (file("f.png"), file("m.ply"), file("m.obj"), file("k.txt"));
    let scan_file = |root: &Path, rel: &str| root.join(rel);
    let open_scan = |root: PathBuf| {
        move || -> Result<(), String> {
            let s = Scan::open(&root, &ScanOptions::default()).map_err(|e| e.to_string())?;
            if let Some(f) = s.frames.first() {
                s.load_depth(f).map_err(|e| e.to_string())?;
            }
            Ok(())
        }
    };
    let sgnn_pose = scan_file(&sgnn, "pose/000000.txt");
    let sgnn_camera = scan_file(&sgnn_b, "camera.json");
    let tum_depth = scan_file(&tum, "depth.txt");
    let tum_truth = scan_file(&tum_b, "groundtruth.txt");
    let (open_a, open_b, open_c, open_d) = (open_scan(sgnn.clone()), open_scan(sgnn_b), open_scan(tum), open_scan(tum_b));
    let (pose_seed, camera_seed) = (read(sgnn_pose.clone()), read(sgnn_camera.clone()));
    let (tum_depth_seed, tum_truth_seed) = (read(tum_depth.clone()), read(tum_truth.clone()));
    std::fs::write(&k_path, b"525.0 0 319.5\n0 525.0 239.5\n0 0 1\n").expect("k");
    // An RGB-D scan whose colour camera differs from the depth camera (stated in camera.json).
    let rgbd = dir.join("scan-rgbd");
    let k = sgnn_runtime::scene::demo_camera();
    let color_camera = sgnn_runtime::geometry::ColorCamera {
        intrinsics: sgnn_runtime::geometry::PinholeIntrinsics {
            width: 200,
            height: 150,
            fx: 180.0,
            fy: 181.0,
            cx: 99.0,
            cy: 75.5,
        },
        depth_to_color: sgnn_runtime::geometry::Rigid3 {
            translation: sgnn_runtime::geometry::Vec3::new(-0.025, 0.0, 0.0),
            ..sgnn_runtime::geometry::Rigid3::IDENTITY
        },
    };
    let room = sgnn_runtime::scene::demo_room();
    let mut w = ScanWriter::create_rgbd(&rgbd, ScanLayout::Sgnn, k, Some(color_camera)).expect("rgbd fixture");
    for pose in sgnn_runtime::scene::demo_trajectory(2) {
        let color = room.render_color(&color_camera.intrinsics, &pose, 8.0);
        w.push_rgbd(&room.render_depth(&k, &pose, 8.0), Some(&color), &pose).expect("push");
    }
    w.finish().expect("finish");
    let rgbd_scan = Scan::open(&rgbd, &ScanOptions::default()).expect("rgbd scan");
    let color_volume = fuse_scan(&rgbd_scan, &FrameSelection::All, params, UpAlignment::NONE, &indicatif::ProgressBar::hidden())
        .expect("fuse")
        .0;
    assert!(color_volume.has_color());
    let rgbd_camera = rgbd.join("camera.json");
    let camera_rgbd_seed = read(rgbd_camera.clone());
    let color_png_seed = read(rgbd.join("color/000001.png"));
    let jpeg_seeds =
        ["pattern444.jpg", "pattern420.jpg"].map(|n| read(root().join("runtime/tests/golden/color").join(n))).to_vec();
    let (color_png_path, jpeg_path) = (file("c.png"), file("c.jpg"));
    vec![
        Target {
            name: "colour PNG",
            seeds: vec![color_png_seed],
            text: false,
            fixup: Some(crate::support::fix_png_crcs),
            exec: Box::new(move |b| {
                write(&color_png_path, b)?;
                ColorImage::read(&color_png_path).map(|_| ()).map_err(|e| e.to_string())
            }),
        },
        Target {
            name: "colour JPEG",
            seeds: jpeg_seeds,
            text: false,
            fixup: None,
            exec: Box::new(move |b| {
                write(&jpeg_path, b)?;
                ColorImage::read(&jpeg_path).map(|_| ()).map_err(|e| e.to_string())
            }),
        },
        Target {
            name: "camera.json (colour)",
            seeds: vec![camera_rgbd_seed],
            text: true,
            fixup: None,
            exec: Box::new(move |b| {
                write(&rgbd_camera, b)?;
                let s = Scan::open(&rgbd, &ScanOptions::default()).map_err(|e| e.to_string())?;
                if let Some(f) = s.frames.get(1) {
                    s.load_depth(f).map_err(|e| e.to_string())?;
                    s.load_color(f).map_err(|e| e.to_string())?;
                }
                Ok(())
            }),
        },
        Target {
            name: ".tsdf with colour",
            seeds: vec![encode_tsdf(&color_volume, serde_json::json!({ "fuzz": "seed" }))],
            text: false,
            fixup: None,
            exec: Box::new(|b| decode_tsdf(b).map(|_| ())),
        },
        Target {
            name: "depth PNG",
            seeds: vec![read(scan_file(&sgnn, "depth/000000.png"))],
            text: false,
            fixup: Some(crate::support::fix_png_crcs),
            exec: Box::new(move |b| {
                write(&png_path, b)?;
                DepthImage::read_png(&png_path, DepthEncoding::MILLIMETRES).map(|_| ()).map_err(|e| e.to_string())
            }),
        },
        Target {
            name: "pose text",
            seeds: vec![pose_seed],
            text: true,
            fixup: None,
            exec: Box::new(move |b| {
                write(&sgnn_pose, b)?;
                open_a()
            }),
        },
        Target {
            name: "intrinsics text",
            seeds: vec![read(k_path.clone())],
            text: true,
            fixup: None,
            exec: Box::new(move |b| {
                write(&k_path, b)?;
                read_camera_matrix(&k_path).map(|_| ()).map_err(|e| e.to_string())
            }),
        },
        Target {
            name: "camera.json",
            seeds: vec![camera_seed],
            text: true,
            fixup: None,
            exec: Box::new(move |b| {
                write(&sgnn_camera, b)?;
                open_b()
            }),
        },
        Target {
            name: "TUM depth list",
            seeds: vec![tum_depth_seed],
            text: true,
            fixup: None,
            exec: Box::new(move |b| {
                write(&tum_depth, b)?;
                open_c()
            }),
        },
        Target {
            name: "TUM trajectory",
            seeds: vec![tum_truth_seed],
            text: true,
            fixup: None,
            exec: Box::new(move |b| {
                write(&tum_truth, b)?;
                open_d()
            }),
        },
        Target {
            name: ".tsdf",
            seeds: vec![encode_tsdf(&volume, serde_json::json!({ "fuzz": "seed" }))],
            text: false,
            fixup: None,
            exec: Box::new(|b| decode_tsdf(b).map(|_| ())),
        },
        Target {
            name: "manifest + plan",
            seeds: vec![read(model.join("manifest.json"))],
            text: true,
            fixup: None,
            exec: Box::new(move |b| {
                let text = std::str::from_utf8(b).map_err(|e| e.to_string())?;
                let m = Manifest::parse(text)?;
                Program::compile(&m, &weights).map(|_| ())
            }),
        },
        Target {
            name: "safetensors",
            seeds: vec![read(model.join("sparse.safetensors"))],
            text: false,
            fixup: None,
            exec: Box::new(|b| Weights::from_safetensors(b).map(|_| ())),
        },
        Target {
            name: "dense.onnx",
            seeds: vec![read(model.join("dense.onnx"))],
            text: false,
            fixup: None,
            exec: Box::new(|b| DenseStage::parse(b).map(|_| ())),
        },
        Target {
            name: "PLY",
            seeds: vec![encode_ply(&mesh)],
            text: false,
            fixup: None,
            exec: Box::new(move |b| {
                write(&ply_path, b)?;
                MeshScene::load(&ply_path, false).map(|_| ()).map_err(|e| e.to_string())
            }),
        },
        Target {
            name: "OBJ",
            seeds: vec![obj],
            text: true,
            fixup: None,
            exec: Box::new(move |b| {
                write(&obj_path, b)?;
                MeshScene::load(&obj_path, false).map(|_| ()).map_err(|e| e.to_string())
            }),
        },
    ]
}

/// The driver (run in the child process by [`readers_survive_mutated_inputs`]).
#[test]
#[ignore = "the fuzz driver: run by readers_survive_mutated_inputs in a capped child process"]
fn fuzz_child() {
    if std::env::var_os("SGNN_FUZZ_CHILD").is_none() {
        return;
    }
    let seconds: f64 = std::env::var("SGNN_FUZZ_SECONDS").ok().and_then(|s| s.parse().ok()).unwrap_or(4.0);
    let max_execs: u64 = std::env::var("SGNN_FUZZ_EXECS").ok().and_then(|s| s.parse().ok()).unwrap_or(u64::MAX);
    let crashes = std::env::var_os("SGNN_FUZZ_CRASHES").map(PathBuf::from).unwrap_or_else(std::env::temp_dir);
    let dir = crate::support::Scratch::new("fuzz");
    // SGNN_FUZZ_REPLAY=FILE SGNN_FUZZ_TARGET=NAME: run one saved input, panic message and all.
    if let (Some(file), Some(name)) = (std::env::var_os("SGNN_FUZZ_REPLAY"), std::env::var("SGNN_FUZZ_TARGET").ok()) {
        let input = std::fs::read(&file).expect("replay input");
        let t = targets(&dir.0).into_iter().find(|t| t.name == name).expect("a target of that name");
        println!("{}: {:?}", t.name, (t.exec)(&input));
        return;
    }
    std::panic::set_hook(Box::new(|_| {}));
    let mut report = String::from(
        "| reader | seeds | executions | accepted | rejected (error) | panics | slowest execution |\n|---|---:|---:|---:|---:|---:|---:|\n",
    );
    let mut total_panics = 0;
    // SGNN_FUZZ_ONLY="depth PNG,pose text": only these readers (each keeps its own seed).
    let only: Option<Vec<String>> = std::env::var("SGNN_FUZZ_ONLY")
        .ok()
        .filter(|s| !s.trim().is_empty())
        .map(|s| s.split(',').map(|n| n.trim().to_string()).collect());
    for (ti, t) in targets(&dir.0).into_iter().enumerate() {
        if only.as_ref().is_some_and(|o| !o.iter().any(|n| n == t.name)) {
            continue;
        }
        let mut m = Mutator { rng: SplitMix64::new(0xF022 + ti as u64) };
        let mut tally = Tally::default();
        let start = Instant::now();
        // Every seed once unmutated, then mutations.
        let mut k = 0usize;
        while tally.execs < max_execs && (k < t.seeds.len() || start.elapsed().as_secs_f64() < seconds) {
            let seed = &t.seeds[k % t.seeds.len()];
            let mut input = if k < t.seeds.len() { seed.clone() } else { m.mutate(seed, t.text) };
            if let Some(fix) = t.fixup
                && k.is_multiple_of(2)
            {
                fix(&mut input);
            }
            k += 1;
            let t0 = Instant::now();
            let result = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| (t.exec)(&input)));
            tally.slowest = tally.slowest.max(t0.elapsed());
            tally.execs += 1;
            match result {
                Ok(Ok(())) => tally.ok += 1,
                Ok(Err(_)) => tally.errors += 1,
                Err(_) => {
                    tally.panics += 1;
                    let p = crashes.join(format!("sgnn-fuzz-{}-{}.bin", t.name.replace([' ', '.', '+'], "_"), tally.panics));
                    let _ = std::fs::write(&p, &input);
                    eprintln!("PANIC in {}: input saved to {}", t.name, p.display());
                }
            }
        }
        total_panics += tally.panics;
        report.push_str(&format!(
            "| {} | {} | {} | {} | {} | {} | {:.1} ms |\n",
            t.name,
            t.seeds.len(),
            tally.execs,
            tally.ok,
            tally.errors,
            tally.panics,
            tally.slowest.as_secs_f64() * 1e3
        ));
    }
    let _ = std::panic::take_hook();
    println!("FUZZ REPORT\n{report}FUZZ PANICS {total_panics}");
    if let Some(p) = std::env::var_os("SGNN_FUZZ_REPORT") {
        std::fs::write(p, &report).expect("report");
    }
    assert_eq!(total_panics, 0, "readers panicked on mutated inputs (saved under {})", crashes.display());
}

#[cfg(target_os = "linux")]
#[test]
fn readers_survive_mutated_inputs() {
    use std::os::unix::process::CommandExt;
    let exe = std::env::current_exe().expect("test binary");
    let mut cmd = std::process::Command::new(exe);
    cmd.args(["fuzz::fuzz_child", "--exact", "--ignored", "--nocapture", "--test-threads=1"])
        .env("SGNN_FUZZ_CHILD", "1")
        .env("MALLOC_ARENA_MAX", "2");
    // Output to files: a pipe that fills up would stall the child.
    let logs = crate::support::Scratch::new("fuzz-logs");
    let (out_path, err_path) = (logs.path("stdout"), logs.path("stderr"));
    cmd.stdout(std::fs::File::create(&out_path).expect("stdout file"));
    cmd.stderr(std::fs::File::create(&err_path).expect("stderr file"));
    const CAP: u64 = 3 << 30;
    // SAFETY: setrlimit is async-signal-safe and touches no memory of the parent.
    unsafe {
        cmd.pre_exec(|| {
            let lim = libc::rlimit { rlim_cur: CAP, rlim_max: CAP };
            if libc::setrlimit(libc::RLIMIT_AS, &lim) != 0 {
                return Err(std::io::Error::last_os_error());
            }
            Ok(())
        });
    }
    let seconds: f64 = std::env::var("SGNN_FUZZ_SECONDS").ok().and_then(|s| s.parse().ok()).unwrap_or(4.0);
    let mut child = cmd.spawn().expect("spawn the fuzz driver");
    // A hang is a failure too: 16 targets, generous setup time.
    let deadline = Instant::now() + Duration::from_secs_f64(16.0 * seconds * 2.0 + 120.0);
    let status = loop {
        if let Some(s) = child.try_wait().expect("wait") {
            break s;
        }
        if Instant::now() > deadline {
            let _ = child.kill();
            panic!("the fuzz driver hung (killed after its deadline)");
        }
        std::thread::sleep(Duration::from_millis(100));
    };
    let stdout = std::fs::read_to_string(&out_path).unwrap_or_default();
    let stderr = std::fs::read_to_string(&err_path).unwrap_or_default();
    eprintln!("{stdout}");
    assert!(
        status.success(),
        "the fuzz driver failed ({status}): a panic, an abort or an allocation past {CAP} bytes\n{stdout}\n{stderr}"
    );
    assert!(stdout.contains("FUZZ PANICS 0"), "{stdout}\n{stderr}");
}
