"""Read and write occupancy grids in ROS ``map_server`` format: a YAML file naming a PGM or PNG image.

The YAML keys are map_server's: ``image`` (path, relative to the YAML file),
``resolution`` (m per cell), ``origin`` (``[x, y, yaw]`` of the lower-left
pixel's corner), ``negate`` (0 or 1), ``occupied_thresh`` and ``free_thresh``,
and optionally ``mode``. Only map_server's default ``trinary`` mode is
supported, and only ``yaw = 0`` (amcl ignores the yaw too).

Resources are bounded before any work: the YAML file is at most
:data:`MAX_MAP_FILE_BYTES`, UTF-8, read with aliases refused (a kilobyte of
nested aliases would otherwise expand to gigabytes), and the image's size is
read from its header and checked against
:data:`~filter_zoo.world.maps.grid.MAX_GRID_CELLS` before a pixel is decoded.

The pixel rule is map_server's (``image_loader.cpp``), exactly:

* the mean over *all* channels of the pixel (in trinary mode map_server
  averages an alpha channel in with the colours);
* ``negate = 0``: ``p = (255 - mean) / 255``; ``negate = 1``: ``p = mean / 255``;
* ``p > occupied_thresh`` -> occupied (100), else ``p < free_thresh`` -> free
  (0), else unknown (-1);
* image row 0 is the *top* of the map: it becomes grid row ``H - 1``.

:func:`write_map_server` writes what ``map_saver`` writes: an 8-bit PGM with
254 for free, 0 for occupied and 205 for unknown, ``negate: 0``,
``occupied_thresh: 0.65``, ``free_thresh: 0.196``, which read back to the same
cells.
"""

from __future__ import annotations

import math
import os
import re
import warnings
from pathlib import Path

import numpy as np
import yaml
from PIL import Image, UnidentifiedImageError

from filter_zoo.world.maps.grid import FREE, MAX_GRID_CELLS, OCCUPIED, UNKNOWN, OccupancyGrid
from filter_zoo.world.validation import quoted

#: What map_saver writes, and what :func:`write_map_server` writes.
SAVER_FREE, SAVER_OCCUPIED, SAVER_UNKNOWN = 254, 0, 205
SAVER_OCCUPIED_THRESH, SAVER_FREE_THRESH = 0.65, 0.196
_REQUIRED = ("image", "resolution", "origin", "negate", "occupied_thresh", "free_thresh")
#: Largest map YAML read (bytes); map_saver writes about 150.
MAX_MAP_FILE_BYTES = 1_000_000


class _NoAliasLoader(yaml.SafeLoader):
    """PyYAML's safe loader that refuses aliases (``*name``): a map file never needs one."""

    what = "a map file"

    def compose_node(self, parent: yaml.Node | None, index: object) -> yaml.Node | None:
        if self.check_event(yaml.AliasEvent):
            event = self.peek_event()
            raise yaml.composer.ComposerError(
                None, None, f"aliases (*{event.anchor}) are not allowed in {self.what}", event.start_mark
            )
        return super().compose_node(parent, index)


def load_yaml(text: str, what: str = "a map file") -> object:
    """``yaml.safe_load`` without aliases (:class:`_NoAliasLoader`); raises ``yaml.YAMLError`` naming ``what``."""
    loader = _NoAliasLoader(text)
    loader.what = what
    try:
        return loader.get_single_data()
    finally:
        loader.dispose()


def _number(path: Path, key: str, value: object) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ValueError(f"{path}: {key} must be a finite number, got {quoted(value)}")
    return float(value)


def cells_from_image(pixels: np.ndarray, negate: bool, occupied_thresh: float, free_thresh: float) -> np.ndarray:
    """map_server's trinary rule (see the module docstring) on pixels (rows, columns[, channels]) -> cells (H, W)."""
    pixels = np.asarray(pixels, dtype=float)
    mean = pixels.mean(axis=-1) if pixels.ndim == 3 else pixels
    occupancy = mean / 255.0 if negate else (255.0 - mean) / 255.0
    cells = np.where(occupancy > occupied_thresh, OCCUPIED, np.where(occupancy < free_thresh, FREE, UNKNOWN))
    return cells[::-1].astype(np.int8)


def read_map_server(yaml_path: str | os.PathLike, robot_radius: float = 0.0525) -> OccupancyGrid:
    """Load a map_server map.

    Parameters
    ----------
    yaml_path : path
        The map's YAML file.
    robot_radius : float
        Radius of the robot's disc (m), for validity.

    Returns
    -------
    OccupancyGrid

    Raises
    ------
    ValueError
        One message naming the file and the problem: missing, too large, not
        UTF-8 or malformed YAML (aliases included), a missing or invalid key
        (resolution outside the grid's documented range, origin not three
        finite numbers, thresholds outside [0, 1]), an unreadable image or one
        with more than :data:`~filter_zoo.world.maps.grid.MAX_GRID_CELLS`
        pixels, or a map with no free space.
    """
    path = Path(yaml_path)
    try:
        size = path.stat().st_size
        if size > MAX_MAP_FILE_BYTES:
            raise ValueError(f"{path}: map file is {size} bytes, more than the {MAX_MAP_FILE_BYTES} allowed")
        raw = path.read_bytes()
    except OSError as error:
        raise ValueError(f"{path}: cannot read map file ({error.strerror or error})") from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as error:
        raise ValueError(
            f"{path}: map file is not UTF-8 text (byte {raw[error.start]:#04x} at position {error.start})"
        ) from None
    try:
        description = load_yaml(text)
    except yaml.YAMLError as error:
        raise ValueError(f"{path}: malformed YAML ({' '.join(str(error).split())})") from None
    except RecursionError:
        raise ValueError(f"{path}: malformed YAML (nested too deeply)") from None
    if not isinstance(description, dict):
        raise ValueError(f"{path}: a map file must be a YAML mapping with keys {list(_REQUIRED)}")
    missing = [key for key in _REQUIRED if key not in description]
    if missing:
        raise ValueError(f"{path}: missing key(s) {missing}")
    mode = description.get("mode", "trinary")
    if mode != "trinary":
        raise ValueError(f"{path}: mode must be 'trinary' (the only mode supported), got {mode!r}")
    resolution = _number(path, "resolution", description["resolution"])
    origin = description["origin"]
    if not isinstance(origin, list) or len(origin) != 3:
        raise ValueError(f"{path}: origin must be [x, y, yaw], got {quoted(origin)}")
    x0, y0, yaw = (_number(path, "origin", value) for value in origin)
    if yaw != 0:
        raise ValueError(f"{path}: origin yaw must be 0 (rotated maps are not supported), got {yaw!r}")
    negate = description["negate"]
    if negate not in (0, 1) or isinstance(negate, float):
        raise ValueError(f"{path}: negate must be 0 or 1, got {quoted(negate)}")
    occupied_thresh = _number(path, "occupied_thresh", description["occupied_thresh"])
    free_thresh = _number(path, "free_thresh", description["free_thresh"])
    if not 0 <= free_thresh <= occupied_thresh <= 1:
        raise ValueError(
            f"{path}: thresholds must satisfy 0 <= free_thresh <= occupied_thresh <= 1, "
            f"got free_thresh={free_thresh!r}, occupied_thresh={occupied_thresh!r}"
        )
    image_name = description["image"]
    if not isinstance(image_name, str) or not image_name:
        raise ValueError(f"{path}: image must be a file name, got {quoted(image_name)}")
    image_path = Path(image_name) if os.path.isabs(image_name) else path.parent / image_name
    mode, pixels = _read_image(path, image_path)
    if mode not in ("L", "LA", "RGB", "RGBA"):
        raise ValueError(f"{path}: image {image_path} has pixel mode {mode!r}; expected 8-bit grey or colour")
    cells = cells_from_image(pixels, bool(negate), occupied_thresh, free_thresh)
    try:
        return OccupancyGrid(cells, resolution, (x0, y0), robot_radius)
    except ValueError as error:
        raise ValueError(f"{path}: {error}") from None


def _read_image(path: Path, image_path: Path) -> tuple[str, np.ndarray]:
    """The image's mode and pixels, its size checked from the header before any pixel is decoded."""
    try:
        with warnings.catch_warnings():
            # Pillow warns (then raises) on images above its own bomb limit; the cap below is lower.
            warnings.simplefilter("error", Image.DecompressionBombWarning)
            with Image.open(image_path) as opened:
                width, height = opened.size
                if width * height > MAX_GRID_CELLS:
                    raise ValueError(_too_large(path, image_path, f"{width} x {height} pixels"))
                opened.load()
                image: Image.Image = opened
                if image.mode == "P":
                    image = image.convert("RGBA" if "transparency" in image.info else "RGB")
                elif image.mode == "1":
                    image = image.convert("L")
                return image.mode, np.asarray(image)
    except (Image.DecompressionBombError, Image.DecompressionBombWarning) as error:
        # Pillow's own limit (above ours) is checked as the header is read, before the size is known here.
        found = re.search(r"\d+ pixels", str(error))
        raise ValueError(_too_large(path, image_path, found.group(0) if found else "too many pixels")) from None
    except (OSError, UnidentifiedImageError, SyntaxError) as error:
        # Pillow reports a corrupt header as ValueError or SyntaxError, a missing or unknown file as OSError.
        raise ValueError(f"{path}: cannot read image {image_path} ({error})") from None
    except ValueError as error:
        message = str(error)
        raise ValueError(
            message if message.startswith(f"{path}:") else f"{path}: cannot read image {image_path} ({message})"
        ) from None


def _too_large(path: Path, image_path: Path, size: str) -> str:
    return f"{path}: image {image_path} has {size}, more than the MAX_GRID_CELLS={MAX_GRID_CELLS} cells a grid may have"


def write_map_server(grid: OccupancyGrid, yaml_path: str | os.PathLike, image_name: str | None = None) -> Path:
    """Write ``grid`` as map_saver does (see the module docstring); returns the YAML path.

    Parameters
    ----------
    grid : OccupancyGrid
    yaml_path : path
        Where the YAML goes; the image goes next to it.
    image_name : str or None
        Image file name (``.pgm`` or ``.png``); default the YAML's stem + ``.pgm``.
    """
    if not isinstance(grid, OccupancyGrid):
        raise ValueError(f"grid must be an OccupancyGrid, got {grid!r}")
    path = Path(yaml_path)
    image_name = path.with_suffix(".pgm").name if image_name is None else image_name
    if Path(image_name).suffix.lower() not in (".pgm", ".png"):
        raise ValueError(f"image_name must end in .pgm or .png, got {image_name!r}")
    if not path.parent.is_dir():
        raise ValueError(f"{path}: directory {path.parent} does not exist")
    pixels = np.select(
        [grid.cells == FREE, grid.cells == OCCUPIED], [SAVER_FREE, SAVER_OCCUPIED], SAVER_UNKNOWN
    ).astype(np.uint8)[::-1]
    Image.fromarray(pixels, mode="L").save(path.parent / image_name)
    description = {
        "image": image_name,
        "resolution": grid.resolution,
        "origin": [grid.origin[0], grid.origin[1], 0.0],
        "negate": 0,
        "occupied_thresh": SAVER_OCCUPIED_THRESH,
        "free_thresh": SAVER_FREE_THRESH,
    }
    path.write_text(yaml.safe_dump(description, sort_keys=False))
    return path
