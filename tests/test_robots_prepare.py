"""Vendor URDFs prepared for PyBullet (meshes behind package://, massless links)."""

import pytest
from robot_urdfs import vendor_style, write

from robots.prepare import prepare_urdf
from robots.spec import inspect_urdf

STL = b"solid t\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 0.01 0 0\nvertex 0 0.01 0\nendloop\nendfacet\nendsolid t\n"


@pytest.fixture
def vendor(tmp_path):
    pkg = tmp_path / "vendorbot_description"
    (pkg / "meshes").mkdir(parents=True)
    (pkg / "meshes" / "body.stl").write_bytes(STL)
    (pkg / "urdf").mkdir()
    return write(pkg / "urdf", "vendorbot.urdf", vendor_style(str(pkg)))


def test_prepare_resolves_drops_and_reroots(vendor, tmp_path):
    before = vendor.read_bytes()
    prep = prepare_urdf(vendor, tmp_path / "out")
    assert vendor.read_bytes() == before  # never edits the user's file
    text = prep.path.read_text()
    assert str(tmp_path / "vendorbot_description" / "meshes" / "body.stl") in text
    assert "missing_pkg" not in text
    joined = "\n".join(prep.changes)
    assert "dropped visual mesh 'package://missing_pkg/meshes/lidar.stl'" in joined
    assert "removed massless root link 'base_footprint'" in joined
    assert "imu_link" in joined
    spec = inspect_urdf(prep.path)
    assert spec.root_link == "base_link" and not spec.massless_links
    assert spec.axle_height == pytest.approx(0.0)


def test_prepared_vendor_file_loads_in_pybullet_with_its_mass(vendor):
    import pybullet as pb
    prep = prepare_urdf(vendor)
    try:
        cid = pb.connect(pb.DIRECT)
        try:
            with pytest.raises(pb.error):  # the raw file: PyBullet cannot find the package:// mesh
                pb.loadURDF(str(vendor), physicsClientId=cid)
            b = pb.loadURDF(str(prep.path), flags=pb.URDF_USE_INERTIA_FROM_FILE, physicsClientId=cid)
            masses = [pb.getDynamicsInfo(b, i, physicsClientId=cid)[0]
                      for i in range(-1, pb.getNumJoints(b, physicsClientId=cid))]
            assert sum(masses) == pytest.approx(0.545)  # no silent 1 kg links
        finally:
            pb.disconnect(cid)
        assert prep.path.exists()
    finally:
        prep.cleanup()
    assert not prep.path.exists()
