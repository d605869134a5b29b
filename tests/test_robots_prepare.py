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


# --- ROS substitution args (issue 8, item 5) ---------------------------------------------------
from robot_urdfs import diff_drive  # noqa: E402

from robots.errors import RobotError  # noqa: E402
from robots.urdf_io import SubstitutionError  # noqa: E402


def _with_imu(rpy, xyz="0 0 0", extra=""):
    imu = (f'<link name="imu"><inertial><mass value="0.001"/><inertia ixx="1e-9" ixy="0" ixz="0" iyy="1e-9" '
           f'iyz="0" izz="1e-9"/></inertial></link><joint name="imu_joint" type="fixed"><parent link="base_link"/>'
           f'<child link="imu"/><origin rpy="{rpy}" xyz="{xyz}"/></joint>{extra}')
    return diff_drive(extra_root=imu)


def test_optenv_takes_its_default_or_the_variable(tmp_path, monkeypatch):
    p = write(tmp_path, "a.urdf", _with_imu("$(optenv PSSIM_TEST_RPY 0 -1.5708 3.1416)"))
    monkeypatch.delenv("PSSIM_TEST_RPY", raising=False)
    s = inspect_urdf(p)
    assert s.substitutions == ("substituted '$(optenv PSSIM_TEST_RPY 0 -1.5708 3.1416)' -> '0 -1.5708 3.1416' "
                               "in <origin> of <joint name='imu_joint'> attribute 'rpy'",)
    prep = prepare_urdf(p, tmp_path / "out")
    assert 'rpy="0 -1.5708 3.1416"' in prep.path.read_text() and s.substitutions[0] in prep.changes
    monkeypatch.setenv("PSSIM_TEST_RPY", "0 0 1")
    assert "-> '0 0 1'" in inspect_urdf(p).substitutions[0]


def test_env_missing_is_one_line_naming_element_and_attribute(tmp_path, monkeypatch):
    monkeypatch.delenv("PSSIM_TEST_MISSING", raising=False)
    p = write(tmp_path, "a.urdf", _with_imu("0 0 0", xyz="$(env PSSIM_TEST_MISSING)"))
    for fn in (inspect_urdf, prepare_urdf):
        with pytest.raises(SubstitutionError) as err:
            fn(p)
        msg = str(err.value)
        assert isinstance(err.value, RobotError) and "\n" not in msg
        assert "<origin> of <joint name='imu_joint'> attribute 'xyz'" in msg and "PSSIM_TEST_MISSING" in msg


def test_arg_default_from_the_file_or_refused(tmp_path):
    decl = '<xacro:arg name="imu_rpy" default="0 0 0.5"/>'
    text = _with_imu("$(arg imu_rpy)", extra=decl).replace('<robot name="test">',
                                                            '<robot name="test" xmlns:xacro="http://ros.org/wiki/xacro">')
    assert "-> '0 0 0.5'" in inspect_urdf(write(tmp_path, "a.urdf", text)).substitutions[0]
    with pytest.raises(SubstitutionError, match=r"\$\(arg other\) cannot be resolved"):
        inspect_urdf(write(tmp_path, "b.urdf", _with_imu("$(arg other)")))


def test_find_resolves_like_package_urls(vendor, tmp_path, monkeypatch):
    pkg = tmp_path / "vendorbot_description"
    (pkg / "package.xml").write_text("<package><name>vendorbot_description</name></package>")
    text = vendor.read_text().replace("package://vendorbot_description", "$(find vendorbot_description)")
    p = write(pkg / "urdf", "find.urdf", text)
    prep = prepare_urdf(p, tmp_path / "out")
    assert str(pkg.resolve() / "meshes" / "body.stl") in prep.path.read_text()
    assert any("$(find vendorbot_description)" in c for c in prep.changes)
    bad = write(pkg / "urdf", "nofind.urdf", text.replace("$(find vendorbot_description)", "$(find nope_pkg)"))
    with pytest.raises(SubstitutionError, match="<mesh> of <link name='base_link'> attribute 'filename'.*nope_pkg"):
        prepare_urdf(bad)


def test_xacro_expressions_and_unknown_substitutions_are_one_line(tmp_path):
    with pytest.raises(SubstitutionError, match="run xacro"):
        inspect_urdf(write(tmp_path, "a.urdf", _with_imu("${pi/2} 0 0")))
    with pytest.raises(SubstitutionError, match=r"unsupported substitution \$\(eval 1\)"):
        inspect_urdf(write(tmp_path, "b.urdf", _with_imu("$(eval 1) 0 0")))


def test_gazebo_blocks_are_left_alone(tmp_path):
    gz = '<gazebo><plugin name="p" filename="$(env NOT_SET_ANYWHERE)"/></gazebo>'
    assert inspect_urdf(write(tmp_path, "a.urdf", _with_imu("0 0 0", extra=gz))).substitutions == ()


def test_billion_laughs_is_still_refused_in_one_line(tmp_path):
    bomb = ('<?xml version="1.0"?>\n<!DOCTYPE r [<!ENTITY a "aaaaaaaaaa"><!ENTITY b "&a;&a;&a;&a;&a;&a;&a;&a;">'
            '<!ENTITY c "&b;&b;&b;&b;&b;&b;&b;&b;">]>\n<robot name="&c;"><link name="base_link"/></robot>\n')
    with pytest.raises(RobotError, match="entit") as err:
        prepare_urdf(write(tmp_path, "bomb.urdf", bomb))
    assert "\n" not in str(err.value)


def test_husky_prepared_loads_in_pybullet_with_the_imu_frame_expanded():
    import os

    import pybullet as pb
    import pybullet_data

    prep = prepare_urdf(os.path.join(pybullet_data.getDataPath(), "husky", "husky.urdf"))
    try:
        assert sum(c.startswith("substituted") for c in prep.changes) == 2
        assert "$(" not in prep.path.read_text()
        cid = pb.connect(pb.DIRECT)
        try:
            b = pb.loadURDF(str(prep.path), physicsClientId=cid)
            assert pb.getNumJoints(b, physicsClientId=cid) >= 4
        finally:
            pb.disconnect(cid)
    finally:
        prep.cleanup()
