//! Analytic scenes rendered to depth (the reference geometry of the tests and the built-in demo),
//! and a depth-sensor model for synthetic scans.

mod analytic_scene;
mod demo_scene;
mod ground_truth;
mod mesh_scene;
mod room_generator;
mod sensor_model;
mod trajectory;

pub use analytic_scene::{AnalyticScene, DEFAULT_ALBEDO, Shape};
pub use demo_scene::{demo_camera, demo_room, demo_trajectory};
pub use ground_truth::GroundTruthError;
pub use mesh_scene::{MeshScene, MeshSceneError};
pub use room_generator::{Furniture, FurnitureKind, Opening, ROOM_GENERATOR_VERSION, RoomDescription, WALL_THICKNESS, overlaps};
pub use sensor_model::SensorModel;
pub use trajectory::TrajectoryConfig;
