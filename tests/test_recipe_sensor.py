"""The user guide's recipe "Add a sensor", followed from outside the package.

A lidar preset registered by name (here a 360-degree, 12 m scanner of the
RPLIDAR A1 class) is what a scenario file's ``[lidar] preset = "..."`` reads;
the scenario then simulates on it and the estimators score the beams its
``max_beams`` keeps.
"""

from __future__ import annotations

import math
from collections.abc import Iterator

import numpy as np
import pytest

from filter_zoo.comparisons.scenarios import load_scenario, scenario_from_dict
from filter_zoo.comparisons.sweeps.trials import EstimatorConfig, run_trial
from filter_zoo.world.sensors.lidar import LIDAR_PRESETS, Lidar, lidar_by_name, register_lidar_preset

NAME = "test-360-12m"
LIDAR = Lidar(
    angle_min=-math.pi,
    angle_max=math.pi * 179 / 180,
    angle_increment=math.pi / 180,
    range_min=0.15,
    range_max=12.0,
    max_beams=30,
)
SCENARIO_FILE = f"""\
name = "lidar-preset"
duration = 2.0
ray_caster = "analytic"

[lidar]
preset = "{NAME}"
max_beams = 12

[start]
kind = "fixed"
pose = [-1.0, -1.0, 0.5]
"""


@pytest.fixture
def preset() -> Iterator[str]:
    register_lidar_preset(NAME, LIDAR)
    yield NAME
    LIDAR_PRESETS.pop(NAME)


def test_a_registered_preset_is_found_by_name(preset: str) -> None:
    assert lidar_by_name(preset) == LIDAR and lidar_by_name(preset).beam_count == 360
    with pytest.raises(ValueError, match="already registered"):
        register_lidar_preset(preset, LIDAR)
    register_lidar_preset(preset, lambda: LIDAR, overwrite=True)  # a function of no arguments serves too
    assert lidar_by_name(preset) == LIDAR


def test_registration_refuses_what_is_not_a_lidar() -> None:
    for name, value in (("Bad Name", LIDAR), ("no-lidar", 3.5), ("returns-none", lambda: None)):
        with pytest.raises(ValueError, match="lidar preset"):
            register_lidar_preset(name, value)  # type: ignore[arg-type]
        assert name not in LIDAR_PRESETS


def test_a_scenario_file_names_it_and_the_estimators_use_its_beams(preset: str, tmp_path) -> None:
    path = tmp_path / "preset.toml"
    path.write_text(SCENARIO_FILE, encoding="utf-8")
    scenario = load_scenario(path)
    assert scenario.lidar is not None and scenario.lidar.beam_count == 360 and scenario.lidar.max_beams == 12
    assert scenario.rangefinder.max_range == 12.0 and scenario.rangefinder.beam_count == 360
    # amcl's subsampling: 359 // 11 = 32, beams 0, 32, ..., 352.
    np.testing.assert_array_equal(scenario.model().measurement_model.beams, np.arange(0, 360, 32))
    # Stored definitions carry the lidar's fields, so results load without the preset registered.
    assert scenario_from_dict(scenario.to_dict()).lidar == scenario.lidar
    recording = scenario.simulate(seed=2)
    assert recording.ranges.shape == (21, 360)
    for name in ("pf", "ekf"):
        result = run_trial(scenario, EstimatorConfig(name), recording, seed=1)
        assert result.ok, result.error
        # Tracking from the default 10 cm prior over 2 s: the kit's tolerance for a tracking run is 10 cm.
        assert result.metrics().position_rmse < 0.1, name


def test_an_unknown_preset_is_one_line_naming_the_key(preset: str, tmp_path) -> None:
    path = tmp_path / "unknown.toml"
    path.write_text(SCENARIO_FILE.replace(NAME, "no-such-lidar"), encoding="utf-8")
    with pytest.raises(
        ValueError, match=rf"scenario.lidar.preset must be one of \[.*'{NAME}'.*\], got 'no-such-lidar'"
    ):
        load_scenario(path)
