#!/usr/bin/env python3
"""Generates the scene suite datasets/suite/ (pure Python 3, stdlib only).

    python3 scripts/make_suite.py            # (re)write datasets/suite/, then check it
    python3 scripts/make_suite.py --check    # only check the committed files, write nothing

Each scene comes from a recipe (which arm, base, support, home and object; RECIPES below) and a
seed: every random choice (distances, azimuths, heights, sizes, yaws) is drawn from
random.Random(seed), and a draw is kept only if it passes the checks of scripts/check_scenes.py
(keys; object box inside the workspace, holding the object and no obstacle; the home clear of
everything by at least HOME_CLEARANCE_M apart from the base's support, and inside the workspace),
the joint box the planners take for free space around home keeps HOME_REGION_CLEARANCE_M from
everything (home_region_clearance()), and the object box is in reach: a view of its centre from
VIEW_DIST_M away, on the robot's side, has an inverse-kinematics solution
(check_scenes.aim_scene) that is itself collision-free. A home meant to look at the box is such a
solution and must pass the view check as well (the centre within 15 deg of the scanner axis,
along a clear line of sight); a home meant not to look at it must have the box centre outside
the field of view. A failed draw is drawn again from the same generator, so the output depends
on the seed alone and is the same bytes on every run. Every draw takes the same random numbers
whatever the checks find, so --check, given the number of the draw each scene kept
(datasets/suite/draws.txt, written with the scenes), replays the draws before it without
checking them and checks that one; regenerating checks every draw.

The object meshes come from the Debian package assimp-testmodels (MESHES below; the licences
are in datasets/suite/README.md). Regenerating them needs the package
(`apt-get install assimp-testmodels`); without it the script uses the meshes committed in
datasets/suite/meshes/, checks that each is closed, and generates the scenes from them. The
meshes are converted as scripts/make_meshes.py writes its own: binary little-endian PLY, metres,
counter-clockwise outward triangles, every part closed (holes in the source are closed by a fan
around the hole's centroid), the object centred on the z axis and standing on z = 0.
"""

import argparse
import json
import math
import os
import random
import struct
import sys
import xml.etree.ElementTree as ET

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
import check_scenes  # noqa: E402  (the FK, clearance, view and aim checks)
import make_meshes  # noqa: E402  (closedness check, PLY writer and reader)

SUITE_DIR = os.path.normpath(os.path.join(HERE, "..", "datasets", "suite"))
ASSIMP_MODELS = "/usr/share/assimp/models"

HOME_CLEARANCE_M = 0.06  # the home's clearance, beyond check_scenes' 3 cm, for the home region
# home_region_clearance()'s bound: the planners' margin (3 cm) and 3 cm for the grid points
# between those it samples
HOME_REGION_CLEARANCE_M = 0.06
HOME_REGION_REPORT_M = 0.3  # home_region_clearance() reports at most this
VIEW_DIST_M = 0.5        # the reach witness: a view of the box centre from this far
MAX_DRAWS = 400

SCANNER = {"width": 256, "height": 256, "fov_deg": 45,
           "min_range_m": 0.05, "max_range_m": 3.0, "noise_sigma_m": 0.001,
           "breakdown_angle_deg": 70,
           "mount": {"xyz": [0.0, 0.0, 0.05], "rpy_deg": [0.0, 0.0, 0.0]}}

# ---------------------------------------------------------------------------------------------
# Meshes from assimp-testmodels: the source file, the geometry in it (Collada), the source's up
# axis, and the size of the largest extent the converted mesh is scaled to (metres).

MESHES = {
    "teapot.ply": {"source": "Collada/teapot_instancenodes.DAE", "geometry": "Teapot01-mesh",
                   "up": "z", "size_m": 0.24},
    "cone.ply": {"source": "Collada/Cinema4D.dae", "geometry": "ID5", "up": "y",
                 "size_m": 0.16},
    "spool.ply": {"source": "OBJ/empty_mat.obj", "geometry": None, "up": "y", "size_m": 0.20},
    "bracket.ply": {"source": "Collada/library_animation_clips.dae", "geometry": "id-mesh-10",
                    "up": "z", "size_m": 0.20},
}


def load_collada(path, geometry_id):
    """The positions and polygons (vertex index lists) of one <geometry> of a Collada file:
    its <triangles>, <polylist> and <polygons>, each reading the VERTEX input's POSITION."""
    root = ET.parse(path).getroot()
    ns = root.tag.split("}")[0] + "}" if root.tag.startswith("{") else ""
    for g in root.iter(ns + "geometry"):
        if g.get("id") != geometry_id:
            continue
        mesh = g.find(ns + "mesh")
        sources = {s.get("id"): s for s in mesh.findall(ns + "source")}
        vertices = {v.get("id"): v for v in mesh.findall(ns + "vertices")}
        verts, polys = [], []
        for prim in mesh:
            kind = prim.tag[len(ns):]
            if kind not in ("triangles", "polylist", "polygons"):
                continue
            inputs = prim.findall(ns + "input")
            stride = max(int(i.get("offset", 0)) for i in inputs) + 1
            vin = next(i for i in inputs if i.get("semantic") == "VERTEX")
            off = int(vin.get("offset", 0))
            pos = next(i for i in vertices[vin.get("source")[1:]].findall(ns + "input")
                       if i.get("semantic") == "POSITION").get("source")[1:]
            values = [float(x) for x in sources[pos].find(ns + "float_array").text.split()]
            base = len(verts)
            verts += [tuple(values[3 * i:3 * i + 3]) for i in range(len(values) // 3)]
            if kind == "triangles":
                idx = [int(x) for x in prim.find(ns + "p").text.split()][off::stride]
                polys += [[base + v for v in idx[3 * i:3 * i + 3]] for i in range(len(idx) // 3)]
            elif kind == "polylist":
                counts = [int(x) for x in prim.find(ns + "vcount").text.split()]
                p = [int(x) for x in prim.find(ns + "p").text.split()]
                k = 0
                for c in counts:
                    polys.append([base + p[(k + j) * stride + off] for j in range(c)])
                    k += c
            else:
                for pe in prim.findall(ns + "p"):
                    polys.append([base + int(x) for x in pe.text.split()][off::stride])
        return verts, polys
    raise ValueError(f"{path}: no geometry {geometry_id}")


def load_obj(path):
    verts, polys = [], []
    with open(path) as f:
        for line in f:
            t = line.split()
            if t and t[0] == "v":
                verts.append(tuple(float(x) for x in t[1:4]))
            elif t and t[0] == "f":
                idx = [int(x.split("/")[0]) for x in t[1:]]
                polys.append([i - 1 if i > 0 else len(verts) + i for i in idx])
    return verts, polys


def weld(verts, polys):
    """Merges vertices closer than 1e-6 of the bounding-box diagonal and fans the polygons into
    triangles, dropping those that collapse."""
    lo, hi = make_meshes.bounds(verts)
    q = 1e-6 * math.dist(lo, hi)
    key, remap, out = {}, [], []
    for v in verts:
        k = tuple(round(c / q) for c in v)
        if k not in key:
            key[k] = len(out)
            out.append(v)
        remap.append(key[k])
    tris = []
    for poly in polys:
        p = [remap[i] for i in poly]
        for k in range(1, len(p) - 1):
            t = (p[0], p[k], p[k + 1])
            if len(set(t)) == 3:
                tris.append(t)
    return out, tris


def orient_consistently(tris):
    """Flips triangles so that neighbours across every manifold edge use it in opposite
    directions (breadth first from the first triangle of each edge-connected component)."""
    by_edge = {}
    for n, (a, b, c) in enumerate(tris):
        for e in ((a, b), (b, c), (c, a)):
            by_edge.setdefault((min(e), max(e)), []).append(n)
    out = list(tris)
    done = [False] * len(tris)
    for start in range(len(tris)):
        if done[start]:
            continue
        done[start] = True
        queue = [start]
        while queue:
            n = queue.pop()
            a, b, c = out[n]
            for e in ((a, b), (b, c), (c, a)):
                for m in by_edge[(min(e), max(e))]:
                    if done[m]:
                        continue
                    x, y, z = out[m]
                    if e in ((x, y), (y, z), (z, x)):  # same direction: flip m
                        out[m] = (x, z, y)
                    done[m] = True
                    queue.append(m)
    return out


def close_holes(verts, tris):
    """Closes each boundary loop (half-edges without an opposite) by a fan around its
    centroid. Assumes each boundary vertex starts one boundary half-edge (simple loops)."""
    directed = {(a, b) for a, b, c in tris for a, b in ((a, b), (b, c), (c, a))}
    nxt = {}
    for a, b in sorted(directed):
        if (b, a) not in directed:
            nxt[b] = a  # the fill runs the hole's half-edges the other way
    verts, tris = list(verts), list(tris)
    while nxt:
        start = min(nxt)
        loop = [start]
        while nxt[loop[-1]] != start:
            loop.append(nxt[loop[-1]])
            if len(loop) > len(nxt):
                raise ValueError("a boundary that is not a simple loop")
        for v in loop:
            del nxt[v]
        centre = tuple(sum(verts[v][a] for v in loop) / len(loop) for a in range(3))
        verts.append(centre)
        c = len(verts) - 1
        tris += [(loop[i], loop[(i + 1) % len(loop)], c) for i in range(len(loop))]
    return verts, tris


def convert_mesh(spec):
    """The parts of a MESHES entry: [(name, (verts, tris))], centred, on z = 0, scaled."""
    path = os.path.join(ASSIMP_MODELS, spec["source"])
    if spec["geometry"] is None:
        verts, polys = load_obj(path)
    else:
        verts, polys = load_collada(path, spec["geometry"])
    if spec["up"] == "y":  # +90 deg about x: the source's +y becomes +z
        verts = [(x, -z, y) for x, y, z in verts]
    verts, tris = weld(verts, polys)
    verts, tris = close_holes(verts, orient_consistently(tris))
    lo, hi = make_meshes.bounds(verts)
    s = spec["size_m"] / max(hi[a] - lo[a] for a in range(3))
    c = [(lo[0] + hi[0]) / 2.0, (lo[1] + hi[1]) / 2.0, lo[2]]
    verts = [tuple(round(s * (v[a] - c[a]), 6) for a in range(3)) for v in verts]
    parts = []
    for n, comp in enumerate(make_meshes.components(verts, tris)):
        used = sorted({i for t in comp for i in t})
        index = {v: k for k, v in enumerate(used)}
        part = ([verts[i] for i in used], [tuple(index[i] for i in t) for t in comp])
        if make_meshes.signed_volume(*part) < 0.0:
            part = (part[0], [(a, c_, b) for a, b, c_ in part[1]])
        parts.append((f"part {n}", part))
    return parts


def mesh_bytes(parts, source):
    data = make_meshes.ply_bytes(parts)
    # the comment line names this script and the source instead of make_meshes.py
    return data.replace(b"comment insitu scripts/make_meshes.py; metres",
                        f"comment insitu scripts/make_suite.py from assimp-testmodels "
                        f"{source}; metres".encode("ascii"), 1)


# ---------------------------------------------------------------------------------------------
# Objects made of primitives, in their own frame: z up, standing on z = 0, centred on the z axis.
# Each takes the random generator and returns a list of shapes (CONTRACT.md section 2).


def box(size, xyz, yaw=0.0):
    return {"box": {"size": size}, "pose": {"xyz": xyz, "rpy_deg": [0.0, 0.0, yaw]}}


def cylinder(r, h, xyz, rpy=(0.0, 0.0, 0.0)):
    return {"cylinder": {"radius": r, "height": h}, "pose": {"xyz": xyz, "rpy_deg": list(rpy)}}


def sphere(r, xyz):
    return {"sphere": {"radius": r}, "pose": {"xyz": xyz, "rpy_deg": [0.0, 0.0, 0.0]}}


def dumbbell(rng):
    length, r = rng.uniform(0.20, 0.32), rng.uniform(0.035, 0.05)
    return [cylinder(0.4 * r, length, [0.0, 0.0, r], (90.0, 0.0, 0.0)),
            sphere(r, [0.0, -length / 2.0, r]), sphere(r, [0.0, length / 2.0, r])]


def lamp(rng):
    foot, pole_h, shade = rng.uniform(0.10, 0.16), rng.uniform(0.14, 0.24), rng.uniform(0.04, 0.06)
    return [box([foot, foot, 0.02], [0.0, 0.0, 0.01]),
            cylinder(0.012, pole_h, [0.0, 0.0, 0.02 + pole_h / 2.0]),
            sphere(shade, [0.0, 0.0, 0.02 + pole_h + 0.6 * shade])]


def snowman(rng):
    r = [rng.uniform(0.06, 0.08)]
    r += [r[0] * rng.uniform(0.65, 0.75), r[0] * rng.uniform(0.40, 0.50)]
    z0 = r[0]
    z1 = z0 + 0.8 * (r[0] + r[1])
    z2 = z1 + 0.8 * (r[1] + r[2])
    return [sphere(r[0], [0.0, 0.0, z0]), sphere(r[1], [0.0, 0.0, z1]),
            sphere(r[2], [0.0, 0.0, z2]), cylinder(0.01, 0.06, [r[2] + 0.02, 0.0, z2],
                                                   (0.0, 90.0, 0.0))]


def stool(rng):
    seat_r, height = rng.uniform(0.10, 0.14), rng.uniform(0.22, 0.34)
    legs = [cylinder(0.012, height - 0.03, [0.7 * seat_r * math.cos(a), 0.7 * seat_r * math.sin(a),
                                            (height - 0.03) / 2.0])
            for a in (0.0, 2.0 * math.pi / 3.0, 4.0 * math.pi / 3.0)]
    return [cylinder(seat_r, 0.03, [0.0, 0.0, height - 0.015])] + legs


def crate(rng):
    sx, sy, sz = rng.uniform(0.22, 0.32), rng.uniform(0.14, 0.22), rng.uniform(0.10, 0.16)
    post = 0.05
    return [box([sx, sy, sz], [0.0, 0.0, sz / 2.0]),
            box([0.02, 0.02, post], [-0.3 * sx, 0.0, sz + post / 2.0]),
            box([0.02, 0.02, post], [0.3 * sx, 0.0, sz + post / 2.0]),
            box([0.6 * sx + 0.02, 0.025, 0.02], [0.0, 0.0, sz + post + 0.01])]


PRIMITIVES = {"dumbbell": dumbbell, "lamp": lamp, "snowman": snowman, "stool": stool,
              "crate": crate}

# ---------------------------------------------------------------------------------------------
# The recipes: arm, base ("floor" or "pedestal"), support ("floor", "table", "shelf", "wall" or
# "pole": the object on the floor or a stand beside a wall or a pole), home ("aim": looks at the
# object box; "default": the preset's home, no home_deg; "away": the preset's pattern turned
# away from the box), and object (a mesh of MESHES or a primitive of PRIMITIVES). The seed is the
# recipe's number; nothing else varies between runs.

RECIPES = [
    ("teapot_table", "ur10e", "floor", "table", "aim", "teapot.ply"),
    ("teapot_shelf", "ur5e", "pedestal", "shelf", "default", "teapot.ply"),
    ("cone_wall", "ur10e", "floor", "wall", "aim", "cone.ply"),
    ("spool_pole", "ur5e", "pedestal", "pole", "aim", "spool.ply"),
    ("bracket_table", "ur10e", "floor", "table", "away", "bracket.ply"),
    ("bracket_floor", "ur5e", "pedestal", "floor", "default", "bracket.ply"),
    ("dumbbell_table", "ur5e", "floor", "table", "aim", "dumbbell"),
    ("stool_floor", "ur10e", "floor", "floor", "default", "stool"),
    ("lamp_shelf", "ur10e", "pedestal", "shelf", "aim", "lamp"),
    ("snowman_pole", "ur10e", "floor", "pole", "away", "snowman"),
    ("crate_wall", "ur5e", "floor", "wall", "aim", "crate"),
    ("spool_table", "ur10e", "pedestal", "table", "away", "spool.ply"),
    ("cone_shelf", "ur5e", "floor", "shelf", "aim", "cone.ply"),
    ("teapot_pole", "ur10e", "pedestal", "pole", "default", "teapot.ply"),
]

# horizontal distance from the base axis to the object's centre, metres
REACH_BAND_M = {"ur5e": (0.38, 0.60), "ur10e": (0.55, 0.90)}


def rz(yaw_deg, p):
    c, s = math.cos(math.radians(yaw_deg)), math.sin(math.radians(yaw_deg))
    return [c * p[0] - s * p[1], s * p[0] + c * p[1], p[2]]


def r3(v):
    return [round(x, 3) + 0.0 for x in v]


def place(shape, xyz, yaw):
    """The shape moved by Rz(yaw) then xyz (its own pose composed after)."""
    out = json.loads(json.dumps(shape))
    pose = out.setdefault("pose", {})
    p = rz(yaw, pose.get("xyz", [0.0, 0.0, 0.0]))
    roll, pitch, y0 = pose.get("rpy_deg", [0.0, 0.0, 0.0])
    pose["xyz"] = r3([xyz[a] + p[a] for a in range(3)])
    pose["rpy_deg"] = [round(roll, 1) + 0.0, round(pitch, 1) + 0.0,
                       round((y0 + yaw + 180.0) % 360.0 - 180.0, 1) + 0.0]
    return out


def world_aabb(shapes, scene_dir):
    lo, hi = [1e9] * 3, [-1e9] * 3
    for n, s in enumerate(shapes):
        a, b = check_scenes.Shape(s, scene_dir, f"objects/{n}").world_aabb()
        lo = [min(lo[i], a[i]) for i in range(3)]
        hi = [max(hi[i], b[i]) for i in range(3)]
    return lo, hi


def object_shapes(rng, kind):
    """The object in its own frame and a note of what it is."""
    if kind in MESHES:
        scale = round(rng.uniform(0.8, 1.3), 3)
        return [{"mesh": {"file": "meshes/" + kind, "scale": scale}}], f"{kind} x{scale}"
    return PRIMITIVES[kind](rng), kind


def draw_scene(rng, recipe, scene_dir):
    """One draw of a recipe: the scene dict (home not yet set) and its description."""
    name, arm, base_kind, support, home, kind = recipe
    shapes, what = object_shapes(rng, kind)
    yaw = round(rng.uniform(-180.0, 180.0), 1)
    local_lo, local_hi = world_aabb([place(s, [0.0, 0.0, 0.0], yaw) for s in shapes], scene_dir)
    obj_h = local_hi[2] - local_lo[2]
    half_xy = max(max(abs(local_lo[a]), abs(local_hi[a])) for a in range(2))

    base_z = round(rng.uniform(0.25, 0.6), 2) if base_kind == "pedestal" else 0.0
    # the placement frame P: origin below the object's centre, x pointing away from the base.
    # Walls and shelves are axis-aligned in the world (so their boxes are exact), so their P
    # faces along a world axis and the object sits off that axis by `lateral`.
    lo_d, hi_d = REACH_BAND_M[arm]
    dist = rng.uniform(lo_d, hi_d)
    if support in ("wall", "shelf"):
        heading = rng.choice([0.0, 0.0, 90.0, -90.0])
        lateral = rng.uniform(-0.25, 0.25)
    else:
        heading = rng.uniform(-60.0, 60.0)
        lateral = 0.0
    obstacles = [box([3.5, 3.5, 0.02], [0.0, 0.0, -0.01])]  # the floor, top at z = 0
    if base_kind == "pedestal":
        r = 0.13 if arm == "ur5e" else 0.15
        obstacles.append(cylinder(r, base_z, [0.0, 0.0, base_z / 2.0]))
    P = rz(heading, [dist, lateral, 0.0])

    def at(xyz, shape_yaw=0.0):
        return rz(heading, xyz), heading + shape_yaw

    def furniture(shape, local_xyz, local_yaw=0.0):
        p, y = at(local_xyz, local_yaw)
        obstacles.append(place(shape, [P[0] + p[0], P[1] + p[1], p[2]], y))

    top = 0.0
    note = ""
    if support == "table":
        top = round(rng.uniform(0.45, 0.75), 3)
        length, width = rng.uniform(0.6, 1.0), rng.uniform(0.5, 0.8)
        near = rng.uniform(0.12, 0.25) + half_xy  # from the near edge to the object's centre
        tyaw = rng.uniform(-15.0, 15.0)
        cx, cy = length / 2.0 - near, rng.uniform(-0.15, 0.15)
        furniture(box([length, width, 0.03], [cx, cy, top - 0.015], tyaw), [0.0, 0.0, 0.0])
        for sx in (-1, 1):
            for sy in (-1, 1):
                leg = rz(tyaw, [sx * (length / 2.0 - 0.04), sy * (width / 2.0 - 0.04), 0.0])
                furniture(box([0.04, 0.04, top - 0.03], [0.0, 0.0, 0.0]),
                          [cx + leg[0], cy + leg[1], (top - 0.03) / 2.0], tyaw)
        note = f"table top at {top:.2f} m"
    elif support == "shelf":
        top = round(rng.uniform(0.3, 0.8), 3)
        above = top + obj_h + rng.uniform(0.12, 0.22)
        depth, width = rng.uniform(0.32, 0.42), rng.uniform(0.8, 1.1)
        front = half_xy + rng.uniform(0.03, 0.08)  # from the front edge to the object's centre
        cx = depth / 2.0 - front
        height = above + 0.35
        for z in (top - 0.01, above + 0.01):
            furniture(box([depth, width, 0.02], [0.0, 0.0, 0.0]), [cx, -lateral, z])
        for sy in (-1, 1):
            furniture(box([depth, 0.02, height], [0.0, 0.0, 0.0]),
                      [cx, -lateral + sy * (width / 2.0 + 0.01), height / 2.0])
        furniture(box([0.02, width + 0.04, height], [0.0, 0.0, 0.0]),
                  [cx + depth / 2.0 + 0.01, -lateral, height / 2.0])
        note = f"shelf board at {top:.2f} m, next board at {above:.2f} m"
    elif support == "wall":
        if rng.random() < 0.5:
            top = round(rng.uniform(0.15, 0.45), 3)
            stand = rng.uniform(half_xy + 0.02, half_xy + 0.08)
            furniture(box([2.0 * stand, 2.0 * stand, top], [0.0, 0.0, 0.0]), [0.0, 0.0, top / 2.0])
            note = f"on a {top:.2f} m stand, "
        gap = rng.uniform(0.08, 0.20)
        furniture(box([0.1, 2.6, 1.8], [0.0, 0.0, 0.0]),
                  [half_xy + 0.03 + gap + 0.05, -lateral, 0.9])
        note += f"wall {gap:.2f} m behind the box"
    elif support == "pole":
        if rng.random() < 0.6:
            top = round(rng.uniform(0.15, 0.5), 3)
            r = half_xy + rng.uniform(0.01, 0.05)
            furniture(cylinder(r, top, [0.0, 0.0, 0.0]), [0.0, 0.0, top / 2.0])
            note = f"on a {top:.2f} m stand, "
        pole_r = rng.uniform(0.03, 0.06)
        gap = rng.uniform(0.06, 0.15)
        side = rng.uniform(-150.0, 150.0)  # 0: behind the object, seen from the base
        off = rz(side, [half_xy + 0.03 + gap + pole_r, 0.0, 0.0])
        furniture(cylinder(pole_r, 2.0, [0.0, 0.0, 0.0]), [off[0], off[1], 1.0])
        note += f"pole {gap:.2f} m from the box at {side:.0f} deg"
    else:
        note = "on the floor"

    objects = [place(s, [P[0], P[1], top], yaw) for s in shapes]
    lo, hi = world_aabb(objects, scene_dir)
    bbox = {"min": r3([lo[0] - 0.03, lo[1] - 0.03, top + 0.005]),
            "max": r3([hi[0] + 0.03, hi[1] + 0.03, hi[2] + 0.03])}

    # the workspace: the arm's reach about its base and the object box with room to look at it,
    # on the 2 cm grid
    res = 0.02
    room = 0.55 if arm == "ur5e" else 0.7
    reach = check_scenes.UR_DH[arm]["reach_m"]
    ws_lo = [min(-room, bbox["min"][a] - 0.5) for a in range(2)] + [-0.02]
    ws_hi = [max(room, bbox["max"][a] + 0.5) for a in range(2)]
    ws_hi.append(max(base_z + reach + 0.3, bbox["max"][2] + 0.6))
    ws_lo = [math.floor(v / res + 1e-9) * res for v in ws_lo]
    ws_hi = [math.ceil(v / res - 1e-9) * res for v in ws_hi]

    scene = {
        "name": name,
        "robot": {"preset": arm, "base": {"xyz": [0.0, 0.0, base_z], "rpy_deg": [0.0, 0.0, 0.0]},
                  "joint_noise_deg": 0.05},
        "scanner": SCANNER,
        "workspace": {"min": r3(ws_lo), "max": r3(ws_hi), "resolution_m": res},
        "object_bbox": bbox,
        "objects": objects,
        "obstacles": obstacles,
    }
    azimuth = math.degrees(math.atan2(P[1], P[0]))
    facts = {"object": what, "support": note, "azimuth_deg": azimuth, "base_z": base_z}
    return scene, facts


# The arm's capsules as kernels/arm_geometry.h builds them for the UR family (check_scenes.py's
# stick figure leaves out the upper arm's and forearm's offset along the joint axes), with the
# radii of schemas/robot_presets.cpp and the scanner housing behind the scanner's origin.
CAPSULE_RADII_M = {"ur5e": [0.075, 0.070, 0.060, 0.050, 0.050, 0.045],
                   "ur10e": [0.085, 0.080, 0.085, 0.060, 0.060, 0.050]}
SCANNER_BODY_RADIUS_M, SCANNER_BODY_LENGTH_M = 0.04, 0.12


def arm_capsules(preset, X_WB, mount, q_deg):
    """[(a, b, radius)] in the world: shoulder housing, upper arm, forearm, wrists 1-3, scanner
    (the shoulder column, which never moves and rests on the base's support, left out)."""
    frames, _ = check_scenes.forward_kinematics(preset, X_WB, q_deg)
    dh = check_scenes.UR_DH[preset]
    r = CAPSULE_RADII_M[preset]
    o = [[f[i][3] for i in range(3)] for f in frames]
    z = [[f[i][2] for i in range(3)] for f in frames]

    def add(p, k, v):
        return [p[c] + k * v[c] for c in range(3)]

    s, d6 = dh["d"][3], dh["d"][5]
    X_WS = check_scenes.matmul(frames[6], check_scenes.pose_matrix(mount))
    o_s, z_s = [X_WS[i][3] for i in range(3)], [X_WS[i][2] for i in range(3)]
    rs = SCANNER_BODY_RADIUS_M
    return [(o[1], add(o[1], s, z[1]), r[0]),
            (add(o[1], s, z[1]), add(o[2], s, z[2]), r[1]),
            (add(o[2], s, z[2]), o[4], r[2]),
            (o[4], o[5], r[3]),
            (o[5], add(o[5], d6 / 2.0, z[5]), r[4]),
            (add(o[5], d6 / 2.0, z[5]), add(o[6], -min(r[5], d6 / 2.0), z[6]), r[5]),
            (add(o_s, -(SCANNER_BODY_LENGTH_M - rs), z_s), add(o_s, -rs, z_s), rs)]


def home_region_clearance(scene, scene_dir):
    """The least clearance (metres; at most HOME_REGION_REPORT_M, and any value below
    HOME_REGION_CLEARANCE_M) of arm_capsules(), sampled at 11 points each, from the scene's
    shapes (a mesh as its box) over the corners and centres of the
    joint box the planners assume free at the start (kernels/free_region.h: home +- 15 deg on
    joints 1-3, +- 90 deg on joints 4 and 5): joints 1-3 at -15, 0, 15 deg and joints 4, 5 at
    -90, -45, 0, 45, 90 deg from home."""
    robot = scene["robot"]
    preset = robot["preset"]
    X_WB = check_scenes.pose_matrix(robot.get("base"))
    home = robot.get("home_deg", check_scenes.UR_DH[preset]["home_deg"])
    shapes = [check_scenes.Shape(s, scene_dir, "") for s in scene["objects"] + scene["obstacles"]]
    shapes = [(o, o.world_aabb()) for o in shapes]
    mount = scene["scanner"].get("mount")
    least = HOME_REGION_REPORT_M  # clearances beyond it are not computed exactly
    for d1 in (-15.0, 0.0, 15.0):
        for d2 in (-15.0, 0.0, 15.0):
            for d3 in (-15.0, 0.0, 15.0):
                for d4 in (-90.0, -45.0, 0.0, 45.0, 90.0):
                    for d5 in (-90.0, -45.0, 0.0, 45.0, 90.0):
                        q = [home[0] + d1, home[1] + d2, home[2] + d3, home[3] + d4, home[4] + d5,
                             home[5]]
                        for a, b, r in arm_capsules(preset, X_WB, mount, q):
                            for k in range(11):
                                p = [a[c] + (b[c] - a[c]) * k / 10.0 for c in range(3)]
                                for o, (lo, hi) in shapes:
                                    # the distance to the shape's world box is a lower bound
                                    dx = max(lo[0] - p[0], 0.0, p[0] - hi[0])
                                    dy = max(lo[1] - p[1], 0.0, p[1] - hi[1])
                                    dz = max(lo[2] - p[2], 0.0, p[2] - hi[2])
                                    if dx * dx + dy * dy + dz * dz < (least + r) ** 2:
                                        least = min(least, o.distance(p) - r)
                        if least < HOME_REGION_CLEARANCE_M:
                            return least
    return least


def check(scene, scene_dir, require_view, facts=None):
    f = {}
    problems = check_scenes.check_scene_data(scene, scene_dir, require_view, lambda *a: None, f)
    if f.get("clearance_m", 0.0) < HOME_CLEARANCE_M:
        problems.append(f"home clearance {f.get('clearance_m', 0.0):.3f} m")
    if facts is not None:
        facts.update(f)
    return problems


def aimed_config(scene, scene_dir, around_deg, above_deg):
    """A collision-free configuration that looks at the box centre from VIEW_DIST_M on the
    robot's side (turned around_deg about the vertical from straight towards the base, from
    above_deg above the centre), or None."""
    bb = scene["object_bbox"]
    c = [(bb["min"][a] + bb["max"][a]) / 2.0 for a in range(3)]
    az = math.atan2(-c[1], -c[0]) + math.radians(around_deg)
    el = math.radians(above_deg)
    eye = [c[0] + VIEW_DIST_M * math.cos(el) * math.cos(az),
           c[1] + VIEW_DIST_M * math.cos(el) * math.sin(az), c[2] + VIEW_DIST_M * math.sin(el)]
    q1 = round(math.degrees(math.atan2(c[1], c[0])), 1)
    for seed in ([q1, -90.0, 90.0, -90.0, -90.0, 0.0], [q1, -60.0, -60.0, -100.0, 90.0, 0.0]):
        q, residual = check_scenes.aim_scene(scene, eye, seed)
        if max(abs(r) for r in residual) > 1e-3 or abs(q[2]) > 175.0:
            continue
        q = [round(v, 1) + 0.0 for v in q]
        trial = json.loads(json.dumps(scene))
        trial["robot"]["home_deg"] = q
        if not check(trial, scene_dir, True):
            return q
    return None


def judge(scene, facts, recipe, scene_dir, around_deg, above_deg, turn_deg):
    """Completes a draw's home and checks it (the script's comment). Returns None if it passes,
    else why not."""
    home = recipe[4]
    witness = aimed_config(scene, scene_dir, around_deg, above_deg)
    if witness is None:
        return "no clear view of the box centre is in reach"
    if home == "aim":
        scene["robot"]["home_deg"] = witness
    elif home == "away":
        turn = facts["azimuth_deg"] + 180.0 + turn_deg
        scene["robot"]["home_deg"] = [round((turn + 180.0) % 360.0 - 180.0, 1),
                                      -80.0, -120.0, -25.0, 90.0, 0.0]
    problems = check(scene, scene_dir, home == "aim", facts)
    if problems:
        return problems[0]
    facts["region_clearance_m"] = home_region_clearance(scene, scene_dir)
    if facts["region_clearance_m"] < HOME_REGION_CLEARANCE_M:
        return "the joint box around home comes near the true scene"  # taken for free space
    if home != "aim" and facts["view_angle_deg"] < SCANNER["fov_deg"] / 2.0:
        return "the home looks at the box"
    return None


def make_scene(recipe, seed, scene_dir, accepted=None):
    """Draws from random.Random(seed) until a draw of the recipe passes; returns the scene, its
    facts and the number of the draw. Every draw takes the same random numbers whatever the
    checks find, so with `accepted` (the number of the draw that passed before) the draws before
    it are only drawn, not checked, and that draw must pass."""
    rng = random.Random(seed)
    for draw in range(1, MAX_DRAWS + 1):
        scene, facts = draw_scene(rng, recipe, scene_dir)
        around, above = rng.uniform(-40.0, 40.0), rng.uniform(25.0, 55.0)
        turn = rng.uniform(-50.0, 50.0)
        if accepted is not None and draw < accepted:
            continue
        why = judge(scene, facts, recipe, scene_dir, around, above, turn)
        if why is None:
            facts["draws"] = draw
            return scene, facts
        if accepted is not None:
            raise RuntimeError(f"{recipe[0]}: draw {draw} no longer passes: {why}")
    raise RuntimeError(f"{recipe[0]}: no draw of {MAX_DRAWS} passes")


def scene_bytes(scene):
    """The scene as JSON in the bundled scenes' layout: one line a shape."""
    def d(v):
        return json.dumps(v, separators=(", ", ": "))
    lines = ["{", f'  "name": {d(scene["name"])},', '  "robot": {']
    robot = scene["robot"]
    rows = [f'    "{k}": {d(robot[k])}' for k in ("preset", "base", "home_deg", "joint_noise_deg")
            if k in robot]
    lines += [",\n".join(rows), "  },", f'  "scanner": {d(scene["scanner"])},',
              f'  "workspace": {d(scene["workspace"])},',
              f'  "object_bbox": {d(scene["object_bbox"])},', '  "objects": [']
    lines.append(",\n".join("    " + d(s) for s in scene["objects"]))
    lines += ["  ],", '  "obstacles": [']
    lines.append(",\n".join("    " + d(s) for s in scene["obstacles"]))
    lines += ["  ]", "}", ""]
    return "\n".join(lines).encode("ascii")


def write(path, data):
    tmp = path + ".tmp"
    with open(tmp, "wb") as f:
        f.write(data)
    os.replace(tmp, path)


def main():
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--check", action="store_true",
                        help="only check the files in datasets/suite/, write nothing")
    args = parser.parse_args()
    mesh_dir = os.path.join(SUITE_DIR, "meshes")
    have_sources = os.path.isdir(ASSIMP_MODELS)
    problems = []
    if not args.check:
        if not have_sources:
            sys.exit(f"{ASSIMP_MODELS} not found: install assimp-testmodels to regenerate")
        os.makedirs(mesh_dir, exist_ok=True)

    for file_name, spec in MESHES.items():
        path = os.path.join(mesh_dir, file_name)
        if have_sources:
            parts = convert_mesh(spec)
            for name, (v, t) in parts:
                problems += make_meshes.check_closed(v, t, f"{file_name}/{name}")
            data = mesh_bytes(parts, spec["source"])
            if not args.check and not problems:
                write(path, data)
            if not os.path.exists(path):
                problems.append(f"{path}: missing")
                continue
            with open(path, "rb") as f:
                if f.read() != data:
                    problems.append(f"{path}: differs from what this script generates")
        elif not os.path.exists(path):
            problems.append(f"{path}: missing (and {ASSIMP_MODELS} is not there to make it)")
            continue
        verts, tris = make_meshes.read_ply(path)
        for n, comp in enumerate(make_meshes.components(verts, tris)):
            problems += make_meshes.check_closed(verts, comp, f"{path} component {n}")
        lo, hi = make_meshes.bounds(verts)
        print(f"{file_name}: {len(tris)} triangles, {os.path.getsize(path)} bytes, extent m "
              + check_scenes.fmt([hi[a] - lo[a] for a in range(3)]))
    if problems:
        print("\n".join(problems), file=sys.stderr)
        sys.exit(1)

    # not *.json: `insitu compare datasets/suite` takes every *.json there for a scene
    draws_path = os.path.join(SUITE_DIR, "draws.txt")
    accepted = {}
    if args.check and os.path.exists(draws_path):
        with open(draws_path) as f:
            accepted = {n: int(d) for n, d in (line.split() for line in f if line.strip())}
    draws = {}
    for seed, recipe in enumerate(RECIPES, start=1):
        name = f"{seed:02d}_{recipe[0]}"
        try:
            scene, facts = make_scene(recipe, seed, SUITE_DIR, accepted.get(name))
        except RuntimeError as e:
            problems.append(str(e))
            continue
        draws[name] = facts["draws"]
        scene["name"] = name
        data = scene_bytes(scene)
        path = os.path.join(SUITE_DIR, name + ".json")
        if not args.check:
            write(path, data)
        if not os.path.exists(path):
            problems.append(f"{path}: missing")
        else:
            with open(path, "rb") as f:
                if f.read() != data:
                    problems.append(f"{path}: differs from what this script generates")
        print(f"{name}: {recipe[1]} on the {recipe[2]}, {facts['object']} {facts['support']}, "
              f"home {recipe[4]} ({facts['view_angle_deg']:.0f} deg off axis, clearance "
              f"{facts['clearance_m']:.2f} m, around it {facts['region_clearance_m']:.2f} m), "
              f"draw {facts['draws']}")
    data = "".join(f"{n} {d}\n" for n, d in draws.items()).encode("ascii")
    if not args.check:
        write(draws_path, data)
    elif accepted and open(draws_path, "rb").read() != data:
        problems.append(f"{draws_path}: differs from what this script generates")
    known = {f"{s:02d}_{r[0]}.json" for s, r in enumerate(RECIPES, start=1)}
    for f in sorted(os.listdir(SUITE_DIR)) if os.path.isdir(SUITE_DIR) else []:
        if f.endswith(".json") and f not in known:
            problems.append(f"{os.path.join(SUITE_DIR, f)}: not a scene this script makes")
    if problems:
        print("\n".join(problems), file=sys.stderr)
        sys.exit(1)


if __name__ == "__main__":
    main()
