//! Builds a bundle's layer plan and weight table from the burn modules (batch norm folded).

use burn::nn::Linear;
use sgnn_runtime::bundle::{ConvKind, PlanOp, Weights};

use crate::sparse::{BnRelu, SparseConv, SparseConvKind};

fn values<const D: usize>(t: burn::tensor::Tensor<D>) -> (Vec<usize>, Vec<f32>) {
    let dims = t.dims().to_vec();
    (dims, t.into_data().convert::<f32>().try_into_vec::<f32>().unwrap_or_default())
}

/// The plan and weights under construction.
#[derive(Debug, Default)]
pub struct PlanBuilder {
    /// Ops so far.
    pub ops: Vec<PlanOp>,
    /// Weights so far.
    pub weights: Weights,
    next: usize,
}

impl PlanBuilder {
    /// A fresh register name.
    fn reg(&mut self, hint: &str) -> String {
        self.next += 1;
        format!("r{}.{hint}", self.next)
    }

    /// Starts a timed stage.
    pub fn stage(&mut self, name: &str) {
        self.ops.push(PlanOp::Stage { name: name.into() });
    }

    /// The input register.
    pub fn input(&mut self) -> String {
        let output = self.reg("input");
        self.ops.push(PlanOp::Input { output: output.clone() });
        output
    }

    /// A convolution, optionally with the batch norm (+ ReLU) that follows it folded in.
    pub fn conv(&mut self, input: &str, conv: &SparseConv, fold: Option<&BnRelu>, name: &str) -> String {
        let (shape, mut w) = conv.weight_values();
        let bias = fold.map(|bn| {
            let (scale, shift) = bn.scale_shift();
            let co = shape[2];
            for row in w.chunks_exact_mut(co.max(1)) {
                row.iter_mut().zip(&scale).for_each(|(v, s)| *v *= s);
            }
            let b = format!("{name}.bias");
            self.weights.insert(&b, vec![co], shift);
            b
        });
        let weight = format!("{name}.weight");
        self.weights.insert(&weight, shape, w);
        let output = self.reg(name);
        let kind = match conv.kind() {
            SparseConvKind::Submanifold => ConvKind::Submanifold,
            SparseConvKind::Down => ConvKind::Down,
        };
        self.ops.push(PlanOp::Conv { input: input.into(), output: output.clone(), kind, weight, bias, relu: fold.is_some() });
        output
    }

    /// Batch norm + ReLU as a per-channel affine.
    pub fn affine(&mut self, input: &str, bn: &BnRelu, name: &str) -> String {
        let (scale, shift) = bn.scale_shift();
        let (s, t) = (format!("{name}.scale"), format!("{name}.shift"));
        self.weights.insert(&s, vec![scale.len()], scale);
        self.weights.insert(&t, vec![shift.len()], shift);
        let output = self.reg(name);
        self.ops.push(PlanOp::Affine { input: input.into(), output: output.clone(), scale: s, shift: t, relu: true });
        output
    }

    /// A linear head.
    pub fn linear(&mut self, input: &str, lin: &Linear, name: &str) -> String {
        let (shape, w) = values(lin.weight.val());
        let b = lin.bias.as_ref().map(|b| values(b.val()).1).unwrap_or_else(|| vec![0.0; shape[1]]);
        let (wn, bn) = (format!("{name}.weight"), format!("{name}.bias"));
        self.weights.insert(&wn, shape, w);
        self.weights.insert(&bn, vec![b.len()], b);
        let output = self.reg(name);
        self.ops.push(PlanOp::Linear { input: input.into(), output: output.clone(), weight: wn, bias: bn });
        output
    }

    /// Pushes `op` built from a fresh output register named after `hint`.
    pub fn push(&mut self, hint: &str, op: impl FnOnce(String) -> PlanOp) -> String {
        let output = self.reg(hint);
        self.ops.push(op(output.clone()));
        output
    }

    /// Pushes an op without output.
    pub fn mark(&mut self, op: PlanOp) {
        self.ops.push(op);
    }

    /// Fresh names for the dense stage's three outputs.
    pub fn dense_outputs(&mut self) -> [String; 3] {
        [self.reg("dense.occ"), self.reg("dense.sdf"), self.reg("dense.features")]
    }
}
