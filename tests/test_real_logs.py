"""Real robot data: CARMEN logs, the repair step, maps from logs, log scenarios on any beams, the belief watch."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from filter_zoo.comparisons.scenarios import SCENARIOS, get_scenario, list_scenarios
from filter_zoo.estimators.gaussian.safety import JUMP_GATE, BeliefWatch
from filter_zoo.reports.cli import main
from filter_zoo.world import Recording, simulate
from filter_zoo.world.logs import LogError, write_csv_log
from filter_zoo.world.logs.carmen import fov_guess, read_carmen
from filter_zoo.world.logs.convert import log_from_recording
from filter_zoo.world.logs.mapping import map_from_recording
from filter_zoo.world.maps import read_map_server, write_map_server
from filter_zoo.world.maps.arena import Arena
from filter_zoo.world.maps.grid import FREE, OCCUPIED, OccupancyGrid
from filter_zoo.world.sensors.lidar import Lidar, assignment_lidar, lds_360
from filter_zoo.world.sensors.rangefinder import Rangefinder

BEAMS = 180


def _pose_at(t: float) -> tuple[float, float, float]:
    """The synthetic robot: 0.2 m/s along x with a slow turn, from (0, 0, 0)."""
    return 0.2 * t, 0.01 * t * t, 0.02 * t


def _flaser(t: float, tag: str = "FLASER") -> str:
    ranges = " ".join(f"{2.0 + 0.01 * i:.2f}" for i in range(BEAMS))
    x, y, theta = _pose_at(t)
    return f"{tag} {BEAMS} {ranges} {x:.6f} {y:.6f} {theta:.6f} {x:.6f} {y:.6f} {theta:.6f} {t:.6f} robot {t:.6f}"


def _odom(t: float, x: float | None = None, stamp: float | None = None) -> str:
    px, py, pt = _pose_at(t)
    stamp = t if stamp is None else stamp
    return f"ODOM {px if x is None else x:.6f} {py:.6f} {pt:.6f} 0.2 0.0 0.0 {stamp:.6f} robot {stamp:.6f}"


@pytest.fixture(scope="module")
def messy_log(tmp_path_factory):
    """A CARMEN log with every message kind and each mess of real logs, plus the line of each mess."""
    lines = [
        "# CARMEN Logfile",
        "PARAM robot_front_laser_max 20.0 nohost 0",
        "PARAM robot_frontlaser_offset 0.0 nohost 0",
        "SYNC start 0.0 robot 0.0",
    ]
    where: dict[str, int] = {}
    clean_odometry = []
    for k in range(60):  # odometry at 10 Hz over 6 s, a scan (and a TRUEPOS, an RLASER) every second
        t = 0.1 * k + 0.05
        if k == 20:  # two messages swapped in the file: the second is out of order
            lines += [_odom(0.1 * 21 + 0.05), _odom(t)]
            where["re-ordered"] = len(lines)
            clean_odometry += [t, 0.1 * 21 + 0.05]
            continue
        if k == 21:
            continue
        lines.append(_odom(t))
        clean_odometry.append(t)
        if k == 30:
            lines.append(_odom(t))  # an exact copy
            where["duplicate"] = len(lines)
        if k == 35:
            lines.append(_odom(0.0, stamp=0.0))  # a stamp of 0 after the log started
            where["zero"] = len(lines)
            lines.append(_odom(0.0, stamp=3.44361e-86))  # uninitialised: denormal
        if k == 40:
            lines.append(_odom(t + 0.01, x=1e32, stamp=t + 0.01))  # a glitch: 1e32 m
            where["glitch"] = len(lines)
        if k % 10 == 5:
            lines.append(_flaser(t + 0.001))
            x, y, theta = _pose_at(t + 0.001)
            lines.append(f"TRUEPOS {x} {y} {theta} {x} {y} {theta} {t + 0.001} robot {t + 0.001}")
            lines.append(_flaser(t + 0.001, "RLASER"))
            lines.append("NEFF 42.0")
        if k == 45:
            lines.append("# a comment in the middle")
    path = tmp_path_factory.mktemp("carmen") / "messy.log"
    path.write_text("\n".join(lines) + "\n")
    return path, where, np.array(clean_odometry)


def test_a_messy_carmen_log_round_trips_with_exact_repair_counts(messy_log):
    path, where, clean = messy_log
    streams = read_carmen(path, truth="laser-pose")
    report = streams.repairs
    assert report.counts == {
        "odometry zero stamp": 2,
        "odometry re-ordered": 1,
        "odometry duplicate": 1,
        "odometry glitch": 1,
    }
    assert report.first == {
        "odometry zero stamp": f"odometry line {where['zero']}",
        "odometry re-ordered": f"odometry line {where['re-ordered']}",
        "odometry duplicate": f"odometry line {where['duplicate']}",
        "odometry glitch": f"odometry line {where['glitch']}",
    }
    assert "repaired 2 odometry zero stamp (first: odometry line" in report.summary()
    # What is left is the clean odometry plus the glitch's stamp, its pose interpolated from its neighbours.
    glitch_stamp = 0.1 * 40 + 0.05 + 0.01
    stamps = np.sort(np.concatenate([clean, [glitch_stamp]]))
    np.testing.assert_allclose(streams.odometry.stamps + streams.time_origin, stamps, atol=1e-9)
    expected = np.array([_pose_at(t) for t in stamps])
    glitch = int(np.argmin(np.abs(stamps - glitch_stamp)))
    keep = np.arange(len(stamps)) != glitch
    np.testing.assert_allclose(streams.odometry.poses[keep], expected[keep], atol=2e-6)
    np.testing.assert_allclose(streams.odometry.poses[glitch], expected[glitch], atol=1e-3)  # linear between neighbours
    # FLASER (not RLASER) are the scans, with CARMEN's layout and PARAM's range limit; the laser poses are the truth.
    assert streams.scans.ranges.shape == (6, BEAMS)
    assert (streams.scans.angle_min, streams.scans.angle_increment) == fov_guess(BEAMS) == (-math.pi / 2, math.pi / 180)
    assert streams.scans.range_max == 20.0
    np.testing.assert_allclose(streams.truth.poses, [_pose_at(0.1 * k + 0.051) for k in range(5, 60, 10)], atol=2e-6)
    assert streams.odometry_is_reference  # NEFF lines: GMapping's output
    rear = read_carmen(path, scan="RLASER", truth="truepos")
    np.testing.assert_allclose(rear.truth.poses, streams.truth.poses, atol=2e-6)


def test_import_prints_the_summary_stores_it_and_strict_refuses_naming_the_line(messy_log, tmp_path, capsys):
    path, where, _ = messy_log
    out = tmp_path / "messy.npz"
    assert main(["import", str(path), "--truth", "laser-pose", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    recording = Recording.load(out)
    assert recording.extra["repairs"]["counts"]["odometry glitch"] == 1
    assert f"repairs: {recording.extra['repairs']['summary']}" in printed
    capsys.readouterr()
    assert main(["import", str(path), "--strict", "--out", str(tmp_path / "strict.npz")]) == 2
    error = capsys.readouterr().err
    # The first repair the log needs is refused: the zero stamp (stamps are checked before their order).
    assert error.count("\n") == 1 and f"line {where['zero']}: zero stamp" in error and "--strict" in error
    assert not (tmp_path / "strict.npz").exists()


def test_a_log_with_unusable_stamps_is_timed_by_file_order_and_says_so(tmp_path):
    lines = []
    for k in range(20):
        lines.append(_odom(0.1 * k).rsplit(" ", 3)[0] + " 1.13486e+09 robot 1.13486e+09")
        if k % 5 == 4:
            lines.append(_flaser(0.1 * k).rsplit(" ", 3)[0] + " 1.13486e+09 robot 1.13486e+09")
    path = tmp_path / "coarse.log"
    path.write_text("\n".join(lines) + "\n")
    streams = read_carmen(path)
    np.testing.assert_allclose(streams.scans.stamps - streams.scans.stamps[0], [0.0, 1.0, 2.0, 3.0])
    assert "ordered by file position, one scan every 1 s assumed" in streams.repairs.summary()
    with pytest.raises(LogError, match="--strict refuses to re-time"):
        read_carmen(path, strict=True)


def test_robotlaser1_uses_its_own_layout_and_the_offset_between_its_poses(tmp_path):
    lines = []
    for k in range(4):
        x = 0.5 * k
        ranges = " ".join(f"{1.5 + 0.01 * i:.2f}" for i in range(10))
        # laser pose 0.04 m behind the robot, heading 0
        lines.append(
            f"ROBOTLASER1 0 -0.5 1.0 0.1 50.0 0.01 0 10 {ranges} 0 {x - 0.04} 0 0 {x} 0 0 0.5 0 1 1 0 "
            f"{float(k)} robot {float(k)}"
        )
    path = tmp_path / "robot.log"
    path.write_text("\n".join(lines) + "\n")
    streams = read_carmen(path, truth="laser-pose")
    assert (streams.scans.angle_min, streams.scans.angle_increment, streams.scans.range_max) == (-0.5, 0.1, 50.0)
    np.testing.assert_allclose(streams.laser_offset, [-0.04, 0.0, 0.0])
    assert "no ODOM lines: odometry from the ROBOTLASER1 lines' base poses" in streams.repairs.summary()


@pytest.mark.parametrize(
    "line, message",
    [
        (
            "FLASER 180 " + " ".join(["1"] * 180) + " 0 0 0 1 robot 1",
            r"line 2: FLASER with 180 beams needs 191 fields, has 188",
        ),
        ("FLASER 3 1 2 3 0 0 0 0 0 0 1 robot 1", r"line 2: FLASER has 3 beams where the first had 180"),
        (
            "FLASER 180 " + " ".join(["x"] * 180) + " 0 0 0 0 0 0 1 robot 1",
            r"line 2: FLASER holds a value that is not a number",
        ),
    ],
)
def test_malformed_carmen_lines_are_named(tmp_path, line, message):
    path = tmp_path / "bad.log"
    path.write_text(_flaser(0.0) + "\n" + line + "\n" + _odom(0.5) + "\n")
    with pytest.raises(LogError, match=message):
        read_carmen(path)


# ----------------------------------------------------------------- map-from-log
def test_map_from_log_reproduces_a_known_grid(tmp_path):
    """A robot turning on the spot in the middle of a 4 m room: the walls' cells occupied, the inside free."""
    room = Arena(cylinders=())
    lidar = Lidar(angle_min=-math.pi, angle_max=math.pi - math.pi / 360, angle_increment=math.pi / 360, range_max=10.0)
    recording = simulate(
        arena=room,
        rangefinder=lidar.rangefinder(),
        controller=lambda ranges: (0.0, 0.5),
        duration=1.0,
        dt=0.5,
        ray_caster="analytic",
        seed=0,
    )
    exact = Recording(**{**recording.__dict__, "ranges": room.cast(recording.poses, lidar.angles, 10.0)})
    grid, counts = map_from_recording(exact, 0.5, margin=0.25)
    expected = np.full((9, 9), OCCUPIED, dtype=np.int8)
    expected[1:-1, 1:-1] = FREE
    np.testing.assert_array_equal(grid.cells, expected)
    assert grid.origin == pytest.approx((-2.25, -2.25))
    assert counts.hits[1:-1, 1:-1].sum() == 0 and counts.hits.sum() == 3 * len(lidar.angles)
    # The command writes it as map_server reads it back.
    out = tmp_path / "room.yaml"
    exact.save(tmp_path / "room.npz")
    assert main(["map-from-log", str(tmp_path / "room.npz"), "--resolution", "0.5", "--out", str(out)]) == 0
    read = read_map_server(out)
    assert read.shape[0] >= 9 and (read.cells == OCCUPIED).sum() > 0


# ----------------------------------------------------------------- log scenarios on any beams
def _log_folder(tmp_path: Path, lidar: Lidar, name: str) -> Path:
    rangefinder = lidar.rangefinder()
    recording = simulate(
        rangefinder=rangefinder,
        duration=1.5,
        seed=3,
        ray_caster="analytic",
        start=(0.0, -1.0, 0.0),
        controller=lambda ranges: (0.1, 0.1),
    )
    streams, _ = log_from_recording(recording)
    folder = write_csv_log(streams, tmp_path / name)
    return folder


@pytest.mark.parametrize(
    "lidar",
    [
        assignment_lidar(),
        Lidar(angle_min=-math.pi, angle_max=math.pi * 62 / 64, angle_increment=2 * math.pi / 64, range_max=3.5),
        Lidar(angle_min=-math.pi / 2, angle_max=math.pi / 2 * 179 / 180, angle_increment=math.pi / 180, range_max=3.5),
        lds_360(max_beams=None),
    ],
    ids=["5", "64", "180", "360"],
)
def test_every_builtin_estimator_replays_a_log_of_any_beam_count(tmp_path, lidar):
    _log_folder(tmp_path, lidar, "log")
    write_map_server(_arena_grid(), tmp_path / "room.yaml")
    toml = tmp_path / "log.toml"
    toml.write_text(
        'name = "beams"\n[log]\nfile = "log"\n'
        '[map]\nfile = "room.yaml"\n[lidar]\nmax_beams = 30\n[measurement]\nmodel = "likelihood-field"\n'
        '[motion]\nmodel = "odometry"\nodom_alpha1 = 0.1\n[prior]\nstd = [0.05, 0.05, 0.05]\n'
    )
    scenario = get_scenario(toml)
    assert scenario.rangefinder.beam_count == lidar.beam_count and scenario.lidar.max_beams == 30
    out = tmp_path / "results"
    estimators = (
        "pf:particle_count=200,pf-seed:particle_count=200,amcl:min_particles=100:max_particles=300,ekf,ukf,ckf,enkf"
    )
    assert main(["run", str(toml), "--estimators", estimators, "--runs", "1", "--workers", "1", "--out", str(out)]) == 0
    import pandas as pd

    summary = pd.read_csv(out / "summary.csv")
    assert len(summary) == 7 and (summary["status"] == "ok").all(), summary[["estimator", "error"]]


def _arena_grid() -> OccupancyGrid:
    """The arena's 4 m room (no cylinder) as a 5 cm grid."""
    cells = np.full((84, 84), OCCUPIED, dtype=np.int8)
    cells[2:-2, 2:-2] = FREE
    return OccupancyGrid(cells, 0.05, (-2.1, -2.1))


# ----------------------------------------------------------------- the shipped real-data scenario
def test_the_shipped_real_data_scenario_is_listed_and_replays_its_log():
    assert "aces" in list_scenarios() and "Real data" in list_scenarios()["aces"]
    scenario = SCENARIOS["aces"]
    assert scenario.rangefinder.beam_count == 180 and scenario.lidar.estimator_indices().size == 60
    first = scenario.with_duration(30.0).simulate(1)
    again = scenario.with_duration(30.0).simulate(1)
    other = scenario.with_duration(30.0).simulate(2)
    np.testing.assert_array_equal(first.odometry, again.odometry)  # the drift is the seed's
    assert not np.array_equal(first.odometry, other.odometry)
    np.testing.assert_array_equal(first.poses, other.poses)  # the reference is the log's
    assert first.extra["repairs"]["counts"] == {"odometry zero stamp": 440, "odometry glitch": 1}
    assert first.extra["odometry_is_reference"] and "odometry_drift" in first.extra


# ----------------------------------------------------------------- the Gaussian filters' belief watch
def test_the_belief_watch_counts_leaving_the_map_and_jumps():
    watch = BeliefWatch(_arena_grid())
    counters = dict.fromkeys(BeliefWatch.COUNTERS, 0)
    cov = np.diag([0.01, 0.01, 0.01])
    watch.before_update(np.zeros(3), cov)
    step = math.sqrt(JUMP_GATE * 0.01)
    assert watch.accept(np.array([0.99 * step, 0.0, 0.0]), cov, counters) and counters["implausible_jumps"] == 0
    watch.before_update(np.zeros(3), cov)
    assert watch.accept(np.array([1.01 * step, 0.0, 0.0]), cov, counters) and counters["implausible_jumps"] == 1
    assert watch.accept(np.array([2.05, 0.0, 0.0]), cov, counters) and counters["off_free_space"] == 1
    assert watch.accept(np.array([5.0, 0.0, 0.0]), cov, counters) and counters["left_map"] == 1
    assert not watch.accept(np.array([1e21, 0.0, 0.0]), cov, counters) and counters["left_map"] == 2


def test_an_ekf_driven_through_a_wall_says_so(tmp_path):
    from filter_zoo.estimators import GaussianPrior, Model, make

    grid = _arena_grid()
    model = Model(grid, Rangefinder(max_range=3.5))
    ekf = make("ekf", model)
    ekf.reset(GaussianPrior(np.array([1.5, 0.0, 0.0]), np.diag([0.01, 0.01, 0.01])), np.random.default_rng(0))
    for _ in range(10):
        ekf.predict(1.0, 0.0, 1.0)  # odometry says 1 m/s straight into and past the wall
        ekf.update(np.full(5, np.inf))
    counters = ekf.diagnostics()
    # Counted after every predict and every update: 20 steps, each outside the free space or the map.
    assert counters["off_free_space"] + counters["left_map"] == 20 and counters["left_map"] >= 1
    assert abs(ekf.estimate().mean[0]) < 2.1 + 2 * 4.2  # undone beyond one map size outside: never 1e21 m


def test_the_report_on_a_users_own_world_reads_right(tmp_path):
    """A grid map, a log with truth, no assignment scenario: no exercises, no dashed-bound text, no truth-free section."""
    _log_folder(tmp_path, lds_360(max_beams=None), "log")
    write_map_server(_arena_grid(), tmp_path / "room.yaml")
    toml = tmp_path / "mine.toml"
    toml.write_text(
        'name = "mine"\n[log]\nfile = "log"\n[map]\nfile = "room.yaml"\n[prior]\nstd = [0.05, 0.05, 0.05]\n'
    )
    results = tmp_path / "results"
    assert main(["run", str(toml), "--estimators", "ekf", "--runs", "1", "--workers", "1", "--out", str(results)]) == 0
    assert main(["report", str(results), "--out", str(tmp_path / "page")]) == 0
    page = (tmp_path / "page" / "index.html").read_text()
    assert 'id="experiments"' not in page and "Exercises 1 to 3" not in page
    assert 'id="without-truth"' not in page and "dashed line" not in page
    assert "A replayed log (scans.csv)" in page and "How the Gaussian filters fared" in page


def test_trajectory_figures_on_a_grid_crop_to_where_the_robot_drove():
    from filter_zoo.reports.figures import Palette, trajectory_figure

    cells = np.full((400, 400), FREE, dtype=np.int8)
    cells[[0, -1], :] = cells[:, [0, -1]] = OCCUPIED
    grid = OccupancyGrid(cells, 0.05, (-10.0, -10.0))  # 20 m x 20 m
    path = np.column_stack([np.linspace(0.0, 1.0, 11), np.zeros(11), np.zeros(11)])
    track = {
        "means": path,
        "covs": np.tile(np.eye(3) * 0.01, (11, 1, 1)),
        "snapshot_steps": [],
        "snapshot_poses": [],
        "particles": False,
    }
    figure = trajectory_figure(grid, path, {"ekf": track}, Palette(["ekf"]), "crop")
    ax = figure.axes[0]
    assert ax.get_xlim() == pytest.approx((-2.0, 3.0)) and ax.get_ylim() == pytest.approx((-2.0, 2.0))
