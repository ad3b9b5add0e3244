//! Walking a segment through the block grid (Amanatides & Woo, 1987).

/// `floor(x)` as an integer without a libm call (`|x| < 2³¹`; NaN gives 0).
#[inline]
pub(crate) fn fast_floor(x: f32) -> i32 {
    let t = x as i32;
    t - i32::from(x < t as f32)
}

/// Calls `visit` with every integer cell `floor(p)` that the segment `a → b` passes through,
/// in order from `a`. Coordinates are in cell units. At most `max_cells` cells are visited.
pub(crate) fn traverse_cells(a: [f32; 3], b: [f32; 3], max_cells: usize, mut visit: impl FnMut([i32; 3])) {
    let mut cell = a.map(fast_floor);
    let end = b.map(fast_floor);
    let d = [b[0] - a[0], b[1] - a[1], b[2] - a[2]];
    let mut step = [0i32; 3];
    let mut t_max = [f32::INFINITY; 3];
    let mut t_delta = [f32::INFINITY; 3];
    for k in 0..3 {
        if d[k] > 0.0 {
            step[k] = 1;
            t_delta[k] = 1.0 / d[k];
            t_max[k] = ((cell[k] as f32 + 1.0) - a[k]) / d[k];
        } else if d[k] < 0.0 {
            step[k] = -1;
            t_delta[k] = -1.0 / d[k];
            t_max[k] = (a[k] - cell[k] as f32) / -d[k];
        }
    }
    for _ in 0..max_cells {
        visit(cell);
        if cell == end {
            return;
        }
        let k = if t_max[0] < t_max[1] {
            if t_max[0] < t_max[2] { 0 } else { 2 }
        } else if t_max[1] < t_max[2] {
            1
        } else {
            2
        };
        if t_max[k] > 1.0 {
            return;
        }
        cell[k] += step[k];
        t_max[k] += t_delta[k];
    }
}
