//! Triangle meshes (OBJ, PLY) as scenes: depth by ray casting through a bounding-volume
//! hierarchy, so scanned or modelled meshes can be rendered like the procedural rooms.

use std::path::{Path, PathBuf};

use crate::geometry::{CameraToWorld, PinholeIntrinsics, Vec3};
use crate::mesh::TriMesh;
use crate::scan::DepthImage;

/// Why a mesh could not be loaded.
#[derive(Debug, thiserror::Error)]
pub enum MeshSceneError {
    /// The file could not be read.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// The file is malformed.
    #[error("{path}: {what}")]
    Format {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        what: String,
    },
}

#[derive(Clone, Copy, Debug)]
struct Node {
    lo: [f64; 3],
    hi: [f64; 3],
    /// Leaf: first triangle and count; inner: left child index (right = left + 1), count 0.
    first: u32,
    count: u32,
}

/// A mesh with its BVH (positions in metres, z up).
#[derive(Clone, Debug)]
pub struct MeshScene {
    /// The mesh (triangles reordered for the hierarchy).
    pub mesh: TriMesh,
    nodes: Vec<Node>,
}

fn tri_bounds(m: &TriMesh, t: [u32; 3]) -> ([f64; 3], [f64; 3]) {
    let mut lo = [f64::INFINITY; 3];
    let mut hi = [f64::NEG_INFINITY; 3];
    for i in t {
        let p = m.positions[i as usize];
        for k in 0..3 {
            lo[k] = lo[k].min(p[k] as f64);
            hi[k] = hi[k].max(p[k] as f64);
        }
    }
    (lo, hi)
}

/// Möller–Trumbore: the ray parameter of the hit, if any (`t > 1e-9`).
fn ray_triangle(o: Vec3, d: Vec3, a: Vec3, b: Vec3, c: Vec3) -> Option<f64> {
    let (e1, e2) = (b - a, c - a);
    let p = d.cross(e2);
    let det = e1.dot(p);
    if det.abs() < 1e-14 {
        return None;
    }
    let inv = 1.0 / det;
    let s = o - a;
    let u = s.dot(p) * inv;
    if !(0.0..=1.0).contains(&u) {
        return None;
    }
    let q = s.cross(e1);
    let v = d.dot(q) * inv;
    if v < 0.0 || u + v > 1.0 {
        return None;
    }
    let t = e2.dot(q) * inv;
    (t > 1e-9).then_some(t)
}

fn slab(o: Vec3, inv: Vec3, lo: [f64; 3], hi: [f64; 3]) -> Option<f64> {
    let (mut t0, mut t1) = (0.0f64, f64::INFINITY);
    for (oo, ii, l, h) in [(o.x, inv.x, lo[0], hi[0]), (o.y, inv.y, lo[1], hi[1]), (o.z, inv.z, lo[2], hi[2])] {
        let (a, b) = ((l - oo) * ii, (h - oo) * ii);
        let (a, b) = if a.is_nan() || b.is_nan() { (f64::NEG_INFINITY, f64::INFINITY) } else { (a.min(b), a.max(b)) };
        t0 = t0.max(a);
        t1 = t1.min(b);
    }
    (t0 <= t1).then_some(t0)
}

impl MeshScene {
    /// Builds the hierarchy (median splits on the longest axis, leaves of ≤ 4 triangles).
    pub fn new(mut mesh: TriMesh) -> MeshScene {
        let mut tris = std::mem::take(&mut mesh.triangles);
        let mut nodes = Vec::with_capacity(2 * tris.len() / 4 + 1);
        nodes.push(Node { lo: [0.0; 3], hi: [0.0; 3], first: 0, count: 0 });
        let mut stack = vec![(0usize, 0usize, tris.len())];
        while let Some((ni, start, end)) = stack.pop() {
            let mut lo = [f64::INFINITY; 3];
            let mut hi = [f64::NEG_INFINITY; 3];
            for &t in &tris[start..end] {
                let (l, h) = tri_bounds(&mesh, t);
                for k in 0..3 {
                    lo[k] = lo[k].min(l[k]);
                    hi[k] = hi[k].max(h[k]);
                }
            }
            if end - start <= 4 {
                nodes[ni] = Node { lo, hi, first: start as u32, count: (end - start) as u32 };
                continue;
            }
            let axis = (0..3).max_by(|&a, &b| (hi[a] - lo[a]).total_cmp(&(hi[b] - lo[b]))).unwrap_or(0);
            let key = |t: &[u32; 3]| t.iter().map(|&i| mesh.positions[i as usize][axis] as f64).sum::<f64>();
            let mid = (start + end) / 2;
            tris[start..end].select_nth_unstable_by(mid - start, |a, b| key(a).total_cmp(&key(b)));
            let left = nodes.len();
            nodes.push(Node { lo: [0.0; 3], hi: [0.0; 3], first: 0, count: 0 });
            nodes.push(Node { lo: [0.0; 3], hi: [0.0; 3], first: 0, count: 0 });
            nodes[ni] = Node { lo, hi, first: left as u32, count: 0 };
            stack.push((left, start, mid));
            stack.push((left + 1, mid, end));
        }
        mesh.triangles = tris;
        MeshScene { mesh, nodes }
    }

    /// The nearest hit of the ray `o + t·d`, `t > 0`.
    pub fn intersect(&self, o: Vec3, d: Vec3) -> Option<f64> {
        if self.mesh.triangles.is_empty() {
            return None;
        }
        let inv = Vec3::new(1.0 / d.x, 1.0 / d.y, 1.0 / d.z);
        let v = |i: u32| {
            let p = self.mesh.positions[i as usize];
            Vec3::new(p[0] as f64, p[1] as f64, p[2] as f64)
        };
        let mut best = f64::INFINITY;
        let mut stack = vec![0usize];
        while let Some(ni) = stack.pop() {
            let n = self.nodes[ni];
            match slab(o, inv, n.lo, n.hi) {
                Some(t) if t < best => {}
                _ => continue,
            }
            if n.count > 0 {
                for t in &self.mesh.triangles[n.first as usize..(n.first + n.count) as usize] {
                    if let Some(h) = ray_triangle(o, d, v(t[0]), v(t[1]), v(t[2])) {
                        best = best.min(h);
                    }
                }
            } else {
                stack.push(n.first as usize);
                stack.push(n.first as usize + 1);
            }
        }
        best.is_finite().then_some(best)
    }

    /// Ray-cast depth image (camera z, metres; 0 where nothing is hit within `max_depth`).
    pub fn render_depth(&self, k: &PinholeIntrinsics, pose: &CameraToWorld, max_depth: f64) -> DepthImage {
        super::analytic_scene::cast_depth(k, pose, max_depth, |o, d| self.intersect(o, d))
    }

    /// Loads an OBJ (`v`, `f`; polygons fanned) or PLY (ASCII or binary little-endian; vertex
    /// `x y z` float or double, faces as a list of int/uint indices). `y_up` rotates a Y-up mesh
    /// to our z-up frame (`(x, y, z) ↦ (x, −z, y)`).
    pub fn load(path: &Path, y_up: bool) -> Result<MeshScene, MeshSceneError> {
        let bytes = std::fs::read(path).map_err(|source| MeshSceneError::Io { path: path.into(), source })?;
        let fmt = |what: String| MeshSceneError::Format { path: path.into(), what };
        let ext = path.extension().map(|e| e.to_string_lossy().to_ascii_lowercase()).unwrap_or_default();
        let (mut positions, triangles) = match ext.as_str() {
            "obj" => parse_obj(&bytes).map_err(fmt)?,
            "ply" => parse_ply(&bytes).map_err(fmt)?,
            _ => return Err(fmt("expected a .obj or .ply mesh".into())),
        };
        if triangles.is_empty() {
            return Err(fmt("no triangles".into()));
        }
        if let Some(t) = triangles.iter().find(|t| t.iter().any(|&i| i as usize >= positions.len())) {
            return Err(fmt(format!("face {t:?} indexes past {} vertices", positions.len())));
        }
        if positions.iter().flatten().any(|v| !v.is_finite()) {
            return Err(fmt("a vertex coordinate is not finite".into()));
        }
        if y_up {
            positions.iter_mut().for_each(|p| *p = [p[0], -p[2], p[1]]);
        }
        let n = positions.len();
        Ok(MeshScene::new(TriMesh { positions, normals: vec![[0.0; 3]; n], colors: None, triangles, scalars: Vec::new() }))
    }
}

type Parsed = (Vec<[f32; 3]>, Vec<[u32; 3]>);

fn parse_obj(bytes: &[u8]) -> Result<Parsed, String> {
    let text = std::str::from_utf8(bytes).map_err(|_| "not UTF-8 text".to_string())?;
    let (mut v, mut f) = (Vec::new(), Vec::new());
    for (ln, line) in text.lines().enumerate() {
        let mut it = line.split_whitespace();
        match it.next() {
            Some("v") => {
                let c: Vec<f32> =
                    it.take(3).map(str::parse).collect::<Result<_, _>>().map_err(|e| format!("line {}: {e}", ln + 1))?;
                let [x, y, z] = c[..] else { return Err(format!("line {}: a vertex needs 3 coordinates", ln + 1)) };
                v.push([x, y, z]);
            }
            Some("f") => {
                let idx: Vec<u32> = it
                    .map(|tok| {
                        let i: i64 = tok.split('/').next().unwrap_or("").parse().map_err(|e| format!("line {}: {e}", ln + 1))?;
                        let i = if i < 0 { v.len() as i64 + i } else { i - 1 };
                        u32::try_from(i).map_err(|_| format!("line {}: index {tok} out of range", ln + 1))
                    })
                    .collect::<Result<_, _>>()?;
                if idx.len() < 3 {
                    return Err(format!("line {}: a face needs 3 vertices", ln + 1));
                }
                for k in 1..idx.len() - 1 {
                    f.push([idx[0], idx[k], idx[k + 1]]);
                }
            }
            _ => {}
        }
    }
    Ok((v, f))
}

fn parse_ply(bytes: &[u8]) -> Result<Parsed, String> {
    let end = bytes.windows(11).position(|w| w == b"end_header\n").ok_or("no end_header")? + 11;
    let header = std::str::from_utf8(&bytes[..end]).map_err(|_| "header is not text")?;
    if !header.starts_with("ply") {
        return Err("not a PLY file".into());
    }
    let (mut binary, mut nv, mut nf) = (false, 0usize, 0usize);
    let mut vprops: Vec<(String, String)> = Vec::new();
    let mut face_types = ("uchar".to_string(), "int".to_string());
    let mut element = String::new();
    for line in header.lines() {
        let w: Vec<&str> = line.split_whitespace().collect();
        match w.as_slice() {
            ["format", "binary_little_endian", ..] => binary = true,
            ["format", "ascii", ..] => binary = false,
            ["format", f, ..] => return Err(format!("unsupported PLY format {f}")),
            ["element", name, n] => {
                element = name.to_string();
                let n: usize = n.parse().map_err(|_| format!("bad element count {n}"))?;
                if *name == "vertex" {
                    nv = n;
                } else if *name == "face" {
                    nf = n;
                }
            }
            ["property", "list", c, i, _] if element == "face" => face_types = (c.to_string(), i.to_string()),
            ["property", t, name] if element == "vertex" => vprops.push((t.to_string(), name.to_string())),
            _ => {}
        }
    }
    let size = |t: &str| match t {
        "char" | "uchar" | "int8" | "uint8" => Some(1),
        "short" | "ushort" | "int16" | "uint16" => Some(2),
        "int" | "uint" | "float" | "int32" | "uint32" | "float32" => Some(4),
        "double" | "float64" => Some(8),
        _ => None,
    };
    let pos = |n: &str| vprops.iter().position(|(_, p)| p == n).ok_or(format!("no vertex property {n}"));
    let (ix, iy, iz) = (pos("x")?, pos("y")?, pos("z")?);
    // Counts come from the header: reserve no more than the data could hold (a vertex or face
    // takes at least one byte).
    let data = bytes.len() - end;
    let mut v = Vec::with_capacity(nv.min(data));
    let mut f = Vec::with_capacity(nf.min(data));
    if binary {
        let read = |b: &[u8], t: &str| -> Option<f64> {
            Some(match t {
                "char" | "int8" => b[0] as i8 as f64,
                "uchar" | "uint8" => b[0] as f64,
                "short" | "int16" => i16::from_le_bytes([b[0], b[1]]) as f64,
                "ushort" | "uint16" => u16::from_le_bytes([b[0], b[1]]) as f64,
                "int" | "int32" => i32::from_le_bytes(b[..4].try_into().ok()?) as f64,
                "uint" | "uint32" => u32::from_le_bytes(b[..4].try_into().ok()?) as f64,
                "float" | "float32" => f32::from_le_bytes(b[..4].try_into().ok()?) as f64,
                "double" | "float64" => f64::from_le_bytes(b[..8].try_into().ok()?),
                _ => return None,
            })
        };
        let mut at = end;
        for _ in 0..nv {
            let mut vals = Vec::with_capacity(vprops.len());
            for (t, _) in &vprops {
                let s = size(t).ok_or(format!("unsupported type {t}"))?;
                let b = bytes.get(at..at + s).ok_or("truncated vertex data")?;
                vals.push(read(b, t).ok_or("bad vertex value")?);
                at += s;
            }
            v.push([vals[ix] as f32, vals[iy] as f32, vals[iz] as f32]);
        }
        let (cs, is) = (size(&face_types.0).ok_or("bad face count type")?, size(&face_types.1).ok_or("bad face index type")?);
        for _ in 0..nf {
            let c = read(bytes.get(at..at + cs).ok_or("truncated face data")?, &face_types.0).ok_or("bad count")? as usize;
            at += cs;
            let mut idx = Vec::with_capacity(c.min((bytes.len() - at.min(bytes.len())) / is.max(1)));
            for _ in 0..c {
                idx.push(read(bytes.get(at..at + is).ok_or("truncated face data")?, &face_types.1).ok_or("bad index")? as u32);
                at += is;
            }
            for k in 1..idx.len().saturating_sub(1) {
                f.push([idx[0], idx[k], idx[k + 1]]);
            }
        }
    } else {
        let body = std::str::from_utf8(&bytes[end..]).map_err(|_| "ASCII body is not text")?;
        let mut lines = body.lines().filter(|l| !l.trim().is_empty());
        for _ in 0..nv {
            let vals: Vec<f64> = lines
                .next()
                .ok_or("truncated vertex list")?
                .split_whitespace()
                .map(str::parse)
                .collect::<Result<_, _>>()
                .map_err(|e| format!("{e}"))?;
            if vals.len() < vprops.len() {
                return Err("a vertex line is short".into());
            }
            v.push([vals[ix] as f32, vals[iy] as f32, vals[iz] as f32]);
        }
        for _ in 0..nf {
            let vals: Vec<u32> = lines
                .next()
                .ok_or("truncated face list")?
                .split_whitespace()
                .map(str::parse)
                .collect::<Result<_, _>>()
                .map_err(|e| format!("{e}"))?;
            let idx = vals.get(1..).unwrap_or(&[]);
            for k in 1..idx.len().saturating_sub(1) {
                f.push([idx[0], idx[k], idx[k + 1]]);
            }
        }
    }
    Ok((v, f))
}
