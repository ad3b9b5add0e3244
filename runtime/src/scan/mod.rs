//! RGB-D scan readers: depth images, poses, intrinsics, four folder layouts, frame subsets, and
//! the up direction estimated from the cameras and the floor.

mod color_frames;
mod color_image;
mod depth_image;
mod depth_profile;
mod frame_selection;
#[allow(clippy::module_inception)]
mod scan;
mod scan_layout;
mod scan_writer;
mod stray_frames;
mod text_matrix;
mod tum;
mod up_estimate;

pub use color_image::{ColorImage, ColorImageError, MAX_COLOR_FILE_BYTES, MAX_COLOR_PIXELS, linear_to_srgb, srgb_to_linear};
pub use depth_image::{DepthEncoding, DepthImage, DepthImageError, MAX_DEPTH_PIXELS};
pub use depth_profile::{DEPTH_PROFILE_FRAMES, DepthProfile};
pub use frame_selection::{DEFAULT_SELECTION_SEED, FrameSelection, FrameSelectionError};
pub use scan::{Frame, Scan, ScanError, ScanOptions, SkippedFrame};
pub use scan_layout::ScanLayout;
pub use scan_writer::{ScanWriteError, ScanWriter};
pub use stray_frames::{STRAY_LINK_M, split_stray_frames};
pub use text_matrix::{read_camera_matrix, read_gravity, read_numbers};
pub use tum::{FREIBURG_INTRINSICS, TUM_DEPTH_SCALE, TUM_MAX_TIME_DIFFERENCE, freiburg_camera};
pub use up_estimate::{UP_ESTIMATE_FRAMES, UpEstimate, estimate_scan_up, estimate_up, up_from_cameras};
