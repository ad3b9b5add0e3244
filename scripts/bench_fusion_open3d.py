#!/usr/bin/env python3
"""Open3D side of scripts/bench_fusion.sh: TSDF fusion + mesh extraction on a real RGB-D scan.

What it measures (one method per process, so that peak RSS belongs to that method alone):
  * vbg      - tensor o3d.t.geometry.VoxelBlockGrid on CPU:0 (attributes tsdf+weight, float32,
               block resolution 16): compute_unique_block_coordinates + integrate per frame.
               Open3D 0.20.0's extract_triangle_mesh raises on a grid without a 'color'
               attribute; if the depth-only mesh fails, the same frames are integrated a second
               time into a grid with a float32 colour attribute fed a constant grey image, and
               the mesh is taken from that grid. The frames/s figure is always the depth-only
               one; the JSON says which grid the mesh came from ("mesh_from").
  * scalable - legacy o3d.pipelines.integration.ScalableTSDFVolume, NoColor. Its integrate()
               takes an RGBDImage, so a constant grey colour image is built (it is not read
               with NoColor). Broken on 0.20.0 (integrates nothing) - use 0.19.0.

Timing: all depth PNGs and poses are read and converted to Open3D images first ("seconds_load");
only the integration loop is timed ("seconds_integrate", median over --reps fresh volumes), then
mesh extraction from the last volume (median over --reps calls). frames_per_s =
frames_used / seconds_integrate. "seconds_wall" = seconds_load + seconds_integrate, the
counterpart of our binary's total fuse wall time (which includes reading PNGs).

Conventions (the data set is OpenCV camera axes, pose = camera-to-world):
  * Open3D's extrinsic is world-to-camera, so extrinsic = inv(pose).
  * Depth range [depth_min, depth_max] is applied here, inclusively, by zeroing pixels outside
    it before Open3D sees them: VoxelBlockGrid has no depth_min parameter at all (it only skips
    depth <= 0 and depth > depth_max), and the legacy RGBDImage only has depth_trunc. On
    7-Scenes valid depth starts at ~0.8 m, so depth_min = 0.4 m masks nothing (counted in
    "pixels_masked_near").
  * Frames whose pose is not finite are skipped (counted in "frames_skipped").

Peak RSS: resource.getrusage(RUSAGE_SELF).ru_maxrss of this process, which includes the
preloaded frames (~300 MB for 500 VGA uint16 frames, reported as "rss_after_load_bytes") and the
Open3D libraries; "peak_rss_delta_bytes" = peak minus RSS after loading.

Usage (normally called by bench_fusion.sh):
  .venv-o3d019/bin/python scripts/bench_fusion_open3d.py --data /work/shared/data/7scenes-redkitchen \
      --method scalable --reps 3 --json out.json [--max-frames 60] [--save-mesh out.ply]
Threads: 0.19.0 uses OpenMP (OMP_NUM_THREADS), 0.20.0 uses TBB (ignores it): pin with taskset.
"""
import argparse
import glob
import json
import os
import resource
import statistics
import sys
import time

import numpy as np
import open3d as o3d
import open3d.core as o3c


def rss_now_bytes():
    """Current resident set size from /proc (Linux)."""
    try:
        with open("/proc/self/statm") as f:
            return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")
    except OSError:
        return -1


def peak_rss_bytes():
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024  # Linux: KiB


def read_intrinsics(data):
    K = np.loadtxt(os.path.join(data, "intrinsics.txt")).reshape(3, 3)
    w, h = 640, 480
    cam = os.path.join(data, "camera.json")
    if os.path.exists(cam):
        with open(cam) as f:
            c = json.load(f)
        w, h = int(c.get("width", w)), int(c.get("height", h))
    return K, w, h


def load_frames(data, depth_scale, depth_min, depth_max, max_frames, convert):
    """Read depth PNGs and poses. convert(uint16 array) -> the Open3D object that integration
    consumes; only that is kept, so the input is held in memory once. Returns a dict with
    the converted frames, world-to-camera extrinsics and counters."""
    paths = sorted(glob.glob(os.path.join(data, "depth", "*.png")))
    if max_frames:
        paths = paths[:max_frames]
    if not paths:
        sys.exit(f"no depth/*.png under {data}")
    frames, extr, skipped, npix = [], [], 0, 0
    near = far = valid = 0
    lo = int(np.ceil(depth_min * depth_scale))    # keep lo <= d <= hi (inclusive)
    hi = int(np.floor(depth_max * depth_scale))
    for p in paths:
        stem = os.path.splitext(os.path.basename(p))[0]
        pose = np.loadtxt(os.path.join(data, "pose", stem + ".txt")).reshape(4, 4)
        if not np.all(np.isfinite(pose)):
            skipped += 1
            continue
        d = np.asarray(o3d.io.read_image(p))
        if d.dtype != np.uint16 or d.ndim != 2:
            sys.exit(f"{p}: expected a 2-D uint16 image, got {d.dtype} {d.shape}")
        d = np.ascontiguousarray(d.copy())
        nz = d > 0
        m_near = nz & (d < lo)
        m_far = d > hi
        near += int(m_near.sum())
        far += int(m_far.sum())
        d[m_near | m_far] = 0
        valid += int((d > 0).sum())
        npix += d.size
        frames.append(convert(d))
        extr.append(np.linalg.inv(pose))          # Open3D wants world-to-camera
    return dict(frames=frames, extrinsics=extr, frames_total=len(paths),
                frames_skipped=skipped, pixels_masked_near=near, pixels_masked_far=far,
                valid_pixel_fraction=valid / max(1, npix))


# --------------------------------------------------------------------------- VoxelBlockGrid
def make_vbg(voxel, with_color, block_count):
    names, dts, ch = ["tsdf", "weight"], [o3c.float32, o3c.float32], [1, 1]
    if with_color:
        names.append("color"); dts.append(o3c.float32); ch.append(3)
    return o3d.t.geometry.VoxelBlockGrid(
        attr_names=tuple(names), attr_dtypes=tuple(dts), attr_channels=tuple(ch),
        voxel_size=voxel, block_resolution=16, block_count=block_count,
        device=o3c.Device("CPU:0"))


def vbg_converter(a, w, h):
    """uint16 depth -> o3d.t.geometry.Image (a copy; integrate reads uint16 directly)."""
    return lambda d: o3d.t.geometry.Image(o3c.Tensor(d))


def run_vbg(fr, K, w, h, a):
    intr = o3c.Tensor(K, o3c.float64)
    imgs = fr["frames"]
    exts = [o3c.Tensor(E, o3c.float64) for E in fr["extrinsics"]]
    grey = o3d.t.geometry.Image(o3c.Tensor(np.full((h, w, 3), 128, np.uint8)))
    tv = float(a.trunc_voxels)

    def integrate(with_color):
        vbg = make_vbg(a.voxel, with_color, a.block_count)
        t0 = time.perf_counter()
        for img, ext in zip(imgs, exts):
            bc = vbg.compute_unique_block_coordinates(
                img, intr, ext, a.depth_scale, a.depth_max, trunc_voxel_multiplier=tv)
            if with_color:
                vbg.integrate(bc, img, grey, intr, intr, ext, a.depth_scale, a.depth_max,
                              trunc_voxel_multiplier=tv)
            else:
                vbg.integrate(bc, img, intr, ext, a.depth_scale, a.depth_max,
                              trunc_voxel_multiplier=tv)
        return vbg, time.perf_counter() - t0

    ts = []
    for _ in range(a.reps):
        vbg, t = integrate(False)
        ts.append(t)
    out = dict(seconds_integrate=statistics.median(ts), seconds_integrate_all=ts,
               blocks=int(vbg.hashmap().size()), block_capacity=int(vbg.hashmap().capacity()),
               block_count_initial=a.block_count, attributes="tsdf,weight (float32)",
               block_resolution=16, device="CPU:0",
               depth_min_note="VoxelBlockGrid has no depth_min parameter; depth < depth_min "
                              "was zeroed in the input images instead")
    out["voxels_allocated"] = out["blocks"] * 16 ** 3
    mesh_grid, out["mesh_from"] = vbg, "depth-only grid"
    try:
        vbg.extract_triangle_mesh(weight_threshold=a.weight_threshold)
    except Exception as e:  # Open3D 0.20.0: needs a 'color' attribute
        out["mesh_error_depth_only"] = str(e).strip().splitlines()[0][:300]
        vbg_c, tc = integrate(True)
        out["seconds_integrate_color"] = tc
        out["mesh_from"] = ("grid re-integrated with a float32 'color' attribute fed a constant "
                            "grey image (depth-only extract_triangle_mesh raised)")
        mesh_grid = vbg_c
        del vbg
    tm, mesh = [], None
    for _ in range(a.reps):
        t0 = time.perf_counter()
        mesh = mesh_grid.extract_triangle_mesh(weight_threshold=a.weight_threshold)
        tm.append(time.perf_counter() - t0)
    out.update(seconds_mesh=statistics.median(tm), seconds_mesh_all=tm,
               triangles=int(mesh.triangle.indices.shape[0]) if "indices" in mesh.triangle else 0,
               vertices=int(mesh.vertex.positions.shape[0]) if "positions" in mesh.vertex else 0,
               weight_threshold=a.weight_threshold)
    if a.save_mesh:
        o3d.io.write_triangle_mesh(a.save_mesh, mesh.to_legacy())
    return out


# --------------------------------------------------------------------------- legacy Scalable
def scalable_converter(a, w, h):
    """uint16 depth -> legacy RGBDImage (float32 metres + a constant grey RGB8 image, which
    NoColor ignores but integrate() requires). ~3.5 MB a frame, so the preloaded input is
    much larger than for VBG (see rss_after_load_bytes)."""
    grey = o3d.geometry.Image(np.full((h, w, 3), 128, np.uint8))
    # depth_trunc: pixels beyond depth_max were already zeroed; a hair above depth_max makes
    # sure a pixel exactly at depth_max survives whatever comparison Open3D uses.
    return lambda d: o3d.geometry.RGBDImage.create_from_color_and_depth(
        grey, o3d.geometry.Image(d), depth_scale=a.depth_scale,
        depth_trunc=a.depth_max + 1e-3, convert_rgb_to_intensity=False)


def run_scalable(fr, K, w, h, a):
    integ = o3d.pipelines.integration
    intr = o3d.camera.PinholeCameraIntrinsic(w, h, K[0, 0], K[1, 1], K[0, 2], K[1, 2])
    rgbds = fr["frames"]

    def integrate():
        vol = integ.ScalableTSDFVolume(voxel_length=a.voxel,
                                       sdf_trunc=a.voxel * a.trunc_voxels,
                                       color_type=integ.TSDFVolumeColorType.NoColor)
        t0 = time.perf_counter()
        for rgbd, E in zip(rgbds, fr["extrinsics"]):
            vol.integrate(rgbd, intr, E)
        return vol, time.perf_counter() - t0

    ts = []
    for _ in range(a.reps):
        vol, t = integrate()
        ts.append(t)
    tm, mesh = [], None
    for _ in range(a.reps):
        t0 = time.perf_counter()
        mesh = vol.extract_triangle_mesh()
        tm.append(time.perf_counter() - t0)
    out = dict(seconds_integrate=statistics.median(ts), seconds_integrate_all=ts,
               seconds_mesh=statistics.median(tm), seconds_mesh_all=tm,
               triangles=len(mesh.triangles), vertices=len(mesh.vertices),
               color_type="NoColor", mesh_from="volume",
               color_note="integrate() needs an RGBDImage: a constant grey 8-bit RGB image is "
                          "passed and ignored (NoColor)",
               depth_min_note="RGBDImage has depth_trunc only; depth < depth_min was zeroed "
                              "in the input images instead",
               sdf_note="legacy SDF is measured along the ray (z-difference x ray-length "
                        "multiplier), voxel centres at (i+0.5)*voxel, nearest-pixel lookup")
    if len(mesh.triangles) == 0:
        out["warning"] = ("0 triangles: on Open3D 0.20.0 the legacy ScalableTSDFVolume "
                          "integrates nothing (known regression); use 0.19.0")
    if a.save_mesh:
        o3d.io.write_triangle_mesh(a.save_mesh, mesh)
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", default=os.environ.get("KITCHEN",
                                                     "/work/shared/data/7scenes-redkitchen"))
    ap.add_argument("--method", choices=("vbg", "scalable"), required=True)
    ap.add_argument("--voxel", type=float, default=0.02)
    ap.add_argument("--trunc-voxels", type=float, default=3.0)
    ap.add_argument("--depth-min", type=float, default=0.4)
    ap.add_argument("--depth-max", type=float, default=4.0)
    ap.add_argument("--depth-scale", type=float, default=1000.0)
    ap.add_argument("--reps", type=int, default=3)
    ap.add_argument("--max-frames", type=int, default=0, help="0 = all (functional tests only)")
    ap.add_argument("--block-count", type=int, default=1000,
                    help="VoxelBlockGrid initial hash capacity; it grows (doubling) when full, "
                         "so a small value keeps RSS honest (10000 would preallocate 330 MB)")
    ap.add_argument("--weight-threshold", type=float, default=0.5,
                    help="VBG mesh: keep voxels with weight > this (legacy: weight > 0)")
    ap.add_argument("--json", help="write the result here too")
    ap.add_argument("--label", default="")
    ap.add_argument("--save-mesh", help="write the extracted mesh (.ply)")
    a = ap.parse_args()

    load0 = time.perf_counter()
    K, w, h = read_intrinsics(a.data)
    conv = (vbg_converter if a.method == "vbg" else scalable_converter)(a, w, h)
    fr = load_frames(a.data, a.depth_scale, a.depth_min, a.depth_max, a.max_frames, conv)
    seconds_load = time.perf_counter() - load0
    rss_load = rss_now_bytes()
    n = len(fr["frames"])
    res = dict(label=a.label, open3d=o3d.__version__, method=a.method,
               python=sys.version.split()[0], data=a.data,
               frames_total=fr["frames_total"], frames_used=n,
               frames_skipped=fr["frames_skipped"],
               pixels_masked_near=fr["pixels_masked_near"],
               pixels_masked_far=fr["pixels_masked_far"],
               valid_pixel_fraction=round(fr["valid_pixel_fraction"], 4),
               voxel_size=a.voxel, trunc_voxels=a.trunc_voxels,
               sdf_trunc=a.voxel * a.trunc_voxels, depth_min=a.depth_min,
               depth_max=a.depth_max, depth_scale=a.depth_scale, reps=a.reps,
               intrinsics=dict(fx=K[0, 0], fy=K[1, 1], cx=K[0, 2], cy=K[1, 2], width=w, height=h),
               extrinsic="inv(pose): world-to-camera",
               omp_num_threads=os.environ.get("OMP_NUM_THREADS", "unset"),
               cpus_allowed=len(os.sched_getaffinity(0)),
               loadavg_start=os.getloadavg()[0], seconds_load=seconds_load,
               rss_after_load_bytes=rss_load)
    res.update((run_vbg if a.method == "vbg" else run_scalable)(fr, K, w, h, a))
    res["frames_per_s"] = n / res["seconds_integrate"] if res["seconds_integrate"] > 0 else 0.0
    res["seconds_wall"] = seconds_load + res["seconds_integrate"]
    res["peak_rss_bytes"] = peak_rss_bytes()
    res["peak_rss_delta_bytes"] = res["peak_rss_bytes"] - rss_load
    res["loadavg_end"] = os.getloadavg()[0]
    text = json.dumps(res, indent=1)
    print(text)
    if a.json:
        with open(a.json, "w") as f:
            f.write(text + "\n")


if __name__ == "__main__":
    main()
