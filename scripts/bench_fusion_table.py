#!/usr/bin/env python3
"""Formats the results of scripts/bench_fusion.sh as one Markdown table (stdlib only).

Reads a results folder laid out by bench_fusion.sh:
  ours/fuse.N.json, ours/mesh.N.json          summary JSON of `sgnn-infer fuse` / `mesh`, rep N
  ours/time_fuse.N.txt, ours/time_mesh.N.txt  `/usr/bin/time -v -o` reports (optional)
  peers/KEY.json, peers/KEY.time.txt          bench_fusion_open3d.py output (+ time -v report)
    KEY in: o3d020-vbg, o3d019-vbg, o3d019-scalable
and prints the table plus notes; --fact key=value pairs become the machine-facts lines.

Expected keys from our binary (missing ones print as "?"):
  fuse: frames_used, frames_skipped, seconds_integrate, seconds, peak_rss_bytes, voxels
        (optional: depth_min, depth_max, threads)
  mesh: triangles, vertices, seconds_mesh, peak_rss_bytes

Usage: python3 scripts/bench_fusion_table.py RESULTS_DIR [--fact "date=..."]... [--out FILE]
"""
import argparse
import glob
import json
import os
import re
import statistics

PEERS = [("o3d020-vbg", "Open3D 0.20.0 VoxelBlockGrid"),
         ("o3d019-vbg", "Open3D 0.19.0 VoxelBlockGrid"),
         ("o3d019-scalable", "Open3D 0.19.0 ScalableTSDFVolume (legacy)")]
MIB = 1024.0 * 1024.0


def load_json(path):
    try:
        with open(path) as f:
            return json.load(f)
    except (OSError, ValueError):
        return None


def time_v(path):
    """Max RSS (bytes) and elapsed seconds from a GNU time -v report, or (None, None)."""
    try:
        text = open(path).read()
    except OSError:
        return None, None
    rss = re.search(r"Maximum resident set size \(kbytes\): (\d+)", text)
    el = re.search(r"Elapsed \(wall clock\) time.*: ([\d:.]+)", text)
    secs = None
    if el:
        secs = 0.0
        for part in el.group(1).split(":"):
            secs = secs * 60 + float(part)
    return (int(rss.group(1)) * 1024 if rss else None), secs


def med(vals):
    vals = [v for v in vals if isinstance(v, (int, float))]
    return statistics.median(vals) if vals else None


def fmt(v, nd=2):
    if v is None:
        return "?"
    if isinstance(v, int):
        return f"{v:,}"
    return f"{v:,.{nd}f}"


def ratio(a, b):
    return f"{a / b:.2f}×" if a is not None and b else "–"


def peak_mib(jsons):
    v = [j["peak_rss_bytes"] for j in jsons if isinstance(j.get("peak_rss_bytes"), (int, float))]
    return fmt(max(v) / MIB, 0) if v else "?"


def ours_row(d, sub="ours", name="ours (sgnn-infer)"):
    fuse = [j for j in (load_json(p) for p in sorted(glob.glob(f"{d}/{sub}/fuse.*.json"))) if j]
    mesh = [j for j in (load_json(p) for p in sorted(glob.glob(f"{d}/{sub}/mesh.*.json"))) if j]
    if not fuse:
        return None
    tf = [time_v(p) for p in sorted(glob.glob(f"{d}/{sub}/time_fuse.*.txt"))]
    tm = [time_v(p) for p in sorted(glob.glob(f"{d}/{sub}/time_mesh.*.txt"))]
    frames = fuse[-1].get("frames_used")
    s_int = med([j.get("seconds_integrate") for j in fuse])
    rss = [j.get("peak_rss_bytes") for j in fuse + mesh if j.get("peak_rss_bytes")]
    trss = [r for r, _ in tf + tm if r]
    return dict(
        name=name, frames=frames, skipped=fuse[-1].get("frames_skipped"),
        fps=(frames / s_int) if frames and s_int else None,
        wall=med([j.get("seconds") for j in fuse]),
        mesh=med([j.get("seconds_mesh") for j in mesh]),
        tris=mesh[-1].get("triangles") if mesh else None,
        rss=max(rss) / MIB if rss else None,
        rss_note=f"fuse {peak_mib(fuse)} / mesh {peak_mib(mesh)}" if mesh else "",
        trss=max(trss) / MIB if trss else None,
        reps=len(fuse), raw_fuse=fuse[-1], raw_mesh=mesh[-1] if mesh else {})


def peer_row(d, key, name):
    j = load_json(f"{d}/peers/{key}.json")
    if not j:
        return None
    trss, _ = time_v(f"{d}/peers/{key}.time.txt")
    return dict(name=name, frames=j.get("frames_used"), skipped=j.get("frames_skipped"),
                fps=j.get("frames_per_s"), wall=j.get("seconds_wall"),
                mesh=j.get("seconds_mesh"), tris=j.get("triangles"),
                rss=j.get("peak_rss_bytes", 0) / MIB,
                rss_note=f"Δ {fmt(j.get('peak_rss_delta_bytes', 0) / MIB, 0)} over input",
                trss=trss / MIB if trss else None, reps=j.get("reps"), raw=j)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("results")
    ap.add_argument("--fact", action="append", default=[])
    ap.add_argument("--out")
    a = ap.parse_args()

    ours = ours_row(a.results, "ours", "ours (sgnn-infer, default: point-to-plane + free-space carving)")
    same = ours_row(a.results, "ours_same", "ours, Open3D's work only (`--projective --no-carve`)")
    peers = [r for r in (peer_row(a.results, k, n) for k, n in PEERS) if r]
    rows = [r for r in (ours, same) if r] + peers
    L = []
    L.append("| system | frames used | frames/s (integration) | fuse wall s | mesh s | triangles "
             "| peak RSS MiB | max RSS MiB (time -v) | frames/s ours/peer (default / same work) | triangles ours/peer (default / same work) |")
    L.append("|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    for r in rows:
        is_ours = r is ours or r is same
        L.append("| " + " | ".join([
            r["name"], fmt(r["frames"]), fmt(r["fps"], 1), fmt(r["wall"], 2),
            fmt(r["mesh"], 3), fmt(r["tris"]),
            f"{fmt(r['rss'], 0)} ({r['rss_note']})" if r["rss_note"] else fmt(r["rss"], 0),
            fmt(r["trss"], 0),
            "–" if is_ours or not ours else ratio(ours["fps"], r["fps"]) + (f" / {ratio(same['fps'], r['fps'])}" if same else ""),
            "–" if is_ours or not ours else ratio(ours["tris"], r["tris"]) + (f" / {ratio(same['tris'], r['tris'])}" if same else ""),
        ]) + " |")

    notes = []
    facts = dict(f.split("=", 1) for f in a.fact if "=" in f)
    if facts:
        notes.append("Machine: " + "; ".join(f"{k} {v}" for k, v in facts.items()) + ".")
    loads = []
    for k in ("load_start", "load_end"):
        try:
            loads.append(float(facts.get(k, "nan").split()[0]))
        except ValueError:
            pass
    if any(x > 1.5 for x in loads):
        notes.append("**Load average above 1.5 during the run: numbers are pessimistic; "
                     "compare ratios, not absolutes.**")
    p0 = peers[0]["raw"] if peers else {}
    if p0:
        notes.append(
            f"Settings: voxel {p0.get('voxel_size')} m, truncation {p0.get('trunc_voxels'):g} voxels "
            f"({p0.get('sdf_trunc'):.3g} m), depth {p0.get('depth_min')}–{p0.get('depth_max')} m, "
            f"K fx={p0['intrinsics']['fx']:g} fy={p0['intrinsics']['fy']:g} "
            f"cx={p0['intrinsics']['cx']:g} cy={p0['intrinsics']['cy']:g}, "
            "no gravity rotation; median of "
            f"{p0.get('reps')} passes per system (ours: {ours['reps'] if ours else 0}).")
    notes.append("frames/s = frames used / integration-only seconds (ours: `seconds_integrate`; "
                 "Open3D: the integrate loop over preloaded frames). Fuse wall: ours = total "
                 "`fuse` wall incl. PNG reading (`seconds`); Open3D = preload + integrate.")
    notes.append("Peak RSS: ours = summary `peak_rss_bytes` (max of fuse / mesh); Open3D = "
                 "ru_maxrss of one process per system, which holds all preloaded frames and "
                 "the Open3D libraries (Δ = growth after loading, i.e. volume + mesh).")
    for r in peers:
        j = r["raw"]
        if j.get("method") == "vbg":
            notes.append(f"{r['name']}: attributes {j.get('attributes')}, {j.get('blocks')} "
                         f"blocks of 16³; mesh from {j.get('mesh_from')}; weight_threshold "
                         f"{j.get('weight_threshold')}; no depth_min parameter (masked in input).")
        else:
            notes.append(f"{r['name']}: {j.get('color_type')}; {j.get('color_note')}.")
        if j.get("warning"):
            notes.append(f"{r['name']}: WARNING {j['warning']}")
        if j.get("frames_skipped"):
            notes.append(f"{r['name']}: {j['frames_skipped']} frames skipped (non-finite pose).")
    if ours:
        f = ours["raw_fuse"]
        extra = [f"{k} {f[k]}" for k in ("voxels", "frames_skipped", "depth_min", "depth_max",
                                          "threads") if k in f]
        if extra:
            notes.append("ours: " + ", ".join(extra) + ".")
        for k, want in (("depth_min", 0.4), ("depth_max", 4.0)):
            if k in f and abs(float(f[k]) - want) > 1e-6:
                notes.append(f"**ours: {k} = {f[k]}, peers use {want}: not like for like.**")
        missing = [k for k in ("frames_used", "frames_skipped", "seconds_integrate", "seconds",
                               "peak_rss_bytes", "voxels") if k not in f]
        missing += [f"mesh.{k}" for k in ("triangles", "vertices", "seconds_mesh",
                                          "peak_rss_bytes") if k not in ours["raw_mesh"]]
        if missing:
            notes.append("ours: summary JSON lacks " + ", ".join(missing) + ".")
    else:
        notes.append("ours: not run (--only-open3d / SKIP_OURS=1).")
    text = "\n".join(L) + "\n\n" + "\n".join(f"- {n}" for n in notes) + "\n"
    print(text, end="")
    if a.out:
        with open(a.out, "w") as fh:
            fh.write(text)


if __name__ == "__main__":
    main()
