"""The conformance kit on users' worlds: the office grid with the 360-beam lidar and the likelihood field, and a polygon map.

Every built-in estimator passes every check there. The whole set runs in
about 2 minutes (the particle filters, with up to 10,000 particles on 60
scored beams, take most of it), so the default run keeps the EKF and the
assignment's particle filter and the rest is marked slow.
"""

from __future__ import annotations

import numpy as np
import pytest
from office_world import office_model

from filter_zoo.estimators import registry
from filter_zoo.estimators.checks import (
    check_estimator,
    check_tracks_small_run,
    parametrize_with_checks,
    small_recording,
    straight_recording,
)
from filter_zoo.estimators.models import OdometryMotionModel
from filter_zoo.estimators.models.model import Model
from filter_zoo.world.maps.arena import Cylinder
from filter_zoo.world.maps.polygon import PolygonMap

OFFICE = office_model()
QUICK_ON_THE_OFFICE = ("ekf", "pf-seed")
SLOW_ON_THE_OFFICE = ("ukf", "ckf", "enkf", "iekf", "inekf", "gsf", "pf", "rpf", "amcl", "grid")
assert set(QUICK_ON_THE_OFFICE + SLOW_ON_THE_OFFICE) == set(registry.available())


@parametrize_with_checks(list(QUICK_ON_THE_OFFICE), model=OFFICE)
def test_built_in_estimators_conform_on_the_office_grid(estimator, check):
    check(estimator)


@pytest.mark.slow
@parametrize_with_checks(list(SLOW_ON_THE_OFFICE), model=OFFICE)
def test_the_other_built_in_estimators_conform_on_the_office_grid(estimator, check):
    check(estimator)


POLYGON = Model(
    arena=PolygonMap(
        boundary=((-2.0, -2.0), (2.0, -2.0), (2.0, 2.0), (-2.0, 2.0)),
        obstacles=(((0.5, 0.5), (1.0, 0.5), (1.0, 1.0)),),
        walls=(((-1.0, -1.0), (-1.0, 1.0)),),
        circles=(Cylinder(0.3, -0.9, 0.2),),
    )
)


@parametrize_with_checks(["ekf"], model=POLYGON)
def test_the_ekf_conforms_on_a_polygon_map_with_truncation(estimator, check):
    check(estimator)


@pytest.mark.slow
@parametrize_with_checks(sorted(set(registry.available()) - {"ekf"}), model=POLYGON)
def test_the_other_built_in_estimators_conform_on_a_polygon_map(estimator, check):
    check(estimator)


def test_the_kits_recordings_are_simulated_on_the_models_map_and_scan():
    for recording in (small_recording(OFFICE), straight_recording(OFFICE)):
        assert recording.ranges.shape[1] == 360
        assert OFFICE.arena.is_valid(recording.poses).all()
        # Noise-free scans on the grid from the true poses explain the readings to the 5 cm noise (or 5 mm).
        expected = OFFICE.expected_ranges(recording.poses)
        both = np.isfinite(expected) & np.isfinite(recording.ranges)
        assert np.median(np.abs(recording.ranges[both] - expected[both])) < 0.05
    assert small_recording(OFFICE) is small_recording(OFFICE)
    assert small_recording(OFFICE) is not small_recording()


def test_check_estimator_takes_an_instance_and_a_model_and_builds_on_that_model():
    instance = registry.make("ekf", Model(), gate_probability=0.95)
    report = check_estimator(instance, model=OFFICE, raise_on_failure=False)
    assert report.passed, str(report)
    # The instance it was given is left alone, on its own model.
    assert instance.model == Model() and instance.gate_probability == 0.95


def test_a_model_with_amcls_odometry_motion_passes_the_tracking_check():
    model = Model(motion=OdometryMotionModel(alpha1=0.05, alpha2=0.05, alpha3=0.05, alpha4=0.05))
    check_tracks_small_run("ekf", model=model)
    check_tracks_small_run("pf", model=model)


def test_the_kit_refuses_a_model_that_is_not_one():
    from filter_zoo.estimators.checks import ConformanceError

    with pytest.raises(ConformanceError, match="model must be a filter_zoo.estimators.Model"):
        check_tracks_small_run("ekf", model="office")
