#!/usr/bin/env python3
"""Generates the bundled object meshes of datasets/meshes/ (pure Python 3, stdlib only).

    python3 scripts/make_meshes.py            # (re)write datasets/meshes/*.ply, then check them
    python3 scripts/make_meshes.py --check    # only check the committed files, write nothing

Each mesh is a union of parts; every part is a closed solid (every edge shared by exactly two
triangles, in opposite directions, no degenerate triangle, positive volume) with counter-clockwise
outward triangles. Parts may interpenetrate where they join (a handle sunk into a wall).
Output: binary little-endian PLY, float x y z, list uchar int vertex_indices. Units: metres.
The output is deterministic (same bytes on every run).

Frames: the object's own frame has z up and the base of the object on z = 0, centred on the
body's axis; the watering can's spout points along +x and its handle is on -x; the mug's handle
is on +x. A scene places them with a pose.
"""

import argparse
import math
import os
import struct
import sys


# ---------------------------------------------------------------------------------------------
# A part is (vertices, triangles): vertices a list of (x, y, z), triangles a list of (i, j, k).


def lathe(profile_rz, segments):
    """Revolves a closed (r, z) polygon about the z axis.

    Points with r == 0 lie on the axis and become one pole vertex; a profile edge along the axis
    produces no faces. The polygon is closed (its last point joins its first) and must be simple
    with r >= 0. Orientation is fixed afterwards by orient_outward()."""
    verts = []
    ring_of = []  # per profile point: list of `segments` vertex indices (one repeated for poles)
    for r, z in profile_rz:
        if r == 0.0:
            verts.append((0.0, 0.0, z))
            ring_of.append([len(verts) - 1] * segments)
        else:
            start = len(verts)
            for s in range(segments):
                a = 2.0 * math.pi * s / segments
                verts.append((r * math.cos(a), r * math.sin(a), z))
            ring_of.append(list(range(start, start + segments)))
    tris = []
    n = len(profile_rz)
    for i in range(n):
        p, q = profile_rz[i], profile_rz[(i + 1) % n]
        ra, rb = ring_of[i], ring_of[(i + 1) % n]
        if p[0] == 0.0 and q[0] == 0.0:
            continue
        for s in range(segments):
            t = (s + 1) % segments
            if p[0] == 0.0:
                tris.append((ra[s], rb[s], rb[t]))
            elif q[0] == 0.0:
                tris.append((ra[s], rb[s], ra[t]))
            else:
                tris.append((ra[s], rb[s], rb[t]))
                tris.append((ra[s], rb[t], ra[t]))
    return verts, tris


def sweep_planar_xz(path_xz, tube_radius, sides):
    """A solid circular tube of `tube_radius` swept along a polyline in the y = 0 plane.

    path_xz: list of (x, z) points; the cross-section at each point is perpendicular to the
    bisector of the adjacent segments (mitred), so straight runs stay straight. Both ends are
    closed by flat caps (a fan around a centre vertex)."""
    k = len(path_xz)
    verts = []
    for i in range(k):
        x, z = path_xz[i]
        # tangent: average of the adjacent segment directions (one-sided at the ends)
        tx, tz = 0.0, 0.0
        for a, b in ((i - 1, i), (i, i + 1)):
            if 0 <= a and b < k:
                dx = path_xz[b][0] - path_xz[a][0]
                dz = path_xz[b][1] - path_xz[a][1]
                d = math.hypot(dx, dz)
                tx += dx / d
                tz += dz / d
        d = math.hypot(tx, tz)
        tx, tz = tx / d, tz / d
        # in-plane normal n = (tz, -tx) (in x, z), binormal = +y; keep the cross-section's
        # extent along n so that the tube has its full radius across a mitred bend
        scale = 1.0
        if 0 < i < k - 1:
            dx = path_xz[i + 1][0] - path_xz[i][0]
            dz = path_xz[i + 1][1] - path_xz[i][1]
            dd = math.hypot(dx, dz)
            cos_half = (tx * dx + tz * dz) / dd
            scale = 1.0 / cos_half
        for s in range(sides):
            a = 2.0 * math.pi * s / sides
            cn, cb = math.cos(a) * tube_radius * scale, math.sin(a) * tube_radius
            verts.append((x + cn * tz, cb, z - cn * tx))
    tris = []
    for i in range(k - 1):
        for s in range(sides):
            t = (s + 1) % sides
            a0, a1 = i * sides + s, i * sides + t
            b0, b1 = (i + 1) * sides + s, (i + 1) * sides + t
            tris.append((a0, b0, b1))
            tris.append((a0, b1, a1))
    for end in (0, k - 1):
        verts.append((path_xz[end][0], 0.0, path_xz[end][1]))
        c = len(verts) - 1
        base = end * sides
        for s in range(sides):
            a, b = base + s, base + (s + 1) % sides
            tris.append((c, a, b) if end == 0 else (c, b, a))
    return verts, tris


def arc_xz(cx, cz, radius, deg_from, deg_to, steps):
    """Points on a circle arc in the y = 0 plane, angles measured from +x towards +z."""
    out = []
    for i in range(steps + 1):
        a = math.radians(deg_from + (deg_to - deg_from) * i / steps)
        out.append((cx + radius * math.cos(a), cz + radius * math.sin(a)))
    return out


def transform(part, rot_y_deg, translate):
    """Rotates a part about +y by rot_y_deg, then translates it."""
    verts, tris = part
    c, s = math.cos(math.radians(rot_y_deg)), math.sin(math.radians(rot_y_deg))
    tx, ty, tz = translate
    out = [(c * x + s * z + tx, y + ty, -s * x + c * z + tz) for x, y, z in verts]
    return out, tris


# ---------------------------------------------------------------------------------------------
# Checks


def signed_volume(verts, tris):
    v = 0.0
    for i, j, k in tris:
        (ax, ay, az), (bx, by, bz), (cx, cy, cz) = verts[i], verts[j], verts[k]
        v += ax * (by * cz - bz * cy) - ay * (bx * cz - bz * cx) + az * (bx * cy - by * cx)
    return v / 6.0


def orient_outward(part):
    verts, tris = part
    if signed_volume(verts, tris) < 0.0:
        tris = [(i, k, j) for i, j, k in tris]
    return verts, tris


def check_closed(verts, tris, name):
    """Returns a list of problems (empty if the part is a closed, consistently oriented solid)."""
    problems = []
    directed = {}
    for i, j, k in tris:
        if len({i, j, k}) < 3:
            problems.append(f"{name}: degenerate triangle {(i, j, k)}")
            continue
        (ax, ay, az), (bx, by, bz), (cx, cy, cz) = verts[i], verts[j], verts[k]
        ux, uy, uz = bx - ax, by - ay, bz - az
        wx, wy, wz = cx - ax, cy - ay, cz - az
        area2 = math.sqrt((uy * wz - uz * wy) ** 2 + (uz * wx - ux * wz) ** 2 +
                          (ux * wy - uy * wx) ** 2)
        if area2 < 1e-12:
            problems.append(f"{name}: zero-area triangle {(i, j, k)}")
        for a, b in ((i, j), (j, k), (k, i)):
            directed[(a, b)] = directed.get((a, b), 0) + 1
    for (a, b), count in directed.items():
        if count != 1:
            problems.append(f"{name}: edge {a}-{b} used {count} times in one direction")
        elif directed.get((b, a), 0) != 1:
            problems.append(f"{name}: edge {a}-{b} has no opposite half-edge (open)")
        if len(problems) > 10:
            break
    vol = signed_volume(verts, tris)
    if not vol > 0.0:
        problems.append(f"{name}: volume {vol} is not positive (inward-facing)")
    return problems


# ---------------------------------------------------------------------------------------------
# The objects


def watering_can_parts():
    """~0.30 m long (x), 0.22 m tall (z), 0.15 m wide (y)."""
    r_out, wall, height, bottom = 0.075, 0.004, 0.170, 0.005
    r_in = r_out - wall
    r_open, lid = 0.045, 0.006  # partial lid: an annular shoulder over the top
    body = lathe([(0.0, 0.0), (r_out, 0.0), (r_out, height), (r_open, height),
                  (r_open, height - lid), (r_in, height - lid), (r_in, bottom), (0.0, bottom)],
                 96)

    # spout: a thick-walled tapered tube from inside the body wall, rising at 50 degrees
    length, ro0, ro1, spout_wall = 0.130, 0.014, 0.008, 0.003
    spout = lathe([(ro0 - spout_wall, 0.0), (ro0, 0.0), (ro1, length), (ro1 - spout_wall, length)],
                  40)
    spout = transform(spout, 90.0 - 50.0, (0.065, 0.0, 0.035))

    # handle: from the shoulder (a short vertical stub sunk in the lid ring), up and over the
    # back in a 270-degree arc, then straight into the rear wall (end cap inside the wall)
    tube, rho = 0.009, 0.044
    x0, z0 = -0.055, height - lid / 2.0
    cx, cz = x0 - rho, z0
    path = [(x0, z0)] + arc_xz(cx, cz, rho, 0.0, 270.0, 54)[1:] + [(-(r_out - 0.0025), cz - rho)]
    handle = sweep_planar_xz(path, tube, 20)
    return [("body", orient_outward(body)), ("spout", orient_outward(spout)),
            ("handle", orient_outward(handle))]


def mug_parts():
    """0.08 m diameter, 0.10 m tall, 5 mm walls and bottom, a C-shaped handle on +x."""
    r_out, wall, height, bottom = 0.040, 0.005, 0.100, 0.005
    body = lathe([(0.0, 0.0), (r_out, 0.0), (r_out, height), (r_out - wall, height),
                  (r_out - wall, bottom), (0.0, bottom)], 72)
    # the arc's ends meet the wall radially at mid-wall, so the end caps lie inside the wall
    tube, rho, cz = 0.005, 0.030, 0.052
    path = arc_xz(r_out - wall / 2.0, cz, rho, -90.0, 90.0, 36)
    handle = sweep_planar_xz(path, tube, 16)
    return [("body", orient_outward(body)), ("handle", orient_outward(handle))]


MESHES = {"watering_can.ply": watering_can_parts, "mug.ply": mug_parts}


# ---------------------------------------------------------------------------------------------
# PLY


def ply_bytes(parts):
    verts, tris = [], []
    for _, (v, t) in parts:
        off = len(verts)
        verts.extend(v)
        tris.extend((a + off, b + off, c + off) for a, b, c in t)
    header = ("ply\nformat binary_little_endian 1.0\n"
              "comment insitu scripts/make_meshes.py; metres\n"
              f"element vertex {len(verts)}\nproperty float x\nproperty float y\nproperty float z\n"
              f"element face {len(tris)}\nproperty list uchar int vertex_indices\nend_header\n")
    body = bytearray(header.encode("ascii"))
    for v in verts:
        body += struct.pack("<3f", *v)
    for t in tris:
        body += struct.pack("<B3i", 3, *t)
    return bytes(body)


def read_ply(path):
    """Reads a PLY written by ply_bytes(): returns (vertices, triangles)."""
    with open(path, "rb") as f:
        data = f.read()
    end = data.index(b"end_header\n") + len(b"end_header\n")
    header = data[:end].decode("ascii").splitlines()
    if header[1] != "format binary_little_endian 1.0":
        raise ValueError(f"{path}: not binary little-endian")
    nv = nf = 0
    for line in header:
        if line.startswith("element vertex "):
            nv = int(line.split()[2])
        elif line.startswith("element face "):
            nf = int(line.split()[2])
    verts = [struct.unpack_from("<3f", data, end + 12 * i) for i in range(nv)]
    off = end + 12 * nv
    tris = []
    for i in range(nf):
        count, a, b, c = struct.unpack_from("<B3i", data, off + 13 * i)
        if count != 3:
            raise ValueError(f"{path}: face {i} is not a triangle")
        tris.append((a, b, c))
    if off + 13 * nf != len(data):
        raise ValueError(f"{path}: {len(data) - off - 13 * nf} trailing bytes")
    return verts, tris


def components(verts, tris):
    """Splits a mesh into its edge-connected components (the parts, in file order)."""
    parent = list(range(len(verts)))

    def find(a):
        while parent[a] != a:
            parent[a] = parent[parent[a]]
            a = parent[a]
        return a

    for i, j, k in tris:
        for a, b in ((i, j), (j, k)):
            ra, rb = find(a), find(b)
            if ra != rb:
                parent[max(ra, rb)] = min(ra, rb)
    groups = {}
    for t in tris:
        groups.setdefault(find(t[0]), []).append(t)
    return [groups[key] for key in sorted(groups)]


def bounds(verts):
    return ([min(v[a] for v in verts) for a in range(3)],
            [max(v[a] for v in verts) for a in range(3)])


def main():
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--check", action="store_true",
                        help="only check the files in datasets/meshes/, write nothing")
    parser.add_argument("--out", default=os.path.join(os.path.dirname(os.path.abspath(__file__)),
                                                      "..", "datasets", "meshes"),
                        help="output folder (default: datasets/meshes next to this script)")
    args = parser.parse_args()

    failed = False
    for file_name, build in MESHES.items():
        path = os.path.normpath(os.path.join(args.out, file_name))
        parts = build()
        problems = []
        for name, (v, t) in parts:
            problems += check_closed(v, t, f"{file_name}/{name}")
        if not args.check:
            if problems:
                print("\n".join(problems), file=sys.stderr)
                sys.exit(1)
            data = ply_bytes(parts)
            tmp = path + ".tmp"
            with open(tmp, "wb") as f:
                f.write(data)
            os.replace(tmp, path)
        # check what is on disk: parse it back, split into parts, check each is closed, and that
        # it is byte-identical to what this script generates
        verts, tris = read_ply(path)
        comps = components(verts, tris)
        for n, comp in enumerate(comps):
            problems += check_closed(verts, comp, f"{path} component {n}")
        if len(comps) != len(parts):
            problems.append(f"{path}: {len(comps)} components, expected {len(parts)}")
        with open(path, "rb") as f:
            if f.read() != ply_bytes(parts):
                problems.append(f"{path}: differs from what this script generates")
        lo, hi = bounds(verts)
        counts = ", ".join(f"{name} {len(t)}" for name, (_, t) in parts)
        vols = ", ".join(f"{name} {signed_volume(v, t) * 1e6:.1f}" for name, (v, t) in parts)
        print(f"{file_name}: {len(verts)} vertices, {len(tris)} triangles ({counts}), "
              f"{os.path.getsize(path)} bytes")
        print(f"  part volumes cm^3: {vols}")
        print("  bounds m: min [" + ", ".join(f"{x:.4f}" for x in lo) + "] max [" +
              ", ".join(f"{x:.4f}" for x in hi) + "]")
        print("  every part closed (each edge in two triangles, opposite directions): " +
              ("yes" if not problems else "NO"))
        if problems:
            print("\n".join("  " + p for p in problems[:20]), file=sys.stderr)
            failed = True
    sys.exit(1 if failed else 0)


if __name__ == "__main__":
    main()
