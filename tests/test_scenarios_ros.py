"""Scenario files in amcl's language: [motion] with amcl's odometry models, [prior] variances, laser_ names."""

from __future__ import annotations

import math

import pytest

from filter_zoo.comparisons.scenarios import PriorSpec
from filter_zoo.comparisons.scenarios.files import scenario_from_dict
from filter_zoo.estimators.models import OdometryMotionModel, UnicycleMotionModel
from filter_zoo.world.sensors.noise import OdometryNoise

OFFICE = {"name": "ros-office", "base": "office"}


def test_motion_table_gives_the_estimators_amcls_odometry_model():
    scenario = scenario_from_dict(
        {"name": "diff", "motion": {"model": "diff", "odom_alpha1": 0.1, "odom_alpha3": 0.3, "alpha4": 0.05}}
    )
    motion = scenario.model().motion_model
    assert motion == OdometryMotionModel(0.1, 0.2, 0.3, 0.05, 0.2, model_type="diff")
    omni = scenario_from_dict({"name": "omni", "motion": {"model": "omni-corrected", "odom_alpha5": 0.4}})
    assert omni.model().motion_model == OdometryMotionModel(alpha5=0.4, model_type="omni-corrected")
    # Without a [motion] table the estimators keep the unicycle with the assumed odometry noise.
    assert isinstance(scenario_from_dict({"name": "plain"}).model().motion_model, UnicycleMotionModel)
    # "odometry", the model a [motion] table without a model gives, is ROS 1's diff.
    assert scenario_from_dict({"name": "o", "motion": {"odom_alpha2": 0.1}}).motion.kind == "diff"
    assert scenario_from_dict({"name": "o", "motion": {"model": "odometry"}}).motion.kind == "diff"
    unicycle = scenario_from_dict({"name": "u", "motion": {"model": "unicycle", "speed_fraction": 0.3}})
    assert unicycle.model().motion_model == UnicycleMotionModel(OdometryNoise(speed_fraction=0.3))
    with pytest.raises(ValueError, match="both give the assumed odometry noise"):
        scenario_from_dict(
            {
                "name": "u",
                "motion": {"model": "unicycle", "turn_fraction": 0.3},
                "model": {"odometry": {"speed_floor": 0.1}},
            }
        )
    data = scenario.to_dict()
    assert data["motion"] == {"model": "diff", "odom_alpha1": 0.1, "odom_alpha3": 0.3, "odom_alpha4": 0.05}
    assert scenario_from_dict(data).to_dict() == data


@pytest.mark.parametrize(
    ("table", "message"),
    [
        ({"model": "tank"}, "scenario.motion.model must be one of"),
        ({"model": "diff", "odom_alpha5": 0.1}, "scenario.motion.odom_alpha5 is not a parameter of model 'diff'"),
        ({"model": "unicycle", "odom_alpha1": 0.1}, "not a parameter of model 'unicycle'"),
        ({"model": "diff", "odom_alpha1": -0.1}, "odom_alpha1 must be a finite number >= 0"),
        ({"model": "diff", "alpha1": 0.1, "odom_alpha1": 0.2}, "the same parameter"),
    ],
)
def test_bad_motion_tables_are_one_line_naming_the_key(table, message):
    with pytest.raises(ValueError, match=message):
        scenario_from_dict({"name": "bad", "motion": table})


def test_prior_takes_amcls_initial_variances_beside_std():
    spec = scenario_from_dict(
        {"name": "v", "prior": {"initial_cov_xx": 0.04, "initial_cov_yy": 0.09, "initial_cov_aa": 0.01}}
    ).prior_spec
    assert spec.std == pytest.approx((0.2, 0.3, 0.1))
    assert spec == PriorSpec(std=(math.sqrt(0.04), math.sqrt(0.09), math.sqrt(0.01)))
    # One given, the others amcl's defaults: 0.25 m^2 and (pi/12)^2 rad^2.
    partial = PriorSpec(initial_cov_xx=0.01)
    assert partial.std == pytest.approx((0.1, 0.5, math.pi / 12))
    with pytest.raises(ValueError, match="give std or initial_cov"):
        PriorSpec(std=(0.2, 0.2, 0.2), initial_cov_xx=0.01)
    with pytest.raises(ValueError, match="prior.initial_cov_yy must be"):
        scenario_from_dict({"name": "z", "prior": {"initial_cov_yy": 0.0}})


def test_lidar_and_measurement_tables_read_ros1s_laser_names():
    scenario = scenario_from_dict(
        {
            **OFFICE,
            "lidar": {"preset": "lds-360", "laser_max_beams": 30},
            "measurement": {"model": "likelihood-field", "laser_z_hit": 0.5, "laser_z_rand": 0.5},
        }
    )
    assert scenario.lidar.max_beams == 30
    assert dict(scenario.measurement.parameters) == {"z_hit": 0.5, "z_rand": 0.5}
    with pytest.raises(ValueError, match="laser_max_beams and scenario.lidar.max_beams are the same"):
        scenario_from_dict({**OFFICE, "lidar": {"preset": "lds-360", "laser_max_beams": 30, "max_beams": 30}})
