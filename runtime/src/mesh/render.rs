//! A small software rasteriser for previews: shaded meshes from above (orthographic) and at an
//! oblique angle (perspective), side by side in one PNG, with a shared frame so that panels
//! compare. Geometry above a clip height is removed so that ceilings do not hide the room.

use super::TriMesh;

/// Where the camera looks from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum View {
    /// Orthographic, straight down the −z axis (x right, y up in the image).
    TopDown,
    /// Perspective from above one corner, looking at the centre.
    Oblique,
}

/// The shared frame of a set of panels: bounds (grid frame, metres, z up) and the clip height.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Frame {
    /// Lower corner.
    pub lo: [f32; 3],
    /// Upper corner.
    pub hi: [f32; 3],
    /// Triangles with a vertex above this height are not drawn.
    pub clip_z: f32,
}

impl Frame {
    /// The union of the meshes' bounds; clip at 80 % of the height.
    pub fn of(meshes: &[&TriMesh]) -> Option<Frame> {
        let mut it = meshes.iter().filter_map(|m| m.bounds());
        let (mut lo, mut hi) = it.next()?;
        for (l, h) in it {
            for k in 0..3 {
                lo[k] = lo[k].min(l[k]);
                hi[k] = hi[k].max(h[k]);
            }
        }
        Some(Frame { lo, hi, clip_z: lo[2] + 0.8 * (hi[2] - lo[2]) })
    }
}

/// An RGB image.
#[derive(Clone, Debug, PartialEq)]
pub struct Image {
    /// Width, pixels.
    pub width: usize,
    /// Height, pixels.
    pub height: usize,
    /// Row-major RGB.
    pub rgb: Vec<u8>,
}

impl Image {
    /// A white image.
    pub fn new(width: usize, height: usize) -> Image {
        Image { width, height, rgb: vec![255; width * height * 3] }
    }

    /// Copies `other` with its top-left corner at `(x, y)`.
    pub fn blit(&mut self, other: &Image, x: usize, y: usize) {
        for r in 0..other.height.min(self.height.saturating_sub(y)) {
            let w = other.width.min(self.width.saturating_sub(x));
            let src = &other.rgb[r * other.width * 3..][..w * 3];
            self.rgb[((y + r) * self.width + x) * 3..][..w * 3].copy_from_slice(src);
        }
    }

    /// PNG bytes.
    pub fn to_png(&self) -> Result<Vec<u8>, png::EncodingError> {
        let mut out = Vec::new();
        {
            let mut enc = png::Encoder::new(&mut out, self.width as u32, self.height as u32);
            enc.set_color(png::ColorType::Rgb);
            enc.set_depth(png::BitDepth::Eight);
            let mut w = enc.write_header()?;
            w.write_image_data(&self.rgb)?;
        }
        Ok(out)
    }
}

fn sub(a: [f32; 3], b: [f32; 3]) -> [f32; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

fn cross(a: [f32; 3], b: [f32; 3]) -> [f32; 3] {
    [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
}

fn dot(a: [f32; 3], b: [f32; 3]) -> f32 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

fn normalize(a: [f32; 3]) -> [f32; 3] {
    let n = dot(a, a).sqrt().max(1e-12);
    [a[0] / n, a[1] / n, a[2] / n]
}

/// Renders `mesh` in `frame` from `view` into a `width × height` image; `tint` is the base colour.
pub fn render(mesh: &TriMesh, frame: &Frame, view: View, width: usize, height: usize, tint: [u8; 3]) -> Image {
    let mut img = Image::new(width, height);
    let mut depth = vec![f32::INFINITY; width * height];
    let centre = [0, 1, 2].map(|k| 0.5 * (frame.lo[k] + frame.hi[k]));
    let ext = [0, 1, 2].map(|k| (frame.hi[k] - frame.lo[k]).max(1e-3));
    let (w, h) = (width as f32, height as f32);
    // Camera basis and projection.
    let (eye, right, up, fwd, ortho_scale) = match view {
        View::TopDown => {
            let s = 0.95 * (w / ext[0]).min(h / ext[1]);
            ([centre[0], centre[1], frame.hi[2] + 10.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, -1.0], s)
        }
        View::Oblique => {
            let eye = [centre[0] - 0.55 * ext[0], centre[1] - 0.9 * ext[1], frame.lo[2] + 1.6 * ext[0].max(ext[1]) * 0.6];
            let fwd = normalize(sub(centre, eye));
            let right = normalize(cross(fwd, [0.0, 0.0, 1.0]));
            let up = cross(right, fwd);
            (eye, right, up, fwd, 0.0)
        }
    };
    let radius = 0.5 * dot(ext, ext).sqrt();
    let dist = dot(sub(centre, eye), fwd).max(1e-3);
    let focal = 1.25 * 0.5 * w.min(h) * dist / radius;
    let project = |p: [f32; 3]| -> Option<[f32; 3]> {
        let d = sub(p, eye);
        let (x, y, z) = (dot(d, right), dot(d, up), dot(d, fwd));
        if ortho_scale > 0.0 {
            Some([0.5 * w + x * ortho_scale, 0.5 * h - y * ortho_scale, z])
        } else if z > 1e-3 {
            Some([0.5 * w + focal * x / z, 0.5 * h - focal * y / z, z])
        } else {
            None
        }
    };
    let light = normalize([0.35, -0.5, 0.8]);
    for t in &mesh.triangles {
        let p = t.map(|i| mesh.positions[i as usize]);
        if p.iter().any(|q| q[2] > frame.clip_z) {
            continue;
        }
        let (Some(a), Some(b), Some(c)) = (project(p[0]), project(p[1]), project(p[2])) else { continue };
        let n = normalize(cross(sub(p[1], p[0]), sub(p[2], p[0])));
        let shade = 0.3 + 0.7 * dot(n, light).abs();
        let colour = tint.map(|v| (v as f32 * shade).min(255.0) as u8);
        let area = (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]);
        if area.abs() < 1e-9 {
            continue;
        }
        let x0 = a[0].min(b[0]).min(c[0]).floor().max(0.0) as usize;
        let x1 = (a[0].max(b[0]).max(c[0]).ceil() as usize).min(width.saturating_sub(1));
        let y0 = a[1].min(b[1]).min(c[1]).floor().max(0.0) as usize;
        let y1 = (a[1].max(b[1]).max(c[1]).ceil() as usize).min(height.saturating_sub(1));
        for y in y0..=y1 {
            for x in x0..=x1 {
                let (px, py) = (x as f32 + 0.5, y as f32 + 0.5);
                let w0 = ((b[0] - px) * (c[1] - py) - (b[1] - py) * (c[0] - px)) / area;
                let w1 = ((c[0] - px) * (a[1] - py) - (c[1] - py) * (a[0] - px)) / area;
                let w2 = 1.0 - w0 - w1;
                if w0 < 0.0 || w1 < 0.0 || w2 < 0.0 {
                    continue;
                }
                let z = w0 * a[2] + w1 * b[2] + w2 * c[2];
                let i = y * width + x;
                if z < depth[i] {
                    depth[i] = z;
                    img.rgb[i * 3..i * 3 + 3].copy_from_slice(&colour);
                }
            }
        }
    }
    img
}

/// Panels: one column per mesh, one row per view, all in one frame; `tints` per column.
pub fn render_panels(meshes: &[&TriMesh], tints: &[[u8; 3]], views: &[View], panel: (usize, usize)) -> Option<Image> {
    let frame = Frame::of(meshes)?;
    let gap = 6;
    let (pw, ph) = panel;
    let mut out = Image::new(meshes.len() * (pw + gap) - gap, views.len() * (ph + gap) - gap);
    for (r, &v) in views.iter().enumerate() {
        for (c, m) in meshes.iter().enumerate() {
            let img = render(m, &frame, v, pw, ph, tints.get(c).copied().unwrap_or([200, 200, 200]));
            out.blit(&img, c * (pw + gap), r * (ph + gap));
        }
    }
    Some(out)
}
