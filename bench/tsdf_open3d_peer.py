#!/usr/bin/python3
"""The peer of bench/tsdf_bench.cpp: Open3D's ScalableTSDFVolume (Debian's python3-open3d 0.16)
integrating the same view of the same object that tsdf_bench fuses, at the same voxel size and
truncation, timed here, in the same run.

    tsdf_open3d_peer.py SCAN.json   # {"ms": median, "again_ms": median, "runs": n, ...}

SCAN.json (written by tsdf_bench): width, height, fx, fy, cx, cy, depth (row-major z-depth in
metres, 0 for no return; only returns inside the object box, as insitu fuses), extrinsic (4x4
world-to-camera, row-major), voxel_m, truncation_m, runs. Each run integrates into a new volume
(ms), then the same view again into the blocks that made (again_ms); the medians are printed. Threads: OpenMP's, OMP_NUM_THREADS as the caller sets it.
"""

import json
import os
import statistics
import sys
import time

import numpy as np
import open3d as o3d


def main() -> int:
    scan = json.load(open(sys.argv[1]))
    w, h = scan["width"], scan["height"]
    depth = o3d.geometry.Image(np.asarray(scan["depth"], dtype=np.float32).reshape(h, w))
    color = o3d.geometry.Image(np.zeros((h, w, 3), dtype=np.uint8))
    rgbd = o3d.geometry.RGBDImage.create_from_color_and_depth(
        color, depth, depth_scale=1.0, depth_trunc=10.0, convert_rgb_to_intensity=False)
    intrinsic = o3d.camera.PinholeCameraIntrinsic(w, h, scan["fx"], scan["fy"], scan["cx"], scan["cy"])
    extrinsic = np.asarray(scan["extrinsic"], dtype=np.float64).reshape(4, 4)
    times, again, voxels = [], [], 0
    for _ in range(scan["runs"]):
        volume = o3d.pipelines.integration.ScalableTSDFVolume(
            voxel_length=scan["voxel_m"], sdf_trunc=scan["truncation_m"],
            color_type=o3d.pipelines.integration.TSDFVolumeColorType.NoColor)
        start = time.perf_counter()
        volume.integrate(rgbd, intrinsic, extrinsic)
        middle = time.perf_counter()
        volume.integrate(rgbd, intrinsic, extrinsic)  # into blocks it has: no allocation
        times.append((middle - start) * 1e3)
        again.append((time.perf_counter() - middle) * 1e3)
        voxels = len(volume.extract_voxel_point_cloud().points)
    print(json.dumps({"ms": statistics.median(times), "again_ms": statistics.median(again),
                      "runs": len(times), "voxels": voxels,
                      "threads": os.environ.get("OMP_NUM_THREADS", "")}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
