//! The free-space grid of a volume (the dense stage's free-space channels): the block-wise
//! construction against a voxel-by-voxel count of the volume's known states, and known shares
//! on a hand-built scene.

use sgnn_runtime::SplitMix64;
use sgnn_runtime::bundle::{FreeSpaceGrid, scene_input};
use sgnn_runtime::fusion::{TsdfVolume, VoxelGrid, split_voxel};
use sgnn_runtime::geometry::UpAlignment;

/// A volume with a slab of near-surface voxels, voxels behind it (sdf < −1), a fully carved
/// block, and a random scatter of free and fused voxels around them, away from the origin.
fn scene() -> TsdfVolume {
    let mut v = TsdfVolume::new(VoxelGrid { voxel_size: 0.04, alignment: UpAlignment::NONE }, 3.0);
    for x in 3..37 {
        for y in -5..29 {
            v.set_fused([x, y, 10], 0.2, 1.0).expect("in range");
            v.set_fused([x, y, 9], -2.5, 1.0).expect("in range");
        }
    }
    v.set_free_mask([2, 1, 2], [u64::MAX; 8]).expect("in range");
    let mut rng = SplitMix64::new(5);
    for _ in 0..3000 {
        let p = [rng.below(48) as i32 - 6, rng.below(48) as i32 - 8, rng.below(40) as i32 - 4];
        if rng.below(2) == 0 {
            let (b, i) = split_voxel(p);
            let mut m = [0u64; 8];
            m[i >> 6] |= 1 << (i & 63);
            v.set_free_mask(b, m).expect("in range");
        } else if v.get(p).known_state() != sgnn_runtime::fusion::KnownState::KnownEmpty {
            v.set_fused(p, rng.below(600) as f32 / 100.0 - 3.0, 1.0).expect("in range");
        }
    }
    v
}

#[test]
fn the_block_wise_grid_counts_every_voxel_state() {
    let v = scene();
    // A box that cuts through blocks on every side, so voxels outside it must be skipped.
    let (origin, dims) = ([-3, -7, 1], [40, 32, 24]);
    for stride in [1, 2, 4, 8] {
        let fast = FreeSpaceGrid::from_volume(&v, origin, dims, stride);
        let reference = FreeSpaceGrid::from_states(dims, stride, |l| {
            v.get([l[0] + origin[0], l[1] + origin[1], l[2] + origin[2]]).known_state()
        });
        assert_eq!(fast, reference, "stride {stride}");
        assert_eq!(fast.dims, dims.map(|d| d / stride));
    }
}

#[test]
fn shares_of_carved_observed_and_unseen_cells() {
    let v = scene();
    let g = FreeSpaceGrid::from_volume(&v, [0, 0, 0], [64, 64, 64], 8);
    let cell = |c: [usize; 3]| (c[0] * g.dims[1] + c[1]) * g.dims[2] + c[2];
    // Block (2, 1, 2) is carved free throughout: voxels 16..24, 8..16, 16..24 = cell (2, 1, 2).
    assert_eq!((g.empty(cell([2, 1, 2])), g.unobserved(cell([2, 1, 2]))), (1.0, 0.0));
    // Far from everything: never observed.
    assert_eq!((g.empty(cell([7, 7, 7])), g.unobserved(cell([7, 7, 7]))), (0.0, 1.0));
    // Every share is a count over 512 voxels, and the two never exceed the whole cell.
    for i in 0..g.dims.iter().product::<usize>() {
        let (e, u) = (g.empty(i), g.unobserved(i));
        assert!((0.0..=1.0).contains(&e) && (0.0..=1.0).contains(&u) && e + u <= 1.0 + 1e-6, "cell {i}: {e} {u}");
        assert_eq!((e * 512.0).fract(), 0.0);
    }
    // The slab's cells are partly near the surface; the voxels behind it (sdf −2.5) count as
    // unobserved, as in the training loss's mask.
    let slab = cell([1, 1, 1]);
    assert!(g.unobserved(slab) < 1.0 && g.empty(slab) + g.unobserved(slab) < 1.0);
    // scene_input carries the grid at the dense stride, over the padded scene.
    let s = scene_input(&v, 0.04, 3.0, 32, 8, &Default::default()).expect("scene input");
    assert_eq!(s.free_space, FreeSpaceGrid::from_volume(&v, s.origin, s.dims, 8));
    assert!(scene_input(&v, 0.04, 3.0, 32, 6, &Default::default()).is_err(), "a stride that does not divide the multiple");
}
