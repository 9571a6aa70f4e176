#!/usr/bin/env python3
"""The paper's point-cloud pipeline done with Open3D, timed on the frames the measure bench
measures, for the comparison in docs/performance.md, "Against Open3D" (issue 16).

The bench writes its cases' frames as recordings (docs/recording-format.md) and checks, by
reading them back, that they hold exactly the depth counts and camera model it measures; this
script reads each recording's depth PNG and pinhole intrinsics and runs, per frame (paper
§3.5–3.6, docs/method.md "Point-cloud pipeline"):

  deproject  depth image -> points with the manifest's pinhole model (create_from_depth_image)
  belt       RANSAC plane, 3 points per sample, 500 iterations (segment_plane)
  cut        the cloud without the belt's inliers (select_by_index, invert)
  top        RANSAC plane on the rest, 3 points, 500 iterations: the tread's upper surface,
             and its inliers taken out
  sor        statistical outlier removal of the top's inliers, 15 neighbours, ratio 1.5
  obb        oriented bounding box of the kept top points (get_oriented_bounding_box)

RANSAC's inlier distance is treadgauge's default rule at the plane's depth, 2.8 mm x (z/700)^2,
at least 1.5 mm, fixed per frame before timing (the belt's at the cloud's median depth, the top's
at the median depth of what the belt leaves). Open3D runs on --threads threads (its TBB pool,
o3d.utility.set_max_threads) with its random generator seeded before every run (its parallel
RANSAC still varies slightly from run to run; the summary says so). Times are wall clock, median
over --runs runs after one warm-up run, the cases interleaved run by run so that other load on
the machine spreads over all of them.

Run (pip install open3d; the first command writes the frames and prints treadgauge's figures,
the second prints Open3D's beside them):

    TREADGAUGE_BENCH_FRAMES=target/bench-frames cargo bench --bench measure -- nomatch
    TREADGAUGE_OPEN3D_US="$(python3 benches/open3d_paper_pipeline.py target/bench-frames)" \\
        cargo bench --bench measure -- nomatch

The per-stage table with the threads' CPU share, and what Open3D found against the synthesiser's
truth (with, untimed, Open3D's minimal box of the same points, to tell the PCA box's error from the
points') go to stderr; stdout gets one line, the value TREADGAUGE_OPEN3D_US takes:
"CASE=MICROSECONDS,...".
"""
import argparse
import csv
import statistics
import sys
import time
import tomllib
from pathlib import Path

# Loaded in main, so that --help needs neither Open3D nor numpy.
numpy = None

STAGES = ("deproject", "belt", "cut", "top", "sor", "obb")
PAPER_RANSAC_POINTS = 3
PAPER_RANSAC_ITERATIONS = 500
PAPER_SOR_NEIGHBOURS = 15
PAPER_SOR_RATIO = 1.5


def arguments():
    parser = argparse.ArgumentParser(
        description="Times the paper's point-cloud pipeline done with Open3D on the measure "
        "bench's frames (written by TREADGAUGE_BENCH_FRAMES=DIR cargo bench --bench measure).",
        epilog="stdout: CASE=MICROSECONDS,... for TREADGAUGE_OPEN3D_US; the tables go to stderr.",
    )
    parser.add_argument("frames", type=Path, help="the directory the bench wrote the recordings to")
    parser.add_argument(
        "--cases",
        default="all",
        help="recordings (sub-directories) to time, comma-separated, e.g. "
        "'640x480-big,1280x1024-big' [default: all in FRAMES]",
    )
    parser.add_argument("--runs", type=int, default=21, help="timed runs per case [default: 21]")
    parser.add_argument("--threads", type=int, default=2, help="Open3D's threads [default: 2]")
    parser.add_argument("--seed", type=int, default=1, help="Open3D's random seed [default: 1]")
    args = parser.parse_args()
    if args.runs < 1 or args.threads < 1:
        parser.error("--runs and --threads must be at least 1")
    return args


def default_threshold_mm(z_mm):
    """treadgauge's noise-following RANSAC inlier distance at depth z_mm
    (measure::default_threshold_mm)."""
    return max(2.8 * (z_mm / 700.0) ** 2, 1.5)


class Case:
    """One recording's first frame, ready for Open3D, with the synthesiser's truth."""

    def __init__(self, o3d, directory):
        manifest = tomllib.loads((directory / "session.toml").read_text())
        depth = manifest["depth"]
        if depth.get("distortion"):
            raise SystemExit(f"{directory}: a distorted camera; the paper's pipeline is pinhole")
        with open(directory / "frames.csv", newline="") as index:
            row = next(csv.DictReader(index))
        self.name = directory.name.replace("-", " ")
        self.image = o3d.io.read_image(str(directory / row["depth"]))
        pixels = numpy.asarray(self.image)
        if pixels.dtype != numpy.uint16 or pixels.shape != (depth["height"], depth["width"]):
            raise SystemExit(f"{directory}: depth is {pixels.dtype} {pixels.shape}, not 16-bit "
                             f"{depth['height']}x{depth['width']}")
        self.intrinsic = o3d.camera.PinholeCameraIntrinsic(
            depth["width"], depth["height"], depth["fx"], depth["fy"], depth["cx"], depth["cy"]
        )
        # Open3D divides a count by depth_scale: this gives millimetres, like treadgauge.
        self.depth_scale = 1.0 / depth["unit_mm"]
        self.truth = tuple(
            float(row[c]) if row.get(c) else None
            for c in ("true_length_mm", "true_width_mm", "true_thickness_mm")
        )
        self.thresholds = self._thresholds(o3d)

    def _thresholds(self, o3d):
        cloud = self.deproject(o3d)
        def threshold(points):
            return default_threshold_mm(float(numpy.median(numpy.asarray(points.points)[:, 2])))

        belt_threshold = threshold(cloud)
        _, inliers = cloud.segment_plane(
            belt_threshold, PAPER_RANSAC_POINTS, PAPER_RANSAC_ITERATIONS
        )
        top_threshold = threshold(cloud.select_by_index(inliers, invert=True))
        return belt_threshold, top_threshold

    def deproject(self, o3d):
        return o3d.geometry.PointCloud.create_from_depth_image(
            self.image, self.intrinsic, depth_scale=self.depth_scale, depth_trunc=1e9
        )


def run_pipeline(o3d, case, seed):
    """One pass of the paper's pipeline on case's frame: (stage times in ns, the result)."""
    o3d.utility.random.seed(seed)
    belt_threshold, top_threshold = case.thresholds
    clock = time.perf_counter_ns
    t0 = clock()
    cloud = case.deproject(o3d)
    t1 = clock()
    belt, belt_inliers = cloud.segment_plane(
        belt_threshold, PAPER_RANSAC_POINTS, PAPER_RANSAC_ITERATIONS
    )
    t2 = clock()
    rest = cloud.select_by_index(belt_inliers, invert=True)
    t3 = clock()
    top, top_inliers = rest.segment_plane(
        top_threshold, PAPER_RANSAC_POINTS, PAPER_RANSAC_ITERATIONS
    )
    top_cloud = rest.select_by_index(top_inliers)
    t4 = clock()
    kept, _ = top_cloud.remove_statistical_outlier(PAPER_SOR_NEIGHBOURS, PAPER_SOR_RATIO)
    t5 = clock()
    box = kept.get_oriented_bounding_box()
    t6 = clock()
    result = {
        "points": len(cloud.points),
        "belt": len(belt_inliers),
        "top": len(top_inliers),
        "kept": len(kept.points),
        "extent": sorted(box.extent, reverse=True),
        "belt_plane": belt,
        "top_plane": top,
        "kept_cloud": kept,
    }
    return [t1 - t0, t2 - t1, t3 - t2, t4 - t3, t5 - t4, t6 - t5], result


def plane_distance_mm(belt, top):
    """Distance between the two near-parallel planes at the top plane's foot point: the
    thickness as the paper takes it (Eq. 9)."""
    belt_normal, top_normal = belt[:3], top[:3]
    foot = -top[3] * top_normal / (top_normal @ top_normal)
    return abs(belt_normal @ foot + belt[3]) / (belt_normal @ belt_normal) ** 0.5


def time_cases(o3d, cases, runs, seed):
    """Runs every case `runs` times, interleaved: per case, the runs' stage times (ns), their
    results and the CPU share (process CPU time over wall time, about the threads busy)."""
    times = {c.name: [] for c in cases}
    results = {c.name: [] for c in cases}
    cpu_ns = {c.name: 0 for c in cases}
    for c in cases:
        run_pipeline(o3d, c, seed)  # warm-up: page-in, allocator, Open3D's thread pool
    for _ in range(runs):
        for c in cases:
            cpu0 = time.process_time_ns()
            stage_ns, result = run_pipeline(o3d, c, seed)
            cpu_ns[c.name] += time.process_time_ns() - cpu0
            if results[c.name]:
                del result["kept_cloud"]  # only the first run's box is looked at again
            times[c.name].append(stage_ns)
            results[c.name].append(result)
    share = {name: cpu_ns[name] / max(sum(map(sum, times[name])), 1) for name in times}
    return times, results, share


def report_box(case, results, log):
    """One line: what Open3D found on the case's frame against the synthesiser's truth."""
    first = results[0]
    length, width, height = first["extent"]
    thickness = plane_distance_mm(first["belt_plane"], first["top_plane"])
    spread = ""
    lengths = [r["extent"][0] for r in results]
    widths = [r["extent"][1] for r in results]
    if max(lengths) - min(lengths) > 0.005 or max(widths) - min(widths) > 0.005:
        spread = (f" (runs differ: length {min(lengths):.2f}–{max(lengths):.2f}, "
                  f"width {min(widths):.2f}–{max(widths):.2f})")
    line = (f"{case.name:<18} points {first['points']} belt {first['belt']} top {first['top']} "
            f"kept {first['kept']}; box {length:.2f} x {width:.2f} x {height:.2f}, "
            f"planes {thickness:.2f} apart{spread}")
    # Untimed, for the note: how much of the box's error is the PCA box's axes (method.md) and
    # how much the kept points.
    minimal_length, minimal_width, _ = sorted(
        first["kept_cloud"].get_minimal_oriented_bounding_box().extent, reverse=True
    )
    line += f"; minimal box {minimal_length:.2f} x {minimal_width:.2f}"
    if None not in case.truth:
        true_length, true_width, true_thickness = case.truth
        line += (f"; true {true_length:.2f} x {true_width:.2f} x {true_thickness:.2f}, error "
                 f"{length - true_length:+.2f} / {width - true_width:+.2f} / "
                 f"{thickness - true_thickness:+.2f} (minimal box "
                 f"{minimal_length - true_length:+.2f} / {minimal_width - true_width:+.2f})")
    log(line)


def main():
    args = arguments()
    import open3d as o3d

    global numpy
    import numpy

    o3d.utility.set_verbosity_level(o3d.utility.VerbosityLevel.Error)
    o3d.utility.set_max_threads(args.threads)
    names = (
        sorted(p.name for p in args.frames.iterdir() if (p / "session.toml").is_file())
        if args.cases == "all"
        else [n.strip().replace(" ", "-") for n in args.cases.split(",") if n.strip()]
    )
    if not names:
        raise SystemExit(f"{args.frames}: no recordings (TREADGAUGE_BENCH_FRAMES writes them)")
    cases = [Case(o3d, args.frames / n) for n in names]
    times, results, share = time_cases(o3d, cases, args.runs, args.seed)

    def log(*parts):
        print(*parts, file=sys.stderr)

    log(f"Open3D {o3d.__version__}, {o3d.utility.get_max_threads()} threads, seed {args.seed}: "
        f"time per frame, µs, median of {args.runs} runs")
    log(f"{'case':<18} " + " ".join(f"{s:>9}" for s in STAGES) + f" {'total':>9} {'cpu/wall':>8}")
    totals = {}
    for c in cases:
        runs = times[c.name]
        per_stage = [statistics.median(run[i] for run in runs) / 1e3 for i in range(len(STAGES))]
        totals[c.name] = statistics.median(sum(run) for run in runs) / 1e3
        log(f"{c.name:<18} " + " ".join(f"{t:>9.0f}" for t in per_stage)
            + f" {totals[c.name]:>9.0f} {share[c.name]:>8.2f}")
    log("\nwhat Open3D found, mm (box: the OBB's extents; planes: belt to top, the thickness)")
    for c in cases:
        report_box(c, results[c.name], log)
    sys.stderr.flush()
    print(",".join(f"{c.name}={totals[c.name]:.0f}" for c in cases))


if __name__ == "__main__":
    main()
