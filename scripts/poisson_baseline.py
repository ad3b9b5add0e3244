#!/usr/bin/env python3
"""Poisson surface reconstruction baseline for `sgnn eval --poisson PYTHON`.

Reads the input scan's mesh (binary PLY with per-vertex normals, written by sgnn eval), takes its
vertices and normals as an oriented point cloud, runs Open3D's screened Poisson reconstruction
(Kazhdan & Hoppe 2013) and writes the mesh in sgnn's raw mesh format:
    b"SGNNMESH", u64 vertex count, u64 triangle count, f32 xyz × V, u32 abc × T, then f32 × V:
    each vertex's Poisson density (the octree depth of the samples that support it, Open3D's
    `densities`), from which sgnn eval trims the low-density surface (little-endian).

    python poisson_baseline.py INPUT.ply OUTPUT.mesh [--depth 9]

Needs open3d (tested with 0.20.0, e.g. the .venv-o3d020 of scripts/bench_fusion.sh).
"""
import argparse
import struct

import numpy as np
import open3d as o3d


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("input")
    ap.add_argument("output")
    ap.add_argument("--depth", type=int, default=9)
    a = ap.parse_args()
    mesh = o3d.io.read_triangle_mesh(a.input)
    if len(mesh.vertices) == 0:
        raise SystemExit(f"{a.input}: no vertices")
    pcd = o3d.geometry.PointCloud()
    pcd.points = mesh.vertices
    pcd.normals = mesh.vertex_normals if mesh.has_vertex_normals() else o3d.utility.Vector3dVector()
    if not pcd.has_normals():
        pcd.estimate_normals()
    out, densities = o3d.geometry.TriangleMesh.create_from_point_cloud_poisson(pcd, depth=a.depth)
    v = np.asarray(out.vertices, dtype=np.float32)
    t = np.asarray(out.triangles, dtype=np.uint32)
    with open(a.output, "wb") as f:
        f.write(b"SGNNMESH")
        f.write(struct.pack("<QQ", len(v), len(t)))
        f.write(v.astype("<f4").tobytes())
        f.write(t.astype("<u4").tobytes())
        f.write(np.asarray(densities, dtype="<f4").tobytes())


if __name__ == "__main__":
    main()
