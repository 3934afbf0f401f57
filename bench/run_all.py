#!/usr/bin/env python3
"""Builds and runs every bench/*_bench program, collects its results (Google Benchmark JSON) and
writes the README's performance table between <!-- bench-table:begin --> and
<!-- bench-table:end -->.

Each program compares insitu's kernel with its peer (stock OctoMap, PCL, FCL, a brute-force or
plain reference) in the same run; the table puts the two side by side with their ratio, so the
ratio is measured under one load.

    bench/run_all.py                      # build, run all (a few minutes), rewrite README.md
    bench/run_all.py --only nbv map_update --no-build --dry-run   # print the table only
    bench/run_all.py --from-json build/bench-results              # re-render saved results

Options: --build-dir (default build), --no-build, --only NAME... (program names without
_bench), --results DIR (where each program's JSON goes; default BUILD/bench-results),
--from-json DIR (no runs: render from saved JSON), --dry-run (print the table, leave README.md).
Programs run one at a time under `nice`. A row whose benchmarks did not run (a program left out
with --only, or missing) keeps its previous line in the README.
"""

import argparse
import json
import os
import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
BEGIN = "<!-- bench-table:begin -->"
END = "<!-- bench-table:end -->"

UNIT_MS = {"ns": 1e-6, "us": 1e-3, "ms": 1.0, "s": 1e3}


class Missing(Exception):
    pass


class Results:
    """Benchmarks by program and base name (the name without /min_time:, /iterations:,
    /real_time, ... suffixes)."""

    def __init__(self):
        self.by_program = {}

    @staticmethod
    def base_name(name):
        parts = [p for p in name.split("/")
                 if not re.match(r"^(min_time|iterations|repeats|min_warmup_time):", p)
                 and p not in ("real_time", "process_time", "manual_time")]
        return "/".join(parts)

    def add(self, program, doc):
        table = self.by_program.setdefault(program, {})
        for b in doc.get("benchmarks", []):
            if b.get("run_type", "iteration") != "iteration":
                continue
            table[self.base_name(b["name"])] = b

    def get(self, program, name):
        try:
            return self.by_program[program][name]
        except KeyError:
            raise Missing(f"{program}_bench {name}")

    def ms(self, program, name):
        b = self.get(program, name)
        return b["real_time"] * UNIT_MS[b.get("time_unit", "ns")]

    def counter(self, program, name, counter):
        b = self.get(program, name)
        if counter not in b:
            raise Missing(f"{program}_bench {name} counter {counter}")
        return b[counter]


def fmt_time(ms):
    """A time with three significant figures in a fitting unit."""
    for unit, scale in (("s", 1e3), ("ms", 1.0), ("µs", 1e-3), ("ns", 1e-6)):
        if ms >= scale or unit == "ns":
            v = ms / scale
            return f"{v:.3g} {unit}" if v < 1000 else f"{v:.0f} {unit}"


def fmt_ratio(x):
    return f"{x:.3g}×" if x < 100 else f"{x:.0f}×"


# One row: (what, program, a function of Results giving (insitu, peer, ratio) strings).
def row_scanner(r):
    serial, parallel = r.ms("scanner", "BM_ScanSerial"), r.ms("scanner", "BM_ScanParallel")
    return f"{fmt_time(serial)} ({fmt_time(parallel)} on 2 threads)", "goal ≤ 5 ms on one core", "—"


def row_map_update(threads):
    def row(r):
        ours, peer = r.ms("map_update", f"BM_IntegrateRays/{threads}"), r.ms("map_update", "BM_OctomapInsertPointCloud")
        return fmt_time(ours), f"OctoMap `insertPointCloud` {fmt_time(peer)}", fmt_ratio(peer / ours)
    return row


def row_icp(r):
    ours_name, peer_name = "BM_InsituIcp/given_normals", "BM_PclIcpWithNormals/gate_10cm_then_8mm"
    ours, peer = r.ms("register", ours_name), r.ms("register", peer_name)
    err = lambda n: f"{r.counter('register', n, 'error_mm'):.2f} mm / {r.counter('register', n, 'error_deg'):.3f}°"
    return (f"{fmt_time(ours)}, {err(ours_name)}",
            f"PCL `IterativeClosestPointWithNormals` {fmt_time(peer)}, {err(peer_name)}", fmt_ratio(peer / ours))


def row_normals(r):
    ours, peer = r.ms("register", "BM_InsituNormals"), r.ms("register", "BM_PclNormalEstimationOMP")
    return fmt_time(ours), f"`pcl::NormalEstimationOMP` {fmt_time(peer)}", fmt_ratio(peer / ours)


def row_targets(r):
    ours, peer = r.ms("targets", "BM_InsituTargets"), r.ms("targets", "BM_PclNormalEstimationOMP")
    speedup = r.counter("targets", "BM_SpeedupInterleaved", "speedup")
    return (fmt_time(ours), f"`pcl::NormalEstimationOMP` at 4 cm on the same points {fmt_time(peer)}",
            f"{fmt_ratio(speedup)} (interleaved)")


def row_mesh(r):
    b = "BM_MeshSceneObject/0"
    return (f"{fmt_time(r.ms('mesh', b))} ({r.counter('mesh', b, 'input_points') / 1e3:.0f}k points, "
            f"{r.counter('mesh', b, 'used_points') / 1e3:.0f}k used)", "—", "—")


def row_parallel(r):
    b = "BM_par_speedup_over_seq"
    seen = r.counter("parallel", "BM_transform_reduce_par", "threads_seen")
    return (f"{fmt_time(r.counter('parallel', b, 'par_ms'))} vs {fmt_time(r.counter('parallel', b, 'seq_ms'))}",
            "—", f"{fmt_ratio(r.counter('parallel', b, 'speedup'))} (`threads_seen={seen:.0f}`)")


def row_nbv(r):
    votes = lambda threads, targets: r.ms("nbv", f"BM_Votes/threads:{threads}/targets:{targets}")
    two, one = votes(2, 2000), votes(1, 2000)
    per_target = r.counter("nbv", "BM_Reference", "ms_per_target")
    ratio = r.counter("nbv", "BM_Reference", "ratio")
    walks = "BM_Walks/threads:2"
    if r.counter("nbv", walks, "vector_walk") > 0:
        walk = (f"; segment walk AVX-512 {fmt_time(r.counter('nbv', walks, 'ms_vector'))} vs portable "
                f"{fmt_time(r.counter('nbv', walks, 'ms_scalar'))}, same tensor")
    else:
        walk = "; no AVX-512 here: the portable segment walk"
    return (f"{fmt_time(two)} ({fmt_time(one)} on 1 thread: {one / two:.2f}×; 500/1000/2000 targets: "
            f"{votes(2, 500):.0f}/{votes(2, 1000):.0f}/{two:.0f} ms{walk})",
            f"brute force over all 4.19 M viewpoints {fmt_time(per_target)} per target; the paper 4 s",
            f"{fmt_ratio(ratio)} the brute force")


def row_select(r):
    first, second = "BM_Select/percent:15/cap:65536", "BM_Select/percent:3/cap:262144"
    c = lambda name, counter: r.counter("nbv", name, counter)
    return (f"{fmt_time(c(first, 'ms'))} ({c(first, 'selected') / 1e3:.1f}k viewpoints); second tier "
            f"{fmt_time(c(second, 'ms'))} ({c(second, 'selected') / 1e3:.0f}k)",
            f"plain partial sort {fmt_time(c(first, 'ms_reference'))}; second tier "
            f"{fmt_time(c(second, 'ms_reference'))}; "
            + ("same lists" if min(c(first, 'identical'), c(second, 'identical')) == 1 else "THE LISTS DIFFER"),
            f"{fmt_ratio(c(first, 'ratio'))}; {fmt_ratio(c(second, 'ratio'))}")


def row_arm_check(r):
    ours, fcl, ref = (r.ms("arm_map_check", f"{n}/0") for n in ("BM_Checker", "BM_FclOcTree", "BM_Reference"))
    return fmt_time(ours), f"FCL on the same voxels {fmt_time(fcl)}; plain reference {fmt_time(ref)}", f"{fmt_ratio(fcl / ours)} FCL"


def row_sbic_build(r):
    return fmt_time(r.ms("sbic_prm", "BM_Build/threads:2/check_ns:3000")), "—", "—"


def row_sbic_update(r):
    b = "BM_UpdateVsRebuild/threads:2"
    return (fmt_time(r.counter("sbic_prm", b, "update_ms")),
            f"rebuilding from scratch {fmt_time(r.counter('sbic_prm', b, 'rebuild_ms'))}",
            fmt_ratio(r.counter("sbic_prm", b, "rebuild_over_update")))


def row_simplify(r):
    b = "BM_PathSearchThenSimplify/iterations:1"
    return (f"{fmt_time(r.counter('sbic_prm', b, 'simplify_ms'))} per path, "
            f"{r.counter('sbic_prm', b, 'length_ratio'):.2f} of the roadmap path's length",
            f"the path search of the same path {fmt_time(r.counter('sbic_prm', b, 'search_ms'))}",
            f"{fmt_ratio(r.counter('sbic_prm', b, 'simplify_over_search'))} its time")


def row_gain(r):
    ours, ref = r.ms("exploration_gain", "BM_ExplorationGain/1/2"), r.ms("exploration_gain", "BM_Reference/1")
    return fmt_time(ours), f"plain reference {fmt_time(ref)} (serial)", fmt_ratio(r.counter("exploration_gain", "BM_ExplorationGain/1/2", "speedup_vs_ref"))


def row_view_gain(r):
    b = "BM_ViewGain/16/2"
    ours = r.ms("view_gain", b)
    speedup = r.counter("view_gain", b, "speedup_vs_ref_per_view")
    diff = r.counter("view_gain", b, "max_diff_vs_ref")
    return (fmt_time(ours), f"exact per-ray voxel lists (serial), {fmt_time(ours * speedup)} at that rate; "
            f"largest term difference {diff:g}", fmt_ratio(speedup))


def row_tsdf(r):
    one, two = r.ms("tsdf", "BM_TsdfFuse/1"), r.ms("tsdf", "BM_TsdfFuse/2")
    again = r.ms("tsdf", "BM_TsdfFuseAgain/2")
    peer = r.ms("tsdf", "BM_Open3dIntegrate/2")
    peer_again = r.counter("tsdf", "BM_Open3dIntegrate/2", "again_ms")
    extract = r.ms("tsdf", "BM_TsdfExtract/2")
    return (f"{fmt_time(two)} into a new field ({fmt_time(one)} on 1 thread), {fmt_time(again)} into its own blocks; "
            f"the surface of that field {fmt_time(extract)}; goal ≤ 50 ms",
            f"Open3D `ScalableTSDFVolume.integrate` {fmt_time(peer)}, {fmt_time(peer_again)} (2 OpenMP threads)",
            f"{fmt_ratio(peer / two)}, {fmt_ratio(peer_again / again)}")


def row_render(r):
    one, two = "BM_RenderArmPicture/1", "BM_RenderArmPicture/2"
    ours = r.counter("render", one, "cpu_ms")
    peer = r.counter("render", one, "scene_rays_cpu_ms")
    return (f"{fmt_time(ours)} ({fmt_time(r.counter('render', two, 'cpu_ms'))} of the calling thread on 2)",
            f"the bare scene ray cast of the same pixels {fmt_time(peer)}", f"{fmt_ratio(ours / peer)} its cost")


ROWS = [
    ("one 256×256 scan, 5.2k triangles + analytic spheres/cylinders, one core", "scanner", row_scanner),
    ("map update (ray integration), one 256×256 scan at 2 cm, 1 thread", "map_update", row_map_update(1)),
    ("map update (ray integration), same scan, 2 threads", "map_update", row_map_update(2)),
    ("ICP, two ~60k-point scans, 4.8 cm / 3° apart", "register", row_icp),
    ("PCA normals, 48k points, 2 cm radius", "register", row_normals),
    ("target extraction + normals, one chair scan", "targets", row_targets),
    ("CGAL advancing-front mesh of the chair model", "mesh", row_mesh),
    ("both cores at work: `std::execution::par` (oneTBB backend) over `seq`, 10⁷ elements", "parallel", row_parallel),
    ("modeling NBV: 2000 targets into the full 4×32⁴ tensor, occlusion checks included, 2 threads (chair after its first scan)", "nbv", row_nbv),
    ("ranking the viewpoints by votes (the 15% rule, cap 65,536; the second tier, 3%, cap 262,144), all the chair's targets, 2 threads",
     "nbv", row_select),
    ("arm status against the map (free / unknown / collision), one configuration", "arm_map_check", row_arm_check),
    ("SBIC-PRM build, 6000 samples, synthetic 3 µs status check, 2 threads", "sbic_prm", row_sbic_build),
    ("SBIC-PRM incremental update after a scan reveals part of the space, 2 threads", "sbic_prm", row_sbic_update),
    ("path simplification (OMPL PathSimplifier, 1° checks) of a roadmap path, synthetic 3 µs status check", "sbic_prm", row_simplify),
    ("MER exploration gain, 2000 roadmap poses × 5000 unknown voxels, 2 threads", "exploration_gain", row_gain),
    ("volumetric view gain (the comparison planners), 4096 centre-facing views × 208 rays into the chair's map, 2 threads",
     "view_gain", row_view_gain),
    ("report.html arm picture, 480×360: chair scene, 100k model points, 36 capsules, 1 thread (CPU time)",
     "render", row_render),
    ("fused surface: one 256×256 chair scan into a new field, 1.5 mm voxels, 4 mm band, 2 threads",
     "tsdf", row_tsdf),
]

HEADER = ["| what | insitu | peer, same run | ratio | program |", "| --- | --- | --- | --- | --- |"]


def programs():
    return sorted(p.stem for p in (ROOT / "bench").glob("*_bench.cpp"))


def render(results, old_rows):
    lines = list(HEADER)
    for what, program, fn in ROWS:
        try:
            ours, peer, ratio = fn(results)
            lines.append(f"| {what} | {ours} | {peer} | {ratio} | `{program}_bench` |")
        except Missing as e:
            kept = old_rows.get(what)
            print(f"bench/run_all.py: {e} did not run; " + ("keeping the old row" if kept else "row left out"),
                  file=sys.stderr)
            if kept:
                lines.append(kept)
    return lines


def read_readme():
    text = (ROOT / "README.md").read_text()
    if BEGIN not in text or END not in text:
        sys.exit(f"bench/run_all.py: README.md lacks the markers {BEGIN} ... {END}")
    head, rest = text.split(BEGIN, 1)
    table, tail = rest.split(END, 1)
    old_rows = {}
    for line in table.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) == 5 and cells[0] not in ("what", "---"):
            old_rows[cells[0]] = line.strip()
    return head, tail, old_rows


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--build-dir", default=str(ROOT / "build"))
    ap.add_argument("--no-build", action="store_true")
    ap.add_argument("--only", nargs="+", metavar="NAME")
    ap.add_argument("--results")
    ap.add_argument("--from-json", metavar="DIR")
    ap.add_argument("--dry-run", action="store_true")
    args = ap.parse_args()

    build = Path(args.build_dir)
    results_dir = Path(args.results or args.from_json or build / "bench-results")
    names = programs()
    if args.only:
        unknown = [n for n in args.only if f"{n}_bench" not in names]
        if unknown:
            sys.exit(f"bench/run_all.py: no such benchmark program: {', '.join(unknown)} "
                     f"(there are {', '.join(n[:-6] for n in names)})")
        names = [f"{n}_bench" for n in args.only]

    results = Results()
    if args.from_json:
        for name in names:
            f = results_dir / f"{name}.json"
            if f.exists():
                results.add(name[:-6], json.loads(f.read_text()))
    else:
        if not args.no_build:
            env = dict(os.environ, CCACHE_BASEDIR=os.environ.get("CCACHE_BASEDIR", "/work"))
            subprocess.run(["cmake", "--build", str(build), "-j2", "--target", *names], check=True, env=env)
        results_dir.mkdir(parents=True, exist_ok=True)
        for name in names:
            exe = build / "bin" / name
            out = results_dir / f"{name}.json"
            print(f"bench/run_all.py: running {name}", file=sys.stderr, flush=True)
            # JSON to a file (--benchmark_out), the console table on stderr as usual: some
            # programs print notes of their own on stdout.
            run = subprocess.run(["nice", str(exe), f"--benchmark_out={out}", "--benchmark_out_format=json"],
                                 stdout=sys.stderr)
            if run.returncode != 0:
                print(f"bench/run_all.py: {name} exited {run.returncode}", file=sys.stderr)
                continue
            results.add(name[:-6], json.loads(out.read_text()))

    head, tail, old_rows = read_readme()
    lines = render(results, old_rows)
    if args.dry_run:
        print("\n".join(lines))
        return
    (ROOT / "README.md").write_text(head + BEGIN + "\n" + "\n".join(lines) + "\n" + END + tail)
    print(f"bench/run_all.py: wrote the table into README.md ({len(lines) - 2} rows)", file=sys.stderr)


if __name__ == "__main__":
    main()
