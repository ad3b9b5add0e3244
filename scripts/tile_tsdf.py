#!/usr/bin/env python3
"""Writes a scene of NX × NY copies of a `.tsdf` volume side by side (x, y), to measure how time
and memory grow with the size of a scene (scripts/bench_chunk_memory.sh).

    scripts/tile_tsdf.py IN.tsdf OUT.tsdf NX NY [--gap-m 0.64]

Copies are placed `extent + gap` apart along x and y (rounded up to whole 8-voxel blocks, so the
free-space masks stay aligned); everything else (header, distances, weights, known states,
free-space masks) is copied as it is, the counts and the FNV-1a-64 checksum rewritten. Version 1
files only (no colour). The format: docs/formats.md.
"""
import argparse
import json
import math
import os
import struct
import sys
from array import array


def fnv1a64(data: bytes) -> int:
    """FNV-1a, 64 bits (sequential by definition: a few seconds per 10 MB)."""
    h, prime, mask = 0xCBF29CE484222325, 0x100000001B3, (1 << 64) - 1
    for byte in data:
        h = ((h ^ byte) * prime) & mask
    return h


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("input")
    ap.add_argument("output")
    ap.add_argument("nx", type=int)
    ap.add_argument("ny", type=int)
    ap.add_argument("--gap-m", type=float, default=0.64, help="space between copies, metres")
    a = ap.parse_args()
    raw = open(a.input, "rb").read()
    if raw[:8] != b"SGNNTSDF":
        sys.exit(f"{a.input}: not a .tsdf file (magic {raw[:8]!r})")
    version, hlen = struct.unpack_from("<II", raw, 8)
    if version != 1:
        sys.exit(f"{a.input}: version {version}; only version 1 (no colour) is tiled")
    if sys.byteorder != "little":
        sys.exit("this script assumes a little-endian machine")
    header = json.loads(raw[16 : 16 + hlen])
    n, m = header["voxels"], header["free_blocks"]
    off = 16 + hlen
    sections = {}
    for name, size in [("coords", 12 * n), ("sdf", 4 * n), ("weight", 4 * n), ("state", n), ("free_coords", 12 * m), ("masks", 64 * m)]:
        sections[name] = raw[off : off + size]
        off += size
    if off + 8 != len(raw):
        sys.exit(f"{a.input}: {len(raw) - off} bytes after the free-space masks; expected the 8-byte checksum")
    coords = array("i", sections["coords"])
    free_coords = array("i", sections["free_coords"])
    vs = header["voxel_size_m"]
    lo = [min(coords[k::3]) for k in range(3)]
    hi = [max(coords[k::3]) for k in range(3)]
    gap = math.ceil(a.gap_m / vs)
    step = [-(-(hi[k] - lo[k] + 1 + gap) // 8) * 8 for k in (0, 1)]
    shifts = [(i * step[0], j * step[1], 0) for i in range(a.nx) for j in range(a.ny)]

    def shifted(c: array, s, unit: int) -> bytes:
        out = array("i", c)
        for k in range(2):
            d = s[k] // unit
            out[k::3] = array("i", (v + d for v in c[k::3]))
        return out.tobytes()

    k = len(shifts)
    header["voxels"], header["free_blocks"] = n * k, m * k
    header["source"] = {"tiled": [a.nx, a.ny], "step_voxels": step, "of": header.get("source")}
    hbytes = json.dumps(header, indent=2).encode()
    body = bytearray(b"SGNNTSDF" + struct.pack("<II", 1, len(hbytes)) + hbytes)
    for s in shifts:
        body += shifted(coords, s, 1)
    for name in ("sdf", "weight", "state"):
        body += sections[name] * k
    for s in shifts:
        body += shifted(free_coords, s, 8)
    body += sections["masks"] * k
    body += struct.pack("<Q", fnv1a64(bytes(body)))
    tmp = a.output + ".tmp"
    with open(tmp, "wb") as f:
        f.write(body)
    os.replace(tmp, a.output)
    print(f"{a.output}: {a.nx} × {a.ny} copies, {n * k} voxels, copies {step[0]} × {step[1]} voxels apart")
    return 0


if __name__ == "__main__":
    sys.exit(main())
