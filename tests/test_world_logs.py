"""Logs: ROS 1 / ROS 2 bags and CSV in and out, time sync, and the errors a damaged log gives."""

from __future__ import annotations

import numpy as np
import pytest

from filter_zoo.estimators import GaussianPrior, Model, make
from filter_zoo.world import Recording, simulate
from filter_zoo.world.kinematics import unicycle_inputs, unicycle_step, wrap_angle
from filter_zoo.world.logs import (
    LogError,
    LogStreams,
    PoseStream,
    ScanStream,
    read_bag,
    read_csv_log,
    recording_from_log,
    write_bag,
    write_csv_log,
)
from filter_zoo.world.logs.convert import interpolate_poses, log_from_recording

EPOCH = 1.7e9  # a realistic absolute clock: float seconds at this size resolve only ~0.24 us


@pytest.fixture(scope="module")
def recording():
    return simulate(duration=20.0, seed=4, ray_caster="analytic")


@pytest.fixture(scope="module")
def streams(recording):
    return log_from_recording(recording, time_origin=EPOCH)


def _replay(name: str, recording, **params) -> np.ndarray:
    model = Model(recording.arena, recording.rangefinder, recording.odometry_noise)
    estimator = make(name, model, **params)
    estimator.reset(GaussianPrior(recording.poses[0], np.diag([0.01, 0.01, 0.01])), np.random.default_rng(0))
    estimator.update(recording.ranges[0])
    means = []
    for k, dt in enumerate(np.diff(recording.times)):
        estimator.predict(*recording.odometry[k], dt)
        estimator.update(recording.ranges[k + 1])
        means.append(estimator.estimate().mean)
    return np.array(means)


def test_unicycle_inputs_invert_the_exact_arc():
    rng = np.random.default_rng(11)
    commands = np.column_stack([rng.uniform(-1, 1, 40), rng.uniform(-3, 3, 40)])
    dts = rng.uniform(0.02, 0.3, 40)
    poses = [np.array([0.4, -1.0, 3.0])]
    for (u, w), dt in zip(commands, dts):
        poses.append(unicycle_step(poses[-1], u, w, dt))
    recovered, lateral = unicycle_inputs(np.array(poses), dts)
    np.testing.assert_allclose(recovered, commands, atol=1e-12)
    np.testing.assert_allclose(lateral, 0.0, atol=1e-12)


@pytest.mark.parametrize("storage", ["mcap", "sqlite3", "ros1"])
def test_a_bag_round_trip_gives_back_the_recording(recording, streams, storage, tmp_path):
    log, velocities = streams
    path = write_bag(
        log, tmp_path / ("run.bag" if storage == "ros1" else "run"), storage=storage, velocities=velocities
    )
    imported = recording_from_log(read_bag(path, truth_topic="/ground_truth"), recording.arena)
    assert imported.steps == recording.steps and imported.extra["has_truth"]
    assert imported.extra["time_origin"] == pytest.approx(EPOCH, abs=1e-6)
    # Stamps travel as integer nanoseconds, poses and odometry as float64: exact up to rounding.
    np.testing.assert_allclose(imported.times, recording.times, atol=1e-12)
    np.testing.assert_allclose(imported.odometry, recording.odometry, atol=1e-9)
    np.testing.assert_allclose(imported.poses, recording.poses, atol=1e-12)
    # LaserScan sorts beams by angle and stores ranges and angles as float32 (7 significant digits).
    order = np.argsort(recording.rangefinder.angles)
    np.testing.assert_allclose(imported.rangefinder.angles, recording.rangefinder.angles[order], atol=1e-7)
    expected = recording.ranges[:, order]
    assert np.array_equal(np.isinf(imported.ranges), np.isinf(expected))
    finite = np.isfinite(expected)
    np.testing.assert_allclose(imported.ranges[finite], expected[finite], rtol=1e-7)


def test_imported_bags_give_the_same_estimates(recording, streams, tmp_path):
    """Deterministic filters agree to 1e-6 m: the only change is float32 rounding of ranges and angles
    (relative 6e-8, i.e. ~2e-7 m at 3.5 m) and the beams' order. A particle filter's resampling decisions
    flip on such differences, so for it the test asks for the same accuracy, not the same particles."""
    log, velocities = streams
    path = write_bag(log, tmp_path / "run.bag", velocities=velocities)
    imported = recording_from_log(read_bag(path, truth_topic="/ground_truth"), recording.arena)
    for name in ("ekf", "ukf"):
        original, replayed = _replay(name, recording), _replay(name, imported)
        difference = original - replayed
        difference[:, 2] = wrap_angle(difference[:, 2])
        assert np.abs(difference).max() < 1e-6, name
    truth = recording.poses[1:, :2]
    original = np.sqrt(np.mean(np.sum((_replay("pf", recording, particle_count=500)[:, :2] - truth) ** 2, axis=1)))
    replayed = np.sqrt(np.mean(np.sum((_replay("pf", imported, particle_count=500)[:, :2] - truth) ** 2, axis=1)))
    assert replayed < 0.05 and abs(replayed - original) < 0.5 * original


def test_a_bag_without_ground_truth_imports_with_nan_poses(recording, streams, tmp_path):
    log, velocities = streams
    blind = LogStreams(log.scans, log.odometry, None, log.laser_offset, log.source, log.time_origin)
    path = write_bag(blind, tmp_path / "blind.bag", velocities=velocities)
    imported = recording_from_log(read_bag(path), recording.arena)
    assert not imported.has_truth and np.all(np.isnan(imported.poses))
    imported.save(tmp_path / "blind.npz")
    assert Recording.load(tmp_path / "blind.npz").equals(imported)
    np.testing.assert_allclose(imported.odometry, recording.odometry, atol=1e-9)
    with pytest.raises(LogError, match="no ground truth topic '/ground_truth'"):
        read_bag(path, truth_topic="/ground_truth")


def test_odometry_at_another_rate_with_jitter_is_interpolated_at_scan_stamps(recording):
    """50 Hz odometry with +-2 ms jitter against 10 Hz scans: the recovered inputs match the recording's."""
    rng = np.random.default_rng(5)
    dense = np.sort(np.arange(0.0, recording.times[-1] + 1e-9, 0.02) + rng.uniform(-0.002, 0.002, 1001))
    dense = np.clip(dense, 0.0, recording.times[-1])
    dense[0], dense[-1] = 0.0, recording.times[-1]
    # The true odometry path is the piecewise-arc integration of the recording's (u, w): sample it densely.
    step = np.searchsorted(recording.times, dense, side="right") - 1
    step = np.minimum(step, recording.steps - 1)
    log, _ = log_from_recording(recording)
    start = log.odometry.poses[step]
    poses = np.array(
        [
            unicycle_step(start[i], *recording.odometry[step[i]], dense[i] - recording.times[step[i]])
            for i in range(len(dense))
        ]
    )
    jittered = LogStreams(log.scans, PoseStream(dense, poses), log.truth, log.laser_offset, "jitter")
    imported = recording_from_log(jittered, recording.arena)
    # Inside one command the heading is linear in time and interpolation is exact up to the chord of the arc.
    # At a scan stamp the command changes, and interpolating across an odometry period h that straddles the
    # change misplaces the pose by at most |jump| h / 4 (h / 4 = max of a b / (a + b) over a + b = h), where
    # the jump is that of w (heading) or of the velocity vector (position). Each step has two ends.
    period = np.diff(dense).max()
    commands = np.vstack([recording.odometry[:1], recording.odometry, recording.odometry[-1:]])
    jump = np.abs(np.diff(commands, axis=0))
    dt = np.diff(recording.times)
    heading_bound = (jump[:-1, 1] + jump[1:, 1]) * period / 4 / dt
    speed_bound = (jump[:-1, 0] + jump[1:, 0]) * period / 4 / dt + np.abs(recording.odometry[:, 0]) * heading_bound
    assert np.all(np.abs(imported.odometry[:, 1] - recording.odometry[:, 1]) <= heading_bound + 1e-9)
    assert np.all(np.abs(imported.odometry[:, 0] - recording.odometry[:, 0]) <= speed_bound + 1e-6)
    # and the bound is not vacuous: most steps are recovered to a millimetre per second
    assert np.median(np.abs(imported.odometry - recording.odometry)) < 1e-3


def test_interpolation_follows_the_heading_across_the_wrap():
    stream = PoseStream(np.array([0.0, 1.0]), np.array([[0.0, 0.0, np.pi - 0.1], [1.0, 0.0, -np.pi + 0.1]]))
    middle = interpolate_poses(stream, np.array([0.5]))[0]
    assert middle[0] == pytest.approx(0.5) and abs(wrap_angle(middle[2] - np.pi)) < 1e-12


def test_ranges_outside_the_sensor_interval_become_no_return(recording):
    ranges = np.array([[0.05, 1.0, 3.5, np.nan, np.inf], [0.5, 4.0, 2.0, 1.0, 1.0]])
    scans = ScanStream(np.array([0.0, 0.1]), ranges, -1.0, 0.5, 0.12, 3.5)
    odometry = PoseStream(np.array([0.0, 0.1]), np.zeros((2, 3)))
    imported = recording_from_log(LogStreams(scans, odometry, None, np.zeros(3), "x"), recording.arena)
    expected = np.array([[np.inf, 1.0, np.inf, np.inf, np.inf], [0.5, np.inf, 2.0, 1.0, 1.0]])
    np.testing.assert_array_equal(imported.ranges, expected)
    np.testing.assert_allclose(imported.rangefinder.angles, [-1.0, -0.5, 0.0, 0.5, 1.0])


def test_the_laser_yaw_offset_turns_the_beams(recording):
    scans = ScanStream(np.array([0.0, 0.1]), np.ones((2, 3)), -0.5, 0.5, 0.0, 3.5)
    odometry = PoseStream(np.array([0.0, 0.1]), np.zeros((2, 3)))
    imported = recording_from_log(LogStreams(scans, odometry, None, np.array([0.0, 0.0, np.pi]), "x"), recording.arena)
    np.testing.assert_allclose(imported.rangefinder.angles, wrap_angle(np.array([-0.5, 0.0, 0.5]) + np.pi))


def test_tf_static_gives_the_laser_offset(recording, streams, tmp_path):
    log, velocities = streams
    mounted = LogStreams(log.scans, log.odometry, log.truth, np.array([0.1, 0.0, 0.2]), log.source, log.time_origin)
    path = write_bag(mounted, tmp_path / "mounted.bag", velocities=velocities)
    np.testing.assert_allclose(read_bag(path).laser_offset, [0.1, 0.0, 0.2], atol=1e-12)
    np.testing.assert_allclose(read_bag(path, laser_offset=(0.0, 0.0, 0.0)).laser_offset, 0.0)


def test_csv_round_trip(recording, streams, tmp_path):
    log, _ = streams
    folder = write_csv_log(log, tmp_path / "csv")
    back = read_csv_log(folder / "scans.csv", folder / "odometry.csv", folder / "truth.csv")
    np.testing.assert_array_equal(back.scans.ranges, log.scans.ranges)
    np.testing.assert_array_equal(back.odometry.poses, log.odometry.poses)
    np.testing.assert_array_equal(back.truth.poses, log.truth.poses)


def _damaged(log: LogStreams, **changes) -> LogStreams:
    fields = {"scans": log.scans, "odometry": log.odometry, "truth": log.truth}
    fields.update(changes)
    return LogStreams(
        fields["scans"], fields["odometry"], fields["truth"], log.laser_offset, log.source, log.time_origin
    )


def test_a_missing_topic_is_named(streams, tmp_path):
    log, velocities = streams
    path = write_bag(log, tmp_path / "run.bag", velocities=velocities)
    with pytest.raises(LogError, match=r"no scan topic '/laser' \(topics in the bag: .*/scan"):
        read_bag(path, scan_topic="/laser")


def test_non_monotonic_stamps_are_reordered_and_counted_or_refused_under_strict(streams, tmp_path):
    log, _ = streams
    stamps = log.odometry.stamps.copy()
    stamps[10], stamps[11] = stamps[11], stamps[10]
    folder = write_csv_log(_damaged(log, odometry=PoseStream(stamps, log.odometry.poses)), tmp_path / "csv")
    read = read_csv_log(folder / "scans.csv", folder / "odometry.csv")
    assert read.repairs.counts == {"odometry re-ordered": 1}
    assert read.repairs.first == {"odometry re-ordered": "odometry row 12"}
    np.testing.assert_array_equal(read.odometry.stamps, log.odometry.stamps - log.odometry.stamps[0])
    np.testing.assert_array_equal(read.odometry.poses[[10, 11]], log.odometry.poses[[11, 10]])
    with pytest.raises(LogError, match=r"odometry row 12: re-ordered .*--strict refuses"):
        read_csv_log(folder / "scans.csv", folder / "odometry.csv", strict=True)


def test_a_beam_count_change_mid_log_is_refused(recording, tmp_path):
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_HUMBLE)
    types = store.types
    path = tmp_path / "changing.bag"
    with Writer(path, version=8, storage_plugin=StoragePlugin.MCAP) as writer:
        connection = writer.add_connection("/scan", "sensor_msgs/msg/LaserScan", typestore=store)
        writer.add_connection("/odom", "nav_msgs/msg/Odometry", typestore=store)
        for index, beams in enumerate((5, 5, 4)):
            scan = types["sensor_msgs/msg/LaserScan"](
                header=types["std_msgs/msg/Header"](
                    stamp=types["builtin_interfaces/msg/Time"](sec=index, nanosec=0), frame_id="laser"
                ),
                angle_min=-1.0,
                angle_max=1.0,
                angle_increment=0.5,
                time_increment=0.0,
                scan_time=0.0,
                range_min=0.1,
                range_max=3.5,
                ranges=np.ones(beams, dtype=np.float32),
                intensities=np.zeros(0, dtype=np.float32),
            )
            writer.write(connection, index * 10**9, store.serialize_cdr(scan, "sensor_msgs/msg/LaserScan"))
    with pytest.raises(LogError, match="scan 2 has 4 beams where the first had 5"):
        read_bag(path)


def test_an_empty_bag_is_refused(tmp_path):
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_HUMBLE)
    path = tmp_path / "empty.bag"
    with Writer(path, version=8, storage_plugin=StoragePlugin.MCAP) as writer:
        writer.add_connection("/scan", "sensor_msgs/msg/LaserScan", typestore=store)
        writer.add_connection("/odom", "nav_msgs/msg/Odometry", typestore=store)
    with pytest.raises(LogError, match="the scan topic '/scan' holds no messages"):
        read_bag(path)


def test_garbage_and_missing_files_are_named(tmp_path):
    garbage = tmp_path / "garbage.bag"
    garbage.write_bytes(b"not a bag at all")
    with pytest.raises(LogError, match=r"garbage.bag: not a readable ROS bag"):
        read_bag(garbage)
    with pytest.raises(LogError, match=r"nothing.bag: no such bag"):
        read_bag(tmp_path / "nothing.bag")


def test_writing_over_an_existing_bag_is_refused_and_leaves_no_staging_folder(streams, tmp_path):
    log, velocities = streams
    path = write_bag(log, tmp_path / "run.bag", velocities=velocities)
    with pytest.raises(LogError, match="exists already"):
        write_bag(log, path)
    assert sorted(entry.name for entry in tmp_path.iterdir()) == ["run.bag"]
