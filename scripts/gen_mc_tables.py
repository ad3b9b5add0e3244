#!/usr/bin/env python3
"""Derive the marching-cubes lookup tables and write ``runtime/src/mesh/mc_tables.rs``.

Nothing here is copied from a published table (Lorensen & Cline, Bourke, ...):
the triangles of every one of the 256 cases are *derived* from the cube
geometry and the conventions below, and then verified by a self-test.

Conventions (the Rust mesher relies on exactly these):

* Corner ``i`` (0..7) sits at offset ``(x, y, z) = (i & 1, (i >> 1) & 1, (i >> 2) & 1)``.
* The 12 edges, in this order, as (lower corner, higher corner):
  along x: (0,1) (2,3) (4,5) (6,7); along y: (0,2) (1,3) (4,6) (5,7);
  along z: (0,4) (1,5) (2,6) (3,7).
* Case index: bit ``i`` is set iff the value at corner ``i`` is *inside*,
  i.e. ``value < iso`` (a value equal to ``iso`` counts as outside).
* Winding: a triangle ``(a, b, c)`` is counter-clockwise seen from OUTSIDE:
  ``cross(b - a, c - a)`` points from inside (negative) to outside (positive),
  i.e. along the gradient of the field.
* Face ambiguity (a face whose corners alternate in/out around it): the two
  INSIDE corners are separated (each gets its own iso-segment), the two outside
  corners are connected across the face.  The rule only looks at the face's own
  four corners, so the two cubes sharing a face always cut it identically and
  the resulting mesh is watertight.

Derivation, per case:

1. On each of the 6 faces, collect the crossed edges (exactly one inside
   corner) and join them into iso-segments: 2 crossed edges -> 1 segment;
   4 crossed edges (ambiguous face) -> one segment around each inside corner.
2. Orient every segment so that, looking at the face from outside the cube,
   the inside corner it cuts off lies on its right.  (The segments on the
   cube surface are then the boundary of the outside region, walked
   counter-clockwise seen from outside the cube.)
3. Every crossed edge lies on exactly two faces, so it is the end of exactly
   one segment and the start of exactly one other: chain the segments into
   closed loops.
4. Triangulate each loop as a fan.  The apex is chosen (deterministically,
   reversal-invariantly) to maximise the worst alignment between a fan
   triangle's normal and the local inside->outside direction, which keeps
   every triangle well shaped and correctly wound.
5. Verify numerically (edge midpoints) that every triangle's normal agrees
   with the inside->outside direction of its three edges, and that no case
   needs more than 5 triangles.

Usage:
    python3 scripts/gen_mc_tables.py           # self-test, then (re)write the Rust file
    python3 scripts/gen_mc_tables.py --check   # self-test + verify the Rust file is up to date
"""

from __future__ import annotations

import math
import os
import random
import sys
from collections import Counter, defaultdict

REPO_ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
RUST_PATH = os.path.join(REPO_ROOT, "runtime", "src", "mesh", "mc_tables.rs")
RUST_REL = "runtime/src/mesh/mc_tables.rs"

MAX_TRIANGLES = 5
ROW_LEN = 16  # 5 triangles * 3 edge indices + terminator

# --------------------------------------------------------------------------- #
# Cube geometry
# --------------------------------------------------------------------------- #

CORNER_OFFSETS = [(i & 1, (i >> 1) & 1, (i >> 2) & 1) for i in range(8)]

EDGE_CORNERS = [
    (0, 1), (2, 3), (4, 5), (6, 7),  # along x
    (0, 2), (1, 3), (4, 6), (5, 7),  # along y
    (0, 4), (1, 5), (2, 6), (3, 7),  # along z
]


def _check_geometry() -> None:
    for e, (a, b) in enumerate(EDGE_CORNERS):
        diff = a ^ b
        assert a < b and diff in (1, 2, 4), f"edge {e} is not a cube edge"
        assert diff == (1, 2, 4)[e // 4], f"edge {e} has the wrong axis"
    assert len(set(EDGE_CORNERS)) == 12


_check_geometry()


def sub(p, q):
    return (p[0] - q[0], p[1] - q[1], p[2] - q[2])


def add(p, q):
    return (p[0] + q[0], p[1] + q[1], p[2] + q[2])


def cross(u, v):
    return (u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0])


def dot(u, v):
    return u[0] * v[0] + u[1] * v[1] + u[2] * v[2]


def norm(u):
    return math.sqrt(dot(u, u))


# Edge midpoints scaled by 2, so that all table-derivation arithmetic is exact integers.
MID2 = [add(CORNER_OFFSETS[a], CORNER_OFFSETS[b]) for a, b in EDGE_CORNERS]
CORNER2 = [tuple(2 * c for c in CORNER_OFFSETS[i]) for i in range(8)]

# Faces: (axis, side).  Corners with bit `axis` == side; outward normal = (2*side-1) * e_axis.
FACES = []
for _axis in range(3):
    for _side in range(2):
        _normal = [0, 0, 0]
        _normal[_axis] = 1 if _side else -1
        _corners = [i for i in range(8) if (i >> _axis) & 1 == _side]
        _edges = [e for e, (a, b) in enumerate(EDGE_CORNERS) if a in _corners and b in _corners]
        assert len(_corners) == 4 and len(_edges) == 4
        FACES.append((tuple(_normal), _corners, _edges))

EDGE_FACES = defaultdict(list)
for _f, (_n, _c, _es) in enumerate(FACES):
    for _e in _es:
        EDGE_FACES[_e].append(_f)
assert all(len(v) == 2 for v in EDGE_FACES.values()) and len(EDGE_FACES) == 12


def inside(case: int, corner: int) -> bool:
    return (case >> corner) & 1 == 1


def crossed_edges(case: int):
    return [e for e, (a, b) in enumerate(EDGE_CORNERS) if inside(case, a) != inside(case, b)]


def inside_corner(case: int, edge: int) -> int:
    a, b = EDGE_CORNERS[edge]
    return a if inside(case, a) else b


def outward_dir2(case: int, edge: int):
    """Inside -> outside direction of a crossed edge (unit axis vector)."""
    a, b = EDGE_CORNERS[edge]
    d = sub(CORNER_OFFSETS[b], CORNER_OFFSETS[a])
    return d if inside(case, a) else (-d[0], -d[1], -d[2])


def face_is_ambiguous(case: int, face: int) -> bool:
    _, corners, edges = FACES[face]
    return sum(1 for e in edges if inside(case, EDGE_CORNERS[e][0]) != inside(case, EDGE_CORNERS[e][1])) == 4


def case_is_ambiguous(case: int) -> bool:
    return any(face_is_ambiguous(case, f) for f in range(6))


# --------------------------------------------------------------------------- #
# Table derivation
# --------------------------------------------------------------------------- #


def face_segments(case: int, face: int):
    """Oriented iso-segments (from_edge, to_edge) on one face."""
    normal, corners, edges = FACES[face]
    xs = [e for e in edges if inside(case, EDGE_CORNERS[e][0]) != inside(case, EDGE_CORNERS[e][1])]
    if not xs:
        return []
    if len(xs) == 2:
        pairs = [(xs[0], xs[1])]
    elif len(xs) == 4:
        # Ambiguous face: cut off each inside corner separately.
        pairs = []
        for c in corners:
            if inside(case, c):
                inc = [e for e in xs if c in EDGE_CORNERS[e]]
                assert len(inc) == 2
                pairs.append((inc[0], inc[1]))
        assert len(pairs) == 2
    else:
        raise AssertionError(f"case {case} face {face}: {len(xs)} crossed edges")

    segs = []
    for e1, e2 in pairs:
        p, q = MID2[e1], MID2[e2]
        c = inside_corner(case, e1)
        if len(xs) == 4:
            assert inside_corner(case, e2) == c
        side = dot(cross(sub(q, p), sub(CORNER2[c], p)), normal)
        assert side != 0
        # Inside corner must be on the RIGHT of p->q seen from outside (side < 0).
        segs.append((e1, e2) if side < 0 else (e2, e1))
    return segs


def case_loops(case: int):
    nxt = {}
    for f in range(6):
        for a, b in face_segments(case, f):
            assert a not in nxt, f"case {case}: edge {a} starts two segments"
            nxt[a] = b
    xs = crossed_edges(case)
    assert sorted(nxt) == xs, f"case {case}: segment starts {sorted(nxt)} != crossed {xs}"
    assert sorted(nxt.values()) == xs, f"case {case}: segment ends do not match crossed edges"
    loops = []
    seen = set()
    for start in sorted(nxt):
        if start in seen:
            continue
        loop = [start]
        seen.add(start)
        e = nxt[start]
        while e != start:
            assert e not in seen
            loop.append(e)
            seen.add(e)
            e = nxt[e]
        assert len(loop) >= 3, f"case {case}: loop {loop} too short"
        loops.append(loop)
    return loops


def tri_score(case: int, tri):
    """cos(angle) between the triangle normal and the summed inside->outside directions."""
    a, b, c = (MID2[e] for e in tri)
    n = cross(sub(b, a), sub(c, a))
    g = (0, 0, 0)
    for e in tri:
        g = add(g, outward_dir2(case, e))
    nn, ng = norm(n), norm(g)
    if nn == 0 or ng == 0:
        return -2.0
    return dot(n, g) / (nn * ng)


def fan(loop, k):
    m = len(loop)
    return [(loop[k], loop[(k + i) % m], loop[(k + i + 1) % m]) for i in range(1, m - 1)]


def triangulate_loop(case: int, loop):
    best = None
    for k in range(len(loop)):
        tris = fan(loop, k)
        score = min(tri_score(case, t) for t in tris)
        key = (-score, loop[k])  # best score, then smallest apex edge id (reversal invariant)
        if best is None or key < best[0]:
            best = (key, tris)
    (neg_score, _), tris = best
    if -neg_score <= 0:
        raise AssertionError(f"case {case}: loop {loop} has no correctly wound fan")
    return tris


def build_triangles():
    table = []
    for case in range(256):
        tris = []
        for loop in sorted(case_loops(case), key=min):
            tris.extend(triangulate_loop(case, loop))
        if len(tris) > MAX_TRIANGLES:
            raise AssertionError(f"case {case}: {len(tris)} triangles > {MAX_TRIANGLES}")
        table.append(tris)
    return table


# --------------------------------------------------------------------------- #
# Rust output
# --------------------------------------------------------------------------- #


def rust_source(table) -> str:
    out = []
    w = out.append
    w("// GENERATED by `python3 scripts/gen_mc_tables.py` (@generated) -- DO NOT EDIT BY HAND.")
    w("// Regenerate with `python3 scripts/gen_mc_tables.py`; verify with")
    w("// `python3 scripts/gen_mc_tables.py --check` (it also runs a watertightness self-test).")
    w("")
    w("//! Marching-cubes lookup tables, derived algorithmically (not copied from a published table).")
    w("//!")
    w("//! Conventions:")
    w("//!")
    w("//! * Corner `i` (0..8) sits at offset `(x, y, z) = (i & 1, (i >> 1) & 1, (i >> 2) & 1)`")
    w("//!   ([`CORNER_OFFSETS`]).")
    w("//! * The 12 edges ([`EDGE_CORNERS`]), as (lower corner, higher corner): along x (0,1) (2,3)")
    w("//!   (4,5) (6,7); along y (0,2) (1,3) (4,6) (5,7); along z (0,4) (1,5) (2,6) (3,7).")
    w("//! * Case index: bit `i` is set iff the value at corner `i` is *inside*, i.e. `value < iso`")
    w("//!   (negative signed distance = inside; a value equal to `iso` counts as outside).")
    w("//! * Winding: triangle `(a, b, c)` is counter-clockwise seen from OUTSIDE, i.e.")
    w("//!   `cross(b - a, c - a)` points from inside (negative) to outside (positive), along the")
    w("//!   gradient of the field.")
    w("//! * Ambiguous faces (corners alternate in/out around the face): the two INSIDE corners are")
    w("//!   separated and the two outside corners are connected across the face. The rule depends")
    w("//!   only on the face's own corner signs, so neighbouring cubes agree and meshes built with")
    w("//!   global (per grid edge) vertex ids are closed, manifold and consistently oriented.")
    w("//! * [`TRIANGLES`]`[case]` lists up to 5 triangles as edge indices, terminated by `-1`.")
    w("")
    w("/// Corner offsets (x, y, z) of the 8 cube corners.")
    w("#[rustfmt::skip]")
    w("pub(crate) const CORNER_OFFSETS: [[u8; 3]; 8] = [")
    for i, (x, y, z) in enumerate(CORNER_OFFSETS):
        w(f"    [{x}, {y}, {z}], // corner {i}")
    w("];")
    w("")
    w("/// The two corners of each of the 12 cube edges.")
    w("#[rustfmt::skip]")
    w("pub(crate) const EDGE_CORNERS: [[u8; 2]; 12] = [")
    for e, (a, b) in enumerate(EDGE_CORNERS):
        axis = "xyz"[e // 4]
        w(f"    [{a}, {b}], // edge {e:2} ({axis})")
    w("];")
    w("")
    w("/// For each of the 256 cases, up to 5 triangles as edge indices, terminated by -1 (16 entries per case).")
    w("#[rustfmt::skip]")
    w("pub(crate) const TRIANGLES: [[i8; 16]; 256] = [")
    for case, tris in enumerate(table):
        row = [e for t in tris for e in t]
        row += [-1] * (ROW_LEN - len(row))
        assert len(row) == ROW_LEN
        cells = ", ".join(f"{v:2}" for v in row)
        w(f"    [{cells}], // case {case}")
    w("];")
    w("")
    return "\n".join(out)


# --------------------------------------------------------------------------- #
# Self-test
# --------------------------------------------------------------------------- #


class TestFailure(Exception):
    pass


def check(cond, msg):
    if not cond:
        raise TestFailure(msg)


def marching_cubes(values, shape, table, iso=0.0):
    """values: flat list indexed ((x*ny)+y)*nz+z.  Returns (tris as global edge ids, positions)."""
    nx, ny, nz = shape

    def val(x, y, z):
        return values[(x * ny + y) * nz + z]

    edge_local = []
    for a, b in EDGE_CORNERS:
        ox, oy, oz = CORNER_OFFSETS[a]
        axis = {1: 0, 2: 1, 4: 2}[a ^ b]
        edge_local.append((ox, oy, oz, axis))

    tris = []
    pos = {}
    for x in range(nx - 1):
        for y in range(ny - 1):
            for z in range(nz - 1):
                case = 0
                for i, (ox, oy, oz) in enumerate(CORNER_OFFSETS):
                    if val(x + ox, y + oy, z + oz) < iso:
                        case |= 1 << i
                for t in table[case]:
                    ids = []
                    for e in t:
                        ox, oy, oz, axis = edge_local[e]
                        gx, gy, gz = x + ox, y + oy, z + oz
                        gid = ((gx * ny + gy) * nz + gz) * 3 + axis
                        if gid not in pos:
                            p0 = [gx, gy, gz]
                            p1 = list(p0)
                            p1[axis] += 1
                            v0, v1 = val(*p0), val(*p1)
                            assert (v0 < iso) != (v1 < iso)
                            s = (iso - v0) / (v1 - v0)
                            p = list(map(float, p0))
                            p[axis] += s
                            pos[gid] = tuple(p)
                        ids.append(gid)
                    tris.append(tuple(ids))
    return tris, pos


def check_mesh(name, tris, pos):
    """Closed, edge- and vertex-manifold, consistently oriented, no degenerate triangles."""
    check(len(tris) > 0, f"{name}: empty mesh")
    directed = Counter()
    for t in tris:
        check(len(set(t)) == 3, f"{name}: degenerate triangle {t}")
        for i in range(3):
            directed[(t[i], t[(i + 1) % 3])] += 1
    for (a, b), n in directed.items():
        check(n == 1, f"{name}: directed edge {a}->{b} used {n} times (inconsistent orientation)")
        check(directed.get((b, a), 0) == 1, f"{name}: edge {a}-{b} is a boundary / non-manifold edge")
    undirected = Counter(frozenset(k) for k in directed)
    check(all(n == 2 for n in undirected.values()), f"{name}: undirected edge not used exactly twice")

    # Vertex manifoldness: the link of every vertex is a single cycle.
    link = defaultdict(dict)
    for a, b, c in tris:
        for v, p, q in ((a, b, c), (b, c, a), (c, a, b)):
            check(p not in link[v], f"{name}: vertex {v} link not a simple cycle")
            link[v][p] = q
    for v, nxt in link.items():
        start = next(iter(nxt))
        cur, steps = nxt[start], 1
        while cur != start:
            check(cur in nxt, f"{name}: vertex {v} link is open")
            cur = nxt[cur]
            steps += 1
            check(steps <= len(nxt), f"{name}: vertex {v} link broken")
        check(steps == len(nxt), f"{name}: vertex {v} is non-manifold ({len(nxt)} link edges, cycle {steps})")

    # Components and Euler characteristic.
    parent = {}

    def find(u):
        while parent.setdefault(u, u) != u:
            parent[u] = parent[parent[u]]
            u = parent[u]
        return u

    for a, b, c in tris:
        ra = find(a)
        parent[find(b)] = ra
        parent[find(c)] = ra
    comps = len({find(v) for v in link})
    V, E, F = len(link), len(undirected), len(tris)
    chi = V - E + F
    check(chi % 2 == 0, f"{name}: odd Euler characteristic {chi}")

    # Signed volume (divergence theorem): positive iff normals point outward overall.
    vol = 0.0
    area = 0.0
    for a, b, c in tris:
        pa, pb, pc = pos[a], pos[b], pos[c]
        vol += dot(pa, cross(pb, pc)) / 6.0
        area += norm(cross(sub(pb, pa), sub(pc, pa))) / 2.0
    check(vol > 0, f"{name}: signed volume {vol:.3f} <= 0 (mesh inside out)")
    return {"V": V, "F": F, "chi": chi, "components": comps, "volume": vol, "area": area}


def grid_from_fn(shape, f):
    nx, ny, nz = shape
    return [f(x, y, z) for x in range(nx) for y in range(ny) for z in range(nz)]


def sphere_sdf(c, r):
    return lambda x, y, z: math.sqrt((x - c[0]) ** 2 + (y - c[1]) ** 2 + (z - c[2]) ** 2) - r


def box_sdf(lo, hi):
    def f(x, y, z):
        q = [max(lo[i] - p, p - hi[i]) for i, p in enumerate((x, y, z))]
        outside = math.sqrt(sum(max(v, 0.0) ** 2 for v in q))
        return outside + min(max(q), 0.0)

    return f


def run_self_test(table, verbose=True) -> bool:
    log = print if verbose else (lambda *a, **k: None)
    ok = True

    def run(name, fn):
        nonlocal ok
        try:
            msg = fn()
            log(f"  PASS  {name}" + (f": {msg}" if msg else ""))
        except (TestFailure, AssertionError) as exc:
            ok = False
            log(f"  FAIL  {name}: {exc}")

    # -- Table-level checks ------------------------------------------------ #
    def t_table_basic():
        check(table[0] == [] and table[255] == [], "cases 0 and 255 must be empty")
        for case, tris in enumerate(table):
            xs = set(crossed_edges(case))
            used = {e for t in tris for e in t}
            check(used == xs, f"case {case}: uses edges {sorted(used)}, crossed {sorted(xs)}")
            check(len(tris) <= MAX_TRIANGLES, f"case {case}: too many triangles")
            for t in tris:
                check(len(set(t)) == 3, f"case {case}: degenerate triangle {t}")
                check(tri_score(case, t) > 0, f"case {case}: triangle {t} wound against the gradient")
        return "0/255 empty; every crossed edge used; <=5 triangles; winding vs inside->outside OK"

    def t_trilinear_gradient():
        # Independent winding check: gradient of the trilinear interpolant of corner
        # values (-1 inside, +1 outside) at each triangle's centroid.
        worst, n_bad, n = 1.0, 0, 0
        for case, tris in enumerate(table):
            v = [-1.0 if inside(case, i) else 1.0 for i in range(8)]
            for t in tris:
                pts = [tuple(c / 2.0 for c in MID2[e]) for e in t]
                nrm = cross(sub(pts[1], pts[0]), sub(pts[2], pts[0]))
                cx, cy, cz = (sum(p[k] for p in pts) / 3.0 for k in range(3))
                g = [0.0, 0.0, 0.0]
                for i, (ox, oy, oz) in enumerate(CORNER_OFFSETS):
                    wx = cx if ox else 1 - cx
                    wy = cy if oy else 1 - cy
                    wz = cz if oz else 1 - cz
                    g[0] += v[i] * (1 if ox else -1) * wy * wz
                    g[1] += v[i] * (1 if oy else -1) * wx * wz
                    g[2] += v[i] * (1 if oz else -1) * wx * wy
                n += 1
                gn = norm(g)
                if gn < 1e-12:
                    continue
                cosang = dot(nrm, g) / (norm(nrm) * gn)
                worst = min(worst, cosang)
                n_bad += cosang <= 0
        check(n_bad == 0, f"{n_bad}/{n} triangles wound against the trilinear gradient")
        return f"{n} table triangles, min cos(normal, grad) = {worst:.3f}"

    def t_complement():
        amb_same, amb_diff, non_amb = 0, [], 0
        for c in range(1, 128):
            a = table[c]
            b = table[255 - c]
            rev = sorted(canon((t[0], t[2], t[1])) for t in a)
            same = rev == sorted(canon(t) for t in b)
            if case_is_ambiguous(c):
                if same:
                    amb_same += 1
                else:
                    amb_diff.append((c, len(a), len(b)))
            else:
                non_amb += 1
                check(same, f"case {c} vs {255 - c}: not the same triangles reversed")
        pairs = Counter((x, y) for _, x, y in amb_diff)
        desc = ", ".join(f"{x}->{y} tris: {k} pairs" for (x, y), k in sorted(pairs.items()))
        return (
            f"{non_amb} non-ambiguous pairs identical up to winding; {len(amb_diff)} ambiguous pairs "
            f"differ in topology as expected ({desc}); {amb_same} ambiguous pairs coincide"
        )

    def t_single_cases():
        # Every case alone in a grid padded with outside values -> closed manifold mesh.
        for case in range(1, 255):
            shape = (4, 4, 4)
            vals = [1.0] * 64
            for i, (ox, oy, oz) in enumerate(CORNER_OFFSETS):
                vals[((1 + ox) * 4 + (1 + oy)) * 4 + (1 + oz)] = -1.0 if inside(case, i) else 1.0
            tris, pos = marching_cubes(vals, shape, table)
            check_mesh(f"isolated case {case}", tris, pos)
        return "all 254 non-trivial cases, padded with outside, give closed oriented manifolds"

    def t_random(seed, p_inside, mode):
        def f():
            rng = random.Random(seed)
            shape = (12, 12, 12)
            nx, ny, nz = shape
            vals = []
            for x in range(nx):
                for y in range(ny):
                    for z in range(nz):
                        border = x in (0, nx - 1) or y in (0, ny - 1) or z in (0, nz - 1)
                        if border:
                            vals.append(1.0)
                        elif mode == "sign":
                            vals.append(-1.0 if rng.random() < p_inside else 1.0)
                        elif mode == "ties":  # values exactly at iso count as outside
                            vals.append(rng.choice((-1.0, 0.0, 0.0, 1.0)) if rng.random() < 0.9 else -2.0)
                        else:
                            vals.append(rng.uniform(-1.0, 1.0) - (p_inside - 0.5) * 2)
            tris, pos = marching_cubes(vals, shape, table)
            st = check_mesh(f"random seed={seed}", tris, pos)
            return f"{st['F']} tris, {st['components']} components, chi={st['chi']}"

        return f

    def t_sphere(r, n, max_err):
        # Sphere of radius r (in voxels) centred (slightly off-grid) in an n^3 grid.
        # A radius of 4.5 world units at voxel size h is r = 4.5 / h voxels; the
        # relative area error does not depend on the unit.
        def f():
            shape = (n, n, n)
            m = (n - 1) / 2.0
            c = (m + 0.1234, m - 0.0771, m + 0.0313)
            tris, pos = marching_cubes(grid_from_fn(shape, sphere_sdf(c, r)), shape, table)
            st = check_mesh("sphere", tris, pos)
            check(st["components"] == 1 and st["chi"] == 2, f"sphere: not a single sphere ({st})")
            bad = 0
            for a, b, cc in tris:
                pa, pb, pc = pos[a], pos[b], pos[cc]
                nrm = cross(sub(pb, pa), sub(pc, pa))
                cen = tuple((pa[k] + pb[k] + pc[k]) / 3.0 - c[k] for k in range(3))
                bad += dot(nrm, cen) <= 0
            check(bad == 0, f"sphere: {bad}/{len(tris)} triangles point inward")
            exact = 4 * math.pi * r * r
            err = (st["area"] - exact) / exact
            vol_err = (st["volume"] - 4 / 3 * math.pi * r**3) / (4 / 3 * math.pi * r**3)
            check(abs(err) < max_err, f"sphere: area error {err * 100:.3f}% >= {max_err * 100:g}%")
            return (
                f"{n}^3 grid: {st['F']} tris, all normals outward, "
                f"area err {err * 100:+.3f}% (limit {max_err * 100:g}%), volume err {vol_err * 100:+.3f}%"
            )

        return f

    def t_two_spheres(overlap):
        def f():
            shape = (12, 12, 12)
            if overlap:
                s1, s2 = sphere_sdf((4.3, 5.1, 5.6), 3.0), sphere_sdf((7.2, 6.0, 5.4), 2.7)
            else:
                s1, s2 = sphere_sdf((3.4, 3.6, 5.5), 2.2), sphere_sdf((7.9, 7.7, 5.6), 2.4)
            tris, pos = marching_cubes(
                grid_from_fn(shape, lambda x, y, z: min(s1(x, y, z), s2(x, y, z))), shape, table
            )
            st = check_mesh("two spheres", tris, pos)
            want = 1 if overlap else 2
            check(st["components"] == want and st["chi"] == 2 * want, f"two spheres: {st}")
            return f"{st['F']} tris, {st['components']} component(s), chi={st['chi']}"

        return f

    def t_slab(thickness):
        def f():
            shape = (12, 12, 12)
            nrm = (0.31, 0.47, 0.83)
            ln = norm(nrm)
            nrm = tuple(v / ln for v in nrm)
            box = box_sdf((1.6, 1.7, 1.55), (9.4, 9.35, 9.45))

            def sdf(x, y, z):
                d = abs(dot((x - 5.5, y - 5.4, z - 5.6), nrm)) - thickness / 2
                return max(d, box(x, y, z))

            tris, pos = marching_cubes(grid_from_fn(shape, sdf), shape, table)
            st = check_mesh(f"slab t={thickness}", tris, pos)
            return f"{st['F']} tris, {st['components']} component(s), chi={st['chi']}"

        return f

    log("Self-test:")
    run("table: basic properties", t_table_basic)
    run("table: winding vs trilinear gradient", t_trilinear_gradient)
    run("table: case c vs 255-c", t_complement)
    run("mesh: every case in isolation", t_single_cases)
    for seed in (1, 2, 3, 4, 5, 6):
        p = (0.3, 0.5, 0.7)[seed % 3]
        run(f"mesh: random signs seed={seed} p_inside={p}", t_random(seed, p, "sign"))
    for seed in (7, 8):
        run(f"mesh: random continuous seed={seed}", t_random(seed, 0.5, "cont"))
    run("mesh: random with values == iso (seed=9)", t_random(9, 0.5, "ties"))
    run("mesh: sphere r=4.5 voxels (h=1)", t_sphere(4.5, 14, 0.02))
    run("mesh: sphere r=4.5 units, h=0.5 (9 voxels)", t_sphere(9.0, 24, 0.01))
    run("mesh: two overlapping spheres", t_two_spheres(True))
    run("mesh: two separate spheres", t_two_spheres(False))
    run("mesh: thin tilted slab (0.6 voxel, boxed)", t_slab(0.6))
    run("mesh: very thin tilted slab (0.3 voxel, boxed)", t_slab(0.3))
    return ok


def canon(t):
    """Rotate a triangle so its smallest id comes first (keeps winding)."""
    k = t.index(min(t))
    return t[k:] + t[:k]


def summary(table):
    hist = Counter(len(t) for t in table)
    amb = sum(1 for c in range(256) if case_is_ambiguous(c))
    print("Triangles per case histogram: " + ", ".join(f"{n}: {hist[n]}" for n in range(MAX_TRIANGLES + 1)))
    print(f"Total triangles over 256 cases: {sum(len(t) for t in table)}; cases with an ambiguous face: {amb}")


def main(argv):
    check_only = "--check" in argv[1:]
    unknown = [a for a in argv[1:] if a != "--check"]
    if unknown:
        print(__doc__)
        print(f"unknown arguments: {unknown}", file=sys.stderr)
        return 2
    table = build_triangles()
    summary(table)
    if not run_self_test(table):
        print("Self-test FAILED; not writing anything.", file=sys.stderr)
        return 1
    src = rust_source(table)
    if check_only:
        try:
            with open(RUST_PATH, encoding="utf-8") as fh:
                on_disk = fh.read()
        except FileNotFoundError:
            print(f"{RUST_REL} is missing; run `python3 scripts/gen_mc_tables.py`", file=sys.stderr)
            return 1
        if on_disk != src:
            print(f"{RUST_REL} is OUT OF DATE; run `python3 scripts/gen_mc_tables.py`", file=sys.stderr)
            return 1
        print(f"{RUST_REL} is up to date.")
        return 0
    os.makedirs(os.path.dirname(RUST_PATH), exist_ok=True)
    with open(RUST_PATH, "w", encoding="utf-8", newline="\n") as fh:
        fh.write(src)
    print(f"Wrote {RUST_REL}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
