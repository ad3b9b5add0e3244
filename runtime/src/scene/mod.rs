//! Analytic scenes rendered to depth: the reference geometry of the tests and the built-in demo.

mod analytic_scene;
mod demo_scene;

pub use analytic_scene::{AnalyticScene, Shape};
pub use demo_scene::{demo_camera, demo_room, demo_trajectory};
