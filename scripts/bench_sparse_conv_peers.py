#!/usr/bin/env python3
"""Peer side of scripts/bench_sparse_conv.sh: 3×3×3 submanifold sparse convolution on CPU.

Runs on the voxel set our criterion bench writes (SGNN_BENCH_COORDS=FILE.npy: int32 [N, 3], x y z,
one batch), so that every implementation convolves exactly the same sites:

  torch-gms  pure PyTorch gather -> mm -> index_add_ over the 27 offsets, kernel map prebuilt
             (sort + searchsorted on packed int64 keys); forward under no_grad, forward+backward
             through autograd with features and weights requiring grad.
  spconv     spconv 2.x SubMConv3d (indices cached in the SparseConvTensor after one call).
             Its backward calls torch.cuda.current_stream() unconditionally; on a machine without
             an NVIDIA driver we patch spconv's get_current_stream to return 0 (the CPU path
             never uses it). spconv 2.3.8's CPU scatter-add races with more than one OpenMP
             thread: its 2-thread numbers are timed but its output is wrong; the agreement
             check records the error per thread count.
  dense      torch.nn.Conv3d (padding 1) on the bounding-box grid, forward only, for C <= 32 and
             only if the grid fits the memory budget (--dense-max-gb, default 8).

Each measurement: one warm-up call, then --reps timed calls (default $REPS or 3); medians in
seconds. Thread counts are set with torch.set_num_threads (spconv's wheel bundles its own libgomp,
but with torch imported first its OpenMP calls bind to torch's runtime; omp_set_num_threads is
called in every loaded runtime anyway, and the counts seen are recorded). An implementation that
fails to import is skipped and the reason is recorded under "skipped" in the JSON.

Agreement: with all 27 kernel slices equal to one matrix W, the output is the sum of W applied to
every neighbour, whatever a library's offset order or weight layout; spconv is compared with
torch-gms that way (max |diff| / max |ref|). If the dense grid fits, torch-gms with 27 distinct
slices is also checked against dense Conv3d at the active sites.

FLOPs (for the table): forward = 2·pairs·C·C, forward+backward = 3× that.

Usage: python bench_sparse_conv_peers.py --coords FILE.npy --out FILE.json
         [--channels 16 32 48 64] [--threads 1 2] [--reps 3] [--impls torch-gms spconv dense]
         [--dense-max-gb 8]
"""
import argparse
import ctypes
import datetime
import itertools
import json
import os
import platform
import re
import statistics
import sys
import time

import numpy as np
import torch

OFFSETS = list(itertools.product((-1, 0, 1), repeat=3))
BITS = 21  # per axis in the packed key


def log(msg):
    print(f"[peers {time.strftime('%H:%M:%S')} load {loadavg():.2f}] {msg}", file=sys.stderr, flush=True)


def loadavg():
    try:
        return os.getloadavg()[0]
    except OSError:
        return float("nan")


def openmp_runtimes():
    """Paths of the OpenMP runtimes loaded in this process (torch's and any bundled by a peer)."""
    libs = set()
    try:
        with open("/proc/self/maps") as f:
            for line in f:
                path = line.split()[-1]
                base = os.path.basename(path)
                if path.startswith("/") and base.startswith(("libgomp", "libiomp", "libomp")) and ".so" in base:
                    libs.add(path)
    except OSError:
        pass
    return sorted(libs)


def set_threads(t):
    """Thread count for torch and for every OpenMP runtime loaded in the process.

    spconv's wheel bundles a second libgomp (spconv.libs/libgomp-*.so). Since torch is imported
    first (and loads its libgomp globally), spconv's omp_* / GOMP_* symbols bind to torch's
    runtime and torch.set_num_threads reaches them; setting the bundled one as well keeps the
    count right should the binding differ. Returns {runtime: omp_get_max_threads()}."""
    seen = {}
    for path in openmp_runtimes():
        try:
            lib = ctypes.CDLL(path)
            lib.omp_set_num_threads(ctypes.c_int(t))
            seen[os.path.basename(path)] = lib.omp_get_max_threads()
        except (OSError, AttributeError):
            continue
    torch.set_num_threads(t)
    seen["torch.get_num_threads"] = torch.get_num_threads()
    return seen


def measure(fn, reps):
    """One untimed warm-up, then `reps` timed calls; returns (median, all times) in seconds."""
    fn()
    ts = []
    for _ in range(reps):
        t0 = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t0)
    return statistics.median(ts), ts


def short_error(e):
    return f"{type(e).__name__}: {e}"[:300]


# ------------------------------------------------------------------ kernel map (sort + search)
def kernel_map(shifted):
    """Submanifold 3×3×3 map of coords `shifted` (int64 [N, 3], every axis in [1, 2^BITS - 2]).

    For each offset d, the pairs (in, out) with coord[in] = coord[out] + d, as two int64 index
    tensors. Coordinates are packed into one int64 key per voxel (x << 2·BITS | y << BITS | z);
    since no axis leaves [0, 2^BITS) after adding d, key(c + d) = key(c) + key(d).
    """
    keys = (shifted[:, 0] << (2 * BITS)) | (shifted[:, 1] << BITS) | shifted[:, 2]
    sorted_keys, order = torch.sort(keys)
    last = len(keys) - 1
    maps = []
    for dx, dy, dz in OFFSETS:
        q = keys + ((dx << (2 * BITS)) + (dy << BITS) + dz)
        pos = torch.searchsorted(sorted_keys, q).clamp_(max=last)
        out_idx = torch.nonzero(sorted_keys[pos] == q).squeeze(1)
        maps.append((order[pos[out_idx]], out_idx))
    return maps


def gms(x, w, maps):
    """y[out] += x[in] @ w[k] for every offset k; x [N, Cin], w [27, Cin, Cout]."""
    y = x.new_zeros((x.shape[0], w.shape[2]))
    for k, (i_idx, o_idx) in enumerate(maps):
        if len(o_idx):
            y.index_add_(0, o_idx, torch.mm(x.index_select(0, i_idx), w[k]))
    return y


def rel_err(a, ref):
    scale = float(ref.abs().max())
    return float((a - ref).abs().max()) / (scale if scale > 0 else 1.0)


# ------------------------------------------------------------------ implementations
class TorchGms:
    name = "torch-gms"

    def __init__(self, ctx):
        self.maps = ctx["maps"]

    def run(self, c, reps, x, w, dy):
        out = {}
        with torch.no_grad():
            out["fwd"], out["fwd_times"] = measure(lambda: gms(x, w, self.maps), reps)
        xr = x.clone().requires_grad_(True)
        wr = w.clone().requires_grad_(True)

        def fb():
            xr.grad = None
            wr.grad = None
            gms(xr, wr, self.maps).backward(dy)
        out["fwd_bwd"], out["fwd_bwd_times"] = measure(fb, reps)
        return out


class Spconv:
    name = "spconv"

    def __init__(self, ctx):
        import spconv
        import spconv.pytorch as sp
        self.sp = sp
        self.version = getattr(spconv, "__version__", "?")
        self.patched = self._patch()
        n = ctx["n"]
        zero_based = ctx["shifted"] - 1
        self.indices = torch.cat([torch.zeros(n, 1, dtype=torch.int32), zero_based.int()], 1).contiguous()
        self.shape = [int(v) + 1 for v in zero_based.max(0).values]  # the bounding box
        self.convs = {}

    @staticmethod
    def _patch():
        """spconv's backward asks torch.cuda for a stream even on CPU; without a driver that
        raises. Replace get_current_stream wherever spconv bound it (the CPU path ignores it)."""
        if torch.cuda.is_available():
            return []
        patched = []
        for mod_name in ("spconv.pytorch.ops", "spconv.pytorch.cppcore", "spconv.pytorch.functional", "spconv.pytorch.hash",
                         "spconv.pytorch.conv"):
            try:
                mod = __import__(mod_name, fromlist=["_"])
            except Exception:
                continue
            if hasattr(mod, "get_current_stream"):
                mod.get_current_stream = lambda: 0
                patched.append(mod_name)
        return patched

    def conv(self, c):
        if c not in self.convs:
            self.convs[c] = self.sp.SubMConv3d(c, c, 3, padding=1, bias=False, indice_key="subm3")
        return self.convs[c]

    def tensor(self, feats):
        return self.sp.SparseConvTensor(feats, self.indices, self.shape, 1)

    def set_uniform_weight(self, conv, wm):
        """All 27 slices = wm ([Cin, Cout]) in spconv's layout (2.x: [Cout, k, k, k, Cin])."""
        shp = tuple(conv.weight.shape)
        c_in, c_out = wm.shape
        with torch.no_grad():
            if shp[1:4] == (3, 3, 3):     # KRSC: [Cout, 3, 3, 3, Cin]
                conv.weight.copy_(wm.t().reshape(c_out, 1, 1, 1, c_in).expand(shp))
            elif shp[:3] == (3, 3, 3):    # RSCK: [3, 3, 3, Cin, Cout]
                conv.weight.copy_(wm.reshape(1, 1, 1, c_in, c_out).expand(shp))
            else:
                raise RuntimeError(f"unknown spconv weight layout {shp}")

    def check(self, x, wm, ref):
        conv = self.sp.SubMConv3d(x.shape[1], wm.shape[1], 3, padding=1, bias=False)
        self.set_uniform_weight(conv, wm)
        with torch.no_grad():
            y = conv(self.tensor(x)).features
        return rel_err(y, ref)

    def run(self, c, reps, x, w, dy, with_map=False):
        conv = self.conv(c)
        out = {}
        with torch.no_grad():
            if with_map:  # forward including spconv's index (pair) generation
                out["fwd_map"], out["fwd_map_times"] = measure(lambda: conv(self.tensor(x)), reps)
            cached = conv(self.tensor(x))  # holds the index pairs for indice_key "subm3"
            out["fwd"], out["fwd_times"] = measure(lambda: conv(cached.replace_feature(x)), reps)
        xr = x.clone().requires_grad_(True)

        def fb():
            xr.grad = None
            conv.weight.grad = None
            conv(cached.replace_feature(xr)).features.backward(dy)
        out["fwd_bwd"], out["fwd_bwd_times"] = measure(fb, reps)
        return out


class Dense:
    name = "dense"
    max_c = 32

    def __init__(self, ctx):
        self.sites = ctx["shifted"] - 1                                 # zero-based
        self.grid = [int(v) + 1 for v in self.sites.max(0).values]      # the bounding box
        self.cells = int(np.prod(self.grid))
        self.max_bytes = ctx["dense_max_gb"] * 1e9

    def bytes_needed(self, c):
        # input + output grids, plus about one more for oneDNN's blocked-format reorders
        return 3 * 4 * c * self.cells

    def fits(self, c):
        return self.bytes_needed(c) <= self.max_bytes

    def scatter(self, x):
        g = x.new_zeros((1, x.shape[1], *self.grid))
        s = self.sites
        g[0, :, s[:, 0], s[:, 1], s[:, 2]] = x.t()
        return g

    def check_gms(self, x, w, maps):
        """torch-gms (27 distinct slices) vs dense Conv3d at the active sites."""
        c_in, c_out = w.shape[1], w.shape[2]
        conv = torch.nn.Conv3d(c_in, c_out, 3, padding=1, bias=False)
        with torch.no_grad():
            for k, (dx, dy, dz) in enumerate(OFFSETS):  # y[p] = sum_d x[p + d] @ w[d]
                conv.weight[:, :, dx + 1, dy + 1, dz + 1] = w[k].t()
            s = self.sites
            yd = conv(self.scatter(x))[0, :, s[:, 0], s[:, 1], s[:, 2]].t()
            return rel_err(gms(x, w, maps), yd)

    def run(self, c, reps, x, w, dy):
        conv = torch.nn.Conv3d(c, c, 3, padding=1, bias=False)
        g = self.scatter(x)
        with torch.no_grad():
            med, ts = measure(lambda: conv(g), reps)
        del g
        return {"fwd": med, "fwd_times": ts, "grid": self.grid, "raw_flops": 2.0 * 27 * c * c * self.cells}


IMPLS = {"torch-gms": TorchGms, "spconv": Spconv, "dense": Dense}


# ------------------------------------------------------------------ main
def versions():
    v = {"python": platform.python_version(), "torch": torch.__version__, "numpy": np.__version__}
    try:
        m = re.search(r"BLAS_INFO=([^,\s]+)", torch.__config__.show())
        v["torch_blas"] = m.group(1) if m else "?"
        for line in torch.__config__.parallel_info().splitlines():
            if "Math Kernel Library Version" in line:
                v["torch_mkl"] = line.split("Version", 1)[1].split("-")[0].strip()
            elif "MKL-DNN" in line or "oneDNN" in line:
                v["torch_onednn"] = line.split("(Git")[0].split()[-1]
            elif "ATen parallel backend" in line:
                v["torch_parallel"] = line.split(":", 1)[1].strip()
    except Exception:
        pass
    for mod in ("spconv", "cumm"):
        try:
            v[mod] = __import__(mod).__version__
        except Exception as e:
            v[mod] = f"unavailable ({type(e).__name__})"
    return v


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--coords", required=True, help="int32 [N, 3] .npy (x y z, one batch)")
    ap.add_argument("--out", required=True, help="JSON results file")
    ap.add_argument("--channels", type=int, nargs="+", default=[16, 32, 48, 64])
    ap.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--reps", type=int, default=int(os.environ.get("REPS", "3")))
    ap.add_argument("--impls", nargs="+", default=list(IMPLS), choices=list(IMPLS))
    ap.add_argument("--dense-max-gb", type=float, default=8.0)
    args = ap.parse_args()

    res = {"date": datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC"),
           "coords": os.path.abspath(args.coords), "loadavg_start": loadavg(), "reps": args.reps,
           "warmup": 1, "threads": args.threads, "channels": args.channels, "impls": args.impls,
           "versions": versions(), "units": "seconds (medians)", "skipped": {}, "failures": {},
           "errors": {}, "results": {}, "openmp_threads": {}}

    def save():
        res["loadavg_end"] = loadavg()
        tmp = args.out + ".tmp"
        with open(tmp, "w") as f:
            json.dump(res, f, indent=1)
            f.write("\n")
        os.replace(tmp, args.out)

    coords = np.load(args.coords)
    if coords.ndim != 2 or coords.shape[1] != 3:
        sys.exit(f"{args.coords}: expected [N, 3] coordinates, got shape {coords.shape}")
    c64 = torch.from_numpy(coords.astype(np.int64))
    shifted = c64 - c64.min(0).values + 1          # every axis >= 1, so c + d >= 0
    if int(shifted.max()) >= (1 << BITS) - 2:
        sys.exit(f"coordinate extent {int(shifted.max())} does not fit {BITS} bits per axis")
    n = len(coords)
    if len(torch.unique((shifted[:, 0] << 42) | (shifted[:, 1] << 21) | shifted[:, 2])) != n:
        sys.exit("duplicate coordinates in the voxel set")
    res["N"] = n
    res["bbox"] = [int(v) for v in (c64.max(0).values - c64.min(0).values + 1)]
    log(f"{args.coords}: N = {n}, bbox {res['bbox']}, torch {torch.__version__}, "
        f"threads {args.threads}, C {args.channels}, reps {args.reps}")

    # kernel map: timed at every thread count, the last one kept
    res["map_build_s"] = {}
    for t in args.threads:
        set_threads(t)
        res["map_build_s"][str(t)], _ = measure(lambda: kernel_map(shifted), args.reps)
        log(f"torch kernel map (sort + searchsorted), {t} thread(s): {res['map_build_s'][str(t)] * 1e3:.0f} ms")
    maps = kernel_map(shifted)
    pairs = sum(len(o) for _, o in maps)
    res["pairs"] = pairs
    res["flops_fwd"] = {str(c): 2.0 * pairs * c * c for c in args.channels}
    log(f"pairs = {pairs} ({pairs / n:.1f} per voxel)")
    save()

    ctx = {"n": n, "shifted": shifted, "maps": maps, "dense_max_gb": args.dense_max_gb}
    impls = {}
    for name in args.impls:
        try:
            impls[name] = IMPLS[name](ctx)
        except Exception as e:  # missing package, broken wheel, ...
            res["skipped"][name] = short_error(e)
            log(f"skipping {name}: {res['skipped'][name]}")
    if "spconv" in impls:
        res["versions"]["spconv_patched_get_current_stream"] = impls["spconv"].patched

    # agreement
    g = torch.Generator().manual_seed(0)
    ck = 16
    xk = torch.randn(n, ck, generator=g)
    wm = torch.randn(ck, ck, generator=g) * 0.1
    if "spconv" in impls:
        res["errors"]["spconv_vs_torch-gms"] = {}
        for t in args.threads:
            set_threads(t)
            with torch.no_grad():
                ref = gms(xk, wm.expand(27, ck, ck).contiguous(), maps)
            try:  # the 2-thread race is intermittent: worst of 3 runs
                err = max(impls["spconv"].check(xk, wm, ref) for _ in range(3))
            except Exception as e:
                err = short_error(e)
            res["errors"]["spconv_vs_torch-gms"][str(t)] = err
            log(f"spconv vs torch-gms, {t} thread(s), C={ck}, all slices equal: max rel. error {err}")
        res["errors"]["method"] = (f"max|y - y_ref| / max|y_ref| (worst of 3 runs), C={ck}, all 27 kernel slices equal "
                                   "to one random matrix (offset order and layout do not matter)")
    if "dense" in impls and impls["dense"].fits(4):
        set_threads(args.threads[-1])
        try:
            w27 = torch.randn(27, 4, 4, generator=g)
            err = impls["dense"].check_gms(torch.randn(n, 4, generator=g), w27, maps)
        except Exception as e:
            err = short_error(e)
        res["errors"]["torch-gms_vs_dense"] = err
        log(f"torch-gms (27 distinct slices, C=4) vs dense Conv3d: max rel. error {err}")
    save()

    # timings
    for name, impl in impls.items():
        res["results"][name] = {}
        for t in args.threads:
            res["openmp_threads"].setdefault(f"{name}/t{t}", set_threads(t))
            per_t = res["results"][name].setdefault(str(t), {})
            for i, c in enumerate(args.channels):
                if name == "dense" and (c > Dense.max_c or not impl.fits(c)):
                    if c <= Dense.max_c:
                        res["failures"][f"{name}/t{t}/c{c}"] = (
                            f"grid {impl.grid} needs ~{impl.bytes_needed(c) / 1e9:.1f} GB > {args.dense_max_gb} GB")
                    continue
                torch.manual_seed(1000 + c)
                x = torch.randn(n, c)
                w = torch.randn(27, c, c) * (1.0 / (27 * c) ** 0.5)
                dy = torch.randn(n, c)
                try:
                    if name == "spconv":
                        r = impl.run(c, args.reps, x, w, dy, with_map=(i == 0))
                    else:
                        r = impl.run(c, args.reps, x, w, dy)
                except Exception as e:
                    res["failures"][f"{name}/t{t}/c{c}"] = short_error(e)
                    log(f"{name} t{t} C={c} failed: {short_error(e)}")
                    continue
                per_t[str(c)] = r
                fl = res["flops_fwd"][str(c)]
                msg = f"{name} t{t} C={c}: fwd {r['fwd'] * 1e3:.1f} ms ({fl / r['fwd'] / 1e9:.1f} GFLOP/s eff)"
                if "fwd_bwd" in r:
                    msg += f", fwd+bwd {r['fwd_bwd'] * 1e3:.1f} ms ({3 * fl / r['fwd_bwd'] / 1e9:.1f} GFLOP/s eff)"
                if "fwd_map" in r:
                    msg += f", fwd+map {r['fwd_map'] * 1e3:.1f} ms"
                log(msg)
                save()
    save()
    log(f"done; results in {args.out}")


if __name__ == "__main__":
    main()
