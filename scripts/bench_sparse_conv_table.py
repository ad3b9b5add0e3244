#!/usr/bin/env python3
"""Formats the results of scripts/bench_sparse_conv.sh as one Markdown table (stdlib only).

Inputs:
  RESULTS_DIR/peers.json      written by scripts/bench_sparse_conv_peers.py (optional)
  --criterion DIR             criterion's output folder ($CARGO_TARGET_DIR/criterion) holding
                              GROUP/BENCH/new/estimates.json (median.point_estimate, ns) for the
                              groups of runtime/benches/sparse_conv.rs: kernel_map (build/t1,
                              build/t2), subm3_t1 / subm3_t2 (fwd/cC, fwd_bwd/cC), sgemm
                              (square1024, skinny/cC, skinny_chunked128/cC), and
                              DIR/sparse_conv_set.json {source, voxels, pairs, map_build_ms_first}
  --fact key=value            machine facts (date, load_start, load_end, ...); missing ones are
                              filled in here (date, nproc, CPU model, current load)

Rows: implementation × threads; per C: forward ms, forward GFLOP/s effective, forward+backward
ms, forward+backward GFLOP/s effective, with forward = 2·pairs·C·C FLOPs and forward+backward
3× that. Below the table: the voxel set, kernel-map build times, sgemm rates (2·n³ for the square
product, 2·100000·C·C for the skinny one), ours as a fraction of the skinny sgemm rate, ours vs
spconv at 1 thread, agreement errors and machine facts.

Usage: python3 scripts/bench_sparse_conv_table.py RESULTS_DIR --criterion DIR [--out FILE]
         [--fact key=value]...
"""
import argparse
import datetime
import json
import os
import sys

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
CHANNELS = [16, 32, 48, 64]
THREADS = [1, 2]
SKINNY_M = 100_000
SQUARE_N = 1024


def load_json(path):
    try:
        with open(path) as f:
            return json.load(f)
    except (OSError, ValueError):
        return None


class Criterion:
    """Median estimates (seconds) of a criterion output folder, looked up by benchmark id."""

    def __init__(self, root):
        self.root = root
        self.by_id, self.mtime = {}, {}
        if not root or not os.path.isdir(root):
            return
        for d, _, files in os.walk(root):
            if os.path.basename(d) != "new" or "estimates.json" not in files:
                continue
            est = load_json(os.path.join(d, "estimates.json"))
            try:
                secs = float(est["median"]["point_estimate"]) * 1e-9
            except (TypeError, KeyError, ValueError):
                continue
            bench_dir = os.path.dirname(d)
            ids = {os.path.relpath(bench_dir, root).replace(os.sep, "/")}
            meta = load_json(os.path.join(d, "benchmark.json"))
            if isinstance(meta, dict) and meta.get("full_id"):
                ids.add(meta["full_id"])
            for i in ids:
                self.by_id[i] = secs
                self.mtime[i] = os.path.getmtime(os.path.join(d, "estimates.json"))

    def get(self, group, bench):
        # criterion names the folder after the id with '/' (and a few other characters) as '_'
        for key in (f"{group}/{bench}", f"{group}/{bench.replace('/', '_')}"):
            if key in self.by_id:
                return self.by_id[key]
        return None

    def newest(self):
        return max(self.mtime.values()) if self.mtime else None


def fmt_ms(s):
    if s is None:
        return "–"
    ms = s * 1e3
    return f"{ms:,.0f}" if ms >= 100 else f"{ms:.1f}" if ms >= 10 else f"{ms:.2f}"


def fmt_rate(flops, s):
    return f"{flops / s / 1e9:.1f}" if flops and s else "–"


def fmt_err(e):
    if isinstance(e, (int, float)):
        return f"{e:.1e}"
    return str(e) if e is not None else "?"


def ratio(a, b, suffix="×"):
    return f"{a / b:.2f}{suffix}" if a is not None and b else "–"


def cpu_model():
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return "unknown"


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("results_dir")
    ap.add_argument("--criterion", default=os.path.join(os.environ.get("CARGO_TARGET_DIR", os.path.join(REPO, "target")), "criterion"))
    ap.add_argument("--out", default=os.path.join(REPO, "scripts", "bench_sparse_conv.last.md"))
    ap.add_argument("--fact", action="append", default=[], metavar="KEY=VALUE")
    args = ap.parse_args()

    facts = dict(f.split("=", 1) for f in args.fact if "=" in f)
    peers = load_json(os.path.join(args.results_dir, "peers.json")) or {}
    crit = Criterion(args.criterion)
    cset = load_json(os.path.join(args.criterion, "sparse_conv_set.json")) or {}
    warnings = []
    if not crit.by_id:
        warnings.append(f"no criterion estimates under {args.criterion} (ours not run?)")
    if not peers:
        warnings.append(f"no {os.path.join(args.results_dir, 'peers.json')} (peers not run?)")

    pairs_ours, pairs_peers = cset.get("pairs"), peers.get("pairs")
    n_ours, n_peers = cset.get("voxels"), peers.get("N")
    if pairs_ours and pairs_peers and (pairs_ours != pairs_peers or n_ours != n_peers):
        warnings.append(f"voxel sets differ: ours N = {n_ours}, pairs = {pairs_ours}; "
                        f"peers N = {n_peers}, pairs = {pairs_peers} (rates use each side's own pairs)")
    channels = sorted(set(CHANNELS) | {int(c) for c in peers.get("channels", [])})

    def flops(pairs, c, mult=1):
        return 2.0 * pairs * c * c * mult if pairs else None

    # ------------------------------------------------------------- rows
    header = ["implementation", "threads"]
    for c in channels:
        header += [f"C{c} fwd ms", f"C{c} fwd GFLOP/s", f"C{c} f+b ms", f"C{c} f+b GFLOP/s"]
    rows = []

    def ours(t, c, mode):
        return crit.get(f"subm3_t{t}", f"{mode}/c{c}")

    for t in THREADS:
        row = ["ours (Rust, sgnn-runtime)", str(t)]
        for c in channels:
            f, fb = ours(t, c, "fwd"), ours(t, c, "fwd_bwd")
            row += [fmt_ms(f), fmt_rate(flops(pairs_ours, c), f), fmt_ms(fb), fmt_rate(flops(pairs_ours, c, 3), fb)]
        rows.append(row)

    res = peers.get("results", {})
    skipped = peers.get("skipped", {})
    errs = peers.get("errors", {})
    sp_err = errs.get("spconv_vs_torch-gms", {})
    ver = {k: (x if isinstance(x, str) and x[:1].isdigit() else "") for k, x in peers.get("versions", {}).items()}
    labels = {"torch-gms": f"torch {ver.get('torch', '')} gather→mm→index_add_".replace("  ", " "),
              "spconv": f"spconv {ver.get('spconv', '')} SubMConv3d".replace("  ", " "),
              "dense": "torch dense Conv3d (bounding-box grid)"}

    def peer(name, t, c, mode):
        return res.get(name, {}).get(str(t), {}).get(str(c), {}).get(mode)

    for name in ("torch-gms", "spconv", "dense"):
        if name in skipped:
            rows.append([labels[name], "–", f"skipped: {skipped[name]}"] + [""] * (len(header) - 3))
            continue
        if name not in res:
            continue
        for t in peers.get("threads", THREADS):
            label = labels[name]
            e = sp_err.get(str(t))
            if name == "spconv" and isinstance(e, (int, float)) and e > 1e-4:
                label += f" (**output wrong**, rel. error {e:.2f})"
            row = [label, str(t)]
            for c in channels:
                f, fb = peer(name, t, c, "fwd"), peer(name, t, c, "fwd_bwd")
                row += [fmt_ms(f), fmt_rate(flops(pairs_peers, c), f), fmt_ms(fb), fmt_rate(flops(pairs_peers, c, 3), fb)]
            rows.append(row)

    out = ["### 3×3×3 submanifold sparse convolution, CPU, same voxel set", ""]
    out.append("| " + " | ".join(header) + " |")
    out.append("|" + "|".join(["---"] * 2 + ["---:"] * (len(header) - 2)) + "|")
    out += ["| " + " | ".join(r) + " |" for r in rows]
    out.append("")

    # ------------------------------------------------------------- notes
    n = n_ours or n_peers
    pairs = pairs_ours or pairs_peers
    src = cset.get("source") or (f"coordinates {peers['coords']}" if peers.get("coords") else "?")
    line = f"- Voxel set: {src}; N = {n:,}, pairs = {pairs:,} ({pairs / n:.1f} per voxel)." if n and pairs else \
        f"- Voxel set: {src}; N = {n}, pairs = {pairs}."
    out.append(line + " GFLOP/s effective: forward 2·pairs·C², forward+backward 3×; dense Conv3d "
               "counted the same way (its raw rate below).")
    mb = [f"ours build/t{t} {fmt_ms(crit.get('kernel_map', f'build/t{t}'))}" for t in THREADS]
    if cset.get("map_build_ms_first") is not None:
        mb.append(f"ours first build {cset['map_build_ms_first']:.1f}")
    for t, s in sorted(peers.get("map_build_s", {}).items()):
        mb.append(f"torch sort+searchsorted t{t} {fmt_ms(s)}")
    for t in peers.get("threads", []):
        r = res.get("spconv", {}).get(str(t), {})
        for c, v in sorted(r.items(), key=lambda kv: int(kv[0])):
            if "fwd_map" in v:
                mb.append(f"spconv (fwd+map − fwd, C{c}) t{t} {fmt_ms(v['fwd_map'] - v['fwd'])}")
    out.append("- Kernel-map build (ms): " + "; ".join(mb) + ".")

    sq = crit.get("sgemm", f"square{SQUARE_N}")
    sk = {c: crit.get("sgemm", f"skinny/c{c}") for c in channels}
    skc = {c: crit.get("sgemm", f"skinny_chunked128/c{c}") for c in channels}
    skinny_rate = {c: (2.0 * SKINNY_M * c * c / s if s else None) for c, s in sk.items()}
    mt = facts.get("MATMUL_NUM_THREADS")
    mt = (f"MATMUL_NUM_THREADS={mt}" if mt and mt != "unset" else
          "MATMUL_NUM_THREADS unset: large one-call products use every physical core")
    out.append(f"- sgemm (matrixmultiply, {mt}; GFLOP/s): square {SQUARE_N} {fmt_rate(2.0 * SQUARE_N ** 3, sq)}; "
               f"skinny [{SKINNY_M}×C]·[C×C] one call / 128-row chunks: " +
               ", ".join(f"C{c} {fmt_rate(2.0 * SKINNY_M * c * c, sk[c])} / {fmt_rate(2.0 * SKINNY_M * c * c, skc[c])}"
                         for c in channels) + ".")
    frac = []
    for c in channels:
        f1, fb1 = ours(1, c, "fwd"), ours(1, c, "fwd_bwd")
        r = skinny_rate[c]
        a = flops(pairs_ours, c) / f1 / r if f1 and r and pairs_ours else None
        b = flops(pairs_ours, c, 3) / fb1 / r if fb1 and r and pairs_ours else None
        frac.append(f"C{c} {a:.2f} / {b:.2f}" if a is not None and b is not None else
                    f"C{c} {a:.2f} / –" if a is not None else f"C{c} –")
    out.append("- Ours (1 thread) as a fraction of the skinny sgemm rate, forward / fwd+bwd: " + ", ".join(frac) + ".")
    sp = []
    for c in channels:
        s_f, s_fb = peer("spconv", 1, c, "fwd"), peer("spconv", 1, c, "fwd_bwd")
        if s_f is None and s_fb is None:
            continue
        parts = [f"fwd t1 {ratio(s_f, ours(1, c, 'fwd'))}", f"t2 {ratio(s_f, ours(2, c, 'fwd'))}",
                 f"fwd+bwd t1 {ratio(s_fb, ours(1, c, 'fwd_bwd'))}", f"t2 {ratio(s_fb, ours(2, c, 'fwd_bwd'))}"]
        sp.append(f"C{c}: " + ", ".join(parts))
    out.append("- Speed ours ÷ spconv at 1 thread (t_spconv,t1 / t_ours; ours at t1 and t2): " +
               ("; ".join(sp) if sp else "no spconv numbers") + ".")
    ag = []
    if sp_err:
        ag.append("spconv vs torch-gms " + ", ".join(f"t{t} {fmt_err(e)}" for t, e in sorted(sp_err.items())))
    if "torch-gms_vs_dense" in errs:
        ag.append(f"torch-gms vs dense Conv3d {fmt_err(errs['torch-gms_vs_dense'])}")
    if ag:
        out.append("- Agreement (max |Δ| / max |ref|; spconv check with all 27 kernel slices equal): " + "; ".join(ag) + ".")
    dense = []
    for t in peers.get("threads", []):
        for c, v in sorted(res.get("dense", {}).get(str(t), {}).items(), key=lambda kv: int(kv[0])):
            if v.get("fwd") and v.get("raw_flops"):
                dense.append(f"t{t} C{c} {v['raw_flops'] / v['fwd'] / 1e9:.1f}")
                grid = v.get("grid")
    if dense:
        out.append(f"- Dense Conv3d raw GFLOP/s (2·27·C²·cells, grid {'×'.join(map(str, grid))}): " + ", ".join(dense) + ".")
    fails = peers.get("failures", {})
    if fails:
        out.append("- Not measured: " + "; ".join(f"{k}: {v}" for k, v in sorted(fails.items())) + ".")

    v = peers.get("versions", {})
    date = facts.get("date") or datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    load_s = facts.get("load_start", f"{peers['loadavg_start']:.2f} (peers)" if "loadavg_start" in peers else "?")
    load_e = facts.get("load_end", f"{peers['loadavg_end']:.2f} (peers)" if "loadavg_end" in peers else
                       " ".join(f"{x:.2f}" for x in os.getloadavg()))
    machine = [f"date {date}", f"nproc {facts.get('nproc', os.cpu_count())}", f"CPU {facts.get('cpu', cpu_model())}",
               f"load average start {load_s}, end {load_e}"]
    out.append("- Machine: " + "; ".join(machine) + ".")
    when = []
    if crit.newest():
        when.append("ours: criterion estimates of " + datetime.datetime.fromtimestamp(
            crit.newest(), datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC") + " (criterion medians, 10 samples)")
    if peers:
        when.append(f"peers: {peers.get('date', '?')}, median of {peers.get('reps', '?')} after {peers.get('warmup', 1)} warm-up; "
                    f"torch {v.get('torch', '?')} (BLAS {v.get('torch_blas', '?')} {v.get('torch_mkl', '')}, "
                    f"oneDNN {v.get('torch_onednn', '?')}, {v.get('torch_parallel', '?')}), spconv {v.get('spconv', '?')}, "
                    f"cumm {v.get('cumm', '?')}, numpy {v.get('numpy', '?')}, Python {v.get('python', '?')}")
    for k in sorted(facts):
        if k not in ("date", "nproc", "cpu", "load_start", "load_end", "MATMUL_NUM_THREADS"):
            when.append(f"{k} {facts[k]}")
    if when:
        out.append("- Runs: " + "; ".join(when) + ".")
    for w in warnings:
        out.append(f"- ⚠ {w}")
    text = "\n".join(out) + "\n"
    sys.stdout.write(text)
    if args.out:
        os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
        with open(args.out, "w") as f:
            f.write(text)


if __name__ == "__main__":
    main()
