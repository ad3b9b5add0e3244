//! Training data: input/target TSDF pairs from real scans, and synthetic scenes with ground truth.

mod scan_pair;
mod synthetic;

pub use scan_pair::{PairError, PairOptions, PairReport, ScanPair, make_scan_pair};
pub use synthetic::{GenerateError, GenerateOptions, generate_dataset, split_of};
