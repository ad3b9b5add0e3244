//! `curves.png` beside the checkpoints: the loss curves and validation metrics of a run.
//!
//! Left panel: training loss (log scale; grey = per iteration, black = 50-iteration moving
//! average) and validation loss (red). Right panel: occupancy IoU per level (0 … 1) on the
//! validation crops, one colour per level (blue = the dense 1/8 level, then green, orange,
//! purple towards full resolution); dashed grid lines every 0.25. Vertical grey lines mark
//! where each level entered. Labels are drawn with a built-in pixel font.

use std::path::Path;

use super::MetricsLine;
use super::pixel_font::{GLYPH, text_pixels, text_width};

const W: usize = 1000;
const H: usize = 420;
const LEVEL_COLOURS: [[u8; 3]; 6] =
    [[31, 119, 180], [44, 160, 44], [255, 127, 14], [148, 103, 189], [140, 86, 75], [227, 119, 194]];

struct Canvas {
    px: Vec<u8>,
}

impl Canvas {
    fn new() -> Canvas {
        Canvas { px: vec![255; W * H * 3] }
    }

    fn dot(&mut self, x: i64, y: i64, c: [u8; 3]) {
        if x >= 0 && y >= 0 && (x as usize) < W && (y as usize) < H {
            let i = (y as usize * W + x as usize) * 3;
            self.px[i..i + 3].copy_from_slice(&c);
        }
    }

    /// Draws `text` with its top-left corner at `(x, y)` (right-aligned at `x` if `right`).
    fn text(&mut self, x: f64, y: f64, text: &str, scale: usize, c: [u8; 3], right: bool) {
        let x0 = if right { x - text_width(text, scale) as f64 } else { x };
        for (dx, dy) in text_pixels(text, scale) {
            self.dot(x0.round() as i64 + dx as i64, y.round() as i64 + dy as i64, c);
        }
    }

    fn line(&mut self, (x0, y0): (f64, f64), (x1, y1): (f64, f64), c: [u8; 3]) {
        let n = ((x1 - x0).abs().max((y1 - y0).abs()).ceil() as usize).max(1);
        for i in 0..=n {
            let t = i as f64 / n as f64;
            self.dot((x0 + t * (x1 - x0)).round() as i64, (y0 + t * (y1 - y0)).round() as i64, c);
        }
    }
}

/// A panel's pixel rectangle `[x0, x1) × [y0, y1)`.
#[derive(Clone, Copy)]
struct Panel {
    x0: f64,
    x1: f64,
    y0: f64,
    y1: f64,
}

impl Panel {
    fn at(&self, t: f64, v: f64) -> (f64, f64) {
        (self.x0 + t.clamp(0.0, 1.0) * (self.x1 - self.x0), self.y1 - v.clamp(0.0, 1.0) * (self.y1 - self.y0))
    }

    fn frame(&self, c: &mut Canvas) {
        let k = [0, 0, 0];
        c.line((self.x0, self.y0), (self.x0, self.y1), k);
        c.line((self.x0, self.y1), (self.x1, self.y1), k);
    }
}

/// Renders the curves of `metrics` (a run with `total` iterations, levels entering every
/// `level_iterations`) as PNG bytes.
pub fn render_curves(metrics: &[MetricsLine], total: usize, level_iterations: usize, levels: usize) -> Vec<u8> {
    let mut c = Canvas::new();
    let (ink, grey) = ([0, 0, 0], [90, 90, 90]);
    let (top, bottom) = (62.0, (H - 48) as f64);
    let left = Panel { x0: 58.0, x1: 470.0, y0: top, y1: bottom };
    let right = Panel { x0: 568.0, x1: (W - 20) as f64, y0: top, y1: bottom };
    let total = total.max(1) as f64;
    let tick_y = bottom + 6.0;
    for p in [left, right] {
        c.text(p.x0, tick_y, "0", 1, grey, false);
        c.text(p.x1, tick_y, &total.to_string(), 1, grey, true);
        for h in 1..=levels {
            let step = h.saturating_mul(level_iterations);
            let x = p.at(step as f64 / total, 0.0).0;
            if x < p.x1 - 30.0 {
                c.line((x, p.y0), (x, p.y1), [210, 210, 210]);
                c.text(x - text_width(&step.to_string(), 1) as f64 / 2.0, tick_y, &step.to_string(), 1, grey, false);
            }
        }
        p.frame(&mut c);
        let label = "iteration";
        c.text((p.x0 + p.x1) / 2.0 - text_width(label, 2) as f64 / 2.0, tick_y + 14.0, label, 2, ink, false);
    }
    c.text(left.x0, 8.0, "loss (log scale)", 2, ink, false);
    c.text(left.x0, 30.0, "grey: per iteration", 1, [150, 150, 150], false);
    c.text(left.x0 + 126.0, 30.0, "black: mean of 50", 1, ink, false);
    c.text(left.x0 + 240.0, 30.0, "red: validation", 1, [214, 39, 40], false);
    c.text(right.x0, 8.0, "validation occupancy IoU", 2, ink, false);
    let mut x = right.x0;
    for level in 0..levels {
        let label = if level == 0 { "level 0 (dense)".to_string() } else { format!("level {level}") };
        c.text(x, 30.0, &label, 1, LEVEL_COLOURS[level % LEVEL_COLOURS.len()], false);
        x += (text_width(&label, 1) + 4 * GLYPH.2) as f64;
    }
    for q in [0.0, 0.25, 0.5, 0.75, 1.0] {
        let (_, y) = right.at(0.0, q);
        c.text(right.x0 - 6.0, y - 3.0, &format!("{q}"), 1, grey, true);
        if q == 0.0 {
            continue;
        }
        let mut x = right.x0;
        while x < right.x1 {
            c.line((x, y), ((x + 4.0).min(right.x1), y), [190, 190, 190]);
            x += 10.0;
        }
    }
    let train: Vec<&MetricsLine> = metrics.iter().filter(|m| m.kind == "train" && m.loss > 0.0).collect();
    let val: Vec<&MetricsLine> = metrics.iter().filter(|m| m.kind == "val").collect();
    let losses = train.iter().map(|m| m.loss as f64).chain(val.iter().map(|m| m.loss as f64)).filter(|v| *v > 0.0);
    let (lo, hi) = losses.fold((f64::MAX, f64::MIN), |(a, b), v| (a.min(v.log10()), b.max(v.log10())));
    let span = if hi > lo { hi - lo } else { 1.0 };
    let y_of = |v: f64| if v > 0.0 { (v.log10() - lo) / span } else { 0.0 };
    if lo <= hi {
        for k in (lo.floor() as i32)..=(hi.ceil() as i32) {
            for m in [1.0, 2.0, 5.0] {
                let v = m * 10f64.powi(k);
                let t = y_of(v);
                if (0.0..=1.0).contains(&t) {
                    let (_, y) = left.at(0.0, t);
                    c.line((left.x0 - 3.0, y), (left.x0, y), ink);
                    let label = if v >= 1.0 { format!("{v:.0}") } else { format!("{v}") };
                    c.text(left.x0 - 6.0, y - 3.0, &label, 1, grey, true);
                }
            }
        }
    }
    let mut prev = None;
    for m in &train {
        let pt = left.at(m.step as f64 / total, y_of(m.loss as f64));
        if let Some(p) = prev {
            c.line(p, pt, [200, 200, 200]);
        }
        prev = Some(pt);
    }
    let window = 50;
    prev = None;
    for i in 0..train.len() {
        let from = i.saturating_sub(window - 1);
        let mean = train[from..=i].iter().map(|m| m.loss as f64).sum::<f64>() / (i - from + 1) as f64;
        let pt = left.at(train[i].step as f64 / total, y_of(mean));
        if let Some(p) = prev {
            c.line(p, pt, [0, 0, 0]);
        }
        prev = Some(pt);
    }
    prev = None;
    for m in &val {
        let pt = left.at(m.step as f64 / total, y_of(m.loss as f64));
        if let Some(p) = prev {
            c.line(p, pt, [214, 39, 40]);
        }
        for d in -2..=2 {
            c.line((pt.0 - 2.0, pt.1 + d as f64), (pt.0 + 2.0, pt.1 + d as f64), [214, 39, 40]);
        }
        prev = Some(pt);
    }
    for level in 0..levels {
        let colour = LEVEL_COLOURS[level % LEVEL_COLOURS.len()];
        let mut prev = None;
        for m in &val {
            let Some(&iou) = m.iou.get(level) else { continue };
            let pt = right.at(m.step as f64 / total, iou as f64);
            if let Some(p) = prev {
                c.line(p, pt, colour);
            }
            c.line((pt.0 - 2.0, pt.1), (pt.0 + 2.0, pt.1), colour);
            prev = Some(pt);
        }
    }
    let mut out = Vec::new();
    {
        let mut enc = png::Encoder::new(&mut out, W as u32, H as u32);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        if let Ok(mut w) = enc.write_header() {
            let _ = w.write_image_data(&c.px);
        }
    }
    out
}

/// Writes `run/curves.png` atomically.
pub fn write_curves(
    run: &Path,
    metrics: &[MetricsLine],
    total: usize,
    level_iterations: usize,
    levels: usize,
) -> std::io::Result<()> {
    sgnn_runtime::atomic_write_bytes(&run.join("curves.png"), &render_curves(metrics, total, level_iterations, levels))
}
