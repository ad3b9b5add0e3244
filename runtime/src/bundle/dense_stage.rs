//! The dense coarse stage through tract: the ONNX graph is parsed once and optimised per input
//! shape (a plan for symbolic sizes runs 25–30× slower than one for concrete sizes), with the
//! optimised plans cached by shape. Its matrix products run on the caller's rayon pool.

use std::collections::HashMap;
use std::sync::{Arc, Mutex};

use tract_linalg::multithread::{Executor, multithread_tract_scope};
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
    /// Parses an ONNX model. The protobuf is decoded and its graph's names checked here first
    /// (every graph output and node input is a graph input, an initializer or a node's output),
    /// because the ONNX translator indexes them without checking; a panic of the translator on
    /// any other malformed graph is caught and returned as an error.
    pub fn parse(onnx: &[u8]) -> Result<DenseStage, String> {
        let onnx_parser = tract_onnx::onnx();
        let proto = onnx_parser.proto_model_for_read(&mut &onnx[..]).map_err(|e| format!("{e:#}"))?;
        let graph = proto.graph.as_ref().ok_or("the model has no graph")?;
        let mut known: std::collections::HashSet<&str> = graph.input.iter().map(|i| i.name.as_str()).collect();
        known.extend(graph.initializer.iter().map(|t| t.name.as_str()));
        for node in &graph.node {
            known.extend(node.output.iter().map(String::as_str));
        }
        for node in &graph.node {
            if let Some(i) = node.input.iter().find(|i| !i.is_empty() && !known.contains(i.as_str())) {
                return Err(format!("node {:?} reads {i:?}, which nothing in the graph produces", node.name));
            }
        }
        if let Some(o) = graph.output.iter().find(|o| !known.contains(o.name.as_str())) {
            return Err(format!("graph output {:?} is produced by no node", o.name));
        }
        let model = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| onnx_parser.model_for_proto_model(&proto)))
            .map_err(|_| "the ONNX translator failed on this graph (a malformed model)".to_string())?
            .map_err(|e| format!("{e:#}"))?;
        Ok(DenseStage { model, plans: Mutex::new(HashMap::new()) })
    }

    fn plan(&self, shape: [usize; 5]) -> Result<Arc<TypedRunnableModel>, String> {
        if let Some(p) = self.plans.lock().map_err(|_| "plan cache poisoned")?.get(&shape) {
            return Ok(p.clone());
        }
        let optimise = || {
            self.model
                .clone()
                .with_input_fact(0, f32::fact(shape).into())
                .and_then(|m| m.into_optimized())
                .and_then(|m| m.into_runnable())
        };
        let plan = std::panic::catch_unwind(std::panic::AssertUnwindSafe(optimise))
            .map_err(|_| format!("optimising the dense stage for shape {shape:?}: the optimiser failed on this model"))?
            .map_err(|e| format!("optimising the dense stage for shape {shape:?}: {e:#}"))?;
        self.plans.lock().map_err(|_| "plan cache poisoned")?.insert(shape, plan.clone());
        Ok(plan)
    }

    /// Runs the stage on `[1, C, X, Y, Z]` data; returns every output's shape and values.
    pub fn run(&self, shape: [usize; 5], data: Vec<f32>) -> Result<Vec<DenseOutputTensor>, String> {
        let plan = self.plan(shape)?;
        let input = Tensor::from_shape(&shape, &data).map_err(|e| format!("{e:#}"))?;
        // tract's matrix products on the caller's rayon pool (`--threads`): each output tile is
        // computed whole by one thread, so the values do not depend on the thread count.
        let run = || plan.run(tvec!(input.into()));
        let outputs =
            multithread_tract_scope(Executor::RayonGlobal, run).map_err(|e| format!("running the dense stage: {e:#}"))?;
        outputs
            .iter()
            .map(|o| {
                let view = o.to_plain_array_view::<f32>().map_err(|e| format!("{e:#}"))?;
                Ok((view.shape().to_vec(), view.iter().copied().collect()))
            })
            .collect()
    }
}
