"""amcl's parameters as ROS spells them: ROS 1 and nav2 names, their defaults, and ROS parameter files.

:class:`~filter_zoo.estimators.particle.amcl.AdaptiveMonteCarloLocalization`
declares each parameter once under its canonical name, ROS 1's where ROS 1 and
nav2 differ (``kld_err``, ``laser_max_beams``, ``odom_alpha1``) and nav2's
where only nav2 has it (``set_initial_pose``), with nav2's default.
:func:`canonical_amcl_params` is the layer in front of the constructor (the
registry's ``make`` / ``validate``, the command line's estimator specs and
``validate_params`` call it through ``canonical_params``), so ``get_params()``
always shows the canonical names:

* nav2's spellings (:data:`ALIASES`: ``pf_err``, ``pf_z``, ``max_beams``,
  ``alpha1..5``, ``z_hit`` ..., ``initial_pose.x``, ``robot_model_type`` with its
  plugin names) become the canonical ones; giving both spellings is an error;
* ``params=FILE`` reads the ``amcl`` node of a nav2 parameter file
  (``amcl: ros__parameters: ...``), a ROS 1 amcl YAML (the node's private
  parameters, flat or under ``amcl:``) or a ROS 1 / ROS 2 launch file's
  ``<param>`` elements of its amcl node; ``params=nav2`` and ``params=ros1``
  are each ROS's defaults. Parameters a file leaves out take *that* ROS's
  defaults (:data:`ROS1_DEFAULTS` for a ROS 1 file, nav2's for a nav2 file,
  where ``set_initial_pose`` starts every particle on the pose, with zero
  covariance, as nav2 does). Keys given beside ``params`` override the file's.
  A key the file has that amcl does not know is refused, all of them in one
  line; ROS's plumbing (frames, topics, TF, rates, persistence:
  :data:`NOT_APPLYING`) is ignored with one warning listing them.

YAML is read with PyYAML's safe loader without aliases
(:func:`~filter_zoo.world.maps.map_server.load_yaml`: no object construction,
no alias expansion); files are at most :data:`MAX_FILE_BYTES`.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from filter_zoo.estimators.parameters import ParameterWarning

#: nav2's spellings (and ROS 1's legacy one) of the canonical names.
ALIASES: dict[str, str] = {
    "pf_err": "kld_err",
    "pf_z": "kld_z",
    **{f"alpha{i}": f"odom_alpha{i}" for i in range(1, 6)},
    "max_beams": "laser_max_beams",
    **{name: f"laser_{name}" for name in ("z_hit", "z_short", "z_max", "z_rand", "sigma_hit", "lambda_short")},
    "initial_pose.x": "initial_pose_x",
    "initial_pose.y": "initial_pose_y",
    "initial_pose.yaw": "initial_pose_a",
    "beam_skip_error_threshold_": "beam_skip_error_threshold",  # ROS 1 reads this misspelling first
    "robot_model_type": "odom_model_type",
}
#: nav2's ``robot_model_type`` plugins (and Galactic's names for the same classes) as ``odom_model_type``.
ROBOT_MODEL_TYPES: dict[str, str] = {
    "nav2_amcl::DifferentialMotionModel": "diff-corrected",
    "nav2_amcl::OmniMotionModel": "omni-corrected",
    "differential": "diff-corrected",
    "omnidirectional": "omni-corrected",
}
_TOPICS = "a topic: filter-zoo passes scans and odometry to the estimator directly"
_FRAMES = "a frame id: filter-zoo has one map frame and passes odometry directly"
_OUTPUT = "publishing or saving output: filter-zoo records every estimate"
#: ROS keys that do not apply to an estimator fed directly (ignored, with a warning), and why.
NOT_APPLYING: dict[str, str] = {
    "scan_topic": _TOPICS,
    "map_topic": _TOPICS,
    "use_map_topic": _TOPICS,
    "first_map_only": "map updates: the estimator's map is fixed",
    "odom_frame_id": _FRAMES,
    "base_frame_id": _FRAMES,
    "global_frame_id": _FRAMES,
    "tf_broadcast": _OUTPUT,
    "transform_tolerance": "TF timing: no transforms are looked up",
    "gui_publish_rate": _OUTPUT,
    "save_pose_rate": _OUTPUT,
    "initialize_at_saved_pose": _OUTPUT,
    "saved_pose_filepath": _OUTPUT,
    "std_warn_level_x": "diagnostics output",
    "std_warn_level_y": "diagnostics output",
    "std_warn_level_yaw": "diagnostics output",
    "bag_scan_period": "ROS 1's --run-from-bag throttle",
    "restore_defaults": "dynamic_reconfigure",
    "force_update_after_initialpose": "no initialpose message arrives after reset (the first scan always updates)",
    "force_update_after_set_map": "no set_map call arrives after reset (the first scan always updates)",
    "always_reset_initial_pose": "lifecycle: every reset starts from the prior it is given",
    "random_seed": "randomness comes from the generator reset is given",
    "freespace_downsampling": "not modelled: random poses are drawn from the map's whole valid region",
    "initial_pose.z": "planar robot",
    "use_sim_time": "ROS clock",
    "introspection_mode": "ROS plumbing",
    "bond_heartbeat_period": "ROS plumbing",
    "allow_parameter_qos_overrides": "ROS plumbing",
}
#: Prefixes of nav2 keys that are ROS plumbing too.
NOT_APPLYING_PREFIXES = ("qos_overrides.",)

#: ROS 1 amcl's defaults (the node's code, ``amcl_node.cpp``, noetic), by canonical name. Its recovery
#: alphas are the node code's 0.001 / 0.1, which the running node uses; AMCL.cfg and the wiki say 0.
ROS1_DEFAULTS: dict[str, Any] = {
    "min_particles": 100,
    "max_particles": 5000,
    "kld_err": 0.01,
    "kld_z": 0.99,
    "update_min_d": 0.2,
    "update_min_a": math.pi / 6,
    "resample_interval": 2,
    "selective_resampling": False,
    "recovery_alpha_slow": 0.001,
    "recovery_alpha_fast": 0.1,
    "odom_model_type": "diff",
    **{f"odom_alpha{i}": 0.2 for i in range(1, 6)},
    "laser_model_type": "likelihood_field",
    "laser_max_beams": 30,
    "laser_min_range": -1.0,
    "laser_max_range": -1.0,
    "laser_z_hit": 0.95,
    "laser_z_short": 0.1,
    "laser_z_max": 0.05,
    "laser_z_rand": 0.05,
    "laser_sigma_hit": 0.2,
    "laser_lambda_short": 0.1,
    "laser_likelihood_max_dist": 2.0,
    "do_beamskip": False,
    "beam_skip_distance": 0.5,
    "beam_skip_threshold": 0.3,
    "beam_skip_error_threshold": 0.9,
    "set_initial_pose": False,
    "initial_pose_x": 0.0,
    "initial_pose_y": 0.0,
    "initial_pose_a": 0.0,
    "initial_cov_xx": 0.25,
    "initial_cov_yy": 0.25,
    "initial_cov_aa": (math.pi / 12) ** 2,
}
#: What nav2 does where the estimator's defaults (nav2's) cannot say it: nav2 has no initial_cov_*, and its
#: set_initial_pose starts every particle on the pose.
NAV2_OVERRIDES: dict[str, Any] = {"initial_cov_xx": 0.0, "initial_cov_yy": 0.0, "initial_cov_aa": 0.0}
#: ``params=`` names that stand for a ROS's defaults rather than a file.
PRESETS = ("nav2", "ros1")
#: Largest parameter file read (bytes).
MAX_FILE_BYTES = 1_000_000
_INITIAL_POSE_KEYS = ("initial_pose_x", "initial_pose_y", "initial_pose_a")


def flavour_defaults(flavour: str, defaults: Mapping[str, Any]) -> dict[str, Any]:
    """Every canonical parameter at ``flavour``'s defaults (``"nav2"`` or ``"ros1"``).

    ``defaults``: the estimator's declared defaults, canonical name -> value (the caller, amcl itself,
    passes them, so this module needs nothing of the estimator's).
    """
    defaults = dict(defaults)
    if flavour == "ros1":
        return {**defaults, **ROS1_DEFAULTS}
    return {**defaults, **NAV2_OVERRIDES}


def _coerced(name: str, value: Any, defaults: Mapping[str, Any]) -> Any:
    """ROS's typing: an integer given for a real parameter is that real (YAML ``0`` for ``0.0``)."""
    default = defaults.get(name)
    real = isinstance(default, float) or name == "kld_confidence"
    if real and isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    if name == "odom_model_type" and isinstance(value, str):
        return ROBOT_MODEL_TYPES.get(value, value)
    return value


def translate(
    params: Mapping[str, Any], defaults: Mapping[str, Any], source: str = "amcl"
) -> tuple[dict[str, Any], dict[str, str], dict[str, str]]:
    """``(canonical parameters, ignored keys with why, how each canonical name was spelled)``.

    Aliases are renamed, plumbing set aside, values coerced to the type of
    their entry in ``defaults`` (the estimator's declared defaults); unknown
    keys are kept under their names (the caller refuses them).

    Raises
    ------
    ValueError
        Two spellings of one parameter, naming both and ``source``.
    """
    out: dict[str, Any] = {}
    spelled: dict[str, str] = {}
    ignored: dict[str, str] = {}
    for key, value in params.items():
        if key in NOT_APPLYING or key.startswith(NOT_APPLYING_PREFIXES):
            ignored[key] = NOT_APPLYING.get(key, "ROS plumbing")
            continue
        name = ALIASES.get(key, key)
        if name in spelled:
            raise ValueError(f"{source}: {spelled[name]!r} and {key!r} are the same parameter ({name}); give one")
        spelled[name] = key
        out[name] = _coerced(name, value, defaults)
    return out, ignored, spelled


def canonical_amcl_params(params: Mapping[str, Any], defaults: Mapping[str, Any]) -> dict[str, Any]:
    """amcl's parameters under their canonical names (see the module docstring).

    Parameters
    ----------
    params : mapping
        Any spelling; ``params`` names a ROS parameter file or a preset.
    defaults : mapping
        amcl's declared defaults, canonical name -> value.

    Returns
    -------
    dict
        With ``params``: every canonical parameter (the file's ROS's
        defaults filled in) with the explicit keys on top; without: the
        given keys, renamed.

    Raises
    ------
    ValueError
        One line: an unreadable file, keys amcl does not know in it, or two
        spellings of one parameter.

    Warns
    -----
    ParameterWarning
        One line listing the ROS keys that do not apply, and why.
    """
    given = dict(params)
    source = given.pop("params", None)
    explicit, ignored, _ = translate(given, defaults)
    if source is None:
        _warn_ignored("amcl", ignored)
        return explicit
    if not isinstance(source, str) or not source:
        raise ValueError(f"amcl: params must name a ROS parameter file or one of {list(PRESETS)}, got {source!r}")
    if source in PRESETS and not Path(source).exists():
        return {**flavour_defaults(source, defaults), **explicit}
    flavour, raw = read_ros_parameters(source)
    from_file, file_ignored, spelled = translate(raw, defaults, source)
    known = set(defaults)
    unknown = sorted(set(from_file) - known)
    if unknown:
        raise ValueError(
            f"{source}: amcl has no parameter {', '.join(unknown)}; see the 'Coming from ROS' table of the real-data guide"
        )
    if not from_file.get("set_initial_pose", False):
        unused = [spelled[name] for name in _INITIAL_POSE_KEYS if name in from_file]
        if unused:
            file_ignored[", ".join(unused)] = (
                "used only with set_initial_pose: true; the prior reset is given acts as amcl's initialpose message"
            )
    _warn_ignored(source, {**file_ignored, **ignored})
    return {**flavour_defaults(flavour, defaults), **from_file, **explicit}


def _warn_ignored(source: str, ignored: Mapping[str, str]) -> None:
    if ignored:
        listed = "; ".join(f"{key} ({why})" for key, why in ignored.items())
        warnings.warn(f"{source}: ROS parameters that do not apply here, ignored: {listed}", ParameterWarning, 3)


# --------------------------------------------------------------------- files
def read_ros_parameters(path: str | Path) -> tuple[str, dict[str, Any]]:
    """``(flavour, parameters)`` of the amcl node in a ROS parameter or launch file.

    ``flavour`` is ``"nav2"`` for a ROS 2 file (``ros__parameters``, or a
    ROS 2 launch file's ``nav2_amcl`` node) and ``"ros1"`` otherwise. Nested
    ROS 2 maps are flattened with dots (``initial_pose.x``).

    Raises
    ------
    ValueError
        One line naming the file: missing, too large, not UTF-8, not YAML / XML,
        no amcl node, or a launch substitution that would need ROS to evaluate.
    """
    path = Path(path)
    try:
        size = path.stat().st_size
        if size > MAX_FILE_BYTES:
            raise ValueError(f"{path}: {size} bytes, more than the {MAX_FILE_BYTES} a parameter file may have")
        text = path.read_bytes().decode("utf-8")
    except FileNotFoundError:
        raise ValueError(f"{path}: no such parameter file") from None
    except IsADirectoryError:
        raise ValueError(f"{path}: a directory, not a parameter file") from None
    except UnicodeDecodeError:
        raise ValueError(f"{path}: not UTF-8 text") from None
    if path.suffix.lower() in (".launch", ".xml"):
        from filter_zoo.estimators.particle.amcl_launch import read_launch_parameters

        return read_launch_parameters(text, str(path))
    return _yaml_parameters(text, str(path))


def _yaml_parameters(text: str, source: str) -> tuple[str, dict[str, Any]]:
    import yaml

    from filter_zoo.world.maps.map_server import load_yaml

    try:
        document = load_yaml(text, "an amcl parameter file")
    except yaml.YAMLError as error:
        raise ValueError(f"{source}: not valid YAML ({' '.join(str(error).split())})") from None
    if not isinstance(document, dict):
        raise ValueError(f"{source}: a parameter file must be a YAML mapping, got {type(document).__name__}")
    node = next((document[key] for key in ("amcl", "/amcl") if key in document), None)
    if node is None and "ros__parameters" in document:
        node = document
    if node is None:
        nodes = sorted(str(key) for key, value in document.items() if isinstance(value, dict))
        if nodes:
            raise ValueError(f"{source}: no amcl node (the file's nodes: {', '.join(nodes)})")
        return "ros1", document  # a ROS 1 file of the node's private parameters
    if not isinstance(node, dict):
        raise ValueError(f"{source}: the amcl node must be a mapping, got {node!r}")
    if "ros__parameters" in node:
        parameters = node["ros__parameters"]
        if not isinstance(parameters, dict):
            raise ValueError(f"{source}: amcl.ros__parameters must be a mapping, got {parameters!r}")
        return "nav2", flattened(parameters)
    return "ros1", node


def flattened(parameters: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """ROS 2's nested parameter maps as dotted names (``initial_pose: {x: 1}`` -> ``initial_pose.x``)."""
    out: dict[str, Any] = {}
    for key, value in parameters.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict):
            out.update(flattened(value, f"{name}."))
        else:
            out[name] = value
    return out
