"""Every input has a resource bound checked before work: YAML aliases, image sizes, map sizes, grid slices.

Bounds are proved under an address-space limit in a subprocess (:mod:`tests.memory_limit`): the inputs
here would take gigabytes if believed, and the test allocates none of it.
"""

from __future__ import annotations

import json
import struct
import textwrap
import zlib
from pathlib import Path

import pytest
from memory_limit import needs_rlimit, run_limited

from filter_zoo.reports.cli import build_parser, main
from filter_zoo.world.maps.arena import MAX_CYLINDERS
from filter_zoo.world.maps.grid import MAX_GRID_CELLS
from filter_zoo.world.maps.map_server import read_map_server
from filter_zoo.world.maps.polygon import MAX_SEGMENTS, PolygonMap
from filter_zoo.world.validation import QUOTE_LIMIT, quoted

MAP_KEYS = "origin: [0.0, 0.0, 0.0]\nnegate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n"


def laughs(depth: int) -> str:
    """A map YAML whose resolution is ``depth`` levels of nine-fold aliases ("billion laughs"), about 1 kB."""
    lines = ['a0: &a0 ["lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol"]']
    for level in range(1, depth):
        lines.append(f"a{level}: &a{level} [{', '.join([f'*a{level - 1}'] * 9)}]")
    return "\n".join([*lines, f"image: map.pgm\nresolution: *a{depth - 1}", MAP_KEYS])


def test_a_map_yaml_with_nested_aliases_is_refused_in_one_short_line(tmp_path: Path) -> None:
    path = tmp_path / "laughs.yaml"
    path.write_text(laughs(6))  # depth 6 expanded to a 2.8 MB message; depth 9 ran out of memory
    with pytest.raises(ValueError) as caught:
        read_map_server(path)
    message = str(caught.value)
    assert message.startswith(f"{path}: malformed YAML (aliases (*a0) are not allowed in a map file")
    assert len(message) < 300 and "\n" not in message


def test_values_echoed_in_messages_are_truncated(tmp_path: Path) -> None:
    path = tmp_path / "long.yaml"
    path.write_text(f"image: map.pgm\nresolution: [{', '.join(['0.05'] * 20000)}]\n{MAP_KEYS}")
    with pytest.raises(ValueError, match=r"resolution must be a finite number, got \[0\.05, 0\.05, ") as caught:
        read_map_server(path)
    assert len(str(caught.value)) < len(str(path)) + 120
    nested: list = ["x"] * 9
    for _ in range(9):  # 387 M leaves if printed in full: reprlib stops after a few levels and items
        nested = [nested] * 9
    assert len(quoted(nested)) == QUOTE_LIMIT and quoted(nested).endswith("...")
    assert quoted([1.99, 0.0, 0.0]) == "[1.99, 0.0, 0.0]"


def test_a_map_yaml_that_is_not_utf8_is_named(tmp_path: Path) -> None:
    path = tmp_path / "latin.yaml"
    path.write_bytes(b"image: map.pgm\nresolution: 0.05 # r\xe9solution\n" + MAP_KEYS.encode())
    with pytest.raises(ValueError, match=rf"^{path}: map file is not UTF-8 text \(byte 0xe9 at position 35\)$"):
        read_map_server(path)


def png(width: int, height: int, rows: int | None = None) -> bytes:
    """An 8-bit grey PNG of ``width`` x ``height`` free pixels, of which only ``rows`` rows are encoded if given."""

    def chunk(kind: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))

    packer = zlib.compressobj(9)
    row = b"\x00" + b"\xfe" * width
    data = b"".join(packer.compress(row) for _ in range(height if rows is None else rows)) + packer.flush()
    header = struct.pack(">IIBBBBB", width, height, 8, 0, 0, 0, 0)
    return b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", header) + chunk(b"IDAT", data) + chunk(b"IEND", b"")


@needs_rlimit
def test_a_huge_image_is_refused_from_its_header_before_decoding(tmp_path: Path) -> None:
    # 9000 x 9000 pixels in 99 kB: 3.3 GB to decode and threshold. A 200 M-pixel header trips Pillow's own
    # bomb check as the image is opened, which must give the same one line.
    (tmp_path / "big.png").write_bytes(png(9000, 9000))
    (tmp_path / "bomb.png").write_bytes(png(20000, 10000, rows=1))
    for name in ("big", "bomb"):
        (tmp_path / f"{name}.yaml").write_text(f"image: {name}.png\nresolution: 0.05\n{MAP_KEYS}")
    result = run_limited(
        "from filter_zoo.world.maps.map_server import read_map_server",
        """
        for name in ("big", "bomb"):
            try:
                read_map_server(f"{name}.yaml")
            except ValueError as error:
                print(error)
        """,
        cwd=str(tmp_path),
    )
    assert result.returncode == 0, result.stderr[-2000:]
    assert result.stdout.splitlines() == [
        f"big.yaml: image big.png has 9000 x 9000 pixels, more than the MAX_GRID_CELLS={MAX_GRID_CELLS} cells "
        "a grid may have",
        f"bomb.yaml: image bomb.png has 200000000 pixels, more than the MAX_GRID_CELLS={MAX_GRID_CELLS} cells "
        "a grid may have",
    ]


def polygon_toml(vertices: int) -> str:
    import numpy as np

    angles = np.linspace(0.0, 2 * np.pi, vertices, endpoint=False)
    points = ", ".join(f"[{3 * np.cos(a):.6f}, {3 * np.sin(a):.6f}]" for a in angles)
    return f"robot_radius = 0.05\nboundary = [{points}]\n"


@needs_rlimit
def test_a_polygon_map_is_capped_and_its_validity_test_allocates_no_particle_by_vertex_arrays(
    tmp_path: Path,
) -> None:
    (tmp_path / "huge.toml").write_text(polygon_toml(20000))  # 480 kB: (8192, 20000, 2) arrays of 2.6 GB each
    (tmp_path / "large.toml").write_text(polygon_toml(2000))  # under the cap: (8192, 2000, 2), 262 MB each
    result = run_limited(
        "import numpy as np\nfrom filter_zoo.world.maps.polygon import PolygonMap",
        """
        try:
            PolygonMap.from_toml("huge.toml")
        except ValueError as error:
            print(error)
        large = PolygonMap.from_toml("large.toml")  # its validity over a 400 x 400 lattice gives the area
        print(round(large.valid_area(), 1), int(large.is_valid(np.zeros((1000, 3))).sum()))
        """,
        budget=256 * 2**20,
        cwd=str(tmp_path),
    )
    assert result.returncode == 0, result.stderr[-2000:]
    refused, area = result.stdout.splitlines()
    assert refused == f"huge.toml: polygon_map.boundary has 20000 vertices, more than MAX_SEGMENTS={MAX_SEGMENTS}"
    # A circle of radius 3 less the robot's 0.05: pi * 2.95^2 = 27.3 m^2; every point at the centre is valid.
    assert area == "27.3 1000"


def test_the_compiled_validity_test_agrees_with_the_even_odd_rule_it_replaced() -> None:
    import numpy as np

    # The numpy formulation the kernel replaced, on a concave map with an obstacle, walls and a circle.
    from filter_zoo.world.maps.arena import Cylinder

    world = PolygonMap(
        boundary=[(-3, -2), (3, -2), (3, 2), (0.5, 0.2), (-3, 2)],
        obstacles=[[(0, -1), (1, -1), (1, -0.5)]],
        walls=[((-1, -2), (-1, 0.5))],
        circles=(Cylinder(2.0, 1.0, 0.3),),
        robot_radius=0.1,
    )
    points = np.random.default_rng(5).uniform(-3.2, 3.2, (20000, 2))

    def inside(vertices: np.ndarray) -> np.ndarray:
        x1, y1 = vertices[:, 0], vertices[:, 1]
        x2, y2 = np.roll(x1, -1), np.roll(y1, -1)
        px, py = points[:, None, 0], points[:, None, 1]
        with np.errstate(divide="ignore", invalid="ignore"):
            crossing = x1 + (py - y1) * (x2 - x1) / (y2 - y1)
        return np.sum(((y1 > py) != (y2 > py)) & (px < crossing), axis=1) % 2 == 1

    segments = world.segments
    e = segments[None, :, 2:] - segments[None, :, :2]
    offset = points[:, None, :] - segments[None, :, :2]
    along = np.clip(np.sum(offset * e, axis=-1) / np.maximum(np.sum(e * e, axis=-1), 1e-300), 0.0, 1.0)
    distance = np.sqrt(np.min(np.sum((offset - along[..., None] * e) ** 2, axis=-1), axis=1))
    expected = inside(np.asarray(world.boundary)) & ~inside(np.asarray(world.obstacles[0])) & (distance >= 0.1)
    expected &= np.hypot(points[:, 0] - 2.0, points[:, 1] - 1.0) >= 0.4
    assert 0.3 < expected.mean() < 0.9
    np.testing.assert_array_equal(world.is_valid(points), expected)


@needs_rlimit
def test_an_arena_with_too_many_cylinders_is_refused_before_its_pairwise_check() -> None:
    result = run_limited(
        "from filter_zoo.world.maps.arena import Arena, Cylinder",
        """
        cylinders = tuple(Cylinder(float(i % 200), float(i // 200), 0.01) for i in range(20000))
        try:
            Arena(half_size=1000.0, cylinders=cylinders)  # the pairwise distances were (20000, 20000): 2.98 GiB
        except ValueError as error:
            print(error)
        print(len(Arena(half_size=1000.0, cylinders=cylinders[:1000]).cylinders))
        """,
    )
    assert result.returncode == 0, result.stderr[-2000:]
    assert result.stdout.splitlines() == [
        f"arena.cylinders has 20000 cylinders, more than MAX_CYLINDERS={MAX_CYLINDERS}",
        str(MAX_CYLINDERS),
    ]


# ---------------------------------------------------------------- map-from-scene
MAP_FROM_SCENE = [
    (
        ["--resolution", "5e-324", "--bounds", "-12", "12", "0", "1"],
        "resolution must be in [0.0001, 100] m, got 5e-324",
    ),
    (["--resolution", "1e300"], "resolution must be in [0.0001, 100] m, got 1e+300"),
    (["--resolution", "1e-6", "--bounds", "-12", "12", "0", "1e-6"], "resolution must be in [0.0001, 100] m"),
    (
        ["--resolution", "1e-4", "--bounds", "-12", "12", "0", "1"],
        f"a 10000 x 240000 grid at resolution 0.0001 m has more than MAX_GRID_CELLS={MAX_GRID_CELLS} cells",
    ),
    (["--resolution", "0.5", "--bounds", "-1e308", "1e308", "0", "1"], "bounds must be in [-1e+06, 1e+06] m"),
]


@needs_rlimit
def test_map_from_scene_refuses_absurd_grids_in_one_line_and_writes_nothing(tmp_path: Path) -> None:
    (tmp_path / "out").mkdir()
    result = run_limited(
        "import contextlib, io, json, os\nfrom filter_zoo.reports.cli import main",
        f"""
        outcomes = []
        for options in {[options for options, _ in MAP_FROM_SCENE]!r}:
            err = io.StringIO()
            with contextlib.redirect_stderr(err):
                code = main(["map-from-scene", "samurai.urdf", *options, "--out", "out/map.yaml"])
            outcomes.append([code, sorted(os.listdir("out")), err.getvalue()])
        print(json.dumps(outcomes))
        """,
        cwd=str(tmp_path),
    )
    assert result.returncode == 0, result.stderr[-2000:]
    outcomes = json.loads(result.stdout.splitlines()[-1])
    for (options, expected), (code, written, err) in zip(MAP_FROM_SCENE, outcomes):
        assert code == 2 and written == [], (options, code, written, err)
        (line,) = err.splitlines()
        assert line.startswith("filter-zoo: error: scene 'samurai.urdf': ") and expected in line, (options, line)


def test_map_from_scene_onto_a_directory_leaves_nothing_behind(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    (tmp_path / "map.yaml").mkdir()
    code = main(["map-from-scene", "samurai.urdf", "--resolution", "1", "--out", str(tmp_path / "map.yaml")])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and "is a directory, not a file to write" in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["map.yaml"] and not any((tmp_path / "map.yaml").iterdir())


def test_a_scene_table_with_absurd_bounds_is_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    scenario = tmp_path / "far.toml"
    scenario.write_text(
        textwrap.dedent(
            """
            name = "far"
            [map]
            scene = "samurai.urdf"
            resolution = 0.5
            bounds = [-1e308, 1e308, -1, 1]
            """
        )
    )
    code = main(["run", str(scenario), "--estimators", "ekf", "--runs", "1", "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1, err
    assert "scenario.map: scene 'samurai.urdf': bounds must be in [-1e+06, 1e+06] m" in err


# ---------------------------------------------------------------- numbers as users type them
@pytest.mark.parametrize(
    "argv, attribute, expected",
    [
        (
            [
                "map-from-scene",
                "s.urdf",
                "--resolution",
                "1",
                "--out",
                "m.yaml",
                "--bounds",
                "-1e1",
                "1e1",
                "-1E1",
                "1e1",
            ],
            "bounds",
            [-10.0, 10.0, -10.0, 10.0],
        ),
        (
            ["map-from-scene", "s.urdf", "--resolution", "1", "--out", "m.yaml", "--free-seed", "-1e-3", "0"],
            "free_seed",
            [-0.001, 0.0],
        ),
        (["import", "log.bag", "--out", "log.npz", "--laser-offset", "-0.1,0,0"], "laser_offset", None),
    ],
    ids=["bounds", "free-seed", "laser-offset"],
)
def test_negative_numbers_in_scientific_notation_and_comma_lists_are_values(
    argv: list[str], attribute: str, expected: list[float] | None
) -> None:
    args = build_parser().parse_args(argv)
    value = getattr(args, attribute)
    if expected is None:  # the log importer's own type reads the list; here it must reach it as a value
        assert value is not None and tuple(value) == (-0.1, 0.0, 0.0)
    else:
        assert value == expected
    with pytest.raises(SystemExit):  # an option that is not a number is still an option
        build_parser().parse_args(
            ["map-from-scene", "s.urdf", "--resolution", "1", "--out", "m.yaml", "--bounds", "-x"]
        )
