"""Bring your amcl configuration: nav2 and ROS 1 parameter files, launch files, both spellings, refusals."""

from __future__ import annotations

import math
import textwrap
import warnings

import numpy as np
import pytest

from filter_zoo.comparisons.sweeps.trials import EstimatorConfig
from filter_zoo.estimators import GaussianPrior, Model, make, validate
from filter_zoo.estimators.parameters import ParameterWarning
from filter_zoo.estimators.particle.amcl import AdaptiveMonteCarloLocalization
from filter_zoo.estimators.particle.amcl_params import NOT_APPLYING, ROS1_DEFAULTS, read_ros_parameters
from filter_zoo.reports.cli import main

#: nav2_bringup's params/nav2_params.yaml amcl block (jazzy), ROS's defaults, with a neighbouring node.
NAV2_PARAMS = """\
bt_navigator:
  ros__parameters:
    global_frame: map
amcl:
  ros__parameters:
    alpha1: 0.2
    alpha2: 0.2
    alpha3: 0.2
    alpha4: 0.2
    alpha5: 0.2
    base_frame_id: "base_footprint"
    beam_skip_distance: 0.5
    beam_skip_error_threshold: 0.9
    beam_skip_threshold: 0.3
    do_beamskip: false
    global_frame_id: "map"
    lambda_short: 0.1
    laser_likelihood_max_dist: 2.0
    laser_max_range: 100.0
    laser_min_range: -1.0
    laser_model_type: "likelihood_field"
    max_beams: 60
    max_particles: 2000
    min_particles: 500
    odom_frame_id: "odom"
    pf_err: 0.05
    pf_z: 0.99
    recovery_alpha_fast: 0.0
    recovery_alpha_slow: 0.0
    resample_interval: 1
    robot_model_type: "nav2_amcl::DifferentialMotionModel"
    save_pose_rate: 0.5
    sigma_hit: 0.2
    tf_broadcast: true
    transform_tolerance: 1.0
    update_min_a: 0.2
    update_min_d: 0.25
    z_hit: 0.5
    z_max: 0.05
    z_rand: 0.5
    z_short: 0.05
    scan_topic: scan
"""

#: ROS 1 amcl's examples/amcl_diff.launch (its example values, not the defaults).
ROS1_LAUNCH = """\
<launch>
<node pkg="amcl" type="amcl" name="amcl" output="screen">
  <param name="odom_model_type" value="diff"/>
  <param name="odom_alpha5" value="0.1"/>
  <param name="gui_publish_rate" value="10.0"/>
  <param name="laser_max_beams" value="30"/>
  <param name="min_particles" value="500"/>
  <param name="max_particles" value="5000"/>
  <param name="kld_err" value="0.05"/>
  <param name="kld_z" value="0.99"/>
  <param name="odom_alpha1" value="0.2"/>
  <param name="odom_alpha2" value="0.2"/>
  <!-- translation std dev, m -->
  <param name="odom_alpha3" value="0.8"/>
  <param name="odom_alpha4" value="0.2"/>
  <param name="laser_z_hit" value="0.5"/>
  <param name="laser_z_short" value="0.05"/>
  <param name="laser_z_max" value="0.05"/>
  <param name="laser_z_rand" value="0.5"/>
  <param name="laser_sigma_hit" value="0.2"/>
  <param name="laser_lambda_short" value="0.1"/>
  <param name="laser_model_type" value="likelihood_field"/>
  <param name="laser_likelihood_max_dist" value="2.0"/>
  <param name="update_min_d" value="0.2"/>
  <param name="update_min_a" value="0.5"/>
  <param name="odom_frame_id" value="odom"/>
  <param name="resample_interval" value="1"/>
  <param name="transform_tolerance" value="0.1"/>
  <param name="recovery_alpha_slow" value="0.0"/>
  <param name="recovery_alpha_fast" value="0.0"/>
</node>
</launch>
"""


def _write(tmp_path, name: str, text: str):
    path = tmp_path / name
    path.write_text(textwrap.dedent(text))
    return path


def _loaded(params) -> tuple[dict, list[str]]:
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", ParameterWarning)
        estimator = make("amcl", Model(), params=str(params))
    return estimator.get_params(), [str(w.message) for w in caught if issubclass(w.category, ParameterWarning)]


def test_a_nav2_params_file_gives_ros_values_under_canonical_names(tmp_path):
    got, warned = _loaded(_write(tmp_path, "nav2_params.yaml", NAV2_PARAMS))
    defaults = AdaptiveMonteCarloLocalization(Model()).get_params()
    # nav2's defaults are the estimator's: every value the same, apart from nav2's zero initial covariance.
    assert {k: v for k, v in got.items() if not k.startswith("initial_cov")} == {
        k: v for k, v in defaults.items() if not k.startswith("initial_cov")
    }
    assert got["kld_err"] == 0.05 and got["kld_z"] == 0.99 and got["laser_max_beams"] == 60
    assert got["odom_model_type"] == "diff-corrected" and got["laser_z_rand"] == 0.5
    assert got["recovery_alpha_slow"] == 0.0 and isinstance(got["recovery_alpha_slow"], float)
    assert (got["initial_cov_xx"], got["initial_cov_yy"], got["initial_cov_aa"]) == (0.0, 0.0, 0.0)
    assert "pf_err" not in got and "max_beams" not in got and "alpha1" not in got
    (line,) = warned
    for key in ("base_frame_id", "global_frame_id", "odom_frame_id", "scan_topic", "tf_broadcast", "save_pose_rate"):
        assert key in line
    assert "\n" not in line


def test_a_ros1_yaml_file_takes_ros1_defaults_for_what_it_leaves_out(tmp_path):
    path = _write(tmp_path, "amcl.yaml", "kld_err: 0.02\nlaser_max_beams: 40\nodom_frame_id: odom\n")
    got, warned = _loaded(path)
    assert got["kld_err"] == 0.02 and got["laser_max_beams"] == 40
    for name in ("min_particles", "max_particles", "resample_interval", "odom_model_type", "laser_z_hit"):
        assert got[name] == ROS1_DEFAULTS[name]
    assert got["update_min_a"] == pytest.approx(math.pi / 6)
    assert (got["recovery_alpha_slow"], got["recovery_alpha_fast"]) == (0.001, 0.1)  # the node code's
    assert len(warned) == 1 and "odom_frame_id" in warned[0]
    nested = _write(tmp_path, "nested.yaml", "amcl:\n  kld_err: 0.02\n")
    assert _loaded(nested)[0]["kld_err"] == 0.02 and _loaded(nested)[0]["resample_interval"] == 2


def test_a_ros1_launch_file_is_read_as_roslaunch_types_its_values(tmp_path):
    got, warned = _loaded(_write(tmp_path, "amcl_diff.launch", ROS1_LAUNCH))
    assert got["odom_model_type"] == "diff" and got["odom_alpha3"] == 0.8 and got["odom_alpha5"] == 0.1
    assert got["laser_max_beams"] == 30 and isinstance(got["laser_max_beams"], int)
    assert got["kld_err"] == 0.05 and got["min_particles"] == 500 and got["update_min_a"] == 0.5
    assert got["laser_max_range"] == -1.0  # not in the file: ROS 1's default
    assert "gui_publish_rate" in warned[0] and "transform_tolerance" in warned[0]


def test_nav2_plugin_names_and_initial_pose(tmp_path):
    path = _write(
        tmp_path,
        "omni.yaml",
        """\
        amcl:
          ros__parameters:
            robot_model_type: "nav2_amcl::OmniMotionModel"
            set_initial_pose: true
            initial_pose: {x: 1.0, y: -2.0, z: 0.0, yaw: 0.5}
        """,
    )
    got, warned = _loaded(path)
    assert got["odom_model_type"] == "omni-corrected"
    assert (got["initial_pose_x"], got["initial_pose_y"], got["initial_pose_a"]) == (1.0, -2.0, 0.5)
    assert "initial_pose.z" in warned[0]
    # nav2's set_initial_pose: every particle on the pose (zero covariance), whatever prior reset is given.
    with pytest.warns(ParameterWarning, match="initial_pose.z"):
        estimator = make("amcl", Model(), params=str(path))
    estimator.reset(GaussianPrior(np.zeros(3), np.eye(3)), np.random.default_rng(0))
    np.testing.assert_array_equal(estimator.particles.poses, np.tile([1.0, -2.0, 0.5], (2000, 1)))


def test_an_initial_pose_without_set_initial_pose_is_named_in_the_warning(tmp_path):
    _, warned = _loaded(_write(tmp_path, "start.yaml", "initial_pose_x: 1.5\ninitial_pose_y: 0.5\n"))
    assert "initial_pose_x" in warned[0] and "set_initial_pose" in warned[0]


def test_presets_stand_for_each_ros_defaults():
    assert make("amcl", Model(), params="ros1").get_params()["max_particles"] == 5000
    assert make("amcl", Model(), params="nav2").get_params()["max_particles"] == 2000


def test_both_spellings_work_and_resolve_to_the_canonical_name():
    estimator = make("amcl", Model(), pf_z=0.5, max_beams=30, alpha3=0.1, z_hit=0.9)
    params = estimator.get_params()
    assert (params["kld_z"], params["laser_max_beams"], params["odom_alpha3"], params["laser_z_hit"]) == (
        0.5,
        30,
        0.1,
        0.9,
    )
    assert validate("amcl", {"pf_err": 0.1})["kld_err"] == 0.1
    assert AdaptiveMonteCarloLocalization.validate_params({"robot_model_type": "differential"})["odom_model_type"] == (
        "diff-corrected"
    )
    config = EstimatorConfig.parse("amcl:pf_err=0.1")
    assert config.params == {"kld_err": 0.1} and config.label == "amcl[kld_err=0.1]"
    assert EstimatorConfig.parse("amcl:kld_err=0.1").spec == config.spec
    with pytest.raises(ValueError, match="'pf_z' and 'kld_z' are the same parameter"):
        make("amcl", Model(), pf_z=0.5, kld_z=0.6)


def test_a_params_file_spec_is_stored_expanded_and_labelled_by_what_differs(tmp_path):
    path = _write(tmp_path, "nav2_params.yaml", NAV2_PARAMS)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ParameterWarning)
        config = EstimatorConfig.parse(f"amcl:params={path}:max_particles=800")
    assert "params" not in config.params and config.params["max_particles"] == 800
    assert config.params["initial_cov_xx"] == 0.0  # nav2's set_initial_pose covariance
    assert config.label == "amcl[max_particles=800,params=nav2_params.yaml]"
    assert "kld_err=0.05" in config.spec and "params" not in config.spec
    assert EstimatorConfig.parse("amcl:params=ros1").label == "amcl[params=ros1]"


def test_unknown_keys_are_refused_in_one_line_naming_them_all(tmp_path):
    path = _write(tmp_path, "typo.yaml", "amcl:\n  ros__parameters:\n    z_hitt: 0.5\n    foo: 1\n    pf_err: 0.1\n")
    with pytest.raises(ValueError, match=r"typo.yaml: amcl has no parameter foo, z_hitt;"):
        make("amcl", Model(), params=str(path))


@pytest.mark.parametrize(
    ("name", "text", "message"),
    [
        ("missing.yaml", None, "no such parameter file"),
        ("bad.yaml", "amcl: [1, 2\n", "not valid YAML"),
        ("alias.yaml", "a: &x {kld_err: 0.1}\namcl: *x\n", "aliases .* are not allowed in an amcl parameter file"),
        ("other.yaml", "controller_server:\n  ros__parameters: {}\n", "no amcl node"),
        (
            "sub.launch",
            '<launch><node pkg="amcl" type="amcl"><param name="kld_z" value="$(arg z)"/></node></launch>',
            "launch substitution",
        ),
        (
            "file.launch",
            '<launch><node pkg="amcl" type="amcl"><rosparam file="a.yaml"/></node></launch>',
            "rosparam file",
        ),
        ("dtd.launch", '<!DOCTYPE x [<!ENTITY a "b">]><launch/>', "DTD"),
    ],
)
def test_unreadable_parameter_files_are_one_line(tmp_path, name, text, message):
    path = tmp_path / name
    if text is not None:
        path.write_text(text)
    with pytest.raises(ValueError, match=message) as raised:
        read_ros_parameters(path) if name != "other.yaml" else make("amcl", Model(), params=str(path))
    assert "\n" not in str(raised.value)


def test_every_not_applying_key_has_a_reason():
    assert all(reason.strip() for reason in NOT_APPLYING.values())


def test_the_command_line_runs_a_nav2_file_and_warns_in_one_line(tmp_path, capsys):
    path = _write(tmp_path, "nav2_params.yaml", NAV2_PARAMS)
    args = ["run", "tracking", "--estimators", f"amcl:params={path}", "--runs", "1", "--duration", "1"]
    assert main([*args, "--workers", "1", "--out", str(tmp_path / "results")]) == 0
    err = capsys.readouterr().err
    warnings_printed = [line for line in err.splitlines() if "warning" in line]
    assert len(warnings_printed) == 1 and "base_frame_id" in warnings_printed[0]
    bad = _write(tmp_path, "bad.yaml", "amcl:\n  ros__parameters:\n    z_hitt: 0.5\n")
    assert main(["run", "tracking", "--estimators", f"amcl:params={bad}", "--out", str(tmp_path / "r2")]) == 2
    assert "amcl has no parameter z_hitt" in capsys.readouterr().err


def test_the_readmes_coming_from_ros_table_names_every_parameter_and_every_ignored_key():
    """Every canonical amcl parameter, every ROS spelling and every ignored ROS key is in the README's section."""
    from pathlib import Path

    from filter_zoo.estimators.particle.amcl_params import ALIASES

    readme = (Path(__file__).parents[1] / "README.md").read_text()
    section = readme.split("## Coming from ROS", 1)[1].split("\n## ", 1)[0]
    ranged = {f"odom_alpha{i}" for i in (2, 3, 4)} | {f"alpha{i}" for i in (2, 3, 4, 5)}  # written as ranges
    names = [*AdaptiveMonteCarloLocalization.parameter_names(), *ALIASES, *NOT_APPLYING]
    missing = [name for name in names if name not in ranged and f"`{name}`" not in section]
    assert not missing
