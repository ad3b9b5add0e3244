//! Training data: input/target TSDF pairs from scans.

mod scan_pair;

pub use scan_pair::{PairError, PairOptions, PairReport, ScanPair, make_scan_pair};
