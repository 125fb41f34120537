"""The ``log_import`` case of ``filter-zoo bench``: reading a recorded log into a recording.

A synthetic 10-minute log of a 360-beam lidar at 10 Hz (6,000 scans) with
odometry at 50 Hz (30,000 messages, +-2 ms jitter) is written once as a ROS 2
MCAP bag; the case times :func:`~filter_zoo.world.logs.read_bag` plus
:func:`~filter_zoo.world.logs.recording_from_log` on it (``--quick``: one minute
of the same log). The target (:mod:`.targets`) is under 10 s for the full log.
It also times the import of the shipped real log (the ACES3 CARMEN log,
``comparisons/scenarios/examples/aces-corrected.log``: read, repaired and made a
recording), whose target is under 2 s.
"""

from __future__ import annotations

import shutil
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from filter_zoo.comparisons.bench.harness import SEED, BenchInputs, bench_case, clock_columns, elapsed, now
from filter_zoo.comparisons.scenarios.example_maps import EXAMPLES
from filter_zoo.world.logs import LogStreams, PoseStream, ScanStream, read_bag, read_log, recording_from_log, write_bag
from filter_zoo.world.maps.arena import Arena

#: Length of the log (s), full and ``--quick``.
LOG_SECONDS = {"full": 600.0, "quick": 60.0}


def synthetic_log(seconds: float, rng: np.random.Generator) -> LogStreams:
    """Scans of 360 beams at 10 Hz and odometry at 50 Hz with jitter, on a slow circle."""
    scan_stamps = np.arange(0.0, seconds, 0.1)
    ranges = rng.uniform(0.12, 3.4, (len(scan_stamps), 360)).astype(np.float32)
    odometry_stamps = np.sort(
        np.arange(0.0, seconds + 0.02, 0.02) + rng.uniform(-0.002, 0.002, int(seconds / 0.02) + 1)
    )
    odometry_stamps[0] = 0.0
    heading = 0.01 * odometry_stamps
    poses = np.column_stack([np.cos(heading), np.sin(heading), heading])
    scans = ScanStream(scan_stamps, ranges, -np.pi, 2 * np.pi / 360, 0.12, 3.5)
    return LogStreams(scans, PoseStream(odometry_stamps, poses), None, np.zeros(3), "synthetic", 1.7e9)


@bench_case("log_import")
def log_import(inputs: BenchInputs) -> dict[str, Any]:
    """Seconds to import the synthetic log (bag read + time sync + recording)."""
    kind = "quick" if inputs.sizes["ray_poses"] < 20_000 else "full"
    seconds = LOG_SECONDS[kind]
    folder = Path(tempfile.mkdtemp(prefix="filter-zoo-bench-log-"))
    try:
        bag = write_bag(synthetic_log(seconds, np.random.default_rng(SEED)), folder / "log.bag")
        start = now()
        recording = recording_from_log(read_bag(bag), Arena())
        timing = elapsed(start, now())
    finally:
        shutil.rmtree(folder, ignore_errors=True)
    start = now()
    shipped = recording_from_log(read_log(EXAMPLES / "aces-corrected.log", truth_topic="laser-pose"), Arena())
    shipped_timing = elapsed(start, now())
    row = {
        "log": f"{seconds / 60:g} min, 360 beams at 10 Hz, odometry at 50 Hz",
        "scans": recording.steps + 1,
        **clock_columns(timing, 1.0, "import_s", "import_cpu_s"),
    }
    # The target is stated for the 10-minute log; a quick run scales its time by the log's length.
    scale = LOG_SECONDS["full"] / seconds
    summary = {
        "ten_minute_import_s": timing.wall * scale,
        "ten_minute_import_s_cpu": timing.cpu * scale,
        "shipped_log_import_s": shipped_timing.wall,
        "shipped_log_import_s_cpu": shipped_timing.cpu,
    }
    shipped_row = {
        "log": f"the shipped ACES3 CARMEN log ({shipped.steps + 1} scans of 180 beams)",
        "scans": shipped.steps + 1,
        **clock_columns(shipped_timing, 1.0, "import_s", "import_cpu_s"),
    }
    return {
        "title": "Log import: ROS 2 bag and CARMEN log -> recording",
        "rows": [row, shipped_row],
        "summary": summary,
    }
