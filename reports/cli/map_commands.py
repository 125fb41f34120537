"""``filter-zoo map-from-scene``: the occupancy grid of a PyBullet scene, written as a ROS map_server map.

The scene (a URDF/SDF path or a ``pybullet_data`` name) is sliced with
``rayTestBatch`` at the sensor's height
(:func:`~filter_zoo.world.scenes.slicing.grid_from_scene`) and written as
map_saver writes (:func:`~filter_zoo.world.maps.map_server.write_map_server`):
``OUT`` (YAML) and an image beside it. Both files are written to temporary
names and moved into place only when both are complete, so a failure writes
nothing; every user error is one line.
"""

from __future__ import annotations

import argparse
import math
import os
import tempfile
from pathlib import Path

from filter_zoo.reports.cli.arguments import add_subcommand, argument_type
from filter_zoo.world.maps import write_map_server

_IMAGE_SUFFIXES = (".png", ".pgm")


def _number(text: str) -> float:
    value = float(text)
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"must be a finite number, got {text!r}")
    return value


_resolution = argument_type(float, lambda value: math.isfinite(value) and value > 0, "a number of metres > 0")


#: The one-line help (in ``filter-zoo --help``) and the description (in its own ``--help``) of each subcommand here.
_TEXTS = {
    "map-from-scene": (
        "slice a PyBullet scene (URDF/SDF) into a map_server occupancy grid",
        "Slice SCENE (a .urdf/.sdf path or a pybullet_data name such as samurai.urdf) with rayTestBatch at "
        "the sensor's height into an occupancy grid of cell side RESOLUTION, and write it as a ROS map_server "
        "map: OUT (YAML) and an image beside it. A scenario's [map] table can then name it as its file.",
    ),
}


def add_map_commands(subparsers: argparse._SubParsersAction) -> None:
    """Add ``map-from-scene`` to the ``filter-zoo`` parser."""
    command = add_subcommand(subparsers, "map-from-scene", *_TEXTS["map-from-scene"], handle_map_from_scene)
    command.add_argument("scene", metavar="SCENE", help="URDF/SDF file, or the name of one in pybullet_data")
    command.add_argument("--resolution", type=_resolution, required=True, help="cell side (m), > 0")
    command.add_argument("--out", required=True, help="map YAML to write (.yaml); the image goes beside it")
    command.add_argument(
        "--bounds",
        type=_number,
        nargs=4,
        metavar=("X_MIN", "X_MAX", "Y_MIN", "Y_MAX"),
        help="region to map (m); default the extent of what the scene has at the sensor's height",
    )
    command.add_argument(
        "--free-seed",
        type=_number,
        nargs=2,
        metavar=("X", "Y"),
        help="keep as free only the space reachable from this point (the rest becomes unknown)",
    )
    command.add_argument("--image", choices=("png", "pgm"), default="pgm", help="image format (default: pgm)")


def handle_map_from_scene(args: argparse.Namespace) -> int:
    """Slice the scene and write the map (nothing is written on any error)."""
    from filter_zoo.world.scenes.slicing import FileScene, check_slice, grid_from_scene

    out = Path(args.out)
    if out.suffix.lower() not in (".yaml", ".yml"):
        raise ValueError(f"--out {str(out)!r} must end in .yaml (the map_server YAML)")
    if not out.parent.is_dir():
        raise ValueError(f"--out {str(out)!r}: directory {str(out.parent)!r} does not exist")
    image_name = f"{out.stem}.{args.image}"
    try:  # what can be refused without the scene is refused before loading it
        check_slice(args.resolution, None if args.bounds is None else tuple(args.bounds))
    except ValueError as error:
        raise ValueError(f"scene {args.scene!r}: {error}") from None
    for target in (out, out.parent / image_name):
        if target.is_dir():
            raise ValueError(f"--out {str(out)!r}: {str(target)!r} is a directory, not a file to write")
    with FileScene(args.scene) as scene:
        try:
            grid = grid_from_scene(
                scene,
                args.resolution,
                bounds=None if args.bounds is None else tuple(args.bounds),
                free_seed=None if args.free_seed is None else tuple(args.free_seed),
            )
        except ValueError as error:
            raise ValueError(f"scene {args.scene!r}: {error}") from None
    # Both files are made in a private folder beside OUT, then moved: a failure leaves neither.
    with tempfile.TemporaryDirectory(dir=out.parent, prefix=f".{out.name}.") as staging:
        staged = write_map_server(grid, Path(staging) / out.name, image_name)
        image = out.parent / image_name
        os.replace(staged.parent / image_name, image)
        try:
            os.replace(staged, out)
        except OSError:
            image.unlink(missing_ok=True)  # the YAML could not follow: take its image back out
            raise
    height, width = grid.shape
    print(
        f"wrote {out} and {out.parent / image_name}: {height} x {width} cells at {grid.resolution:g} m, "
        f"origin ({grid.origin[0]:g}, {grid.origin[1]:g}), {grid.valid_area():.1f} m^2 of valid free space"
    )
    return 0
