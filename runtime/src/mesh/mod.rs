//! Meshing: marching cubes over the sparse TSDF, triangle meshes, GLB and PLY output.

mod glb;
mod marching_cubes;
mod mc_tables;
mod mesh_sdf;
mod ply;
mod render;
mod simplify;
mod tri_mesh;
mod triangle_distance;
mod vertex_colors;

pub use glb::{
    GlbOptions, MeshWriteError, encode_glb, encode_glb_with, quantization_step, write_glb, write_glb_with, z_up_to_gltf,
};
pub use marching_cubes::{MeshRangeError, TRUNCATION_MARGIN, marching_cubes};
pub use mesh_sdf::{closest_point_on_triangle, mesh_to_tsdf};
pub use ply::{encode_ply, write_ply};
pub use render::{Frame, Image, View, render, render_panels};
pub use simplify::{SimplifyError, SimplifyReport, simplify_mesh};
pub use tri_mesh::{EdgeReport, TriMesh};
pub use triangle_distance::{TriangleDistance, nearest_in_rings, point_triangle_distance};
pub use vertex_colors::{CREASE_COS, FLAT_COLOR, fill_vertex_colors, to_rgba8};
