//! Where a run's scenes came from, saved as `data.json` beside its checkpoints, so that a run
//! (and the bundle exported from it) says what it was trained on, and a resumed run cannot
//! silently continue on other data.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

/// One `--data` source of a run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DataSource {
    /// The folder as given.
    pub path: PathBuf,
    /// `synthetic` (a `dataset.json` folder) or `pair` (one `input.tsdf` + `target.tsdf` folder).
    pub kind: String,
    /// The room generator that made a synthetic dataset (`dataset.json`'s
    /// `room_generator_version`; datasets from before version 2 do not record it: `None`).
    pub room_generator_version: Option<u64>,
    /// Training scenes taken from this source.
    pub train_scenes: usize,
    /// Validation scenes taken from this source.
    pub val_scenes: usize,
    /// FNV-1a 64 (hex) over the scenes' names relative to the source and the byte sizes of
    /// their `input.tsdf` and `target.tsdf`: equal for the same data regenerated elsewhere, and
    /// in practice different for other scenes, generators or input-frame selections (file
    /// sizes, not contents: a change that keeps every size would go unseen).
    pub fingerprint: String,
}

impl DataSource {
    /// Describes `path` given the scene folders taken from it (paths below `path`).
    pub(super) fn describe(path: &Path, kind: &str, train: &[PathBuf], val: &[PathBuf]) -> DataSource {
        let room_generator_version = std::fs::read_to_string(path.join("dataset.json"))
            .ok()
            .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok())
            .and_then(|v| v.get("room_generator_version").and_then(serde_json::Value::as_u64));
        let mut text = String::new();
        for dir in train.iter().chain(val) {
            let name = dir.strip_prefix(path).unwrap_or(dir);
            let size = |f: &str| std::fs::metadata(dir.join(f)).map(|m| m.len()).unwrap_or(0);
            text.push_str(&format!("{}\t{}\t{}\n", name.display(), size("input.tsdf"), size("target.tsdf")));
        }
        DataSource {
            path: path.into(),
            kind: kind.into(),
            room_generator_version,
            train_scenes: train.len(),
            val_scenes: val.len(),
            fingerprint: sgnn_runtime::bundle::fnv1a64_hex(text.as_bytes()),
        }
    }

    /// Whether two descriptions are of the same data (everything but the path).
    pub fn same_data(&self, other: &DataSource) -> bool {
        DataSource { path: other.path.clone(), ..self.clone() } == *other
    }
}
