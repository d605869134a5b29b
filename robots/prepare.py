"""Make a vendor URDF loadable by PyBullet, as a prepared copy (the user's file is never edited).

What PyBullet gets wrong with description files as vendors publish them, and what is done:

- ROS substitution args left by xacro (``$(optenv VAR default)``, ``$(arg ...)``,
  ``$(find pkg)``) make PyBullet read zeros: they are expanded (:mod:`robots.urdf_io`).

- ``package://pkg/...`` (and relative) mesh paths it cannot find make ``loadURDF`` fail. Each
  mesh is looked up (``ROS_PACKAGE_PATH``, then the folders above the URDF: a folder named
  ``pkg``, a sibling ``pkg/``, or one whose ``package.xml`` names ``pkg``); found ones are
  written as absolute paths, missing ones are dropped (visual and collision alike). A dropped
  collision mesh is also listed in :attr:`PreparedURDF.missing_collision`: that part of the
  robot no longer touches anything (a body whose only collision was that mesh is a ghost that
  other robots drive through), so calibration and validation FAIL on it unless allowed
  (``--allow-missing-collision``).
- A link without ``<inertial>`` silently gets a mass of 1 kg. A massless root with no geometry
  and a single fixed child (the common ``base_footprint``) is removed and its child becomes
  the root; a massless leaf frame without geometry (sensor frames) is removed; any other
  massless link gets a tiny inertial (fixed links) or a small one (moving links).

Every change is reported as one line in :attr:`PreparedURDF.changes`.
"""

from __future__ import annotations

import copy
import logging
import shutil
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

from lxml import etree

from .errors import RobotError
from .urdf_io import read_urdf, resolve_mesh

log = logging.getLogger(__name__)


@dataclass
class PreparedURDF:
    """A prepared copy of a URDF.

    Attributes:
        path: the copy PyBullet should load.
        source: the user's file (untouched).
        changes: one line per change made.
        tmpdir: a temporary folder this object owns (removed by :meth:`cleanup`), or None.
        missing_collision: one dict per collision mesh that could not be found and was dropped:
            link, filename, left (collision elements the link still has: 0 = the link no longer
            collides at all).
    """

    path: Path
    source: Path
    changes: list[str] = field(default_factory=list)
    tmpdir: Path | None = None
    missing_collision: list[dict] = field(default_factory=list)

    def missing_collision_line(self) -> str:
        """One line naming the links that lost collision geometry ("" when none did)."""
        if not self.missing_collision:
            return ""
        parts = [f"link {m['link']!r} ({m['filename']}" + (", now without any collision)" if m["left"] == 0
                                                            else ")") for m in self.missing_collision]
        return "collision mesh not found, dropped: " + "; ".join(parts)

    def cleanup(self) -> None:
        if self.tmpdir is not None:
            shutil.rmtree(self.tmpdir, ignore_errors=True)
            self.tmpdir = None


def _has_geometry(link) -> bool:
    return link.find("visual") is not None or link.find("collision") is not None


def _add_inertial(link, mass: float, inertia: float) -> None:
    el = etree.SubElement(link, "inertial")
    etree.SubElement(el, "origin", xyz="0 0 0", rpy="0 0 0")
    etree.SubElement(el, "mass", value=f"{mass:.6g}")
    etree.SubElement(el, "inertia", ixx=f"{inertia:.6g}", ixy="0", ixz="0", iyy=f"{inertia:.6g}", iyz="0",
                     izz=f"{inertia:.6g}")


def prepare_tree(tree: etree._ElementTree, urdf_dir: Path, missing: list | None = None
                 ) -> tuple[etree._ElementTree, list[str]]:
    """Return a prepared copy of a parsed URDF tree and the list of changes (``missing``: a list
    that gets one dict per dropped collision mesh, see :attr:`PreparedURDF.missing_collision`)."""
    tree = copy.deepcopy(tree)
    root = tree.getroot()
    changes: list[str] = []
    # meshes
    for mesh in list(root.iter("mesh")):
        fn = mesh.get("filename", "")
        owner = mesh.getparent().getparent() if mesh.getparent() is not None else None  # visual/collision
        found = resolve_mesh(fn, urdf_dir) if fn else None
        if found is not None:
            if str(found) != fn:
                mesh.set("filename", str(found))
        elif owner is not None and owner.tag in ("visual", "collision"):
            link = owner.getparent()
            link.remove(owner)
            changes.append(f"dropped {owner.tag} mesh {fn!r} of link {link.get('name')!r}: file not found")
            if owner.tag == "collision" and missing is not None:
                missing.append({"link": link.get("name"), "filename": fn, "left": -1, "_el": link})
    for m in missing or []:
        if "_el" in m:
            m["left"] = len(m.pop("_el").findall("collision"))
    # massless links
    links = {l.get("name"): l for l in root.findall("link")}
    joints = root.findall("joint")
    children = {}
    parent_of = {}
    for j in joints:
        p, c = j.find("parent"), j.find("child")
        if p is None or c is None:
            continue
        children.setdefault(p.get("link"), []).append(j)
        parent_of[c.get("link")] = j
    total = 0.0
    for l in links.values():
        m = l.find("inertial/mass")
        if m is not None:
            try:
                total += float(m.get("value", "0"))
            except ValueError:
                pass
    tiny = max(1e-6, 1e-4 * total)
    roots = [n for n in links if n not in parent_of]
    for name, link in list(links.items()):
        if link.find("inertial") is not None:
            continue
        kids = children.get(name, [])
        pj = parent_of.get(name)
        if name in roots and not _has_geometry(link) and len(kids) == 1 and kids[0].get("type") == "fixed":
            root.remove(link)
            root.remove(kids[0])
            new_root = kids[0].find("child").get("link")
            changes.append(f"removed massless root link {name!r} (fixed to {new_root!r}, which is now the root): "
                           "PyBullet would give it 1 kg")
        elif pj is not None and not kids and not _has_geometry(link) and pj.get("type") == "fixed":
            root.remove(link)
            root.remove(pj)
            changes.append(f"removed massless frame link {name!r} (no geometry, fixed joint {pj.get('name')!r})")
        elif pj is None or pj.get("type") == "fixed":
            _add_inertial(link, tiny, tiny * 1e-4)
            changes.append(f"gave massless link {name!r} a tiny inertial ({tiny:.3g} kg) instead of PyBullet's 1 kg")
        else:
            mass = max(1e-3, 0.05 * total)
            _add_inertial(link, mass, mass * 1e-4)
            changes.append(f"gave massless moving link {name!r} a mass of {mass:.3g} kg (5% of the robot); "
                           "its inertia is a guess")
    return tree, changes


def prepare_urdf(path: str | Path, out_dir: str | Path | None = None) -> PreparedURDF:
    """Write a PyBullet-ready copy of a URDF and say what was changed.

    Args:
        path: the user's URDF (read only).
        out_dir: where to write the copy; default a new temporary folder owned by the result.
    """
    path = Path(path)
    tree, substitutions = read_urdf(path)
    missing: list[dict] = []
    prepared, changes = prepare_tree(tree, path.resolve().parent, missing)
    changes = substitutions + changes
    tmp = None
    if out_dir is None:
        tmp = Path(tempfile.mkdtemp(prefix="pssim-urdf-"))
        out_dir = tmp
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    out = out_dir / f"{path.stem}.prepared.urdf"
    if out.resolve() == path.resolve():
        raise RobotError(f"refusing to overwrite the source URDF {path}")
    prepared.write(str(out), xml_declaration=True, encoding="utf-8", pretty_print=True)
    for line in changes:
        log.info("%s: %s", path.name, line)
    return PreparedURDF(path=out, source=path, changes=changes, tmpdir=tmp, missing_collision=missing)
