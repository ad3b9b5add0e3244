//! The runtime's integration tests, one binary (compile time is the scarce resource; this one
//! does not link burn).
//!
//! Every test checks a result against a reference: analytic geometry, a naive re-computation,
//! the Khronos glTF validator, or a read-back through an independent library.

mod support;

mod atomic_output;
mod blend;
mod cli;
mod color;
mod free_space;
mod fusion_analytic;
mod fuzz;
mod gltf_output;
mod golden_bundle;
mod ground_truth;
mod kitchen;
mod mesh_scene;
mod mesh_sphere;
mod readers;
mod room_generator;
mod scene_domain;
mod scene_parts;
mod sensor_model;
mod shipped_model;
mod simplify;
mod sparse_conv;
mod tsdf_file;
mod up_estimate;
mod viewer;
