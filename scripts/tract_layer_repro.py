#!/usr/bin/env python3
"""Minimal reproduction of tract's slow 3-D convolutions at large grids (the dense stage's layers
one by one): writes single-layer ONNX models (the shapes the dense stage of models/default has on
a 32×32×64 coarse grid) into OUT and times them in onnxruntime on one thread.

    scripts/tract_layer_repro.py OUT        (run by scripts/tract_layer_repro.sh)

Prints one line per model: name, input channels, grid, onnxruntime median ms.
"""
import sys
import time

import numpy as np
import onnx
import onnxruntime as ort
from onnx import TensorProto, helper, numpy_helper

# name, op, input channels, output channels, input grid (the dense stage's layers)
LAYERS = [
    ("conv_4x4x4_s2_16to24", "Conv", 16, 24, [32, 32, 64]),
    ("conv_4x4x4_s2_24to32", "Conv", 24, 32, [16, 16, 32]),
    ("convtranspose_4x4x4_s2_64to32", "ConvTranspose", 64, 32, [8, 8, 16]),
    ("convtranspose_4x4x4_s2_56to28", "ConvTranspose", 56, 28, [16, 16, 32]),
]


def write(out, name, op, cin, cout, grid, rng):
    shape = (cout, cin, 4, 4, 4) if op == "Conv" else (cin, cout, 4, 4, 4)
    w = (rng.standard_normal(shape) * 0.05).astype(np.float32)
    b = np.zeros(cout, np.float32)
    node = helper.make_node(op, ["x", "w", "b"], ["y"], kernel_shape=[4, 4, 4], strides=[2, 2, 2], pads=[1] * 6)
    graph = helper.make_graph(
        [node],
        name,
        [helper.make_tensor_value_info("x", TensorProto.FLOAT, [1, cin] + grid)],
        [helper.make_tensor_value_info("y", TensorProto.FLOAT, None)],
        [numpy_helper.from_array(w, "w"), numpy_helper.from_array(b, "b")],
    )
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 13)])
    model.ir_version = 8
    onnx.save(model, f"{out}/{name}.onnx")


def main():
    out = sys.argv[1]
    rng = np.random.default_rng(0)
    for name, op, cin, cout, grid in LAYERS:
        write(out, name, op, cin, cout, grid, rng)
        so = ort.SessionOptions()
        so.intra_op_num_threads = 1
        s = ort.InferenceSession(f"{out}/{name}.onnx", so, providers=["CPUExecutionProvider"])
        x = np.maximum(rng.standard_normal([1, cin] + grid).astype(np.float32), 0)
        s.run(None, {"x": x})
        ts = []
        for _ in range(7):
            t = time.perf_counter()
            s.run(None, {"x": x})
            ts.append(time.perf_counter() - t)
        macs = cin * cout * 64 * np.prod(grid) / (8 if op == "Conv" else 1)
        print(name, cin, ",".join(map(str, grid)), f"{sorted(ts)[3] * 1e3:.2f}", f"{2 * macs / 1e9:.3f}")


if __name__ == "__main__":
    main()
