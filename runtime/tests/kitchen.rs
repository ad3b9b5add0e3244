//! The real 7-Scenes kitchen (500 frames; research use only, never copied into the repo).
//! Skipped with a message when `../shared/data` is absent.

use std::path::PathBuf;

use sgnn_runtime::fusion::{FusionParams, fuse_scan};

use sgnn_runtime::mesh::{marching_cubes, write_glb};
use sgnn_runtime::scan::{FrameSelection, Scan, ScanLayout, ScanOptions};

use crate::support::{Scratch, assert_valid_gltf, root};

/// The kitchen folder: `$SGNN_DATA/7scenes-redkitchen`, else `../shared/data/…` beside the
/// checkout, else `/work/shared/data/…`.
pub fn kitchen() -> Option<PathBuf> {
    let mut candidates = Vec::new();
    if let Some(d) = std::env::var_os("SGNN_DATA") {
        candidates.push(PathBuf::from(d));
    }
    candidates.push(root().join("../shared/data"));
    candidates.push(PathBuf::from("/work/shared/data"));
    let found = candidates.into_iter().map(|d| d.join("7scenes-redkitchen")).find(|d| d.join("depth").is_dir());
    if found.is_none() {
        eprintln!("skipping: the 7-Scenes kitchen is not in $SGNN_DATA, ../shared/data or /work/shared/data");
    }
    found
}

#[test]
fn kitchen_fuses_into_one_coherent_mesh_and_subsets_observe_less() {
    let Some(dir) = kitchen() else { return };
    let scan = Scan::open(&dir, &ScanOptions::default()).expect("open kitchen");
    assert_eq!(scan.layout, ScanLayout::Sgnn);
    assert_eq!(scan.frames.len(), 500);
    let up = sgnn_runtime::scan::read_gravity(&dir.join("gravity-direction.txt")).expect("gravity");
    let params = FusionParams::default();
    let hidden = indicatif::ProgressBar::hidden();
    let (full, report) = fuse_scan(&scan, &FrameSelection::All, params, up, &hidden).expect("fuse all");
    assert_eq!(report.frames_used, 500);

    let mesh = marching_cubes(&full).expect("mesh");
    let components = mesh.component_sizes();
    let largest = components[0] as f64 / mesh.triangle_count() as f64;
    let (lo, hi) = mesh.bounds().expect("bounds");
    let extent: Vec<f32> = (0..3).map(|k| hi[k] - lo[k]).collect();
    eprintln!(
        "kitchen: {} triangles, {} components, largest {:.1} %, extent {:.2} × {:.2} × {:.2} m, stats {:?}",
        mesh.triangle_count(),
        components.len(),
        largest * 100.0,
        extent[0],
        extent[1],
        extent[2],
        full.stats()
    );
    // One coherent surface: the largest connected piece carries most of the geometry.
    assert!(largest > 0.75, "largest component holds only {:.1} % of the triangles", largest * 100.0);
    // Up alignment: z is up, so the room is about 2.4 m high and wider than high.
    assert!(extent[2] > 1.5 && extent[2] < 3.5, "height {}", extent[2]);
    // Open3D's VoxelBlockGrid meshes the same frames at 2 cm into ~180 k triangles
    // (scripts/bench_fusion.last.md); a comparable mesh is within 15 %.
    let t = mesh.triangle_count() as f64;
    assert!((t / 180_000.0 - 1.0).abs() < 0.15, "{t} triangles vs Open3D's ~180 k");

    let out = Scratch::new("kitchen");
    let glb = out.path("kitchen.glb");
    write_glb(&glb, &mesh, "sgnn tests").expect("write glb");
    assert_valid_gltf(&glb);

    // Every other frame: fewer voxels observed, and none that the full fusion did not observe.
    let (half, report) = fuse_scan(&scan, &"every:2".parse().expect("spec"), params, up, &hidden).expect("fuse half");
    assert_eq!(report.frames_used, 250);
    let (obs_half, obs_full) = (half.observed_voxels(), full.observed_voxels());
    eprintln!("observed voxels: every other frame {}, all frames {}", obs_half.len(), obs_full.len());
    assert!(obs_half.len() < obs_full.len());
    let full_set: std::collections::HashSet<[i32; 3]> = obs_full.into_iter().collect();
    let outside = obs_half.iter().filter(|v| !full_set.contains(*v)).count();
    assert_eq!(outside, 0, "{outside} voxels observed in the subset but not in the full fusion");
}
