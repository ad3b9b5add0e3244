//! The sparse core against naive references: dense 3-D convolution on the densified grid, and
//! the definitions of strided convolution, child expansion, unpooling and skip joins — forward
//! and both gradients, at 1 and 2 threads, plus finite differences.

use std::collections::HashMap;

use sgnn_runtime::SplitMix64;
use sgnn_runtime::sparse::{
    BatchNorm, COORD_MAX, COORD_MIN, ConvWeights, Coord, CoordError, CoordSet, DenseGrid, KernelMap, KernelMapCache, Linear,
    RowMap, concat_skip, concat_skip_backward, conv_backward, conv_forward, conv_forward_of_children, conv_input_grad,
    conv_input_grad_of_children, conv_weight_grad, conv_weight_grad_of_children, gather_rows, scatter_add_rows,
};

/// Random coordinate sets: `slab` = surface-like (a few 2-voxel-thick planes), else uniform in a box.
fn coords(rng: &mut SplitMix64, batches: u32, n_per_batch: usize, slab: bool) -> Vec<Coord> {
    let mut seen = std::collections::HashSet::new();
    let mut out = Vec::new();
    for b in 0..batches {
        let mut tries = 0;
        let mut count = 0;
        while count < n_per_batch && tries < n_per_batch * 50 {
            tries += 1;
            let r = |rng: &mut SplitMix64, n: usize| rng.below(n) as i32 - (n as i32 / 2);
            let c = if slab {
                // Points on one of three axis planes or an oblique one, 2 voxels thick.
                let (u, v, t) = (r(rng, 16), r(rng, 16), rng.below(2) as i32);
                match rng.below(4) {
                    0 => Coord::new(b, u, v, t),
                    1 => Coord::new(b, u, t - 3, v),
                    2 => Coord::new(b, t + 4, u, v),
                    _ => Coord::new(b, u, v, (u + v) / 2 + t),
                }
            } else {
                Coord::new(b, r(rng, 10), r(rng, 10), r(rng, 10))
            };
            if seen.insert(c) {
                out.push(c);
                count += 1;
            }
        }
    }
    out
}

fn random(rng: &mut SplitMix64, n: usize) -> Vec<f32> {
    (0..n).map(|_| (rng.unit_f64() * 2.0 - 1.0) as f32).collect()
}

fn weights(rng: &mut SplitMix64, volume: usize, ci: usize, co: usize, bias: bool) -> ConvWeights {
    let mut w = ConvWeights::zeros(volume, ci, co, bias);
    w.w = random(rng, volume * ci * co);
    if let Some(b) = &mut w.bias {
        *b = random(rng, co);
    }
    w
}

/// Max |a − b| relative to max(1, max |b|).
fn rel_err(a: &[f32], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len());
    let scale = b.iter().fold(1.0f64, |m, v| m.max(v.abs()));
    a.iter().zip(b).map(|(x, y)| (*x as f64 - y).abs()).fold(0.0, f64::max) / scale
}

/// The problem: naive dense 3-D convolution (kernel K³, zero padding) on the densified grid.
struct DenseConv {
    lo: [i32; 3],
    dims: [usize; 3],
    batches: usize,
}

impl DenseConv {
    fn new(set: &CoordSet, pad: i32) -> DenseConv {
        let (lo, hi) = DenseGrid::bounds(set).expect("non-empty");
        let lo = lo.map(|c| c - pad);
        let dims = std::array::from_fn(|k| (hi[k] + pad - lo[k] + 1) as usize);
        DenseConv { lo, dims, batches: set.batch_size() }
    }

    fn cell(&self, b: u32, p: [i32; 3]) -> Option<usize> {
        let mut idx = 0usize;
        for ((&c, &lo), &dim) in p.iter().zip(&self.lo).zip(&self.dims) {
            let d = c - lo;
            if d < 0 || d >= dim as i32 {
                return None;
            }
            idx = idx * dim + d as usize;
        }
        Some(b as usize * self.dims.iter().product::<usize>() + idx)
    }

    fn densify(&self, set: &CoordSet, x: &[f32], c: usize) -> Vec<f64> {
        let mut g = vec![0.0; self.batches * self.dims.iter().product::<usize>() * c];
        for (r, s) in set.coords().iter().enumerate() {
            let cell = self.cell(s.batch, s.xyz()).expect("inside");
            for ch in 0..c {
                g[cell * c + ch] = x[r * c + ch] as f64;
            }
        }
        g
    }

    /// y[o] = Σ_offsets x_dense[o + d] · W_k, at the active sites of `set` (submanifold output).
    fn forward(&self, set: &CoordSet, x: &[f32], w: &ConvWeights, kernel: i32) -> Vec<f64> {
        let (ci, co) = (w.c_in, w.c_out);
        let g = self.densify(set, x, ci);
        let r = kernel / 2;
        let mut y = Vec::with_capacity(set.len() * co);
        for s in set.coords() {
            let mut acc = w.bias.as_ref().map_or(vec![0.0f64; co], |b| b.iter().map(|&v| v as f64).collect());
            let mut k = 0;
            for dx in -r..=r {
                for dy in -r..=r {
                    for dz in -r..=r {
                        if let Some(cell) = self.cell(s.batch, [s.x + dx, s.y + dy, s.z + dz]) {
                            for i in 0..ci {
                                let xv = g[cell * ci + i];
                                for (o, a) in acc.iter_mut().enumerate() {
                                    *a += xv * w.w[(k * ci + i) * co + o] as f64;
                                }
                            }
                        }
                        k += 1;
                    }
                }
            }
            y.extend(acc);
        }
        y
    }

    /// dx (at active sites) and dW of L = Σ y·dy, by scattering every output's contribution.
    fn backward(&self, set: &CoordSet, x: &[f32], dy: &[f32], w: &ConvWeights, kernel: i32) -> (Vec<f64>, Vec<f64>) {
        let (ci, co) = (w.c_in, w.c_out);
        let g = self.densify(set, x, ci);
        let mut dg = vec![0.0f64; g.len()];
        let mut dw = vec![0.0f64; w.w.len()];
        let r = kernel / 2;
        for (row, s) in set.coords().iter().enumerate() {
            let mut k = 0;
            for dx in -r..=r {
                for dy_ in -r..=r {
                    for dz in -r..=r {
                        if let Some(cell) = self.cell(s.batch, [s.x + dx, s.y + dy_, s.z + dz]) {
                            for i in 0..ci {
                                for o in 0..co {
                                    let d = dy[row * co + o] as f64;
                                    dg[cell * ci + i] += d * w.w[(k * ci + i) * co + o] as f64;
                                    dw[(k * ci + i) * co + o] += g[cell * ci + i] * d;
                                }
                            }
                        }
                        k += 1;
                    }
                }
            }
        }
        let mut dx = Vec::with_capacity(set.len() * ci);
        for s in set.coords() {
            let cell = self.cell(s.batch, s.xyz()).expect("inside");
            dx.extend_from_slice(&dg[cell * ci..(cell + 1) * ci]);
        }
        (dx, dw)
    }
}

fn in_pool<T: Send>(threads: usize, f: impl FnOnce() -> T + Send) -> T {
    rayon::ThreadPoolBuilder::new().num_threads(threads).build().expect("pool").install(f)
}

#[test]
fn submanifold_conv_matches_dense_conv_forward_and_gradients() {
    let mut rng = SplitMix64::new(7);
    let cases = [
        (1, 1, 1, true, 3),
        (1, 8, 2, false, 3),
        (3, 5, 3, true, 3),
        (16, 16, 1, true, 3),
        (8, 33, 2, false, 3),
        (64, 64, 1, true, 3),
        (4, 6, 2, true, 5),
        (2, 3, 1, false, 1),
        // The widths of the SG-NN model (8, 12, 16, 24, 32): every register block of the AVX2
        // kernels, with and without a partial last block, as forward and as input gradient.
        (12, 12, 2, true, 3),
        (32, 24, 1, false, 3),
        (7, 32, 1, true, 3),
        (24, 8, 2, true, 3),
        // 25–32 output channels: the weight gradient's two 16-wide panels, the second partial.
        (9, 29, 1, false, 3),
        // Rows wider than 32 run in panels of 24 channels (the skip joins' 26–48-channel
        // inputs make wide input gradients): full and partial last panels.
        (48, 16, 2, false, 3),
        (34, 45, 1, true, 3),
    ];
    for (ci, co, batches, slab, kernel) in cases {
        let n = if ci * co > 1000 { 150 } else { 400 };
        let set = CoordSet::new(coords(&mut rng, batches, n, slab), 1).expect("set");
        let map = KernelMap::submanifold(&set, kernel).expect("odd kernel");
        let w = weights(&mut rng, map.volume(), ci, co, ci % 2 == 1);
        let x = random(&mut rng, set.len() * ci);
        let dy = random(&mut rng, set.len() * co);
        let dense = DenseConv::new(&set, kernel as i32 / 2);
        let y_ref = dense.forward(&set, &x, &w, kernel as i32);
        let (dx_ref, dw_ref) = dense.backward(&set, &x, &dy, &w, kernel as i32);
        for threads in [1, 2] {
            let (y, g) = in_pool(threads, || {
                (conv_forward(&x, &map, &w, false).expect("forward"), conv_backward(&x, &dy, &map, &w, true).expect("backward"))
            });
            let tag = format!("cin {ci} cout {co} batches {batches} slab {slab} k {kernel} threads {threads}");
            assert!(rel_err(&y, &y_ref) < 1e-5, "{tag}: forward {}", rel_err(&y, &y_ref));
            let dx = g.dx.expect("dx");
            assert!(rel_err(&dx, &dx_ref) < 1e-5, "{tag}: dx {}", rel_err(&dx, &dx_ref));
            assert!(rel_err(&g.dw, &dw_ref) < 1e-5, "{tag}: dW {}", rel_err(&g.dw, &dw_ref));
            let db_ref: Vec<f64> = (0..co).map(|o| (0..set.len()).map(|r| dy[r * co + o] as f64).sum()).collect();
            assert!(rel_err(&g.db, &db_ref) < 1e-5, "{tag}: db");
        }
    }
}

/// Every thread count gives bit-identical results (spconv's CPU scatter races at 2 threads).
#[test]
fn results_are_identical_at_every_thread_count() {
    let mut rng = SplitMix64::new(11);
    let set = CoordSet::new(coords(&mut rng, 2, 3000, true), 1).expect("set");
    let map = KernelMap::submanifold(&set, 3).expect("map");
    // 13 → 12: a width with a partial register block and an input width that is not a multiple of any block.
    for (ci, co) in [(16, 16), (13, 12)] {
        let w = weights(&mut rng, 27, ci, co, true);
        let x = random(&mut rng, set.len() * ci);
        let dy = random(&mut rng, set.len() * co);
        let run =
            || (conv_forward(&x, &map, &w, true).expect("forward"), conv_backward(&x, &dy, &map, &w, true).expect("backward"));
        let one = in_pool(1, run);
        for threads in [2, 3, 8] {
            assert_eq!(in_pool(threads, run), one, "{ci} → {co} channels, {threads} threads");
        }
    }
}

#[test]
fn strided_conv_matches_its_definition() {
    let mut rng = SplitMix64::new(3);
    for (ci, co, batches, slab) in [(1, 1, 1, true), (8, 12, 2, false), (16, 16, 3, true), (12, 64, 1, true)] {
        let fine = CoordSet::new(coords(&mut rng, batches, 300, slab), 1).expect("set");
        let coarse = fine.downsample();
        assert_eq!(coarse.stride(), 2);
        // Definition: coarse sites are exactly the distinct parents.
        let parents: std::collections::HashSet<Coord> = fine.coords().iter().map(|c| c.parent()).collect();
        assert_eq!(coarse.len(), parents.len());
        assert!(coarse.coords().iter().all(|c| parents.contains(c)));
        let map = KernelMap::down(&fine, &coarse).expect("map");
        let w = weights(&mut rng, 8, ci, co, false);
        let x = random(&mut rng, fine.len() * ci);
        let dy = random(&mut rng, coarse.len() * co);
        let mut y_ref = vec![0.0f64; coarse.len() * co];
        let mut dx_ref = vec![0.0f64; fine.len() * ci];
        let mut dw_ref = vec![0.0f64; w.w.len()];
        for (i, c) in fine.coords().iter().enumerate() {
            let p = coarse.find(c.parent()).expect("parent") as usize;
            let k = (c.x - 2 * c.parent().x) + 2 * (c.y - 2 * c.parent().y) + 4 * (c.z - 2 * c.parent().z);
            let k = k as usize;
            for a in 0..ci {
                for o in 0..co {
                    let wv = w.w[(k * ci + a) * co + o] as f64;
                    y_ref[p * co + o] += x[i * ci + a] as f64 * wv;
                    dx_ref[i * ci + a] += dy[p * co + o] as f64 * wv;
                    dw_ref[(k * ci + a) * co + o] += x[i * ci + a] as f64 * dy[p * co + o] as f64;
                }
            }
        }
        for threads in [1, 2] {
            let (y, g) = in_pool(threads, || {
                (conv_forward(&x, &map, &w, false).expect("fwd"), conv_backward(&x, &dy, &map, &w, true).expect("bwd"))
            });
            assert!(rel_err(&y, &y_ref) < 1e-5, "forward");
            assert!(rel_err(&g.dx.expect("dx"), &dx_ref) < 1e-5, "dx");
            assert!(rel_err(&g.dw, &dw_ref) < 1e-5, "dW");
        }
    }
}

/// Central finite differences of L = Σ y·g for x and W, in f32 with a step of 1e-2.
#[test]
fn gradients_match_finite_differences() {
    let mut rng = SplitMix64::new(5);
    let set = CoordSet::new(coords(&mut rng, 2, 40, true), 1).expect("set");
    let map = KernelMap::submanifold(&set, 3).expect("map");
    let (ci, co) = (3, 4);
    let mut w = weights(&mut rng, 27, ci, co, true);
    let mut x = random(&mut rng, set.len() * ci);
    let g = random(&mut rng, set.len() * co);
    let loss = |x: &[f32], w: &ConvWeights| -> f64 {
        conv_forward(x, &map, w, false).expect("fwd").iter().zip(&g).map(|(a, b)| *a as f64 * *b as f64).sum()
    };
    let grads = conv_backward(&x, &g, &map, &w, true).expect("bwd");
    let dx = grads.dx.expect("dx");
    let h = 1e-2f32;
    for i in (0..x.len()).step_by(7) {
        let v = x[i];
        x[i] = v + h;
        let up = loss(&x, &w);
        x[i] = v - h;
        let down = loss(&x, &w);
        x[i] = v;
        let fd = (up - down) / (2.0 * h as f64);
        assert!((fd - dx[i] as f64).abs() < 2e-3 * (1.0 + fd.abs()), "dx[{i}]: fd {fd} vs {}", dx[i]);
    }
    for j in (0..w.w.len()).step_by(5) {
        let v = w.w[j];
        w.w[j] = v + h;
        let up = loss(&x, &w);
        w.w[j] = v - h;
        let down = loss(&x, &w);
        w.w[j] = v;
        let fd = (up - down) / (2.0 * h as f64);
        assert!((fd - grads.dw[j] as f64).abs() < 2e-3 * (1.0 + fd.abs()), "dW[{j}]: fd {fd} vs {}", grads.dw[j]);
    }
}

#[test]
fn child_expansion_unpooling_and_skip_joins_match_their_definitions() {
    let mut rng = SplitMix64::new(9);
    let coarse = CoordSet::new(coords(&mut rng, 2, 100, true), 2).expect("set");
    let c = 5;
    let x = random(&mut rng, coarse.len() * c);
    // Child expansion: 8 children per site, each a copy of its parent.
    let children = coarse.children().expect("children");
    assert_eq!(children.len(), 8 * coarse.len());
    assert_eq!(children.stride(), 1);
    let expand = RowMap::expansion(coarse.len());
    let xc = gather_rows(&x, c, &expand);
    for (r, ch) in children.coords().iter().enumerate() {
        let p = coarse.find(ch.parent()).expect("parent") as usize;
        assert_eq!(&xc[r * c..(r + 1) * c], &x[p * c..(p + 1) * c]);
    }
    // Its adjoint sums the 8 children.
    let d = random(&mut rng, children.len() * c);
    let dp = scatter_add_rows(&d, c, &expand);
    for p in 0..coarse.len() {
        for ch in 0..c {
            let s: f32 = (0..8).map(|o| d[(8 * p + o) * c + ch]).sum();
            assert!((dp[p * c + ch] - s).abs() < 1e-5);
        }
    }
    // Unpooling: a fine set reads its parents.
    let fine = CoordSet::new(coords(&mut rng, 2, 300, true), 1).expect("fine");
    let down = fine.downsample();
    let up = RowMap::parents(&fine, &down).expect("parents");
    let feats = random(&mut rng, down.len() * c);
    let un = gather_rows(&feats, c, &up);
    for (r, s) in fine.coords().iter().enumerate() {
        let p = down.find(s.parent()).expect("parent") as usize;
        assert_eq!(&un[r * c..(r + 1) * c], &feats[p * c..(p + 1) * c]);
    }
    // Skip join: destination features first, then the source's at the same site, else zeros.
    let src = CoordSet::new(coords(&mut rng, 2, 300, true), 1).expect("src");
    let (cd, cs) = (3, 4);
    let fd = random(&mut rng, fine.len() * cd);
    let fs = random(&mut rng, src.len() * cs);
    let join = RowMap::matching(&fine, &src);
    let joined = concat_skip(&fd, cd, &fs, cs, &join);
    let lookup: HashMap<Coord, usize> = src.coords().iter().enumerate().map(|(i, c)| (*c, i)).collect();
    let mut hits = 0;
    for (r, s) in fine.coords().iter().enumerate() {
        let row = &joined[r * (cd + cs)..(r + 1) * (cd + cs)];
        assert_eq!(&row[..cd], &fd[r * cd..(r + 1) * cd]);
        match lookup.get(s) {
            Some(&i) => {
                hits += 1;
                assert_eq!(&row[cd..], &fs[i * cs..(i + 1) * cs]);
            }
            None => assert!(row[cd..].iter().all(|&v| v == 0.0)),
        }
    }
    assert!(hits > 0 && hits < fine.len(), "the test must exercise both cases ({hits})");
    let g = random(&mut rng, joined.len());
    let (gd, gs) = concat_skip_backward(&g, cd, cs, &join);
    // Adjoint identity: <join(a, b), g> = <a, gd> + <b, gs>.
    let lhs: f64 = joined.iter().zip(&g).map(|(a, b)| *a as f64 * *b as f64).sum();
    let rhs: f64 = fd.iter().zip(&gd).map(|(a, b)| *a as f64 * *b as f64).sum::<f64>()
        + fs.iter().zip(&gs).map(|(a, b)| *a as f64 * *b as f64).sum::<f64>();
    assert!((lhs - rhs).abs() < 1e-3, "{lhs} vs {rhs}");
}

#[test]
fn the_convolution_of_children_computed_on_their_parents() {
    // The executor's fused expansion: the submanifold convolution of all eight children of
    // every site, each child carrying its parent's features, from the parents' rows and map
    // with folded weights — against the convolution of the expanded rows on the children's map.
    let mut rng = SplitMix64::new(21);
    for (slab, batches) in [(true, 2), (false, 1)] {
        let coarse = CoordSet::new(coords(&mut rng, batches, 150, slab), 2).expect("set");
        let children = coarse.children().expect("children");
        let parent_map = KernelMap::submanifold(&coarse, 3).expect("parents' map");
        let child_map = KernelMap::submanifold(&children, 3).expect("children's map");
        for (ci, co, bias, relu) in
            [(5, 7, true, true), (16, 16, false, false), (48, 16, true, false), (8, 40, false, true), (3, 50, true, false)]
        {
            let x = random(&mut rng, coarse.len() * ci);
            let w = weights(&mut rng, 27, ci, co, bias);
            let expanded = gather_rows(&x, ci, &RowMap::expansion(coarse.len()));
            let want = conv_forward(&expanded, &child_map, &w, relu).expect("expanded");
            let got = conv_forward_of_children(&x, &parent_map, &w, relu).expect("from parents");
            assert_eq!(got.len(), want.len());
            let scale = want.iter().fold(1.0f32, |m, v| m.max(v.abs()));
            let worst = got.iter().zip(&want).map(|(a, b)| (a - b).abs()).fold(0.0f32, f32::max);
            assert!(worst <= 1e-5 * scale, "C {ci} → {co}: worst {worst} of {scale}");
            let single = in_pool(1, || conv_forward_of_children(&x, &parent_map, &w, relu).expect("one thread"));
            assert!(
                single.iter().zip(&got).all(|(a, b)| a.to_bits() == b.to_bits()),
                "C {ci} → {co}: the same bits on one thread"
            );
            let short = &x[..x.len() - ci];
            assert!(conv_forward_of_children(short, &parent_map, &w, relu).is_err(), "a parent row missing is an error");
            // Both gradients against the expanded convolution's, the expansion's adjoint (the
            // sum over each parent's eight children) applied to its input gradient.
            let dy = random(&mut rng, children.len() * co);
            let expansion = RowMap::expansion(coarse.len());
            let want_dx = scatter_add_rows(&conv_input_grad(&dy, &child_map, &w).expect("dx"), ci, &expansion);
            let (want_dw, want_db) = conv_weight_grad(&expanded, &dy, &child_map, &w).expect("dw");
            let got_dx = conv_input_grad_of_children(&dy, &parent_map, &w).expect("dx of children");
            let (got_dw, got_db) = conv_weight_grad_of_children(&x, &dy, &parent_map, &w).expect("dw of children");
            let close = |got: &[f32], want: &[f32], what: &str| {
                assert_eq!(got.len(), want.len(), "{what}");
                let scale = want.iter().fold(1.0f32, |m, v| m.max(v.abs()));
                let worst = got.iter().zip(want).map(|(a, b)| (a - b).abs()).fold(0.0f32, f32::max);
                assert!(worst <= 2e-5 * scale, "C {ci} → {co}, {what}: worst {worst} of {scale}");
            };
            close(&got_dx, &want_dx, "input gradient");
            close(&got_dw, &want_dw, "weight gradient");
            close(&got_db, &want_db, "bias gradient");
            let (dx1, (dw1, _)) = in_pool(1, || {
                (
                    conv_input_grad_of_children(&dy, &parent_map, &w).expect("dx"),
                    conv_weight_grad_of_children(&x, &dy, &parent_map, &w).expect("dw"),
                )
            });
            let same = |a: &[f32], b: &[f32]| a.iter().zip(b).all(|(p, q)| p.to_bits() == q.to_bits());
            assert!(same(&dx1, &got_dx) && same(&dw1, &got_dw), "C {ci} → {co}: the same gradient bits on one thread");
            assert!(conv_input_grad_of_children(&dy[co..], &parent_map, &w).is_err(), "a child's gradient missing is an error");
        }
        let down = KernelMap::down(&children, &coarse).expect("down map");
        let w = weights(&mut rng, 27, 4, 4, false);
        assert!(
            conv_forward_of_children(&random(&mut rng, children.len() * 4), &down, &w, false).is_err(),
            "not a submanifold map"
        );
    }
}

#[test]
fn dense_round_trip_and_pruning() {
    let mut rng = SplitMix64::new(13);
    let set = CoordSet::new(coords(&mut rng, 2, 200, false), 8).expect("set");
    let (lo, hi) = DenseGrid::bounds(&set).expect("bounds");
    let dims = std::array::from_fn(|k| (hi[k] - lo[k] + 1) as usize);
    let c = 3;
    let feats: Vec<f32> = random(&mut rng, set.len() * c);
    let mut grid = DenseGrid::filled(lo, dims, c, set.batch_size(), 0.0);
    grid.scatter(&set, &feats).expect("scatter");
    assert_eq!(grid.gather(&set).expect("gather"), feats);
    // Pruning by channel 0 > 0 keeps exactly the sites with a positive first feature.
    let kept: std::collections::HashSet<Coord> = grid.sites_above(0, 0.0).into_iter().collect();
    let expected: std::collections::HashSet<Coord> =
        set.coords().iter().enumerate().filter(|(r, _)| feats[r * c] > 0.0).map(|(_, s)| *s).collect();
    assert_eq!(kept, expected);
    let rows = CoordSet::rows_where((0..set.len()).map(|r| feats[r * c] > 0.0));
    let sub = set.select(&rows);
    assert_eq!(sub.len(), expected.len());
    // Sites outside the grid are errors, not panics.
    let outside = CoordSet::new(vec![Coord::new(0, hi[0] + 1, lo[1], lo[2])], 8).expect("set");
    assert!(grid.gather(&outside).is_err());
}

#[test]
fn batch_norm_folds_into_the_convolution_and_linear_heads() {
    let mut rng = SplitMix64::new(17);
    let set = CoordSet::new(coords(&mut rng, 1, 200, true), 1).expect("set");
    let map = KernelMap::submanifold(&set, 3).expect("map");
    let (ci, co) = (6, 7);
    let w = weights(&mut rng, 27, ci, co, false);
    let x = random(&mut rng, set.len() * ci);
    let bn = BatchNorm {
        gamma: random(&mut rng, co),
        beta: random(&mut rng, co),
        mean: random(&mut rng, co),
        var: random(&mut rng, co).iter().map(|v| v.abs() + 0.1).collect(),
        eps: 1e-4,
    };
    let mut y = conv_forward(&x, &map, &w, false).expect("fwd");
    bn.apply(&mut y, true);
    let mut folded = w.clone();
    bn.fold_into(&mut folded);
    let y2 = conv_forward(&x, &map, &folded, true).expect("fwd");
    let y64: Vec<f64> = y.iter().map(|&v| v as f64).collect();
    assert!(rel_err(&y2, &y64) < 1e-5);
    let (lw, lb) = (random(&mut rng, ci * 2), random(&mut rng, 2));
    let lin = Linear::new(ci, 2, lw.clone(), lb.clone()).expect("linear");
    let out = lin.forward(&x).expect("linear forward");
    // Sizes are checked: wrong weights, bias or input rows are errors, never out-of-bounds.
    assert!(Linear::new(ci, 2, lw[1..].to_vec(), lb.clone()).is_err());
    assert!(Linear::new(ci, 3, lw.clone(), lb.clone()).is_err());
    assert!(lin.forward(&x[1..]).is_err());
    for r in 0..set.len() {
        for o in 0..2 {
            let v: f64 = lb[o] as f64 + (0..ci).map(|i| x[r * ci + i] as f64 * lw[i * 2 + o] as f64).sum::<f64>();
            assert!((out[r * 2 + o] as f64 - v).abs() < 1e-5);
        }
    }
}

#[test]
fn edge_cases_empty_single_limits_duplicates() {
    // Empty input.
    let empty = CoordSet::new(Vec::new(), 1).expect("empty");
    let map = KernelMap::submanifold(&empty, 3).expect("map");
    let w = ConvWeights::zeros(27, 4, 4, true);
    assert!(conv_forward(&[], &map, &w, true).expect("fwd").is_empty());
    let g = conv_backward(&[], &[], &map, &w, true).expect("bwd");
    assert!(g.dx.expect("dx").is_empty() && g.dw.iter().all(|&v| v == 0.0));
    assert!(empty.downsample().is_empty() && empty.children().expect("children").is_empty());
    // A single voxel: only the centre offset contributes.
    let one = CoordSet::new(vec![Coord::new(0, 5, -3, 7)], 1).expect("one");
    let map = KernelMap::submanifold(&one, 3).expect("map");
    assert_eq!(map.pairs(), 1);
    let mut w = ConvWeights::zeros(27, 1, 1, false);
    w.w[13] = 2.0;
    w.w[0] = 100.0;
    assert_eq!(conv_forward(&[1.5], &map, &w, false).expect("fwd"), vec![3.0]);
    // Coordinates at the limits of the packed key: neighbours beyond the range are absent.
    let corners = vec![
        Coord::new(255, COORD_MAX, COORD_MAX, COORD_MAX),
        Coord::new(0, COORD_MIN, COORD_MIN, COORD_MIN),
        Coord::new(255, COORD_MAX - 1, COORD_MAX, COORD_MAX),
    ];
    let set = CoordSet::new(corners.clone(), 1).expect("limits");
    for c in &corners {
        assert_eq!(set.find(*c).map(|r| set.coords()[r as usize]), Some(*c));
    }
    let map = KernelMap::submanifold(&set, 3).expect("map");
    assert_eq!(map.pairs(), 3 + 2, "centres plus the one neighbouring pair");
    assert!(matches!(set.children(), Err(CoordError::OutOfRange(_))));
    let down = set.downsample();
    assert!(KernelMap::down(&set, &down).is_some());
    // Out of range and duplicates are errors naming the coordinate.
    assert!(matches!(CoordSet::new(vec![Coord::new(256, 0, 0, 0)], 1), Err(CoordError::OutOfRange(_))));
    assert!(matches!(CoordSet::new(vec![Coord::new(0, COORD_MAX + 1, 0, 0)], 1), Err(CoordError::OutOfRange(_))));
    let dup = CoordSet::new(vec![Coord::new(0, 1, 2, 3), Coord::new(0, 4, 5, 6), Coord::new(0, 1, 2, 3)], 1);
    assert_eq!(dup.err(), Some(CoordError::Duplicate { coord: Coord::new(0, 1, 2, 3), first: 0, second: 2 }));
    // Shape mismatches are errors.
    let w = ConvWeights::zeros(27, 2, 2, false);
    assert!(conv_forward(&[1.0], &KernelMap::submanifold(&one, 3).expect("map"), &w, false).is_err());
    assert!(conv_input_grad(&[1.0, 2.0, 3.0], &KernelMap::submanifold(&one, 3).expect("map"), &w).is_err());
    assert!(KernelMap::submanifold(&one, 2).is_none(), "even kernels are refused");
}

#[test]
fn kernel_maps_are_cached_per_coordinate_set() {
    let mut rng = SplitMix64::new(19);
    let set = CoordSet::new(coords(&mut rng, 1, 300, true), 1).expect("set");
    let coarse = set.downsample();
    let cache = KernelMapCache::new();
    let a = cache.submanifold(&set, 3).expect("map");
    let b = cache.submanifold(&set, 3).expect("map");
    assert!(std::sync::Arc::ptr_eq(&a, &b));
    let d1 = cache.down(&set, &coarse).expect("down");
    let d2 = cache.down(&set, &coarse).expect("down");
    assert!(std::sync::Arc::ptr_eq(&d1, &d2));
    let other = cache.submanifold(&coarse, 3).expect("map");
    assert!(!std::sync::Arc::ptr_eq(&a, &other));
    let s = cache.stats();
    assert_eq!((s.builds, s.hits), (3, 2));
    assert!(s.build_seconds >= 0.0);
}
