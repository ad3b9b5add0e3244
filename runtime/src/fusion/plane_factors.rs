//! The point-to-plane model's per-pixel factors: a surface normal from the depth image's
//! neighbours, the factor from camera-z differences to distances from the tangent plane, and the
//! observation weight.

use rayon::prelude::*;

/// Smallest cosine used for the point-to-plane factor and weight (about 84°).
const MIN_COS: f32 = 0.1;
/// Neighbouring pixels belong to the same surface if their depths differ by at most this fraction.
const CONTINUITY: f32 = 0.05;

/// Per-pixel `(factor, weight)` of the point-to-plane model: the normal comes from central (or,
/// at edges, one-sided) differences of the back-projected neighbours on the same surface;
/// `factor = |ray| · cos θ` turns the camera-z difference into the distance to the tangent
/// plane, `weight = cos θ`. Pixels without a usable normal get weight 0.
pub(super) fn plane_factors(depth: &[f32], width: usize, height: usize, k: [f32; 4]) -> Vec<(f32, f32)> {
    plane_factors_with(depth, width, height, k, true)
}

/// [`plane_factors`], with the vectorisable interior path or (`fast = false`, the reference of
/// the tests) the per-pixel path everywhere.
fn plane_factors_with(depth: &[f32], width: usize, height: usize, k: [f32; 4], fast: bool) -> Vec<(f32, f32)> {
    // Back-projection tables: x = xs[u]·d, y = ys[v]·d.
    let xs: Vec<f32> = (0..width).map(|u| (u as f32 - k[2]) / k[0]).collect();
    let ys: Vec<f32> = (0..height).map(|v| (v as f32 - k[3]) / k[1]).collect();
    let mut out = vec![(0.0, 0.0); depth.len()];
    out.par_chunks_mut(width).enumerate().for_each(|(v, row)| {
        let at = |vv: usize| &depth[vv * width..(vv + 1) * width];
        let (cur, above, below) = (at(v), (v > 0).then(|| at(v - 1)), (v + 1 < height).then(|| at(v + 1)));
        let y = ys[v];
        // Interior pixels of inner rows: the same arithmetic, branch-free, so that it vectorises
        // (bit-identical to the per-pixel path below, which handles the borders).
        let interior = match (above, below) {
            (Some(up), Some(dn)) if fast && width >= 3 => {
                let n = width - 2;
                let (mut f, mut w) = (vec![0.0f32; n], vec![0.0f32; n]);
                let rows = InteriorRow {
                    left: &cur[..n],
                    centre: &cur[1..n + 1],
                    right: &cur[2..],
                    up: &up[1..n + 1],
                    down: &dn[1..n + 1],
                    xs: &xs,
                    ys: [ys[v - 1], y, ys[v + 1]],
                };
                rows.factors(&mut f, &mut w);
                for ((slot, f), w) in row[1..n + 1].iter_mut().zip(f).zip(w) {
                    *slot = (f, w);
                }
                true
            }
            _ => false,
        };
        for (u, slot) in row.iter_mut().enumerate() {
            if interior && u > 0 && u + 1 < width {
                continue;
            }
            let d = cur[u];
            if d <= 0.0 {
                continue;
            }
            let tol = CONTINUITY * d;
            let ok = |e: f32| e > 0.0 && (e - d).abs() <= tol;
            // Horizontal tangent from the continuous neighbours (central, else one-sided).
            let l = if u > 0 && ok(cur[u - 1]) { Some((xs[u - 1], cur[u - 1])) } else { None };
            let r = if u + 1 < width && ok(cur[u + 1]) { Some((xs[u + 1], cur[u + 1])) } else { None };
            let (a, b) = match (r, l) {
                (Some(r), Some(l)) => (r, l),
                (Some(r), None) => (r, (xs[u], d)),
                (None, Some(l)) => ((xs[u], d), l),
                (None, None) => continue,
            };
            let tx = [a.0 * a.1 - b.0 * b.1, y * (a.1 - b.1), a.1 - b.1];
            let up = above.map(|row| row[u]).filter(|&e| ok(e)).map(|e| (ys[v - 1], e));
            let dn = below.map(|row| row[u]).filter(|&e| ok(e)).map(|e| (ys[v + 1], e));
            let (a, b) = match (dn, up) {
                (Some(a), Some(b)) => (a, b),
                (Some(a), None) => (a, (y, d)),
                (None, Some(b)) => ((y, d), b),
                (None, None) => continue,
            };
            let x = xs[u];
            let ty = [x * (a.1 - b.1), a.0 * a.1 - b.0 * b.1, a.1 - b.1];
            let n = [tx[1] * ty[2] - tx[2] * ty[1], tx[2] * ty[0] - tx[0] * ty[2], tx[0] * ty[1] - tx[1] * ty[0]];
            let nn = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
            if !(nn > 0.0 && nn.is_finite()) {
                continue;
            }
            // With p = d·(x, y, 1): cos θ = |n·p| / (|n| |p|), factor = |p|/d · cos θ = |n·r| / |n|.
            let dot = (n[0] * x + n[1] * y + n[2]).abs() / nn;
            let rn = (x * x + y * y + 1.0).sqrt();
            let cos = (dot / rn).max(MIN_COS);
            *slot = (rn * cos, cos);
        }
    });
    out
}

/// The pixels `1..width − 1` of an inner row of [`plane_factors`], as slices of equal length.
struct InteriorRow<'a> {
    left: &'a [f32],
    centre: &'a [f32],
    right: &'a [f32],
    up: &'a [f32],
    down: &'a [f32],
    /// Back-projection table of the whole row (`xs[u]`).
    xs: &'a [f32],
    /// `ys` of the rows above, at and below.
    ys: [f32; 3],
}

impl InteriorRow<'_> {
    /// [`plane_factors`] of the interior pixels into `factor` and `weight`: every selection of
    /// the per-pixel path is a select here, every operation the same and in the same order.
    fn factors(&self, factor: &mut [f32], weight: &mut [f32]) {
        let n = self.centre.len();
        let (l, c, r, up, dn) = (&self.left[..n], self.centre, &self.right[..n], &self.up[..n], &self.down[..n]);
        let (xl, xc, xr) = (&self.xs[..n], &self.xs[1..n + 1], &self.xs[2..n + 2]);
        let (factor, weight) = (&mut factor[..n], &mut weight[..n]);
        let [yu, y, yd] = self.ys;
        for i in 0..n {
            let d = c[i];
            let tol = CONTINUITY * d;
            let ok = |e: f32| (e > 0.0) & ((e - d).abs() <= tol);
            let (lo, ro, uo, dno) = (ok(l[i]), ok(r[i]), ok(up[i]), ok(dn[i]));
            let (ax, ad) = if ro { (xr[i], r[i]) } else { (xc[i], d) };
            let (bx, bd) = if lo { (xl[i], l[i]) } else { (xc[i], d) };
            let tx = [ax * ad - bx * bd, y * (ad - bd), ad - bd];
            let (ay, a2) = if dno { (yd, dn[i]) } else { (y, d) };
            let (by, b2) = if uo { (yu, up[i]) } else { (y, d) };
            let x = xc[i];
            let ty = [x * (a2 - b2), ay * a2 - by * b2, a2 - b2];
            let nv = [tx[1] * ty[2] - tx[2] * ty[1], tx[2] * ty[0] - tx[0] * ty[2], tx[0] * ty[1] - tx[1] * ty[0]];
            let nn = (nv[0] * nv[0] + nv[1] * nv[1] + nv[2] * nv[2]).sqrt();
            let dot = (nv[0] * x + nv[1] * y + nv[2]).abs() / nn;
            let rn = (x * x + y * y + 1.0).sqrt();
            let cos = (dot / rn).max(MIN_COS);
            let good = (d > 0.0) & (lo | ro) & (uo | dno) & (nn > 0.0) & nn.is_finite();
            factor[i] = if good { rn * cos } else { 0.0 };
            weight[i] = if good { cos } else { 0.0 };
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn vectorised_plane_factors_equal_the_per_pixel_path_bit_for_bit() {
        let (w, h) = (37, 23);
        let mut rng = crate::SplitMix64::new(7);
        let k = [30.0, 31.0, 18.2, 11.4];
        for _ in 0..8 {
            // Smooth slopes, steps beyond the continuity limit, and holes.
            let depth: Vec<f32> = (0..w * h)
                .map(|i| {
                    let (u, v) = ((i % w) as f32, (i / w) as f32);
                    let r = rng.unit_f64() as f32;
                    if r < 0.1 {
                        0.0
                    } else if r < 0.2 {
                        1.0 + 3.0 * r
                    } else {
                        1.5 + 0.01 * u + 0.02 * v + 0.001 * r
                    }
                })
                .collect();
            let fast = plane_factors_with(&depth, w, h, k, true);
            let slow = plane_factors_with(&depth, w, h, k, false);
            assert!(slow.iter().any(|p| p.1 > 0.0) && slow.iter().any(|p| p.1 == 0.0));
            for (i, (a, b)) in fast.iter().zip(&slow).enumerate() {
                assert_eq!((a.0.to_bits(), a.1.to_bits()), (b.0.to_bits(), b.1.to_bits()), "pixel {i}");
            }
        }
    }
}
