//! The dense coarse stage through tract: the ONNX graph is parsed once and optimised per input
//! shape (a plan for symbolic sizes runs 25–30× slower than one for concrete sizes), with the
//! optimised plans cached by shape.

use std::collections::HashMap;
use std::sync::{Arc, Mutex};

use tract_onnx::prelude::*;

/// One output of the dense stage: shape and values (row-major).
pub type DenseOutputTensor = (Vec<usize>, Vec<f32>);

/// The parsed dense stage with a per-shape plan cache.
pub struct DenseStage {
    model: InferenceModel,
    plans: Mutex<HashMap<[usize; 5], Arc<TypedRunnableModel>>>,
}

impl std::fmt::Debug for DenseStage {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "DenseStage({} cached plans)", self.plans.lock().map(|p| p.len()).unwrap_or(0))
    }
}

impl DenseStage {
    /// Parses an ONNX model.
    pub fn parse(onnx: &[u8]) -> Result<DenseStage, String> {
        let model = tract_onnx::onnx().model_for_read(&mut &onnx[..]).map_err(|e| format!("{e:#}"))?;
        Ok(DenseStage { model, plans: Mutex::new(HashMap::new()) })
    }

    fn plan(&self, shape: [usize; 5]) -> Result<Arc<TypedRunnableModel>, String> {
        if let Some(p) = self.plans.lock().map_err(|_| "plan cache poisoned")?.get(&shape) {
            return Ok(p.clone());
        }
        let plan = self
            .model
            .clone()
            .with_input_fact(0, f32::fact(shape).into())
            .and_then(|m| m.into_optimized())
            .and_then(|m| m.into_runnable())
            .map_err(|e| format!("optimising the dense stage for shape {shape:?}: {e:#}"))?;
        self.plans.lock().map_err(|_| "plan cache poisoned")?.insert(shape, plan.clone());
        Ok(plan)
    }

    /// Runs the stage on `[1, C, X, Y, Z]` data; returns every output's shape and values.
    pub fn run(&self, shape: [usize; 5], data: Vec<f32>) -> Result<Vec<DenseOutputTensor>, String> {
        let plan = self.plan(shape)?;
        let input = Tensor::from_shape(&shape, &data).map_err(|e| format!("{e:#}"))?;
        let outputs = plan.run(tvec!(input.into())).map_err(|e| format!("running the dense stage: {e:#}"))?;
        outputs
            .iter()
            .map(|o| {
                let view = o.to_plain_array_view::<f32>().map_err(|e| format!("{e:#}"))?;
                Ok((view.shape().to_vec(), view.iter().copied().collect()))
            })
            .collect()
    }
}
