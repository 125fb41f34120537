"""The PyBullet scene: rayTestBatch against the exact analytic caster, isolation, silence."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from filter_zoo.world.maps.arena import Arena, Cylinder
from filter_zoo.world.scenes.bullet import RAY_BATCH, Scene
from filter_zoo.world.sensors.rangefinder import DEFAULT_BEAM_ANGLES, Rangefinder

ANGLES = np.asarray(DEFAULT_BEAM_ANGLES)
MAX_RANGE = 3.5
POSES = 4000  # x 5 beams = 20,000 rays, more than one rayTestBatch chunk

ARENAS = {
    "default": Arena(),
    "offset": Arena(centre=(1.0, 1.0), cylinders=(Cylinder(1.5, 1.6, 0.3), Cylinder(0.0, 0.2, 0.2))),
}


@pytest.fixture(scope="module", params=sorted(ARENAS))
def comparison(request):
    """Both casters' ranges and surfaces on the same 20,000 rays from uniform valid poses."""
    arena = ARENAS[request.param]
    poses = arena.sample_valid(POSES, np.random.default_rng(20261213))
    with Scene(arena) as scene:
        bullet, bullet_surface = scene.scan(poses, ANGLES, MAX_RANGE, return_surface=True)
    exact, exact_surface = arena.cast(poses, ANGLES, MAX_RANGE, return_surface=True)
    return arena, poses, bullet, bullet_surface, exact, exact_surface


def test_enough_rays_and_more_than_one_batch(comparison):
    _, _, bullet, *_ = comparison
    assert bullet.shape == (POSES, 5)
    assert bullet.size >= 10_000
    assert bullet.size > RAY_BATCH


def test_walls_agree_to_a_nanometre(comparison):
    _, _, bullet, bullet_surface, exact, exact_surface = comparison
    walls = (exact_surface >= 0) & (exact_surface < 4) & (bullet_surface == exact_surface)
    assert walls.sum() > 5_000
    assert np.max(np.abs(bullet[walls] - exact[walls])) < 1e-9


def test_cylinders_agree_within_bullets_approximation(comparison):
    _, _, bullet, bullet_surface, exact, exact_surface = comparison
    cylinders = (exact_surface >= 4) & (bullet_surface == exact_surface)
    assert cylinders.sum() > 1_000
    error = np.abs(bullet[cylinders] - exact[cylinders])
    assert np.median(error) < 1e-4
    assert np.max(error) < 2e-2


def test_misses_agree(comparison):
    _, _, bullet, bullet_surface, exact, exact_surface = comparison
    both = bullet_surface == exact_surface
    assert np.all(np.isinf(bullet[both & (exact_surface == -1)]))
    assert np.all(np.isfinite(bullet[both & (exact_surface >= 0)]))
    assert (exact_surface == -1).sum() > 100  # the diagonals of a 4 m room exceed 3.5 m


def test_every_disagreement_is_a_grazing_ray(comparison):
    arena, poses, _, bullet_surface, _, exact_surface = comparison
    pose_index, beam = np.nonzero(bullet_surface != exact_surface)
    assert len(pose_index) <= 0.001 * bullet_surface.size
    # Bullet's cylinder is marginally fat: the rays that disagree pass so close to
    # tangency that a cylinder off by the 2 cm range tolerance would decide them.
    # A ray passing delta inside a radius-r circle cuts a half chord of about
    # sqrt(2 r delta), so 2 cm of range corresponds to delta = 0.02^2 / (2 r).
    cylinders = arena.cylinder_array
    heading = poses[pose_index, 2] + ANGLES[beam]
    direction = np.stack((np.cos(heading), np.sin(heading)), axis=-1)
    offset = poses[pose_index, None, :2] - cylinders[None, :, :2]
    along = np.einsum("nci,ni->nc", offset, direction)
    perpendicular = np.sqrt(np.einsum("nci,nci->nc", offset, offset) - along**2)
    allowed = 0.02**2 / (2 * cylinders[:, 2])
    assert np.all(np.any(np.abs(perpendicular - cylinders[None, :, 2]) < allowed[None, :], axis=1))


def test_two_scenes_do_not_interfere():
    first_arena = ARENAS["default"]
    second_arena = ARENAS["offset"]
    poses = np.array([[0.0, 0.0, 0.3], [-1.0, 1.2, -2.0], [1.3, -0.4, 1.0]])
    first = Scene(first_arena)
    second = Scene(second_arena)
    try:
        assert first.client_id != second.client_id
        for scene, arena in ((first, first_arena), (second, second_arena)):
            np.testing.assert_allclose(scene.scan(poses), arena.cast(poses, ANGLES, MAX_RANGE), atol=2e-2)
        first.close()
        assert first.closed and not second.closed
        np.testing.assert_allclose(second.scan(poses), second_arena.cast(poses, ANGLES, MAX_RANGE), atol=2e-2)
        with pytest.raises(RuntimeError, match="closed"):
            first.scan(poses)
    finally:
        first.close()
        second.close()
    first.close()  # closing twice is harmless


def test_rays_pass_through_the_robot_body():
    arena = Arena()
    pose = np.array([-1.5, -1.0, np.pi])
    with Scene(arena) as scene:
        scene.set_robot_pose(pose)
        np.testing.assert_allclose(scene.robot_pose(), pose, atol=1e-12)
        # Only walls in view from here, so agreement is to rounding.
        np.testing.assert_allclose(scene.scan(pose), arena.cast(pose[None], ANGLES, MAX_RANGE), atol=1e-9)


def test_rangefinder_supplies_default_beams_and_range():
    rangefinder = Rangefinder(beam_angles=(0.0, np.pi / 2), max_range=1.0)
    with Scene(Arena(), rangefinder) as scene:
        ranges = scene.scan([[-1.5, -1.5, 0.0], [1.9, 0.0, 0.0]])
    # From (-1.5, -1.5) facing east, the east wall is 3.5 m away (beyond 1 m); north is 3.5 m too.
    assert ranges.shape == (2, 2)
    assert np.all(np.isinf(ranges[0]))
    assert ranges[1, 0] == pytest.approx(0.1, abs=1e-9)


def test_no_chatter_on_stdout_or_stderr_from_a_scene(capfd):
    with Scene(Arena()) as scene:
        scene.scan([0.0, 0.0, 0.0])
    out, err = capfd.readouterr()
    assert out == ""
    assert err == ""


def test_no_chatter_when_pybullet_is_first_imported():
    code = (
        "from filter_zoo.world.scenes.bullet import Scene\n"
        "from filter_zoo.world.maps.arena import Arena\n"
        "with Scene(Arena()) as s:\n"
        "    print(s.scan([0.0, 0.0, 0.0]).shape)\n"
    )
    completed = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=True)
    assert completed.stdout == "(1, 5)\n"
    assert completed.stderr == ""


@pytest.mark.parametrize(
    "call, field",
    [
        (lambda s: s.scan(np.zeros((2, 2))), "poses"),
        (lambda s: s.scan([0.0, np.nan, 0.0]), "poses"),
        (lambda s: s.scan([0.0, 0.0, 0.0], max_range=0.0), "max_range"),
        (lambda s: s.scan([0.0, 0.0, 0.0], beam_angles=[np.inf]), "beam_angles"),
        (lambda s: s.set_robot_pose([0.0, 0.0]), "pose"),
        (lambda s: s.set_robot_pose([0.0, np.inf, 0.0]), "pose"),
    ],
)
def test_bad_queries_name_the_argument(call, field):
    with Scene(Arena()) as scene, pytest.raises(ValueError, match=field):
        call(scene)


@pytest.mark.parametrize(
    "kwargs, field",
    [
        ({"arena": "square"}, "arena"),
        ({"arena": Arena(), "rangefinder": 3.5}, "rangefinder"),
        ({"arena": Arena(), "sensor_height": 0.0}, "sensor_height"),
        ({"arena": Arena(), "sensor_height": 5.0}, "sensor_height"),
    ],
)
def test_bad_construction_names_the_argument(kwargs, field):
    with pytest.raises(ValueError, match=field):
        Scene(**kwargs)
