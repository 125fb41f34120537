"""Issue 26's log cases: every implausible log value refused in one line naming the file and the field."""

from __future__ import annotations

import numpy as np
import pytest

from filter_zoo.comparisons.scenarios import get_scenario
from filter_zoo.reports.cli import main
from filter_zoo.world import simulate
from filter_zoo.world.logs import LogError, read_bag, write_bag, write_csv_log
from filter_zoo.world.logs.convert import log_from_recording
from filter_zoo.world.maps import write_map_server
from filter_zoo.world.maps.grid import FREE, OCCUPIED, OccupancyGrid


def _bag(path, scans, odometry):
    """A ROS 2 bag: ``scans`` as (second, angle_min, angle_increment, beams), ``odometry`` as (second, x)."""
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_HUMBLE)
    types = store.types

    def header(second):
        return types["std_msgs/msg/Header"](
            stamp=types["builtin_interfaces/msg/Time"](sec=int(second), nanosec=int(round((second % 1) * 1e9))),
            frame_id="laser",
        )

    with Writer(path, version=8, storage_plugin=StoragePlugin.MCAP) as writer:
        scan = writer.add_connection("/scan", "sensor_msgs/msg/LaserScan", typestore=store)
        odom = writer.add_connection("/odom", "nav_msgs/msg/Odometry", typestore=store)
        messages = []
        for second, angle_min, increment, beams in scans:
            message = types["sensor_msgs/msg/LaserScan"](
                header=header(second),
                angle_min=angle_min,
                angle_max=angle_min + increment * (beams - 1),
                angle_increment=increment,
                time_increment=0.0,
                scan_time=0.0,
                range_min=0.1,
                range_max=3.5,
                ranges=np.ones(beams, dtype=np.float32),
                intensities=np.zeros(0, dtype=np.float32),
            )
            messages.append((second, scan, store.serialize_cdr(message, "sensor_msgs/msg/LaserScan")))
        for second, x in odometry:
            pose = types["geometry_msgs/msg/Pose"](
                position=types["geometry_msgs/msg/Point"](x=float(x), y=0.0, z=0.0),
                orientation=types["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0),
            )
            twist = types["geometry_msgs/msg/Twist"](
                linear=types["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0),
                angular=types["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0),
            )
            message = types["nav_msgs/msg/Odometry"](
                header=header(second),
                child_frame_id="base_link",
                pose=types["geometry_msgs/msg/PoseWithCovariance"](pose=pose, covariance=np.zeros(36)),
                twist=types["geometry_msgs/msg/TwistWithCovariance"](twist=twist, covariance=np.zeros(36)),
            )
            messages.append((second, odom, store.serialize_cdr(message, "nav_msgs/msg/Odometry")))
        for second, connection, data in sorted(messages, key=lambda item: item[0]):
            writer.write(connection, int(second * 1e9), data)
    return path


SCANS = [(float(k), -1.0, 0.5, 5) for k in range(5)]
ODOMETRY = [(k * 0.5, 0.05 * k) for k in range(10)]


@pytest.mark.parametrize(
    "scans, odometry, message",
    [
        (SCANS[:2] + [(2.0, -1.0, 0.25, 5)], ODOMETRY, r"scan 2 has angle_increment 0.25 where the first had 0.5"),
        (
            [(float(k), 1e30, 0.5, 5) for k in range(3)],
            ODOMETRY,
            r"angle_min must be in \[-2 pi, 2 pi\] rad, got 1\.0\d*e\+30",
        ),
        (
            [(float(k), float("nan"), 0.5, 5) for k in range(3)],
            ODOMETRY,
            r"\.bag: scan 0: angle_min must be finite, got nan",
        ),
        (
            SCANS,
            [(k * 0.5, 2e31 * k) for k in range(10)],
            r"odometry message \d+: \d+ of 10 odometry poses imply a speed",
        ),
    ],
    ids=["increment-changes", "angle-min-1e30", "angle-min-nan", "odometry-2e31"],
)
def test_implausible_bags_are_refused_naming_the_bag_and_field(tmp_path, scans, odometry, message):
    path = _bag(tmp_path / "bad.bag", scans, odometry)
    with pytest.raises(LogError, match=message):
        read_bag(path)


def test_a_few_odometry_glitches_in_a_bag_are_repaired_and_counted(tmp_path):
    odometry = [(second, 1e32 if 3 <= index < 5 else x) for index, (second, x) in enumerate(ODOMETRY)]
    streams = read_bag(_bag(tmp_path / "glitch.bag", SCANS, odometry))
    assert streams.repairs.counts == {"odometry glitch": 2}
    np.testing.assert_allclose(streams.odometry.poses[:, 0], [x for _, x in ODOMETRY])


def _refused(argv, capsys) -> str:
    capsys.readouterr()
    assert main(argv) == 2
    captured = capsys.readouterr()
    assert captured.err.count("\n") == 1 and "Traceback" not in captured.err, captured.err
    return captured.err


@pytest.mark.parametrize(
    "offset, expected",
    [("nan,0,0", "must be finite, got [nan, 0.0, 0.0]"), ("1e308,0,0", "must be within 5 m of the base")],
)
def test_laser_offset_option_is_checked(tmp_path, capsys, offset, expected):
    path = _bag(tmp_path / "run.bag", SCANS, ODOMETRY)
    error = _refused(["import", str(path), "--laser-offset", offset, "--out", str(tmp_path / "r.npz")], capsys)
    assert "--laser-offset" in error and expected in error


@pytest.fixture
def csv_log(tmp_path):
    recording = simulate(duration=1.0, seed=1, ray_caster="analytic")
    return write_csv_log(log_from_recording(recording)[0], tmp_path / "csv")


def test_csv_nan_angle_min_names_the_file_and_field(csv_log, tmp_path, capsys):
    scans = csv_log / "scans.csv"
    lines = scans.read_text().splitlines()
    header = lines[0].split(",")
    for row in range(1, len(lines)):
        values = lines[row].split(",")
        values[header.index("angle_min")] = "nan"
        lines[row] = ",".join(values)
    scans.write_text("\n".join(lines) + "\n")
    error = _refused(["import", str(csv_log), "--out", str(tmp_path / "r.npz")], capsys)
    assert "scans.csv row 1: angle_min must be finite, got nan" in error


def test_a_header_only_scans_csv_is_one_line(csv_log, tmp_path, capsys):
    scans = csv_log / "scans.csv"
    scans.write_text(scans.read_text().splitlines()[0] + "\n")
    error = _refused(["import", str(csv_log), "--out", str(tmp_path / "r.npz")], capsys)
    assert "scans.csv: the scan CSV has a header but no rows" in error


def _room(tmp_path):
    cells = np.full((84, 84), OCCUPIED, dtype=np.int8)
    cells[2:-2, 2:-2] = FREE
    return write_map_server(OccupancyGrid(cells, 0.05, (-2.1, -2.1)), tmp_path / "room.yaml")


def test_log_laser_offset_is_applied_or_refused_and_a_map_beside_a_bag_is_read(tmp_path, capsys):
    recording = simulate(duration=2.0, seed=1, ray_caster="analytic")
    streams, velocities = log_from_recording(recording)
    write_bag(streams, tmp_path / "run.bag", velocities=velocities)
    _room(tmp_path)
    toml = tmp_path / "offset.toml"
    toml.write_text(
        'name = "offset"\n[log]\nfile = "run.bag"\nmap = "room.yaml"\nlaser_offset = [0.5, 0, 3]\n'
        "[prior]\npose = [0.0, 0.0, 0.0]\n"
    )
    scenario = get_scenario(toml)
    assert scenario.arena.shape == (84, 84)  # the map_server map beside the bag, not a scenario file
    turned = scenario.simulate(0).rangefinder.angles
    plain = recording.rangefinder.angles
    np.testing.assert_allclose(np.sort(np.mod(turned - 3.0, 2 * np.pi)), np.sort(np.mod(plain, 2 * np.pi)), atol=1e-9)
    toml.write_text('name = "offset"\n[log]\nfile = "run.bag"\nlaser_offset = "garbage"\n[prior]\npose = [0, 0, 0]\n')
    error = _refused(["run", str(toml), "--estimators", "ekf", "--runs", "1", "--out", str(tmp_path / "out")], capsys)
    assert "scenario.log.laser_offset must be three numbers (x, y, yaw), got 'garbage'" in error
