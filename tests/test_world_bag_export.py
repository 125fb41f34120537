"""Bags that play: ROS 1 files for *.bag names, ROS 2 folders otherwise, QoS, stamps, covariances, re-import."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import yaml
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore

from filter_zoo.reports.cli import main
from filter_zoo.world import Recording, simulate
from filter_zoo.world.logs import read_bag, recording_from_log
from filter_zoo.world.logs.bag_export import DEFAULT_START_NS, odometry_covariances, parse_start_time
from filter_zoo.world.logs.convert import log_from_recording

TOPICS = {"/scan", "/odom", "/tf", "/tf_static", "/ground_truth"}
#: What ``ros2 bag info`` needs of a version-8 metadata.yaml (rosbag2's MetadataIo), by key.
REQUIRED = (
    "version",
    "storage_identifier",
    "duration",
    "starting_time",
    "message_count",
    "topics_with_message_count",
    "relative_file_paths",
    "compression_format",
    "compression_mode",
    "files",
    "custom_data",
    "ros_distro",
)


@pytest.fixture(scope="module")
def recording_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("export") / "sim.npz"
    simulate(duration=4.0, seed=7, ray_caster="analytic").save(path)
    return path


def _export(recording_file, out: Path, *extra: str) -> None:
    assert main(["export", str(recording_file), "--out", str(out), *extra]) == 0


def _same_recording(path: Path, original: Recording) -> None:
    imported = recording_from_log(read_bag(path, truth_topic="/ground_truth"), original.arena)
    np.testing.assert_allclose(imported.times, original.times, atol=1e-12)
    np.testing.assert_allclose(imported.odometry, original.odometry, atol=1e-9)
    np.testing.assert_allclose(imported.poses, original.poses, atol=1e-12)
    order = np.argsort(original.rangefinder.angles)
    expected = original.ranges[:, order]
    assert np.array_equal(np.isinf(imported.ranges), np.isinf(expected))
    np.testing.assert_allclose(imported.ranges[np.isfinite(expected)], expected[np.isfinite(expected)], rtol=1e-7)


def test_a_bag_name_gives_a_ros1_file_with_tf_static_latched(recording_file, tmp_path):
    bag = tmp_path / "robot.bag"
    _export(recording_file, bag)
    assert bag.is_file()
    with AnyReader([bag], default_typestore=get_typestore(Stores.ROS1_NOETIC)) as reader:
        assert not reader.is2
        connections = {connection.topic: connection for connection in reader.connections}
        assert set(connections) == TOPICS
        assert connections["/tf_static"].ext.latching == 1 and connections["/scan"].ext.latching == 0
        # The standard tf2_msgs/TFMessage, so ROS 1's tf reads it.
        assert connections["/tf_static"].digest == "94810edda583a504dfda3829e70d7eec"
        (_, _, raw), *_ = reader.messages(connections=[connections["/tf_static"]])
        transform = reader.deserialize(raw, "tf2_msgs/msg/TFMessage").transforms[0]
        assert (transform.header.frame_id, transform.child_frame_id) == ("base_link", "laser")
    _same_recording(bag, Recording.load(recording_file))


def _metadata(folder: Path) -> dict:
    return yaml.safe_load((folder / "metadata.yaml").read_text())["rosbag2_bagfile_information"]


@pytest.mark.parametrize("storage", ["mcap", "sqlite3"])
def test_another_name_gives_a_ros2_folder_whose_tf_static_is_transient_local(recording_file, tmp_path, storage):
    folder = tmp_path / "robot"
    _export(recording_file, folder, *(["--storage", storage] if storage == "sqlite3" else []))
    metadata = _metadata(folder)
    assert all(key in metadata for key in REQUIRED)
    assert metadata["version"] == 8 and metadata["storage_identifier"] == storage
    assert metadata["ros_distro"] == "humble"
    topics = {
        entry["topic_metadata"]["name"]: entry["topic_metadata"] for entry in metadata["topics_with_message_count"]
    }
    assert set(topics) == TOPICS
    # Version 8: each topic's offered profiles are one YAML string of a list, with rmw's integer enums.
    (static,) = yaml.safe_load(topics["/tf_static"]["offered_qos_profiles"])
    assert (static["reliability"], static["durability"], static["history"], static["depth"]) == (1, 1, 1, 1)
    (scan,) = yaml.safe_load(topics["/scan"]["offered_qos_profiles"])
    assert (scan["reliability"], scan["durability"]) == (1, 2)
    assert static["deadline"] == {"sec": 9223372036, "nsec": 854775807}
    with AnyReader([folder]) as reader:
        assert reader.is2 and {connection.topic for connection in reader.connections} == TOPICS
    _same_recording(folder, Recording.load(recording_file))


def test_the_mcap_bag_reads_in_the_mcap_tools(recording_file, tmp_path):
    mcap_reader = pytest.importorskip("mcap_ros2.reader")
    folder = tmp_path / "robot"
    _export(recording_file, folder)
    (mcap_file,) = folder.glob("*.mcap")
    counts: dict[str, int] = {}
    first_scan = None
    for message in mcap_reader.read_ros2_messages(str(mcap_file)):
        counts[message.channel.topic] = counts.get(message.channel.topic, 0) + 1
        if message.channel.topic == "/scan" and first_scan is None:
            first_scan = message.ros_msg
    original = Recording.load(recording_file)
    assert counts == {"/tf_static": 1, "/scan": 41, "/odom": 41, "/tf": 41, "/ground_truth": 41}
    assert first_scan.header.stamp.sec * 10**9 + first_scan.header.stamp.nanosec == DEFAULT_START_NS
    assert len(first_scan.ranges) == original.rangefinder.beam_count


def test_stamps_start_at_the_chosen_time_or_the_logs_own_clock(recording_file, tmp_path):
    folder = tmp_path / "later"
    _export(recording_file, folder, "--start-time", "2024-05-01T12:00:00Z")
    start = parse_start_time("2024-05-01T12:00:00Z")
    assert _metadata(folder)["starting_time"]["nanoseconds_since_epoch"] == start == 1714564800 * 10**9
    # A log exported again keeps its clock: imported with time_origin, it stamps from there.
    imported = recording_from_log(read_bag(folder, truth_topic="/ground_truth"), Recording.load(recording_file).arena)
    again = tmp_path / "again.npz"
    imported.save(again)
    _export(again, tmp_path / "again")
    assert _metadata(tmp_path / "again")["starting_time"]["nanoseconds_since_epoch"] == pytest.approx(start, abs=1e3)


def test_parse_start_time_reads_seconds_and_iso_8601():
    assert parse_start_time("1700000000.5") == 1_700_000_000_500_000_000
    assert parse_start_time("2025-01-01T00:00:00") == DEFAULT_START_NS  # no zone: UTC
    assert parse_start_time("2025-01-01T01:00:00+01:00") == DEFAULT_START_NS
    for bad in ("yesterday", "-5", "nan", "1960-01-01T00:00:00Z"):
        with pytest.raises(ValueError, match="start time"):
            parse_start_time(bad)


def test_odometry_covariances_come_from_the_recordings_noise_model(recording_file, tmp_path):
    original = Recording.load(recording_file)
    folder = tmp_path / "cov"
    _export(recording_file, folder)
    with AnyReader([folder]) as reader:
        (connection,) = [c for c in reader.connections if c.topic == "/odom"]
        messages = [reader.deserialize(raw, connection.msgtype) for _, _, raw in reader.messages([connection])]
    u, w = original.odometry[0]
    noise = original.odometry_noise
    twist = messages[0].twist.covariance.reshape(6, 6)
    assert twist[0, 0] == pytest.approx((noise.speed_fraction * abs(u) + noise.speed_floor) ** 2, rel=1e-12)
    assert twist[5, 5] == pytest.approx((noise.turn_fraction * abs(w) + noise.turn_floor) ** 2, rel=1e-12)
    assert np.count_nonzero(twist) == 2
    poses = np.array([message.pose.covariance.reshape(6, 6)[np.ix_([0, 1, 5], [0, 1, 5])] for message in messages])
    streams, velocities = log_from_recording(original)
    expected, _ = odometry_covariances(streams, velocities, noise)
    np.testing.assert_allclose(poses, expected, rtol=1e-12, atol=1e-18)
    assert np.all(poses[0] == 0) and poses[-1, 0, 0] > 0 and np.all(np.diff(poses[:, 2, 2]) > 0)
    # By hand for the first step: P1 = G M G^T, heading variance = (dt std_w)^2.
    dt = float(np.diff(original.times)[0])
    assert poses[1, 2, 2] == pytest.approx((dt * (noise.turn_fraction * abs(w) + noise.turn_floor)) ** 2, rel=1e-9)
    assert math.isclose(messages[0].header.stamp.sec * 10**9 + messages[0].header.stamp.nanosec, DEFAULT_START_NS)


@pytest.mark.parametrize(
    ("name", "extra", "message"),
    [
        ("x.bag", ["--storage", "mcap"], "read as a ROS 1 bag file"),
        ("x", ["--storage", "ros1"], "must end in .bag"),
        ("x", ["--start-time", "soon"], "start time must be"),
    ],
)
def test_a_storage_that_does_not_fit_the_name_is_one_line_and_writes_nothing(
    recording_file, tmp_path, capsys, name, extra, message
):
    out = tmp_path / name
    assert main(["export", str(recording_file), "--out", str(out), *extra]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1
    assert not out.exists() and not list(tmp_path.glob(f".{name}.*"))
