//! Binary glTF 2.0 (`.glb`) output: metres, +Y up, right-handed.

use std::borrow::Cow;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use gltf_json as json;
use json::validation::{Checked, USize64};

use super::TriMesh;

/// Why a mesh file could not be written.
#[derive(Debug, thiserror::Error)]
pub enum MeshWriteError {
    /// File system error.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// The mesh cannot be stored in this format.
    #[error("{path}: cannot write mesh: {problem}")]
    Unsupported {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        problem: String,
    },
}

/// The glTF frame from our z-up frame: `(x, y, z) ↦ (x, z, −y)`, a rotation of −90° about x,
/// so +z (up) becomes glTF's +Y and handedness and winding are preserved.
#[inline]
pub fn z_up_to_gltf(p: [f32; 3]) -> [f32; 3] {
    [p[0], p[2], -p[1]]
}

fn pad4(buf: &mut Vec<u8>) {
    while !buf.len().is_multiple_of(4) {
        buf.push(0);
    }
}

/// How a GLB is stored.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct GlbOptions {
    /// `KHR_mesh_quantization` (listed in `extensionsRequired`): positions as 16-bit integers
    /// on the mesh's bounding box (dequantised by the node's uniform scale and translation, so
    /// the error is at most half a step of `extent / 65535` per axis), normals as normalised
    /// 8-bit integers, indices as 16 bits where the vertex count allows.
    pub quantize: bool,
    /// `EXT_meshopt_compression` (also required) on top of the quantisation: every buffer view
    /// compressed with meshoptimizer's vertex (version 0) and index (version 1) codecs, the
    /// uncompressed layout kept as a fallback buffer without data. Implies `quantize`.
    pub meshopt: bool,
    /// The voxel size (metres) of the grid the mesh was extracted from, voxel centres at
    /// `index · size` (marching cubes puts two of the three coordinates of every vertex on it):
    /// quantised positions then use a power-of-two subdivision of the voxel aligned to the grid
    /// (1/64 voxel, coarser only where 16 bits do not span the mesh at that step), so grid
    /// coordinates are exact and the delta codecs see regular values; the error stays at most
    /// 1/128 voxel. `None`: the bounding box over 65535.
    pub lattice: Option<f32>,
}

/// The finest subdivision a lattice-aligned quantisation uses: 1/2⁶ of a voxel (finer than
/// gltfpack's default 14 bits over a room-sized mesh, and what compresses best at that precision).
const MAX_LATTICE_SUBDIVISION: u32 = 6;

/// The quantisation step (metres) and origin of a quantised GLB of `mesh` in the glTF frame:
/// positions decode within half a step per axis (step 0 for an empty mesh).
fn quantization_grid(min: [f32; 3], max: [f32; 3], lattice: Option<f32>) -> (f32, [f32; 3]) {
    let extent = (0..3).map(|k| max[k] - min[k]).fold(0.0f32, f32::max);
    if let Some(vs) = lattice.filter(|v| v.is_finite() && *v > 0.0) {
        for k in (0..=MAX_LATTICE_SUBDIVISION).rev() {
            let step = vs / (1u32 << k) as f32;
            let origin = min.map(|m| (m / step).floor() * step);
            // One step of slack for the aligned origin and rounding.
            if (0..3).all(|a| (max[a] - origin[a]) / step <= 65534.0) {
                return (step, origin);
            }
        }
    }
    (extent / 65535.0, min)
}

/// The quantisation step of a quantised GLB of `mesh` written with `options`, metres
/// (positions decode within half a step per axis; 0 for an empty mesh).
pub fn quantization_step(mesh: &TriMesh, options: GlbOptions) -> f32 {
    mesh.bounds().map_or(0.0, |(lo, hi)| {
        let (lo, hi) = (z_up_to_gltf(lo), z_up_to_gltf(hi));
        let (min, max) = ([0, 1, 2].map(|k| lo[k].min(hi[k])), [0, 1, 2].map(|k| lo[k].max(hi[k])));
        quantization_grid(min, max, options.lattice).0
    })
}

/// Encodes `mesh` (z-up metres) as a GLB in memory: one mesh, node and scene; POSITION with
/// min/max, NORMAL, optional COLOR_0 (normalised u8 RGBA), optional custom `_NAME` f32
/// scalars, u32 indices.
pub fn encode_glb(mesh: &TriMesh, generator: &str) -> Result<Vec<u8>, String> {
    encode_glb_with(mesh, generator, GlbOptions::default())
}

/// [`encode_glb`] with storage options.
pub fn encode_glb_with(mesh: &TriMesh, generator: &str, options: GlbOptions) -> Result<Vec<u8>, String> {
    let options = GlbOptions { quantize: options.quantize || options.meshopt, ..options };
    let reordered;
    let mesh = if options.meshopt {
        reordered = reorder_for_compression(mesh)?;
        &reordered
    } else {
        mesh
    };
    if mesh.positions.len() > u32::MAX as usize - 1 {
        return Err(format!("{} vertices exceed the u32 index range", mesh.positions.len()));
    }
    if mesh.triangles.is_empty() {
        return Err("the mesh has no triangles (nothing was observed within the truncation band?)".into());
    }
    let positions: Vec<[f32; 3]> = mesh.positions.iter().map(|&p| z_up_to_gltf(p)).collect();
    let normals: Vec<[f32; 3]> = mesh.normals.iter().map(|&n| z_up_to_gltf(n)).collect();
    let (min, max) = positions.iter().fold(([f32::MAX; 3], [f32::MIN; 3]), |(lo, hi), p| {
        (std::array::from_fn(|k| lo[k].min(p[k])), std::array::from_fn(|k| hi[k].max(p[k])))
    });

    let mut bin: Vec<u8> = Vec::new();
    let mut root = json::Root::default();
    let buffer =
        root.push(json::Buffer { byte_length: USize64(0), name: None, uri: None, extensions: None, extras: Default::default() });
    let view = |root: &mut json::Root, bin: &mut Vec<u8>, bytes: &[u8], stride: Option<usize>, target: json::buffer::Target| {
        pad4(bin);
        let offset = bin.len();
        bin.extend_from_slice(bytes);
        root.push(json::buffer::View {
            buffer,
            byte_length: USize64(bytes.len() as u64),
            byte_offset: Some(USize64(offset as u64)),
            byte_stride: stride.map(json::buffer::Stride),
            name: None,
            target: Some(Checked::Valid(target)),
            extensions: None,
            extras: Default::default(),
        })
    };
    let f32_bytes = |v: &[[f32; 3]]| v.iter().flatten().flat_map(|x| x.to_le_bytes()).collect::<Vec<u8>>();
    let accessor =
        |view, count: usize, ty, comp, normalized, min: Option<json::Value>, max: Option<json::Value>| json::Accessor {
            buffer_view: Some(view),
            byte_offset: None,
            count: USize64(count as u64),
            component_type: Checked::Valid(json::accessor::GenericComponentType(comp)),
            extensions: None,
            extras: Default::default(),
            type_: Checked::Valid(ty),
            min,
            max,
            name: None,
            normalized,
            sparse: None,
        };
    use json::accessor::{ComponentType, Type};
    use json::buffer::Target;

    // Quantised: one uniform step (so normals are not distorted by the node's scale).
    let (step, origin) = quantization_grid(min, max, options.lattice);
    let step = if step > 0.0 { step } else { 1.0 };
    let (pa, na) = if options.quantize {
        let q: Vec<[u16; 3]> = positions
            .iter()
            .map(|p| std::array::from_fn(|k| ((p[k] - origin[k]) / step).round().clamp(0.0, 65535.0) as u16))
            .collect();
        let (qmin, qmax) = q.iter().fold(([u16::MAX; 3], [0u16; 3]), |(lo, hi), p| {
            (std::array::from_fn(|k| lo[k].min(p[k])), std::array::from_fn(|k| hi[k].max(p[k])))
        });
        // Vertex attributes are 4-byte aligned: x, y, z, padding.
        let bytes: Vec<u8> = q.iter().flat_map(|p| [p[0], p[1], p[2], 0]).flat_map(u16::to_le_bytes).collect();
        let pv = view(&mut root, &mut bin, &bytes, Some(8), Target::ArrayBuffer);
        let pa = root.push(accessor(
            pv,
            q.len(),
            Type::Vec3,
            ComponentType::U16,
            false,
            Some(json::Value::from(qmin.to_vec())),
            Some(json::Value::from(qmax.to_vec())),
        ));
        let snorm = |v: f32| (v.clamp(-1.0, 1.0) * 127.0).round() as i8 as u8;
        let bytes: Vec<u8> = normals.iter().flat_map(|n| [snorm(n[0]), snorm(n[1]), snorm(n[2]), 0]).collect();
        let nv = view(&mut root, &mut bin, &bytes, Some(4), Target::ArrayBuffer);
        (pa, root.push(accessor(nv, normals.len(), Type::Vec3, ComponentType::I8, true, None, None)))
    } else {
        let pv = view(&mut root, &mut bin, &f32_bytes(&positions), Some(12), Target::ArrayBuffer);
        let pa = root.push(accessor(
            pv,
            positions.len(),
            Type::Vec3,
            ComponentType::F32,
            false,
            Some(json::Value::from(min.to_vec())),
            Some(json::Value::from(max.to_vec())),
        ));
        let nv = view(&mut root, &mut bin, &f32_bytes(&normals), Some(12), Target::ArrayBuffer);
        (pa, root.push(accessor(nv, normals.len(), Type::Vec3, ComponentType::F32, false, None, None)))
    };
    let mut attributes = BTreeMap::new();
    attributes.insert(Checked::Valid(json::mesh::Semantic::Positions), pa);
    attributes.insert(Checked::Valid(json::mesh::Semantic::Normals), na);
    if let Some(colors) = &mesh.colors {
        let bytes: Vec<u8> = colors.iter().flatten().copied().collect();
        let cv = view(&mut root, &mut bin, &bytes, Some(4), Target::ArrayBuffer);
        let ca = root.push(accessor(cv, colors.len(), Type::Vec4, ComponentType::U8, true, None, None));
        attributes.insert(Checked::Valid(json::mesh::Semantic::Colors(0)), ca);
    }
    for (name, values) in &mesh.scalars {
        if values.len() != mesh.positions.len() {
            return Err(format!("attribute {name}: {} values for {} vertices", values.len(), mesh.positions.len()));
        }
        let bytes: Vec<u8> = values.iter().flat_map(|v| v.to_le_bytes()).collect();
        // The meshopt vertex codec needs a stride.
        let sv = view(&mut root, &mut bin, &bytes, options.meshopt.then_some(4), Target::ArrayBuffer);
        let sa = root.push(accessor(sv, values.len(), Type::Scalar, ComponentType::F32, false, None, None));
        attributes.insert(Checked::Valid(json::mesh::Semantic::Extras(name.clone())), sa);
    }
    let short = options.quantize && mesh.positions.len() <= usize::from(u16::MAX);
    let idx: Vec<u8> = if short {
        mesh.triangles.iter().flatten().flat_map(|&i| (i as u16).to_le_bytes()).collect()
    } else {
        mesh.triangles.iter().flatten().flat_map(|i| i.to_le_bytes()).collect()
    };
    let iv = view(&mut root, &mut bin, &idx, None, Target::ElementArrayBuffer);
    let itype = if short { ComponentType::U16 } else { ComponentType::U32 };
    let ia = root.push(accessor(iv, mesh.triangles.len() * 3, Type::Scalar, itype, false, None, None));
    pad4(&mut bin);
    root.buffers[0].byte_length = USize64(bin.len() as u64);

    let primitive = json::mesh::Primitive {
        attributes,
        extensions: None,
        extras: Default::default(),
        indices: Some(ia),
        material: None,
        mode: Checked::Valid(json::mesh::Mode::Triangles),
        targets: None,
    };
    let m = root.push(json::Mesh {
        extensions: None,
        extras: Default::default(),
        name: Some("scene".into()),
        primitives: vec![primitive],
        weights: None,
    });
    let node = if options.quantize {
        root.extensions_used.push("KHR_mesh_quantization".into());
        root.extensions_required.push("KHR_mesh_quantization".into());
        root.push(json::Node {
            mesh: Some(m),
            name: Some("scene".into()),
            translation: Some(origin),
            scale: Some([step; 3]),
            ..Default::default()
        })
    } else {
        root.push(json::Node { mesh: Some(m), name: Some("scene".into()), ..Default::default() })
    };
    let scene = root.push(json::Scene { extensions: None, extras: Default::default(), name: None, nodes: vec![node] });
    root.scene = Some(scene);
    root.asset = json::Asset { generator: Some(generator.to_string()), version: "2.0".into(), ..Default::default() };

    let (mut json_bytes, bin) = if options.meshopt {
        let value = serde_json::to_value(&root).map_err(|e| e.to_string())?;
        // Normals through the octahedral filter (EXT_meshopt_compression's `OCTAHEDRAL`: two
        // 8-bit components per unit vector, which the vertex codec compresses far better).
        let normal_view = value["accessors"][na.value()]["bufferView"].as_u64();
        let xyzw: Vec<f32> = normals.iter().flat_map(|n| [n[0], n[1], n[2], 0.0]).collect();
        let (value, packed) = meshopt_compress(value, &bin, normal_view.map(|v| (v, xyzw.as_slice())))?;
        (serde_json::to_vec(&value).map_err(|e| e.to_string())?, packed)
    } else {
        (json::serialize::to_vec(&root).map_err(|e| e.to_string())?, bin)
    };
    while json_bytes.len() % 4 != 0 {
        json_bytes.push(b' ');
    }
    let glb = gltf::binary::Glb {
        header: gltf::binary::Header { magic: *b"glTF", version: 2, length: 0 },
        json: Cow::Owned(json_bytes),
        bin: Some(Cow::Owned(bin)),
    };
    glb.to_vec().map_err(|e| e.to_string())
}

/// `mesh` with its triangles in strip-friendly vertex-cache order and its vertices in first-use
/// order (meshoptimizer's `optimizeVertexCacheStrip` and `optimizeVertexFetch`, as gltfpack -cc), which is what makes the
/// meshopt codecs compress well; the same surface, unused vertices dropped.
fn reorder_for_compression(mesh: &TriMesh) -> Result<TriMesh, String> {
    let n = mesh.positions.len();
    let mut work = meshoptimizer_rs::Workspace::new(meshoptimizer_rs::Limits { max_bytes: usize::MAX, max_work: u64::MAX });
    let indices: Vec<u32> = mesh.triangles.iter().flatten().copied().collect();
    let cached = meshoptimizer_rs::optimize_vertex_cache_strip(&indices, n, &mut work).map_err(|e| e.to_string())?;
    let remap = meshoptimizer_rs::optimize_vertex_fetch_remap(&cached, n, &mut work).map_err(|e| e.to_string())?;
    let m = remap.vertex_count;
    let mut order = vec![0usize; m];
    for (old, &new) in remap.remap.iter().enumerate() {
        if (new as usize) < m {
            order[new as usize] = old;
        }
    }
    let pick = |v: &[[f32; 3]]| order.iter().map(|&i| v[i]).collect::<Vec<_>>();
    Ok(TriMesh {
        positions: pick(&mesh.positions),
        normals: pick(&mesh.normals),
        colors: mesh.colors.as_ref().map(|c| order.iter().map(|&i| c[i]).collect()),
        triangles: cached.chunks_exact(3).map(|t| [t[0], t[1], t[2]].map(|i| remap.remap[i as usize])).collect(),
        scalars: mesh.scalars.iter().map(|(k, v)| (k.clone(), order.iter().map(|&i| v[i]).collect())).collect(),
    })
}

/// Compresses every buffer view of a one-buffer glTF with `EXT_meshopt_compression`: the new
/// buffer 0 holds the compressed streams, buffer 1 is the fallback (the uncompressed layout,
/// without data) that the views now point into.
fn meshopt_compress(
    mut root: serde_json::Value,
    bin: &[u8],
    octahedral: Option<(u64, &[f32])>,
) -> Result<(serde_json::Value, Vec<u8>), String> {
    use meshoptimizer_rs::codec::{
        IndexEncoding, VertexEncoding, encode_filter_oct, encode_index_buffer_generic, encode_vertex_buffer,
    };
    const EXT: &str = "EXT_meshopt_compression";
    let mut work = meshoptimizer_rs::Workspace::new(meshoptimizer_rs::Limits { max_bytes: usize::MAX, max_work: u64::MAX });
    let index_type: std::collections::HashMap<u64, u64> = root["accessors"]
        .as_array()
        .map(|a| a.iter().filter_map(|x| Some((x["bufferView"].as_u64()?, x["componentType"].as_u64()?))).collect())
        .unwrap_or_default();
    let mut packed: Vec<u8> = Vec::new();
    let mut filters: Vec<usize> = Vec::new();
    let views = root["bufferViews"].as_array_mut().ok_or("no buffer views")?;
    for (i, v) in views.iter_mut().enumerate() {
        let off = v["byteOffset"].as_u64().unwrap_or(0) as usize;
        let len = v["byteLength"].as_u64().ok_or("a view without a length")? as usize;
        let data = bin.get(off..off + len).ok_or("a view outside the buffer")?;
        let (encoded, stride, count, mode) = if v["target"].as_u64() == Some(34963) {
            let e = IndexEncoding::new(1).map_err(|e| e.to_string())?;
            match index_type.get(&(i as u64)) {
                Some(5123) => {
                    let idx: Vec<u16> = data.chunks_exact(2).map(|b| u16::from_le_bytes([b[0], b[1]])).collect();
                    (encode_index_buffer_generic(&idx, e, &mut work).map_err(|e| e.to_string())?, 2, idx.len(), "TRIANGLES")
                }
                _ => {
                    let idx: Vec<u32> = data.chunks_exact(4).map(|b| u32::from_le_bytes([b[0], b[1], b[2], b[3]])).collect();
                    (encode_index_buffer_generic(&idx, e, &mut work).map_err(|e| e.to_string())?, 4, idx.len(), "TRIANGLES")
                }
            }
        } else {
            let stride = v["byteStride"].as_u64().ok_or("an attribute view without a stride")? as usize;
            let count = len / stride.max(1);
            let e = VertexEncoding::new(0, 0).map_err(|e| e.to_string())?;
            let filtered = match octahedral {
                Some((view, xyzw)) if view == i as u64 && stride == 4 && xyzw.len() == 4 * count => {
                    Some(encode_filter_oct(count, 4, 8, xyzw, &mut work).map_err(|e| e.to_string())?)
                }
                _ => None,
            };
            let data = filtered.as_deref().unwrap_or(data);
            if filtered.is_some() {
                filters.push(i);
            }
            (encode_vertex_buffer(data, count, stride, e, &mut work).map_err(|e| e.to_string())?, stride, count, "ATTRIBUTES")
        };
        pad4(&mut packed);
        let at = packed.len();
        packed.extend_from_slice(&encoded);
        v["buffer"] = 1.into();
        v["extensions"] = serde_json::json!({ EXT: {
            "buffer": 0, "byteOffset": at, "byteLength": encoded.len(), "byteStride": stride, "count": count, "mode": mode,
        }});
        if filters.contains(&i) {
            v["extensions"][EXT]["filter"] = "OCTAHEDRAL".into();
        }
    }
    pad4(&mut packed);
    root["buffers"] = serde_json::json!([
        { "byteLength": packed.len() },
        { "byteLength": bin.len(), "extensions": { EXT: { "fallback": true } } },
    ]);
    for key in ["extensionsUsed", "extensionsRequired"] {
        let list = root[key].as_array_mut().map(std::mem::take).unwrap_or_default();
        let mut list: Vec<serde_json::Value> = list;
        list.push(EXT.into());
        root[key] = serde_json::Value::Array(list);
    }
    Ok((root, packed))
}

/// Writes `mesh` as GLB to `path` atomically.
pub fn write_glb(path: &Path, mesh: &TriMesh, generator: &str) -> Result<(), MeshWriteError> {
    write_glb_with(path, mesh, generator, GlbOptions::default())
}

/// [`write_glb`] with storage options.
pub fn write_glb_with(path: &Path, mesh: &TriMesh, generator: &str, options: GlbOptions) -> Result<(), MeshWriteError> {
    let bytes = encode_glb_with(mesh, generator, options)
        .map_err(|problem| MeshWriteError::Unsupported { path: path.into(), problem })?;
    crate::atomic_write_bytes(path, &bytes).map_err(|source| MeshWriteError::Io { path: path.into(), source })
}
