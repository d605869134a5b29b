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

Before anything reads it (:func:`check_urdf`, run by :func:`read_urdf`), a file must be:

- a regular file (not a folder, a FIFO or a device) of at most :data:`MAX_URDF_BYTES`
  (20 MiB; ``PSSIM_MAX_URDF_BYTES`` sets another cap, in bytes), XML nested at most
  :data:`MAX_URDF_DEPTH` elements deep;
- one kinematic tree: every joint names a declared ``<parent link>`` and ``<child link>``, not
  the same one; no link is the child of two joints; exactly one root link; no loops;
- made of finite numbers in range (:data:`NUMBER_RULES`): ``xyz`` / ``rpy`` / ``size`` /
  ``scale`` three numbers each (extra ones are ignored, as PyBullet does), positions and
  sizes within :data:`MAX_LENGTH_M`, radii, lengths, sizes and masses >= 0, the axis of a
  moving joint not zero, joint limits, inertias and angles within :data:`MAX_LIMIT`. ``nan``,
  ``inf``, ``1e999`` and words are refused, naming the element and the attribute.
"""

from __future__ import annotations

import logging
import math
import os
import re
from pathlib import Path

from lxml import etree

from .errors import RobotError

log = logging.getLogger(__name__)

MAX_URDF_BYTES = 20 * 1024 * 1024
MAX_URDF_BYTES_ENV = "PSSIM_MAX_URDF_BYTES"
#: the deepest element nesting accepted (a URDF nests 4 or 5 deep: robot/link/collision/geometry/box)
MAX_URDF_DEPTH = 64
#: the largest magnitude of a position or a size, metres
MAX_LENGTH_M = 1e4
#: the largest magnitude of any other number (joint limits, masses, inertias, angles)
MAX_LIMIT = 1e12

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

    skip = _in_ignored_block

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
    from pssim.fileio import byte_limit, read_bounded_bytes

    path = Path(path)
    data = read_bounded_bytes(path, limit=byte_limit(MAX_URDF_BYTES_ENV, MAX_URDF_BYTES, RobotError),
                              what="URDF file", error=RobotError, limit_env=MAX_URDF_BYTES_ENV)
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
    depth, stack = 0, [(root, 1)]
    while stack:
        el, d = stack.pop()
        depth = max(depth, d)
        if depth > MAX_URDF_DEPTH:
            raise RobotError(f"{path}: elements nested more than {MAX_URDF_DEPTH} deep (is this a URDF?)")
        stack.extend((c, d + 1) for c in el)
    return doc


# -- the checks every URDF passes before use ---------------------------------------------------
#: (element, attribute) -> (how many numbers, smallest, largest, what it is); ``None`` count:
#: any number of values >= 1. Elements inside <gazebo>, <transmission>, <ros2_control> are
#: not checked (pssim and PyBullet ignore them).
NUMBER_RULES: dict[tuple[str, str], tuple[int | None, float, float, str]] = {
    ("origin", "xyz"): (3, -MAX_LENGTH_M, MAX_LENGTH_M, "a position, metres"),
    ("origin", "rpy"): (3, -MAX_LIMIT, MAX_LIMIT, "angles, radians"),
    ("axis", "xyz"): (3, -MAX_LIMIT, MAX_LIMIT, "an axis"),
    ("limit", "velocity"): (1, -MAX_LIMIT, MAX_LIMIT, "a speed limit"),
    ("limit", "effort"): (1, -MAX_LIMIT, MAX_LIMIT, "an effort limit"),
    ("limit", "lower"): (1, -MAX_LIMIT, MAX_LIMIT, "a joint limit"),
    ("limit", "upper"): (1, -MAX_LIMIT, MAX_LIMIT, "a joint limit"),
    ("cylinder", "radius"): (1, 0.0, MAX_LENGTH_M, "a radius, metres"),
    ("cylinder", "length"): (1, 0.0, MAX_LENGTH_M, "a length, metres"),
    ("sphere", "radius"): (1, 0.0, MAX_LENGTH_M, "a radius, metres"),
    ("capsule", "radius"): (1, 0.0, MAX_LENGTH_M, "a radius, metres"),
    ("capsule", "length"): (1, 0.0, MAX_LENGTH_M, "a length, metres"),
    ("box", "size"): (3, 0.0, MAX_LENGTH_M, "sizes, metres"),
    ("mesh", "scale"): (3, -MAX_LENGTH_M, MAX_LENGTH_M, "scale factors"),
    ("mass", "value"): (1, 0.0, MAX_LIMIT, "a mass, kg"),
    **{("inertia", k): (1, -MAX_LIMIT, MAX_LIMIT, "an inertia, kg m^2")
       for k in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")},
    ("dynamics", "damping"): (1, -MAX_LIMIT, MAX_LIMIT, "a damping"),
    ("dynamics", "friction"): (1, -MAX_LIMIT, MAX_LIMIT, "a friction"),
    ("mimic", "multiplier"): (1, -MAX_LIMIT, MAX_LIMIT, "a multiplier"),
    ("mimic", "offset"): (1, -MAX_LIMIT, MAX_LIMIT, "an offset"),
    ("color", "rgba"): (4, -MAX_LIMIT, MAX_LIMIT, "a colour"),
    **{("safety_controller", k): (1, -MAX_LIMIT, MAX_LIMIT, "a safety limit")
       for k in ("soft_lower_limit", "soft_upper_limit", "k_position", "k_velocity")},
    ("calibration", "rising"): (1, -MAX_LIMIT, MAX_LIMIT, "a calibration"),
    ("calibration", "falling"): (1, -MAX_LIMIT, MAX_LIMIT, "a calibration"),
}
_PARTS = {1: "one number", 3: "three numbers", 4: "four numbers"}


def _in_ignored_block(el) -> bool:
    cur = el
    while cur is not None:
        if isinstance(cur.tag, str) and etree.QName(cur).localname in _IGNORED_BLOCKS:
            return True
        cur = cur.getparent()
    return False


def _check_numbers(root, src: str) -> None:
    for el in root.iter():
        if not isinstance(el.tag, str):
            continue
        tag = etree.QName(el).localname
        for attr, value in el.attrib.items():
            rule = NUMBER_RULES.get((tag, attr))
            if rule is None or _in_ignored_block(el):
                continue
            count, lo, hi, what = rule
            where = f"{src}: {_where(el)} attribute {attr}={value[:60]!r}"
            words = value.split()
            try:
                vals = [float(w) for w in words]
            except ValueError:
                vals = None
            if vals is None or (count is not None and len(vals) < count) or not vals:
                raise RobotError(f"{where} must be {_PARTS.get(count, 'numbers')} ({what})")
            for v in vals:
                if not math.isfinite(v):
                    raise RobotError(f"{where} is not finite ({what})")
                if not lo <= v <= hi:
                    raise RobotError(f"{where} is out of range: {what} within [{lo:g}, {hi:g}]")
            parent = el.getparent()
            if (tag == "axis" and not any(vals) and parent is not None
                    and parent.get("type") in ("continuous", "revolute", "prismatic")):
                raise RobotError(f"{where}: the axis of a moving joint cannot be zero")


def _check_tree(root, src: str) -> None:
    """One kinematic tree: declared links, one root, no link with two parents, no loops."""
    links = [el.get("name") for el in root.findall("link")]
    if not links:
        raise RobotError(f"{src}: declares no <link>: not a robot")
    seen: set[str] = set()
    for name in links:
        if not name:
            raise RobotError(f"{src}: a <link> has no name")
        if name in seen:
            raise RobotError(f"{src}: two links are named {name!r}")
        seen.add(name)
    parent_of: dict[str, str] = {}
    children: dict[str, list[str]] = {}
    jnames: set[str] = set()
    for j in root.findall("joint"):
        jn = j.get("name")
        if not jn:
            raise RobotError(f"{src}: a <joint> has no name")
        if jn in jnames:
            raise RobotError(f"{src}: two joints are named {jn!r}")
        jnames.add(jn)
        ends = {}
        for end in ("parent", "child"):
            el = j.find(end)
            ends[end] = None if el is None else el.get("link")
            if not ends[end]:
                raise RobotError(f"{src}: joint {jn!r} has no <{end} link=...>")
            if ends[end] not in seen:
                raise RobotError(f"{src}: joint {jn!r} names {end} link {ends[end]!r}, which the file does not "
                                 "declare")
        parent, child = ends["parent"], ends["child"]
        if parent == child:
            raise RobotError(f"{src}: joint {jn!r} joins link {child!r} to itself (a loop)")
        if child in parent_of:
            raise RobotError(f"{src}: link {child!r} is the child of two joints ({parent_of[child]!r} and {jn!r}); "
                             "a URDF is a tree")
        parent_of[child] = jn
        children.setdefault(parent, []).append(child)
    roots = [n for n in links if n not in parent_of]
    if not roots:
        raise RobotError(f"{src}: every link is a joint's child, so the joints form a loop and there is no root link")
    reached, todo = set(), list(roots)
    while todo:
        n = todo.pop()
        if n not in reached:
            reached.add(n)
            todo.extend(children.get(n, ()))
    loop = [n for n in links if n not in reached]
    if loop:
        raise RobotError(f"{src}: the joints form a loop through link {loop[0]!r} (a URDF is a tree)")
    if len(roots) > 1:
        raise RobotError(f"{src}: {len(roots)} root links ({', '.join(repr(r) for r in roots[:4])}): every link "
                         "but the root must be a joint's child (connect or remove the others)")


def check_urdf(tree: etree._ElementTree, path: str | Path) -> None:
    """Refuse (:class:`RobotError`, one line) a URDF that is not one tree of declared links or
    holds a number that is not finite or out of range (rules in the module docstring)."""
    root = tree.getroot()
    src = Path(path).name
    _check_tree(root, src)
    _check_numbers(root, src)


def read_urdf(path: str | Path) -> tuple[etree._ElementTree, list[str]]:
    """:func:`parse_urdf_xml`, :func:`expand_substitutions`, :func:`check_urdf`: the tree and the expansions."""
    path = Path(path)
    tree = parse_urdf_xml(path)
    subs = expand_substitutions(tree, path)
    check_urdf(tree, path)
    return tree, subs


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
