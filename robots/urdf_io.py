"""Safe reading of untrusted URDF files.

Every URDF is parsed first with lxml ``XMLParser(resolve_entities=False, no_network=True)``
and refused when it declares entities or a DTD (no "billion laughs", no external entities,
no network); only then is the already parsed tree handed to yourdfpy. yourdfpy's own loader
is never pointed at the file (it parses with entity expansion on).

ROS substitution args in attribute values, as xacro leaves them in generated files (e.g.
pybullet_data's husky.urdf: ``rpy="$(optenv HUSKY_IMU_RPY 0 -1.5708 3.1416)"``), are expanded
after parsing (:func:`expand_substitutions`): ``$(optenv VAR default...)`` (the variable, else
the default), ``$(env VAR)``, ``$(arg NAME)`` (the default of an ``<xacro:arg>`` / ``<arg>`` in
the file), ``$(find PKG)`` (the package folder, found like ``package://``) and ``$(dirname)``.
Each one is reported; one that cannot be resolved is one line naming the element and the
attribute (:class:`SubstitutionError`). Inside ``<gazebo>``, ``<transmission>`` and
``<ros2_control>`` (which pssim and PyBullet ignore) nothing is expanded or refused.
"""

from __future__ import annotations

import logging
import os
import re
from pathlib import Path

from lxml import etree

from .errors import RobotError

log = logging.getLogger(__name__)

MAX_URDF_BYTES = 20 * 1024 * 1024

_SUBST = re.compile(r"\$\(([^()$]*)\)")  # innermost $(...) first
_IGNORED_BLOCKS = ("gazebo", "transmission", "ros2_control")


class SubstitutionError(RobotError):
    """A ROS substitution arg in a URDF cannot be resolved."""


def _package_xml_name(d: Path) -> str | None:
    px = d / "package.xml"
    if not px.is_file():
        return None
    try:
        root = etree.fromstring(px.read_bytes(), parser=_parser())
    except etree.XMLSyntaxError:
        return None
    el = root.find("name")
    return el.text.strip() if el is not None and el.text else None


def find_package(pkg: str, urdf_dir: Path) -> Path | None:
    """The folder of ROS package ``pkg``: ``ROS_PACKAGE_PATH`` entries (``entry/pkg``, or an
    entry whose package.xml names it), then the folders above the URDF (``anc/pkg``, or a
    folder named ``pkg`` or whose package.xml names it); None if not found."""
    cands = []
    for entry in os.environ.get("ROS_PACKAGE_PATH", "").split(os.pathsep):
        if entry:
            cands += [Path(entry) / pkg, Path(entry)]
    for anc in [urdf_dir, *urdf_dir.parents]:
        cands += [anc / pkg, anc]
    for c in cands:
        if c.is_dir() and (c.name == pkg or _package_xml_name(c) == pkg):
            return c.resolve()
    return None


def resolve_mesh(filename: str, urdf_dir: Path) -> Path | None:
    """Find the file behind a URDF mesh filename (``file://``, ``package://``, relative or
    absolute), or None."""
    if filename.startswith("file://"):
        p = Path(filename[7:])
        return p if p.is_file() else None
    if filename.startswith("package://"):
        rest = filename[len("package://"):]
        pkg, _, rel = rest.partition("/")
        candidates = []
        for entry in os.environ.get("ROS_PACKAGE_PATH", "").split(os.pathsep):
            if entry:
                candidates += [Path(entry) / pkg, Path(entry)]
        for anc in [urdf_dir, *urdf_dir.parents]:
            candidates += [anc / pkg]
            if anc.name == pkg or _package_xml_name(anc) == pkg:
                candidates.append(anc)
        for c in candidates:
            p = c / rel
            if p.is_file():
                return p.resolve()
        return None
    p = Path(filename)
    if not p.is_absolute():
        p = urdf_dir / p
    return p.resolve() if p.is_file() else None


def _where(el) -> str:
    """``<origin> of <joint name='imu_joint'>``: the element, and its nearest named ancestor."""
    def tag(x):
        name = x.get("name")
        return f"<{etree.QName(x).localname}" + (f" name={name!r}>" if name is not None else ">")

    if el.get("name") is not None:
        return tag(el)
    cur = el.getparent()
    while cur is not None and cur.get("name") is None:
        cur = cur.getparent()
    return tag(el) + (f" of {tag(cur)}" if cur is not None else "")


def _arg_defaults(root) -> dict[str, str]:
    out = {}
    for el in root.iter():
        if isinstance(el.tag, str) and etree.QName(el).localname == "arg" and el.get("name"):
            val = el.get("default", el.get("value"))
            if val is not None:
                out[el.get("name")] = val
    return out


def expand_substitutions(tree: etree._ElementTree, path: Path) -> list[str]:
    """Expand ROS substitution args in the attribute values of a parsed URDF, in place.

    Returns one line per expansion. Raises :class:`SubstitutionError` (one line naming the
    element and attribute) for one that cannot be resolved, and for a xacro ``${...}`` expression
    (the file needs xacro first).
    """
    root = tree.getroot()
    urdf_dir = path.resolve().parent
    args = None
    done: list[str] = []

    def skip(el) -> bool:
        cur = el
        while cur is not None:
            if isinstance(cur.tag, str) and etree.QName(cur).localname in _IGNORED_BLOCKS:
                return True
            cur = cur.getparent()
        return False

    for el in root.iter():
        if not isinstance(el.tag, str):
            continue
        for attr, value in list(el.attrib.items()):
            if "$" not in value or skip(el):
                continue
            where = f"{path.name}: {_where(el)} attribute {attr!r}"
            if "${" in value:
                raise SubstitutionError(f"{where}: xacro expression {value!r}; run xacro on the file first")
            text = value
            for _ in range(32):  # nested substitutions resolve from the inside out
                m = _SUBST.search(text)
                if m is None:
                    break
                words = m.group(1).split()
                kind, rest = (words[0], words[1:]) if words else ("", [])
                if kind == "optenv" and rest:
                    val = os.environ.get(rest[0], " ".join(rest[1:]))
                elif kind == "env" and len(rest) == 1:
                    if rest[0] not in os.environ:
                        raise SubstitutionError(f"{where}: $(env {rest[0]}) cannot be resolved: environment "
                                                f"variable {rest[0]} is not set")
                    val = os.environ[rest[0]]
                elif kind == "arg" and len(rest) == 1:
                    args = _arg_defaults(root) if args is None else args
                    if rest[0] not in args:
                        raise SubstitutionError(f"{where}: $(arg {rest[0]}) cannot be resolved: the file declares "
                                                "no default for it")
                    val = args[rest[0]]
                elif kind == "find" and len(rest) == 1:
                    found = find_package(rest[0], urdf_dir)
                    if found is None:
                        raise SubstitutionError(f"{where}: $(find {rest[0]}) cannot be resolved: no package "
                                                f"{rest[0]!r} in ROS_PACKAGE_PATH or the folders above the file")
                    val = str(found)
                elif kind == "dirname" and not rest:
                    val = str(urdf_dir)
                else:
                    raise SubstitutionError(f"{where}: unsupported substitution $({m.group(1)})")
                text = text[:m.start()] + val + text[m.end():]
            else:
                raise SubstitutionError(f"{where}: substitutions nested too deeply")
            if "$(" in text:
                raise SubstitutionError(f"{where}: malformed substitution in {value!r}")
            el.set(attr, text)
            done.append(f"substituted {value!r} -> {text!r} in {_where(el)} attribute {attr!r}")
    return done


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
        if b"<!ENTITY" in data or b"<!DOCTYPE" in data:  # e.g. libxml2's amplification limit: say it our way
            raise RobotError(f"{path}: refusing an untrusted URDF that declares XML entities "
                             "(entity expansion is disabled)") from None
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


def read_urdf(path: str | Path) -> tuple[etree._ElementTree, list[str]]:
    """:func:`parse_urdf_xml` then :func:`expand_substitutions`: the tree and the expansions."""
    path = Path(path)
    tree = parse_urdf_xml(path)
    return tree, expand_substitutions(tree, path)


def load_urdf(path: str | Path, tree: etree._ElementTree | None = None):
    """Load a URDF with yourdfpy from a safely parsed tree (no meshes loaded).

    Returns:
        yourdfpy.URDF with its scene graph built (for transforms).
    """
    import yourdfpy

    path = Path(path)
    tree = read_urdf(path)[0] if tree is None else tree
    root = tree.getroot()
    ylog = logging.getLogger("yourdfpy")  # its WARNINGs (unconnected links...) would precede our one line
    level, ylog.level = ylog.level, logging.ERROR
    try:
        robot = yourdfpy.URDF._parse_robot(xml_element=root)
        return yourdfpy.URDF(robot=robot, build_scene_graph=True, load_meshes=False,
                             load_collision_meshes=False, mesh_dir=str(path.parent))
    except RobotError:
        raise
    except Exception as exc:  # yourdfpy raises bare TypeErrors/KeyErrors on malformed files
        raise RobotError(f"{path}: not a valid URDF ({type(exc).__name__}: {exc})") from None
    finally:
        ylog.setLevel(level)
