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

/// Encodes `mesh` (z-up metres) as a GLB in memory: one mesh, node and scene; POSITION with
/// min/max, NORMAL, optional COLOR_0 (normalised u8 RGBA), optional custom `_NAME` f32
/// scalars, u32 indices.
pub fn encode_glb(mesh: &TriMesh, generator: &str) -> Result<Vec<u8>, String> {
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
    let na = root.push(accessor(nv, normals.len(), Type::Vec3, ComponentType::F32, false, None, None));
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
        let sv = view(&mut root, &mut bin, &bytes, None, Target::ArrayBuffer);
        let sa = root.push(accessor(sv, values.len(), Type::Scalar, ComponentType::F32, false, None, None));
        attributes.insert(Checked::Valid(json::mesh::Semantic::Extras(name.clone())), sa);
    }
    let idx: Vec<u8> = mesh.triangles.iter().flatten().flat_map(|i| i.to_le_bytes()).collect();
    let iv = view(&mut root, &mut bin, &idx, None, Target::ElementArrayBuffer);
    let ia = root.push(accessor(iv, mesh.triangles.len() * 3, Type::Scalar, ComponentType::U32, false, None, None));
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
    let node = root.push(json::Node { mesh: Some(m), name: Some("scene".into()), ..Default::default() });
    let scene = root.push(json::Scene { extensions: None, extras: Default::default(), name: None, nodes: vec![node] });
    root.scene = Some(scene);
    root.asset = json::Asset { generator: Some(generator.to_string()), version: "2.0".into(), ..Default::default() };

    let mut json_bytes = json::serialize::to_vec(&root).map_err(|e| e.to_string())?;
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

/// Writes `mesh` as GLB to `path` atomically.
pub fn write_glb(path: &Path, mesh: &TriMesh, generator: &str) -> Result<(), MeshWriteError> {
    let bytes = encode_glb(mesh, generator).map_err(|problem| MeshWriteError::Unsupported { path: path.into(), problem })?;
    crate::atomic_write_bytes(path, &bytes).map_err(|source| MeshWriteError::Io { path: path.into(), source })
}
