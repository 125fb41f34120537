"""The built-in scenarios, by name.

Built-ins use the PyBullet sensor: the data then come from a physics engine's
ray tests rather than from the analytic caster every estimator uses as its
map, so an error in that map cannot cancel out between truth and estimate.
Tests of other layers override ``ray_caster="analytic"`` (``dataclasses.replace``),
which is several times faster.

The ``heavy-tailed`` built-in is the reference assignment's part (i) case: the
true range noise is Student-t (3 degrees of freedom), and *every* estimator is
told that true model. That is the fair comparison of the claim: with the same
knowledge, a particle filter can weight particles by the exact heavy-tailed
density, while a Kalman filter can only use its first two moments (a Gaussian
of the same variance, ``3 sigma^2``). Giving the filters different knowledge
would measure the knowledge, not the filters. ``gaussian-twin`` is its
control: the same runs (trajectories, odometry, starts: ``recordings_from =
"heavy-tailed"``) with every reading redrawn from the exact ranges with a
Gaussian of the Student-t's variance, so a paired comparison across the two
isolates what the noise's *shape* does to each filter.

Two built-ins bring their own world. ``office`` is the generated office grid
(20 m x 20 m at 5 cm) with the 360-beam, 3.5 m lidar (the estimators use 60
beams, amcl's subsampling) and amcl's likelihood field as the estimators'
measurement model; the truth is ``rayTestBatch`` on the grid's PyBullet
scene. ``samurai`` runs in ``pybullet_data``'s ``samurai.urdf`` (a walled
courtyard, about 19 m across) as the true world, with a 270-degree, 12 m
LaserScan-style lidar (the 3.5 m preset sees nothing in the middle of it);
the estimators' map is that scene sliced into a 10 cm grid, shipped as
``comparisons/scenarios/examples/samurai.yaml``, so their map differs from the truth
the way a real map does. (``stadium.sdf`` has nothing at the sensor's
height to slice, so it cannot serve.) On both the robot drives the
assignment's Braitenberg weights, placed on the beams nearest its five angles.

Adding a built-in is one more entry in the list :func:`_builtins` returns.
A built-in that is costly to build (a replayed log, read from its file) is
added with :meth:`ScenarioCatalogue.add_lazy` instead: it is built the first
time it is asked for, so importing the package reads no log. From outside the
package, :func:`register_scenario` adds one to :data:`SCENARIOS`, where
``filter-zoo list``, :func:`~filter_zoo.comparisons.scenarios.get_scenario`
and a scenario file's ``base`` find it.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Iterator, Mapping

from filter_zoo.comparisons.scenarios.example_maps import EXAMPLES
from filter_zoo.comparisons.scenarios.model import (
    PriorSpec,
    Scenario,
    StartDistribution,
)
from filter_zoo.comparisons.scenarios.sensors import MeasurementSpec, braitenberg_for
from filter_zoo.world.controllers import Constant
from filter_zoo.world.maps import office_grid, read_map_server
from filter_zoo.world.maps.arena import Arena
from filter_zoo.world.scenes.scene_map import SceneMap
from filter_zoo.world.sensors.lidar import Lidar, lds_360
from filter_zoo.world.sensors.noise import GaussianRangeNoise, StudentTRangeNoise
from filter_zoo.world.sensors.rangefinder import Rangefinder

#: The true range noise of ``heavy-tailed``: Student-t, 3 degrees of freedom (variance 3 sigma^2).
HEAVY_TAILED_NOISE = StudentTRangeNoise(sigma=0.05, dof=3.0)


def _builtins() -> dict[str, Scenario]:
    arena = Arena()
    # A circle of radius 0.45 m around the cylinder (radius 0.3 m): the robot's
    # edge passes about 0.1 m from its surface all the way round.
    cylinder = arena.cylinders[0]
    orbit = cylinder.radius + 0.15
    speed = 0.2
    tracking = Scenario(
        name="tracking",
        description="Gaussian noise, known start (prior 0.1 m / 0.1 rad), Braitenberg drive from a random valid pose",
        start=StartDistribution("uniform"),
    )
    heavy_tailed = dataclasses.replace(
        tracking,
        name="heavy-tailed",
        description="Student-t (3 dof) range noise, told to every estimator: part (i), shape vs moments",
        rangefinder=Rangefinder(noise=HEAVY_TAILED_NOISE),
    )
    scenarios = [
        tracking,
        dataclasses.replace(
            tracking,
            name="global",
            description="Global localisation: uniform prior over the arena, random valid start",
            prior_spec=PriorSpec("uniform"),
        ),
        dataclasses.replace(
            tracking,
            name="kidnapped",
            description="Known start, then teleported to a random valid pose half way (t = 30 s) without odometry",
            kidnap_time=30.0,
        ),
        heavy_tailed,
        dataclasses.replace(
            heavy_tailed,
            name="gaussian-twin",
            description="The heavy-tailed runs' trajectories with Gaussian range noise of equal variance (part (i)'s control)",
            recordings_from="heavy-tailed",
            readings_noise=GaussianRangeNoise(math.sqrt(HEAVY_TAILED_NOISE.variance)),
        ),
        Scenario(
            name="near-cylinder",
            description="Orbit the cylinder 0.1 m from its surface (where the assignment's filter lost accuracy)",
            arena=arena,
            controller=Constant(u=speed, w=speed / orbit),
            duration=30.0,
            start=StartDistribution("fixed", (cylinder.x, cylinder.y - orbit, 0.0)),
        ),
        Scenario(
            name="offset-arena",
            description="Arena and cylinder centred at (1, 1); global localisation from the arena centre",
            arena=arena.translated(1.0, 1.0),
            start=StartDistribution("fixed", (1.0, 1.0, 0.0)),
            prior_spec=PriorSpec("uniform"),
        ),
        _wide_belief(arena),
        *_own_worlds(),
    ]
    return {scenario.name: scenario for scenario in scenarios}


def _wide_belief(arena: Arena) -> Scenario:
    """Truncation where it acts: a wide belief on a circle that grazes two walls and the cylinder.

    The circle (centre (0.9, 0.9), radius 0.95 m) is the one that passes 0.15 m
    (the robot's edge 0.1 m) from the top wall, the right wall and the
    cylinder's surface; one lap takes the 30 s run. A loose prior (0.3 m,
    0.3 rad) and 0.3 m range noise keep the belief wider than the clearance,
    so the Gaussian filters' belief spills through an obstacle on most steps.
    """
    radius, speed, centre = 0.95, 0.2, (0.9, 0.9)
    return Scenario(
        name="wide-belief",
        description="Wide belief (prior 0.3 m, range noise 0.3 m) on a lap grazing two walls and the cylinder",
        arena=arena,
        rangefinder=Rangefinder(noise=GaussianRangeNoise(sigma=0.3)),
        controller=Constant(u=speed, w=speed / radius),
        duration=30.0,
        start=StartDistribution("fixed", (centre[0], centre[1] + radius, math.pi)),
        prior_spec=PriorSpec("gaussian", (0.3, 0.3, 0.3)),
    )


#: The samurai built-in's lidar: 270 degrees at 1 degree, 12 m, as a LaserScan describes it.
SAMURAI_LIDAR = Lidar(
    angle_min=-0.75 * math.pi,
    angle_max=0.75 * math.pi,
    angle_increment=math.pi / 180,
    range_min=0.1,
    range_max=12.0,
    max_beams=60,
)


def _own_worlds() -> list[Scenario]:
    """The office grid with the likelihood field, and the samurai scene with its sliced grid."""
    office_lidar = lds_360()
    office = Scenario(
        name="office",
        description="Office grid (map_server), 360-beam 3.5 m lidar, likelihood field; Braitenberg from a random pose",
        arena=office_grid(),
        lidar=office_lidar,
        rangefinder=office_lidar.rangefinder(),
        controller=braitenberg_for(office_lidar),
        start=StartDistribution("uniform"),
        measurement=MeasurementSpec("likelihood-field"),
    )
    samurai = Scenario(
        name="samurai",
        description="pybullet_data samurai.urdf as the truth, estimators on its 10 cm slice; 270-degree 12 m lidar",
        arena=SceneMap("samurai.urdf", read_map_server(EXAMPLES / "samurai.yaml")),
        lidar=SAMURAI_LIDAR,
        rangefinder=SAMURAI_LIDAR.rangefinder(),
        controller=braitenberg_for(SAMURAI_LIDAR),
        start=StartDistribution("uniform"),
    )
    return [office, samurai]


class ScenarioCatalogue(Mapping[str, Scenario]):
    """The built-in scenarios by name; some built on first use (see the module docstring)."""

    def __init__(self, built: dict[str, Scenario]) -> None:
        self._built = dict(built)
        self._simulated = tuple(built)
        self._lazy: dict[str, tuple[str, Callable[[], Scenario]]] = {}
        self._registered: list[str] = []

    def add_lazy(self, name: str, description: str, build: Callable[[], Scenario]) -> None:
        """Register a built-in that ``build()`` makes the first time it is asked for."""
        self._lazy[name] = (description, build)

    def __getitem__(self, name: str) -> Scenario:
        if name not in self._built:
            if name not in self._lazy:
                raise KeyError(name)
            self._built[name] = self._lazy[name][1]()
        return self._built[name]

    def __iter__(self) -> Iterator[str]:
        lazy = [name for name in self._lazy if name not in self._simulated]
        return iter([*self._simulated, *lazy, *(name for name in self._registered if name not in self._lazy)])

    def __len__(self) -> int:
        return len(set(self._simulated) | set(self._lazy) | set(self._registered))

    def add(self, scenario: Scenario) -> None:
        """Add (or replace) a scenario under its name (see :func:`register_scenario`)."""
        self._built[scenario.name] = scenario
        if scenario.name not in self._simulated and scenario.name not in self._registered:
            self._registered.append(scenario.name)

    def pop(self, name: str) -> Scenario:
        """Remove a scenario added by :meth:`add` and return it (``KeyError`` for a built-in or an unknown name)."""
        if name not in self._registered:
            raise KeyError(name)
        self._registered.remove(name)
        return self._built.pop(name)

    def simulated(self) -> tuple[str, ...]:
        """The names of the simulated built-ins (those that build without reading a file)."""
        return self._simulated

    def description(self, name: str) -> str:
        """A built-in's one line, without building it."""
        return self._lazy[name][0] if name in self._lazy else self._built[name].description


#: The built-in scenarios by name.
SCENARIOS = ScenarioCatalogue(_builtins())


def register_scenario(scenario: Scenario, *, overwrite: bool = False) -> Scenario:
    """Add ``scenario`` to :data:`SCENARIOS` under its name, as a built-in; returns it.

    Raises
    ------
    ValueError
        Not a :class:`Scenario`, or its name is taken (``overwrite=True``
        replaces it); nothing is registered then.
    """
    if not isinstance(scenario, Scenario):
        raise ValueError(f"scenario must be a Scenario, got {type(scenario).__name__}")
    if scenario.name in SCENARIOS and not overwrite:
        raise ValueError(f"scenario name {scenario.name!r} is already registered; pass overwrite=True to replace it")
    SCENARIOS.add(scenario)
    return scenario


def list_scenarios() -> dict[str, str]:
    """Built-in and registered scenario names with their one-line descriptions."""
    return {name: SCENARIOS.description(name) for name in SCENARIOS}
