#!/usr/bin/env python3
"""A bundle's layer plan executed in PyTorch on CPU — the peer of runtime/benches/sparse_stages.rs.

Reads the bundle (manifest.json, sparse.safetensors parsed by hand, dense.onnx through
onnxruntime) and the network input the Rust side wrote, runs every op of the plan with
PyTorch tensors — sparse convolutions as gather → mm → index_add_ over kernel maps built by
sort + searchsorted (the implementation of scripts/bench_sparse_conv_peers.py) — times each
stage (one warm-up, then --reps runs, medians) at 1 and 2 threads, and compares every level's
sites and values with the runtime's outputs. Prints one JSON line per thread count.

    python sparse_plan_torch.py BUNDLE OUT_DIR [--threads 1 2] [--reps 3]

Semantics follow runtime/src/bundle/executor.rs: coordinates are local, at each set's own
stride; submanifold weights are [27, Cin, Cout] over offsets dx-major (dx, dy, dz in −1..1);
the strided conv's weight slice is the child index (bit 0 = x); expansion puts child o of row r
at row 8r + o; pruning keeps logit > 0, at most the manifest's max_sites (highest first).
"""
import argparse
import json
import os
import statistics
import struct
import sys
import time

import numpy as np
import torch

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from bench_sparse_conv_peers import BITS, gms, kernel_map  # noqa: E402


def read_safetensors(path):
    with open(path, "rb") as f:
        blob = f.read()
    (n,) = struct.unpack("<Q", blob[:8])
    header = json.loads(blob[8:8 + n])
    out = {}
    for name, t in header.items():
        if name == "__metadata__":
            continue
        if t["dtype"] != "F32":
            sys.exit(f"{path}: tensor {name} is {t['dtype']}, expected F32")
        a, b = t["data_offsets"]
        out[name] = torch.from_numpy(np.frombuffer(blob[8 + n + a:8 + n + b], dtype="<f4").copy()).reshape(t["shape"])
    return out


def keys_of(c):
    return (c[:, 0] << (2 * BITS)) | (c[:, 1] << BITS) | c[:, 2]


class SiteSet:
    """Coordinates (int64 [N, 3], local, at `stride`) with a sorted-key index."""

    def __init__(self, coords, stride):
        self.coords = coords
        self.stride = stride
        self._index = None

    def __len__(self):
        return self.coords.shape[0]

    def find(self, q):
        """Rows of coordinates `q` (int64 [M, 3]) in this set, −1 where absent."""
        if self._index is None:
            k = keys_of(self.coords + 1)
            self._index = torch.sort(k)
        sk, order = self._index
        if len(sk) == 0:
            return torch.full((q.shape[0],), -1, dtype=torch.int64)
        qk = keys_of(q + 1)
        pos = torch.searchsorted(sk, qk).clamp_(max=len(sk) - 1)
        hit = sk[pos] == qk
        return torch.where(hit, order[pos], torch.full_like(pos, -1))


def keep_rows(logits, max_sites):
    rows = torch.nonzero(logits > 0).squeeze(1)
    if max_sites > 0 and len(rows) > max_sites:
        top = torch.topk(logits[rows], max_sites).indices
        rows = torch.sort(rows[top]).values
    return rows


class Executor:
    def __init__(self, bundle):
        import onnxruntime as ort
        self.m = json.load(open(os.path.join(bundle, "manifest.json")))
        self.w = read_safetensors(os.path.join(bundle, "sparse.safetensors"))
        self.ort = ort
        self.onnx = os.path.join(bundle, "dense.onnx")
        self.sessions = {}

    def dense_session(self, threads):
        if threads not in self.sessions:
            so = self.ort.SessionOptions()
            so.intra_op_num_threads = threads
            so.inter_op_num_threads = 1
            self.sessions[threads] = self.ort.InferenceSession(self.onnx, so, providers=["CPUExecutionProvider"])
        return self.sessions[threads]

    def run(self, sites, tsdf, dims, threads):
        m = self.m
        regs = {}
        maps = {}
        stages = []
        current = None
        result = {"levels": {}, "surface": None}
        dense_dims = None

        def close():
            if current is not None:
                stages.append((current[0], time.perf_counter() - current[1]))

        for op in m["plan"]:
            kind = op["op"]
            if kind == "stage":
                close()
                current = (op["name"], time.perf_counter())
                continue
            if kind == "input":
                regs[op["output"]] = (SiteSet(sites, 1), tsdf.reshape(-1, 1))
            elif kind == "conv":
                s, x = regs[op["input"]]
                w = self.w[op["weight"]]
                if op["kind"] == "submanifold":
                    out_set = s
                    if id(s) not in maps:
                        maps[id(s)] = kernel_map(s.coords + 1) if len(s) else []
                    y = gms(x, w, maps[id(s)]) if len(s) else x.new_zeros((0, w.shape[2]))
                else:
                    parents = s.coords >> 1
                    uniq, inverse = torch.unique(parents, dim=0, return_inverse=True)
                    out_set = SiteSet(uniq, s.stride * 2)
                    child = (s.coords[:, 0] & 1) | ((s.coords[:, 1] & 1) << 1) | ((s.coords[:, 2] & 1) << 2)
                    y = x.new_zeros((len(uniq), w.shape[2]))
                    for o in range(8):
                        sel = torch.nonzero(child == o).squeeze(1)
                        if len(sel):
                            y.index_add_(0, inverse[sel], torch.mm(x.index_select(0, sel), w[o]))
                if op.get("bias"):
                    y = y + self.w[op["bias"]]
                if op["relu"]:
                    y = torch.relu_(y)
                regs[op["output"]] = (out_set, y)
            elif kind == "affine":
                s, x = regs[op["input"]]
                y = x * self.w[op["scale"]] + self.w[op["shift"]]
                regs[op["output"]] = (s, torch.relu_(y) if op["relu"] else y)
            elif kind == "add":
                s, a = regs[op["a"]]
                regs[op["output"]] = (s, a + regs[op["b"]][1])
            elif kind == "concat":
                parts = [regs[r] for r in op["inputs"]]
                regs[op["output"]] = (parts[0][0], torch.cat([p[1] for p in parts], 1))
            elif kind == "unpool":
                coarse, x = regs[op["input"]]
                fine = regs[op["like"]][0]
                rows = coarse.find(fine.coords >> 1)
                if bool((rows < 0).any()):
                    sys.exit("unpool: a fine site has no parent")
                regs[op["output"]] = (fine, x.index_select(0, rows))
            elif kind == "expand":
                s, x = regs[op["input"]]
                o = torch.arange(8)
                offs = torch.stack([o & 1, (o >> 1) & 1, (o >> 2) & 1], 1)
                children = (2 * s.coords[:, None, :] + offs[None]).reshape(-1, 3)
                regs[op["output"]] = (SiteSet(children, max(s.stride // 2, 1)), x.repeat_interleave(8, 0))
            elif kind == "linear":
                s, x = regs[op["input"]]
                regs[op["output"]] = (s, torch.addmm(self.w[op["bias"]], x, self.w[op["weight"]]))
            elif kind == "to_dense":
                s, x = regs[op["input"]]
                d = [n // op["stride"] for n in dims]
                cells = d[0] * d[1] * d[2]
                grid = x.new_zeros((x.shape[1], cells))
                cell = (s.coords[:, 0] * d[1] + s.coords[:, 1]) * d[2] + s.coords[:, 2]
                grid[:, cell] = x.t()
                dense_dims = d
                regs[op["output"]] = ("dense", grid)
            elif kind == "dense":
                d = dense_dims
                grid = regs[op["input"]][1]
                sess = self.dense_session(threads)
                feed = {sess.get_inputs()[0].name: grid.reshape(1, -1, *d).numpy()}
                outs = sess.run(None, feed)
                for name, o in zip(op["outputs"], outs):
                    regs[name] = ("dense", torch.from_numpy(o).reshape(o.shape[1], -1))
            elif kind == "sparsify":
                d = dense_dims
                logits = regs[op["logits"]][1][0]
                kept = keep_rows(logits, m["max_sites"])
                coords = torch.stack([kept // (d[1] * d[2]), (kept // d[2]) % d[1], kept % d[2]], 1)
                feats = torch.cat([regs[r][1][:, kept].t() for r in op["inputs"]], 1)
                regs[op["output"]] = (SiteSet(coords, op["stride"]), feats)
                if len(kept) == 0:
                    break
            elif kind == "prune":
                logits = regs[op["logits"]][1][:, 0]
                s, x = regs[op["input"]]
                kept = keep_rows(logits, m["max_sites"])
                regs[op["output"]] = (SiteSet(s.coords[kept], s.stride), x[kept])
                if len(kept) == 0:
                    break
            elif kind == "skip":
                s, x = regs[op["input"]]
                ss, sx = regs[op["skip"]]
                rows = ss.find(s.coords)
                got = torch.where((rows >= 0)[:, None], sx[rows.clamp(min=0)], sx.new_zeros(()))
                regs[op["output"]] = (s, torch.cat([x, got], 1))
            elif kind == "level_output":
                s, occ = regs[op["occ"]]
                result["levels"][op["level"]] = (s.coords, occ[:, 0], regs[op["sdf"]][1][:, 0])
                continue
            elif kind == "surface_output":
                s, sdf = regs[op["sdf"]]
                result["surface"] = (s.coords, sdf[:, 0])
                continue
            else:
                sys.exit(f"unknown plan op {kind!r}")
        close()
        return stages, result


def read(path, dtype, cols=None):
    a = np.fromfile(path, dtype=dtype)
    return a.reshape(-1, cols) if cols else a


def compare(coords, values, out, prefix, names):
    """Sites identical as sets? max |Δ| of each value at the common sites."""
    ref_c = torch.from_numpy(read(os.path.join(out, f"{prefix}_coords.i32"), "<i4", 3).astype(np.int64))
    ref = SiteSet(ref_c, 1)
    rows = ref.find(coords)
    common = rows >= 0
    res = {"sites": len(coords), "runtime_sites": len(ref_c), "common": int(common.sum())}
    for name, v in zip(names, values):
        r = torch.from_numpy(read(os.path.join(out, f"{prefix}_{name}.f32"), "<f4"))
        res[f"max_abs_diff_{name}"] = float((v[common] - r[rows[common]]).abs().max()) if bool(common.any()) else 0.0
    return res


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("bundle")
    ap.add_argument("out")
    ap.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--reps", type=int, default=int(os.environ.get("REPS", "3")))
    a = ap.parse_args()
    ex = Executor(a.bundle)
    meta = json.load(open(os.path.join(a.out, "input.json")))
    sites = torch.from_numpy(read(os.path.join(a.out, "input_sites.i32"), "<i4", 3).astype(np.int64))
    tsdf = torch.from_numpy(read(os.path.join(a.out, "input_tsdf.f32"), "<f4"))
    for threads in a.threads:
        torch.set_num_threads(threads)
        runs = []
        with torch.no_grad():
            for i in range(a.reps + 1):
                t0 = time.perf_counter()
                stages, result = ex.run(sites, tsdf, meta["dims"], threads)
                total = time.perf_counter() - t0
                if i > 0:
                    runs.append((stages, total))
        checks = {}
        for level, (c, occ, sdf) in result["levels"].items():
            checks[f"level{level}"] = compare(c, [occ, sdf], a.out, f"level{level}", ["occ", "sdf"])
        if result["surface"] is not None:
            c, sdf = result["surface"]
            checks["surface"] = compare(c, [sdf], a.out, "surface", ["sdf"])
        line = {
            "runtime": f"pytorch {torch.__version__} gather-mm-index_add",
            "threads": threads,
            "torch_threads": torch.get_num_threads(),
            "total_seconds": statistics.median(t for _, t in runs),
            "stages": [{"stage": name, "seconds": statistics.median(r[0][k][1] for r in runs)}
                       for k, (name, _) in enumerate(runs[0][0])],
            "checks": checks,
            "reps": a.reps,
            "load_average": os.getloadavg()[0],
        }
        print(json.dumps(line), flush=True)


if __name__ == "__main__":
    main()
