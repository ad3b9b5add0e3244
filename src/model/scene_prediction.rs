//! Whole-scene prediction through burn (batch 1, inference mode), in the runtime's
//! [`PlanResult`] form so that burn and the portable runtime compare directly.

use burn::tensor::{Device, Tensor};
use sgnn_runtime::bundle::{LevelResult, PlanResult, SceneInput};
use sgnn_runtime::sparse::{CoordError, KernelMapCache};

use super::Sgnn;

fn values<const D: usize>(t: &Tensor<D>) -> Vec<f32> {
    t.clone().into_data().convert::<f32>().try_into_vec::<f32>().unwrap_or_default()
}

impl Sgnn {
    /// Predicts a whole scene (see [`sgnn_runtime::bundle::scene_input`]) with every level.
    /// The model should be in inference mode (on a plain device, or after `valid()`).
    pub fn predict_scene(&self, scene: &SceneInput) -> Result<PlanResult, CoordError> {
        let device = Device::flex();
        let input = Sgnn::input(scene.sites.clone(), scene.tsdf.clone(), std::slice::from_ref(&scene.free_space), &device)?;
        let maps = KernelMapCache::new();
        let run = vec![true; self.levels() + 1];
        let t = std::time::Instant::now();
        // Whole scenes are not capped (as exported bundles are not).
        let out = self
            .forward_with_pruning(&input, 1, scene.dims, &run, &maps, &mut |_, l| sgnn_runtime::bundle::keep_rows(l, 0.0, 0))?;
        let scale = 1usize << (self.levels() - 1);
        let levels = out
            .levels
            .iter()
            .enumerate()
            .map(|(i, l)| LevelResult { level: i + 1, set: l.set.clone(), occ: values(&l.occ), sdf: values(&l.sdf) })
            .collect();
        Ok(PlanResult {
            dense_dims: scene.dims.map(|d| d / scale),
            dense_occ: values(&out.dense.occ),
            dense_sdf: values(&out.dense.sdf),
            levels,
            surface: out.surface.as_ref().map(|(s, v)| (s.clone(), values(v))),
            stages: vec![("burn forward".into(), t.elapsed().as_secs_f64())],
            kernel_maps: maps.stats(),
        })
    }
}
