#!/usr/bin/env python3
"""Writes the settings matrix of issue 22 as scenes (pure Python 3, stdlib only).

    python3 scripts/make_settings_matrix.py --out runs/matrix-scenes
    build/bin/insitu compare runs/matrix-scenes --seeds 3 --out runs/matrix
    python3 scripts/make_settings_matrix.py --check   # check the variants, write nothing

A user's first change to a scene is one setting. For each base scene (the bundled mug, on the
UR5e, and table, on the UR10e) this writes the scene as bundled and, for each setting, one
variant with that setting alone changed (SETTINGS below: the map resolution, the field of view,
the image size, the range noise), named <scene>_<setting>.json. `insitu compare` then runs them
all (every seed; compare.md has each run's ending, scans and coverage). The arm is the base
scene's: the two base scenes cover both presets where the object is in their reach.

Mesh paths are made absolute, so the variants load from any folder. Nothing else is changed
(the variant's name says what differs), but for the map resolution the workspace's max corner
grows to a whole number of voxels, as insitu's grid does anyway (schemas/voxel_grid.h rounds
the voxel count up), so that scripts/check_scenes.py accepts it. Every variant is checked
before anything is written: the changed key exists in the base scene and takes a new value (so
that the matrix stays what it says when a bundled scene changes), and the scene passes
scripts/check_scenes.py's checks. --check does the same and writes nothing (CTest runs it).
"""

import argparse
import contextlib
import copy
import io
import json
import math
import pathlib
import sys
import tempfile

import check_scenes

ROOT = pathlib.Path(__file__).resolve().parent.parent
SCENES = ROOT / "datasets" / "scenes"
BASES = ("mug", "table")

# name -> (path of the key in the scene, the value); a list of such pairs for one setting that
# changes two keys together (the image's width and height).
SETTINGS = {
    "res1cm": [(("workspace", "resolution_m"), 0.01)],
    "res5cm": [(("workspace", "resolution_m"), 0.05)],
    "fov30": [(("scanner", "fov_deg"), 30)],
    "fov60": [(("scanner", "fov_deg"), 60)],
    "img128": [(("scanner", "width"), 128), (("scanner", "height"), 128)],
    "img512": [(("scanner", "width"), 512), (("scanner", "height"), 512)],
    "noise0.5mm": [(("scanner", "noise_sigma_m"), 0.0005)],
    "noise3mm": [(("scanner", "noise_sigma_m"), 0.003)],
}


def absolute_meshes(scene, folder):
    """Mesh file paths of objects and obstacles, made absolute against the scene's folder."""
    for key in ("objects", "obstacles"):
        for shape in scene.get(key, []):
            mesh = shape.get("mesh")
            if isinstance(mesh, dict) and "file" in mesh:
                mesh["file"] = str((folder / mesh["file"]).resolve())


def whole_voxels(workspace):
    """Grows the workspace's max corner to a whole number of voxels, as the grid does."""
    res = workspace["resolution_m"]
    for a in range(3):
        lo, hi = workspace["min"][a], workspace["max"][a]
        cells = max(1, math.ceil((hi - lo) / res - 1e-6))
        workspace["max"][a] = round(lo + cells * res, 9)


def variants():
    """(file name, scene) of every scene of the matrix. Raises ValueError naming the scene and
    the key if a setting does not apply to a base scene."""
    out = []
    for base in BASES:
        path = SCENES / f"{base}.json"
        scene = json.loads(path.read_text())
        absolute_meshes(scene, path.parent)
        out.append((f"{base}.json", scene))
        for name, changes in SETTINGS.items():
            variant = copy.deepcopy(scene)
            variant["name"] = f"{base}_{name}"
            for keys, value in changes:
                holder = variant
                for key in keys[:-1]:
                    holder = holder.get(key)
                    if not isinstance(holder, dict):
                        raise ValueError(f"{path}: {'/'.join(keys)}: no such key")
                if keys[-1] not in holder:
                    raise ValueError(f"{path}: {'/'.join(keys)}: no such key")
                if holder[keys[-1]] == value:
                    raise ValueError(f"{path}: {'/'.join(keys)}: already {value}, "
                                     f"so {name} would change nothing")
                holder[keys[-1]] = value
            whole_voxels(variant["workspace"])
            out.append((f"{base}_{name}.json", variant))
    return out


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    group = parser.add_mutually_exclusive_group(required=True)
    group.add_argument("--out", type=pathlib.Path, help="folder to write the scenes into")
    group.add_argument("--check", action="store_true", help="check the variants, write nothing")
    args = parser.parse_args()
    try:
        scenes = variants()
    except (OSError, ValueError, json.JSONDecodeError) as error:
        print(f"make_settings_matrix: error: {error}", file=sys.stderr)
        return 2
    with tempfile.TemporaryDirectory() as folder:
        for file_name, scene in scenes:
            path = pathlib.Path(folder) / file_name
            path.write_text(json.dumps(scene))
            with contextlib.redirect_stdout(io.StringIO()):  # its report of the numbers
                problems = check_scenes.check_scene(str(path))
            if problems:
                print(f"make_settings_matrix: error: {file_name}: {'; '.join(problems)}",
                      file=sys.stderr)
                return 2
    if args.check:
        print(f"make_settings_matrix: {len(scenes)} scenes")
        return 0
    args.out.mkdir(parents=True, exist_ok=True)
    for file_name, scene in scenes:
        (args.out / file_name).write_text(json.dumps(scene, indent=2) + "\n")
    print(f"make_settings_matrix: wrote {len(scenes)} scenes to {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
