#!/usr/bin/env python3
"""What a refactoring must not change: the outputs of the bundled scenes at seed 1.

Runs `insitu scan` on each bundled scene (datasets/scenes/*.json, seed 1, the default planner)
and takes the SHA-256 of model.ply, mesh.ply, surface.ply and workspace.bt, and of the run's
scans in report.json with the times taken out (each scan's stage_ms; nothing else in a scan is
a time), together with the termination and the safety record. These are compared with the digests
committed in tests/pipeline/output_digests.json.

  scripts/output_digests.py --insitu build/bin/insitu --check    # exit 1 on any difference
  scripts/output_digests.py --insitu build/bin/insitu --update   # rewrite the committed file
  scripts/output_digests.py --check-run mug OUT   # a finished run's OUT against mug's digests

The committed file changes only in a commit whose message says which output changed and why.
The runs are deterministic at any thread count (contract section 3), so --threads does not
enter the digests. CTest checks them with --check-run: the ScanLoop tests that run each bundled
scene at seed 1 with the default options (tests/pipeline/scan_loop_test.cpp) check their own
outputs, so the scenes are not run twice.
"""

import argparse
import hashlib
import json
import pathlib
import subprocess
import sys
import tempfile

ROOT = pathlib.Path(__file__).resolve().parent.parent
SCENES = ROOT / "datasets" / "scenes"
DIGESTS = ROOT / "tests" / "pipeline" / "output_digests.json"
FILES = ("model.ply", "mesh.ply", "surface.ply", "workspace.bt")


def sha256(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def report_digest(report_file: pathlib.Path) -> str:
    report = json.loads(report_file.read_text())
    scans = []
    for scan in report["scans"]:
        scan = dict(scan)
        scan.pop("stage_ms", None)
        scans.append(scan)
    kept = {
        "termination": report["termination"],
        "termination_detail": report["termination_detail"],
        "safety": report["safety"],
        "scans": scans,
    }
    return sha256(json.dumps(kept, sort_keys=True, separators=(",", ":")).encode())


def digests_of_run(insitu: str, scene: pathlib.Path, work: pathlib.Path, threads: int) -> dict:
    out = work / scene.stem
    command = [insitu, "scan", str(scene), "--out", str(out), "--seed", "1", "--quiet",
               "--threads", str(threads)]
    run = subprocess.run(command, capture_output=True, text=True)
    if run.returncode != 0:
        sys.exit(f"output_digests: {' '.join(command)} exited {run.returncode}:\n{run.stderr}")
    return digests_of_outputs(out)


def digests_of_outputs(out: pathlib.Path) -> dict:
    digests = {name: sha256((out / name).read_bytes()) for name in FILES}
    digests["report.json scans"] = report_digest(out / "report.json")
    return digests


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--insitu", help="path of the insitu program (--check, --update)")
    mode = parser.add_mutually_exclusive_group(required=True)
    mode.add_argument("--check", action="store_true")
    mode.add_argument("--update", action="store_true")
    mode.add_argument("--check-run", nargs=2, metavar=("SCENE", "OUT"),
                      help="check the outputs of a finished `scan` of bundled scene SCENE "
                           "(seed 1, default options) in folder OUT")
    parser.add_argument("--threads", type=int, default=2)
    args = parser.parse_args()
    if not args.check_run and not args.insitu:
        parser.error("--check and --update need --insitu")

    if args.check_run:
        scene, out = args.check_run
        found = {scene: digests_of_outputs(pathlib.Path(out))}
    else:
        scenes = sorted(SCENES.glob("*.json"))
        with tempfile.TemporaryDirectory(prefix="insitu_digests_") as tmp:
            found = {s.stem: digests_of_run(args.insitu, s, pathlib.Path(tmp), args.threads)
                     for s in scenes}
    if args.update:
        DIGESTS.write_text(json.dumps(found, indent=2, sort_keys=True) + "\n")
        print(f"output_digests: wrote {DIGESTS.relative_to(ROOT)} ({len(found)} scenes)")
        return 0
    expected = json.loads(DIGESTS.read_text())
    if args.check_run:
        scene = args.check_run[0]
        expected = {scene: expected[scene]} if scene in expected else {}
    differences = []
    for scene in sorted(set(expected) | set(found)):
        if scene not in found or scene not in expected:
            differences.append(f"{scene}: {'not run' if scene not in found else 'no committed digest'}")
            continue
        for name in sorted(set(expected[scene]) | set(found[scene])):
            if expected[scene].get(name) != found[scene].get(name):
                differences.append(f"{scene}: {name} differs")
    for line in differences:
        print(f"output_digests: {line}")
    checked = sum(len(d) for d in found.values())
    print(f"output_digests: {checked - len(differences)} of {checked} outputs as committed")
    return 1 if differences else 0


if __name__ == "__main__":
    sys.exit(main())
