"""The ``grid_maps`` case of ``filter-zoo bench``: grid casters beside ``rayTestBatch``, and the likelihood field.

The rows are :func:`filter_zoo.comparisons.bench_worlds.bench_worlds`'s: on
the office grid (400 x 400 cells at 5 cm, 3.5 m range, 60 of the 360-beam
lidar's beams) in the particle-filter pattern, one thread, rays per second of
the exact grid caster and the lookup table, their speed-up over
``rayTestBatch`` on the same map and poses, and their agreement with it
(median and largest difference, hit/miss disagreements); then the likelihood
field's beams per second. The targets (:mod:`.targets`) read them.
"""

from __future__ import annotations

from typing import Any

from filter_zoo.comparisons.bench.harness import BenchInputs, bench_case
from filter_zoo.comparisons.bench_worlds import bench_worlds

#: Below this many ray poses the bench runs ``--quick`` (see :func:`~.harness.bench_sizes`).
_FULL_RAY_POSES = 20_000


@bench_case("grid_maps")
def grid_maps(inputs: BenchInputs) -> dict[str, Any]:
    """Rows of :func:`bench_worlds` at the bench's size (quick when the bench is)."""
    quick = inputs.sizes["ray_poses"] < _FULL_RAY_POSES
    result = bench_worlds(quick=quick, repeats=int(inputs.sizes["repeats"]) if quick else None)
    # The bench prints summaries as numbers: the setting's description goes into the title.
    summary = dict(result["summary"])
    setting = summary.pop("grid")
    return {**result, "title": f"{result['title']}: {setting}", "summary": summary}
