#!/usr/bin/env python3
"""Sanity checks of the bundled scene files (pure Python 3, stdlib only).

    python3 scripts/check_scenes.py                       # every datasets/scenes/*.json
    python3 scripts/check_scenes.py datasets/scenes/chair.json
    python3 scripts/check_scenes.py SCENE.json --aim EYE_X EYE_Y EYE_Z --seed-deg Q1 ... Q6
        # suggests a home_deg that puts the scanner at EYE looking at the object_bbox centre

For each scene: the keys are those of CONTRACT.md section 2 (no unknown key); the object_bbox is
inside the workspace and contains every object (its lowest centimetre may stick out below, where
it rests on its support) and no obstacle; the home configuration (forward kinematics of the
standard-DH UR arm, scanner = flange * mount) keeps the arm clear of every shape and inside the
workspace, and the scanner looks at the object_bbox centre (angle to its +z axis <= 15 degrees,
distance 0.3-1.5 m) along a line of sight that no obstacle blocks. Prints the numbers.
This is a check of the data, independent of the C++ loader; it does not replace it.
"""

import argparse
import glob
import json
import math
import os
import struct
import sys

# Public Universal Robots DH parameters (standard DH): a [m], d [m], alpha [deg]; the capsule
# radii and the default home (used where a scene gives no home_deg) are those of
# schemas/robot_presets.cpp.
UR_DH = {
    "ur5e": {"a": [0.0, -0.425, -0.3922, 0.0, 0.0, 0.0],
             "d": [0.1625, 0.0, 0.0, 0.1333, 0.0997, 0.0996],
             "link_radius_m": [0.075, 0.070, 0.060, 0.050, 0.050, 0.045],
             "reach_m": 0.85, "home_deg": [0.0, -80.0, -120.0, -25.0, 90.0, 0.0]},
    "ur10e": {"a": [0.0, -0.6127, -0.57155, 0.0, 0.0, 0.0],
              "d": [0.1807, 0.0, 0.0, 0.17415, 0.11985, 0.11655],
              "link_radius_m": [0.085, 0.080, 0.070, 0.060, 0.060, 0.050],
              "reach_m": 1.3, "home_deg": [0.0, -80.0, -120.0, -25.0, 90.0, 0.0]},
}
UR_ALPHA_DEG = [90.0, 0.0, 0.0, 90.0, -90.0, 0.0]
SCANNER_RADIUS_M = 0.04  # the scanner body, taken as a ball at its origin

TOP_KEYS = {"name", "robot", "scanner", "workspace", "object_bbox", "objects", "obstacles"}
ROBOT_KEYS = {"preset", "base", "home_deg", "joint_noise_deg", "dh", "joint_limits_deg",
              "link_radii_m"}
SCANNER_KEYS = {"width", "height", "fov_deg", "min_range_m", "max_range_m", "noise_sigma_m",
                "breakdown_angle_deg", "mount"}
POSE_KEYS = {"xyz", "rpy_deg"}


# ---------------------------------------------------------------------------------------------
# 4x4 homogeneous transforms as nested lists


def matmul(A, B):
    # unrolled (make_suite.py calls this often); the sums are in the order sum() took them
    return [[a[0] * B[0][j] + a[1] * B[1][j] + a[2] * B[2][j] + a[3] * B[3][j] for j in range(4)]
            for a in A]


def apply(T, p):
    return [T[i][0] * p[0] + T[i][1] * p[1] + T[i][2] * p[2] + T[i][3] for i in range(3)]


def inverse(T):
    R = [[T[j][i] for j in range(3)] for i in range(3)]  # transpose
    t = [-sum(R[i][k] * T[k][3] for k in range(3)) for i in range(3)]
    return [R[0] + [t[0]], R[1] + [t[1]], R[2] + [t[2]], [0.0, 0.0, 0.0, 1.0]]


def pose_matrix(pose):
    """CONTRACT: {"xyz": [m], "rpy_deg": [roll, pitch, yaw]}, R = Rz(yaw) Ry(pitch) Rx(roll)."""
    pose = pose or {}
    x, y, z = pose.get("xyz", [0.0, 0.0, 0.0])
    r, p, w = (math.radians(v) for v in pose.get("rpy_deg", [0.0, 0.0, 0.0]))
    cr, sr, cp, sp, cw, sw = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(w), math.sin(w)
    return [[cw * cp, cw * sp * sr - sw * cr, cw * sp * cr + sw * sr, x],
            [sw * cp, sw * sp * sr + cw * cr, sw * sp * cr - cw * sr, y],
            [-sp, cp * sr, cp * cr, z],
            [0.0, 0.0, 0.0, 1.0]]


def dh_matrix(a, d, alpha_rad, theta_rad):
    """Rz(theta) Tz(d) Tx(a) Rx(alpha)."""
    ct, st, ca, sa = math.cos(theta_rad), math.sin(theta_rad), math.cos(alpha_rad), math.sin(alpha_rad)
    return [[ct, -st * ca, st * sa, a * ct],
            [st, ct * ca, -ct * sa, a * st],
            [0.0, sa, ca, d],
            [0.0, 0.0, 0.0, 1.0]]


def forward_kinematics(preset, X_WB, q_deg):
    """Returns the world frames [base, frame 1, ..., frame 6 (flange)] and, per link i, the
    polyline (frame i-1 origin -> after d_i -> frame i origin) that its capsule covers."""
    dh = UR_DH[preset]
    frames = [X_WB]
    T = X_WB
    link_polylines = []
    for i in range(6):
        theta = math.radians(q_deg[i])
        p0 = apply(T, [0.0, 0.0, 0.0])
        mid = apply(T, [0.0, 0.0, dh["d"][i]])
        T = matmul(T, dh_matrix(dh["a"][i], dh["d"][i], math.radians(UR_ALPHA_DEG[i]), theta))
        frames.append(T)
        link_polylines.append([p0, mid, apply(T, [0.0, 0.0, 0.0])])
    return frames, link_polylines


# ---------------------------------------------------------------------------------------------
# Shapes: exact point distance for primitives; a mesh is approximated by its oriented box


def read_ply_vertices(path):
    with open(path, "rb") as f:
        data = f.read()
    end = data.index(b"end_header\n") + len(b"end_header\n")
    header = data[:end].decode("ascii").splitlines()
    if header[1] != "format binary_little_endian 1.0":
        raise ValueError(f"{path}: only binary little-endian PLY is read here")
    nv = next(int(l.split()[2]) for l in header if l.startswith("element vertex "))
    return [struct.unpack_from("<3f", data, end + 12 * i) for i in range(nv)]


class Shape:
    def __init__(self, spec, scene_dir, where):
        self.where = where
        self.X_WO = pose_matrix(spec.get("pose"))
        self.X_OW = inverse(self.X_WO)
        kinds = [k for k in spec if k != "pose"]
        if len(kinds) != 1 or kinds[0] not in ("box", "cylinder", "sphere", "mesh"):
            raise ValueError(f"{where}: expected exactly one of box/cylinder/sphere/mesh, got {kinds}")
        self.kind = kinds[0]
        body = spec[self.kind]
        self.local_points = None  # vertices in O, for the world AABB
        if self.kind == "box":
            assert set(body) == {"size"}, where
            self.half = [s / 2.0 for s in body["size"]]
        elif self.kind == "cylinder":
            assert set(body) == {"radius", "height"}, where
            self.radius, self.half_h = body["radius"], body["height"] / 2.0
        elif self.kind == "sphere":
            assert set(body) == {"radius"}, where
            self.radius = body["radius"]
        else:
            assert set(body) <= {"file", "scale"}, where
            path = os.path.normpath(os.path.join(scene_dir, body["file"]))
            s = body.get("scale", 1.0)
            self.local_points = [(s * x, s * y, s * z) for x, y, z in read_ply_vertices(path)]
            lo = [min(p[a] for p in self.local_points) for a in range(3)]
            hi = [max(p[a] for p in self.local_points) for a in range(3)]
            self.mesh_centre = [(lo[a] + hi[a]) / 2.0 for a in range(3)]
            self.half = [(hi[a] - lo[a]) / 2.0 for a in range(3)]

    def world_points(self):
        """Points whose AABB is the shape's world AABB (box corners, a dense cylinder rim...)."""
        if self.local_points is not None:
            pts = self.local_points
        elif self.kind == "box":
            hx, hy, hz = self.half
            pts = [(sx * hx, sy * hy, sz * hz) for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]
        elif self.kind == "cylinder":
            pts = [(self.radius * math.cos(a * math.pi / 180), self.radius * math.sin(a * math.pi / 180), sz)
                   for a in range(0, 360, 2) for sz in (-self.half_h, self.half_h)]
        else:
            r = self.radius
            pts = [(sx * r, sy * r, sz * r) for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]
        return [apply(self.X_WO, p) for p in pts]

    def world_aabb(self):
        pts = self.world_points()
        return ([min(p[a] for p in pts) for a in range(3)], [max(p[a] for p in pts) for a in range(3)])

    def distance(self, p_W):
        """Distance from a world point to the shape (0 inside). A mesh counts as its box."""
        p = apply(self.X_OW, p_W)
        if self.kind == "sphere":
            return max(0.0, math.sqrt(sum(c * c for c in p)) - self.radius)
        if self.kind == "cylinder":
            dr = max(0.0, math.hypot(p[0], p[1]) - self.radius)
            dz = max(0.0, abs(p[2]) - self.half_h)
            return math.hypot(dr, dz)
        c = self.mesh_centre if self.kind == "mesh" else [0.0, 0.0, 0.0]
        return math.sqrt(sum(max(0.0, abs(p[a] - c[a]) - self.half[a]) ** 2 for a in range(3)))

    def segment_blocked(self, a_W, b_W, steps=400):
        """Whether the open segment a-b passes through the shape (sampled every ~1/steps)."""
        for i in range(1, steps):
            t = i / steps
            if self.distance([a_W[k] + t * (b_W[k] - a_W[k]) for k in range(3)]) == 0.0:
                return True
        return False


def aabb_overlap(lo1, hi1, lo2, hi2):
    return all(lo1[a] < hi2[a] and lo2[a] < hi1[a] for a in range(3))


def fmt(v, digits=3):
    return "[" + ", ".join(f"{x:.{digits}f}" for x in v) + "]"


# ---------------------------------------------------------------------------------------------


def scanner_view(preset, X_WB, mount, q_deg):
    frames, links = forward_kinematics(preset, X_WB, q_deg)
    X_WS = matmul(frames[6], pose_matrix(mount))
    return X_WS, frames, links


def view_to(X_WS, target):
    eye = [X_WS[i][3] for i in range(3)]
    axis = [X_WS[i][2] for i in range(3)]
    d = [target[i] - eye[i] for i in range(3)]
    dist = math.sqrt(sum(c * c for c in d))
    cosang = sum(axis[i] * d[i] for i in range(3)) / dist
    return dist, math.degrees(math.acos(max(-1.0, min(1.0, cosang))))


def check_scene(path):
    with open(path) as f:
        scene = json.load(f)
    return check_scene_data(scene, os.path.dirname(os.path.abspath(path)))


def check_scene_data(scene, scene_dir, require_view=True, log=print, facts=None):
    """The checks of check_scene() on a parsed scene whose mesh paths are relative to scene_dir.
    Returns the problems (empty if none) and prints the numbers through `log`. Without
    require_view the home need not look at the object_bbox (everything else is checked).
    `facts`, if given, is a dict that receives the home's numbers: "clearance_m" (apart from
    the base's support), "view_dist_m", "view_angle_deg" (the bbox centre off the scanner axis)
    and "view_blocked" (an obstacle on the line of sight)."""
    problems = []

    def need(cond, msg):
        if not cond:
            problems.append(msg)

    need(set(scene) == TOP_KEYS, f"top-level keys {sorted(set(scene) ^ TOP_KEYS)} differ")
    robot, scanner = scene["robot"], scene["scanner"]
    need(set(robot) <= ROBOT_KEYS, f"unknown robot keys {sorted(set(robot) - ROBOT_KEYS)}")
    need(set(scanner) <= SCANNER_KEYS, f"unknown scanner keys {sorted(set(scanner) - SCANNER_KEYS)}")
    for where, pose in [("robot.base", robot.get("base")), ("scanner.mount", scanner.get("mount"))]:
        need(pose is None or set(pose) <= POSE_KEYS, f"{where}: unknown pose keys")
    need(set(scene["workspace"]) == {"min", "max", "resolution_m"}, "workspace keys")
    need(set(scene["object_bbox"]) == {"min", "max"}, "object_bbox keys")

    preset = robot["preset"]
    X_WB = pose_matrix(robot.get("base"))
    q = robot.get("home_deg", UR_DH[preset]["home_deg"])
    ws_lo, ws_hi, res = scene["workspace"]["min"], scene["workspace"]["max"], scene["workspace"]["resolution_m"]
    bb_lo, bb_hi = scene["object_bbox"]["min"], scene["object_bbox"]["max"]
    cells = [round((ws_hi[a] - ws_lo[a]) / res) for a in range(3)]
    for a in range(3):
        need(abs(cells[a] * res - (ws_hi[a] - ws_lo[a])) < 1e-9, f"workspace axis {a} not a whole number of voxels")
        need(ws_lo[a] < bb_lo[a] < bb_hi[a] < ws_hi[a], f"object_bbox not strictly inside the workspace on axis {a}")

    objects = [Shape(s, scene_dir, f"objects/{i}") for i, s in enumerate(scene["objects"])]
    obstacles = [Shape(s, scene_dir, f"obstacles/{i}") for i, s in enumerate(scene["obstacles"])]

    # the bbox holds every object (the bottom centimetre may rest below it) and no obstacle
    for o in objects:
        lo, hi = o.world_aabb()
        for a in range(3):
            need(lo[a] >= bb_lo[a] - (0.01 if a == 2 else 0.0) and hi[a] <= bb_hi[a],
                 f"{o.where} pokes out of object_bbox on axis {a}: {fmt(lo)}..{fmt(hi)}")
        margin = min(min(lo[a] - bb_lo[a], bb_hi[a] - hi[a]) for a in range(2))
        log(f"  {o.where} ({o.kind}) aabb {fmt(lo)}..{fmt(hi)}; xy margin to object_bbox {margin:.3f} m")
    for o in obstacles:
        lo, hi = o.world_aabb()
        need(not aabb_overlap(lo, hi, bb_lo, bb_hi), f"{o.where} ({o.kind}) overlaps object_bbox")

    # the home configuration
    X_WS, frames, links = scanner_view(preset, X_WB, scanner.get("mount"), q)
    base = [X_WB[i][3] for i in range(3)]
    eye = [X_WS[i][3] for i in range(3)]
    axis = [X_WS[i][2] for i in range(3)]
    centre = [(bb_lo[a] + bb_hi[a]) / 2.0 for a in range(3)]
    dist, ang = view_to(X_WS, centre)
    corner_ang = max(view_to(X_WS, [(bb_lo, bb_hi)[(c >> a) & 1][a] for a in range(3)])[1] for c in range(8))
    fov_half = scanner.get("fov_deg", 45.0) / 2.0
    if require_view:
        need(ang <= 15.0, f"bbox centre {ang:.1f} deg off the scanner axis")
        need(0.3 <= dist <= 1.5, f"bbox centre {dist:.2f} m from the scanner")
        for o in obstacles:
            need(not o.segment_blocked(eye, centre),
                 f"{o.where} blocks the line of sight to the bbox centre")
    need(0.0 < X_WB[2][3] + 1e-9 or abs(X_WB[2][3]) < 1e-9, "base below the floor")

    radii = UR_DH[preset]["link_radius_m"]
    # the base stands on its support (the floor or a pedestal): link 1's pillar may touch it
    support = [o for o in obstacles if o.distance([base[0], base[1], base[2] - 0.005]) == 0.0]
    min_clear = (1e9, "")
    min_other = (1e9, "")  # the same, leaving out the base's support
    for li, poly in enumerate(links):
        for s in range(2):
            a, b = poly[s], poly[s + 1]
            for k in range(21):
                p = [a[c] + (b[c] - a[c]) * k / 20.0 for c in range(3)]
                for a_ in range(3):
                    need(ws_lo[a_] <= p[a_] <= ws_hi[a_], f"link {li + 1} leaves the workspace at {fmt(p)}")
                for o in objects + obstacles:
                    if li == 0 and s == 0 and o in support:
                        continue
                    c = o.distance(p) - radii[li]
                    if c < min_clear[0]:
                        min_clear = (c, f"link {li + 1} to {o.where} ({o.kind})")
                    if o not in support and c < min_other[0]:
                        min_other = (c, f"link {li + 1} to {o.where} ({o.kind})")
    for o in objects + obstacles:
        c = o.distance(eye) - SCANNER_RADIUS_M
        if c < min_clear[0]:
            min_clear = (c, f"scanner to {o.where} ({o.kind})")
        if o not in support and c < min_other[0]:
            min_other = (c, f"scanner to {o.where} ({o.kind})")
    need(min_clear[0] > 0.03, f"home clearance {min_clear[0]:.3f} m ({min_clear[1]}) below 3 cm")
    if facts is not None:
        facts.update(clearance_m=min_other[0], view_dist_m=dist, view_angle_deg=ang,
                     view_blocked=any(o.segment_blocked(eye, centre) for o in obstacles))
    wrist = [frames[4][i][3] for i in range(3)]
    shoulder = [frames[1][i][3] for i in range(3)]
    wrist_reach = math.sqrt(sum((wrist[i] - shoulder[i]) ** 2 for i in range(3)))

    log(f"  robot {preset} base {fmt(base)}, home_deg {q}")
    log(f"  scanner at home: xyz {fmt(eye)}, +z axis {fmt(axis)}")
    log(f"  bbox centre {fmt(centre)}: {dist:.3f} m away, {ang:.2f} deg off axis "
          f"(bbox corners up to {corner_ang:.1f} deg; fov half-angle {fov_half:.1f})")
    log(f"  home clearance {min_clear[0]:.3f} m ({min_clear[1]}); apart from the base's support "
          f"{min_other[0]:.3f} m ({min_other[1]})")
    log(f"  wrist {wrist_reach:.2f} m from "
          f"shoulder (reach {UR_DH[preset]['reach_m']} m)")
    log(f"  workspace {cells[0]}x{cells[1]}x{cells[2]} = {cells[0] * cells[1] * cells[2] / 1e6:.2f} M voxels")
    return problems


def aim(path, eye, seed_deg):
    """Prints the home_deg of aim_scene() for the scene file at `path`."""
    with open(path) as f:
        scene = json.load(f)
    q, r = aim_scene(scene, eye, seed_deg)
    print("residual", fmt(r, 5))
    print("home_deg", [round(v, 1) for v in q])
    return q


def aim_scene(scene, eye, seed_deg):
    """Damped least squares from seed_deg: scanner origin at `eye`, +z through the bbox centre.
    Returns the joint angles (deg, wrapped to [-180, 180)) and the final residual (metres for
    the position, 0.3 x the axis error, 0.1 x the scanner +x's height)."""
    robot, mount = scene["robot"], scene["scanner"].get("mount")
    X_WB = pose_matrix(robot.get("base"))
    bb = scene["object_bbox"]
    centre = [(bb["min"][a] + bb["max"][a]) / 2.0 for a in range(3)]
    want = [centre[i] - eye[i] for i in range(3)]
    n = math.sqrt(sum(c * c for c in want))
    want = [c / n for c in want]

    def residual(q):
        X_WS, _, _ = scanner_view(robot["preset"], X_WB, mount, q)
        p = [X_WS[i][3] - eye[i] for i in range(3)]
        z = [X_WS[i][2] for i in range(3)]
        # the wrist roll (q6) is left free; keep the scanner's +x horizontal
        x = [X_WS[i][0] for i in range(3)]
        return p + [0.3 * (z[i] - want[i]) for i in range(3)] + [0.1 * x[2]]

    q = list(seed_deg)
    for _ in range(200):
        r = residual(q)
        J = []
        for j in range(6):
            dq = list(q)
            dq[j] += 1e-4
            rj = residual(dq)
            J.append([(rj[i] - r[i]) / 1e-4 for i in range(len(r))])
        # (J^T J + lambda I) dq = -J^T r, J stored as columns
        A = [[sum(J[a][i] * J[b][i] for i in range(len(r))) + (1e-6 if a == b else 0.0)
              for b in range(6)] + [-sum(J[a][i] * r[i] for i in range(len(r)))] for a in range(6)]
        for c in range(6):
            piv = max(range(c, 6), key=lambda k: abs(A[k][c]))
            A[c], A[piv] = A[piv], A[c]
            for k in range(6):
                if k != c:
                    f = A[k][c] / A[c][c]
                    A[k] = [A[k][m] - f * A[c][m] for m in range(7)]
        step = [A[c][6] / A[c][c] for c in range(6)]
        mx = max(abs(s) for s in step)
        if mx > 10.0:
            step = [s * 10.0 / mx for s in step]
        q = [q[i] + step[i] for i in range(6)]
        if mx < 1e-6:
            break
    q = [((v + 180.0) % 360.0) - 180.0 for v in q]
    return q, residual(q)


def main():
    here = os.path.dirname(os.path.abspath(__file__))
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("scenes", nargs="*",
                        default=sorted(glob.glob(os.path.join(here, "..", "datasets", "scenes", "*.json"))))
    parser.add_argument("--aim", nargs=3, type=float, metavar=("X", "Y", "Z"))
    parser.add_argument("--seed-deg", nargs=6, type=float, default=[0, -90, 90, -90, -90, 0])
    args = parser.parse_args()
    if args.aim:
        aim(args.scenes[0], args.aim, args.seed_deg)
        return
    failed = False
    for path in args.scenes:
        print(os.path.normpath(path))
        problems = check_scene(path)
        for p in problems:
            print("  PROBLEM: " + p)
        print("  ok" if not problems else "  FAILED")
        failed |= bool(problems)
    sys.exit(1 if failed else 0)


if __name__ == "__main__":
    main()
