"""The amcl node's ``<param>`` elements of a ROS 1 or ROS 2 launch file (XML).

ROS 1: ``<node pkg="amcl" type="amcl" ...>`` with ``<param name=... value=...
type=...>`` children (values typed as ``roslaunch`` types them: ``int``, then
``float``, then ``true`` / ``false``, else a string) and inline ``<rosparam>``
YAML. ROS 2: ``<node pkg="nav2_amcl" exec="amcl" ...>`` with ``<param>``
children. The node is looked for anywhere in the file (inside ``<group>`` too).
What only ROS can evaluate is refused in one line naming it: ``$(...)``
substitutions, ``<rosparam file=...>`` and ``<param from=...>`` (point
``params=`` at that YAML file instead). Files with a DTD are refused, so no
entity is ever expanded; YAML in them is read without aliases.
"""

from __future__ import annotations

import xml.etree.ElementTree as ElementTree
from typing import Any

from filter_zoo.world.maps.map_server import load_yaml

_PACKAGES = ("amcl", "nav2_amcl")


def _typed(text: str, kind: str | None, where: str) -> Any:
    """A ``<param>`` value as roslaunch types it (``type`` attribute, else int, float, bool, string)."""
    if kind in ("str", "string"):
        return text
    if kind == "yaml":
        return load_yaml(text, "a launch file's parameter")
    if kind == "bool" or (kind is None and text.strip().lower() in ("true", "false")):
        if text.strip().lower() not in ("true", "false"):
            raise ValueError(f"{where} must be true or false, got {text!r}")
        return text.strip().lower() == "true"
    for convert, names in ((int, ("int", "integer")), (float, ("double", "float"))):
        if kind is None or kind in names:
            try:
                return convert(text)
            except ValueError:
                if kind is not None:
                    raise ValueError(f"{where} must be {names[0]}, got {text!r}") from None
    if kind is not None:
        raise ValueError(f"{where} has the unknown type {kind!r}")
    return text


def _amcl_node(root: ElementTree.Element, source: str) -> ElementTree.Element:
    nodes = [element for element in root.iter("node")]
    for node in nodes:
        if node.get("pkg") in _PACKAGES or "amcl" in (node.get("type"), node.get("exec")):
            return node
    found = ", ".join(sorted({str(node.get("pkg") or node.get("name")) for node in nodes})) or "none"
    raise ValueError(f"{source}: no amcl node (pkg amcl or nav2_amcl; the file's nodes: {found})")


def read_launch_parameters(text: str, source: str) -> tuple[str, dict[str, Any]]:
    """``(flavour, parameters)`` of the amcl node in launch-file ``text`` (see the module docstring)."""
    import yaml

    if "<!DOCTYPE" in text or "<!ENTITY" in text:
        raise ValueError(f"{source}: a launch file with a DTD is not read")
    try:
        root = ElementTree.fromstring(text)
    except ElementTree.ParseError as error:
        raise ValueError(f"{source}: not valid XML ({error})") from None
    node = _amcl_node(root, source)
    flavour = "nav2" if node.get("pkg") == "nav2_amcl" or node.get("exec") is not None else "ros1"
    parameters: dict[str, Any] = {}
    for child in node:
        if child.tag == "param":
            name, value = child.get("name"), child.get("value")
            if child.get("from") is not None:
                raise ValueError(f"{source}: <param from=...> is not followed; point params= at that file")
            if not name or value is None:
                raise ValueError(f"{source}: a <param> of the amcl node needs name and value")
            if "$(" in value:
                raise ValueError(f"{source}: {name} = {value!r} needs a launch substitution; give its value")
            parameters[name] = _typed(value, child.get("type"), f"{source}: {name}")
        elif child.tag == "rosparam":
            if child.get("file") is not None:
                raise ValueError(f"{source}: <rosparam file=...> is not followed; point params= at that file")
            try:
                inline = load_yaml(child.text or "", "a launch file's rosparam") or {}
            except yaml.YAMLError as error:
                raise ValueError(
                    f"{source}: an inline <rosparam> is not valid YAML ({' '.join(str(error).split())})"
                ) from None
            if not isinstance(inline, dict):
                raise ValueError(f"{source}: an inline <rosparam> must be a YAML mapping")
            parameters.update(inline)
    return flavour, parameters
