"""Safe reading of untrusted URDF files.

Every URDF is parsed first with lxml ``XMLParser(resolve_entities=False, no_network=True)``
and refused when it declares entities or a DTD (no "billion laughs", no external entities,
no network); only then is the already parsed tree handed to yourdfpy. yourdfpy's own loader
is never pointed at the file (it parses with entity expansion on).
"""

from __future__ import annotations

import logging
from pathlib import Path

from lxml import etree

from .errors import RobotError

log = logging.getLogger(__name__)

MAX_URDF_BYTES = 20 * 1024 * 1024


def _parser() -> etree.XMLParser:
    return etree.XMLParser(resolve_entities=False, no_network=True, load_dtd=False, dtd_validation=False,
                           huge_tree=False, remove_blank_text=True, remove_comments=True)


def parse_urdf_xml(path: str | Path) -> etree._ElementTree:
    """Parse a URDF file safely and return its lxml tree.

    Raises:
        RobotError: the file is missing, too large, not XML, declares a DTD or entities, or
            its root is not ``<robot>``.
    """
    path = Path(path)
    if not path.is_file():
        raise RobotError(f"URDF file {path} does not exist")
    size = path.stat().st_size
    if size > MAX_URDF_BYTES:
        raise RobotError(f"{path}: {size} bytes is too large for a URDF (limit {MAX_URDF_BYTES})")
    data = path.read_bytes()
    try:
        doc = etree.fromstring(data, parser=_parser()).getroottree()
    except etree.XMLSyntaxError as exc:
        raise RobotError(f"{path}: not well-formed XML ({exc.msg})") from None
    dtd = doc.docinfo.internalDTD
    if dtd is not None or doc.docinfo.doctype:
        n_ent = len(list(dtd.iterentities())) if dtd is not None else 0
        what = f"declares {n_ent} XML entit{'y' if n_ent == 1 else 'ies'}" if n_ent else "has a DOCTYPE"
        raise RobotError(f"{path}: refusing an untrusted URDF that {what} (entity expansion is disabled)")
    root = doc.getroot()
    if any(isinstance(el, etree._Entity) for el in root.iter()):
        raise RobotError(f"{path}: refusing a URDF that uses XML entities")
    if root.tag != "robot":
        raise RobotError(f"{path}: root element is <{root.tag}>, expected <robot> (is this a URDF?)")
    return doc


def load_urdf(path: str | Path, tree: etree._ElementTree | None = None):
    """Load a URDF with yourdfpy from a safely parsed tree (no meshes loaded).

    Returns:
        yourdfpy.URDF with its scene graph built (for transforms).
    """
    import yourdfpy

    path = Path(path)
    tree = parse_urdf_xml(path) if tree is None else tree
    root = tree.getroot()
    try:
        robot = yourdfpy.URDF._parse_robot(xml_element=root)
        return yourdfpy.URDF(robot=robot, build_scene_graph=True, load_meshes=False,
                             load_collision_meshes=False, mesh_dir=str(path.parent))
    except RobotError:
        raise
    except Exception as exc:  # yourdfpy raises bare TypeErrors/KeyErrors on malformed files
        raise RobotError(f"{path}: not a valid URDF ({type(exc).__name__}: {exc})") from None
