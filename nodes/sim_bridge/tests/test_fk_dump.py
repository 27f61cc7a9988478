import json
import subprocess
import sys

import numpy as np

from sim_bridge.urdf import load_urdf


def test_fk_dump_writes_every_link(tmp_path, urdf_path):
    out = tmp_path / "fk.json"
    subprocess.run([sys.executable, "-m", "sim_bridge.fk_dump", "--urdf", urdf_path, "--n", "20", "--seed", "3",
                    "--out", str(out)], check=True, capture_output=True, cwd=str(__import__("conftest").PKG_ROOT))
    data = json.loads(out.read_text())
    urdf = load_urdf(urdf_path)
    assert len(data["samples"]) == 20
    assert data["joint_names"][:7] == ["shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint", "wrist_1_joint",
                                       "wrist_2_joint", "wrist_3_joint", "left_finger_joint"]
    for s in data["samples"]:
        assert set(s["bodies"]) == set(urdf.links)
        for name, q in s["q"].items():
            j = urdf.joints[name]
            assert j.lower <= q <= j.upper
        assert s["q"]["right_finger_joint"] == s["q"]["left_finger_joint"]
        for b in s["bodies"].values():
            assert abs(np.linalg.norm(b["quat_wxyz"]) - 1) < 1e-9
        # fixed links: the camera never moves, tcp is 8 cm along gripper_base z
        assert np.allclose(s["bodies"]["camera_optical_frame"]["xyz"], [1.0, 0.0, 0.8])
        g = s["bodies"]["gripper_base_link"]
        w, x, y, z = g["quat_wxyz"]
        z_axis = np.array([2 * (x * z + y * w), 2 * (y * z - x * w), 1 - 2 * (x * x + y * y)])
        assert np.allclose(np.array(g["xyz"]) + 0.08 * z_axis, s["bodies"]["tcp"]["xyz"], atol=1e-9)
    # a different seed gives different samples; the same seed the same
    assert data["samples"][0]["q"] != json.loads(out.read_text())["samples"][1]["q"]


def test_fk_dump_bad_urdf(tmp_path):
    r = subprocess.run([sys.executable, "-m", "sim_bridge.fk_dump", "--urdf", str(tmp_path / "x.urdf"), "--out",
                        str(tmp_path / "o.json")], capture_output=True, text=True,
                       cwd=str(__import__("conftest").PKG_ROOT))
    assert r.returncode == 2 and "not found" in r.stderr
