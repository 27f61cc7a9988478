import math

import mujoco
import numpy as np
import pytest

from sim_bridge import kinematics, model_builder as mb
from sim_bridge.scene import load_scene
from sim_bridge.sim import HOME_POSITIONS, Simulator
from sim_bridge.trajectory import TrajectoryPoint, TrajectoryRequest
from sim_bridge.urdf import UrdfError, load_urdf


def test_model_builds_with_every_link_as_a_body(urdf_path):
    bm = mb.build_model(urdf_path)
    m = bm.model
    urdf = load_urdf(urdf_path)
    assert set(bm.link_bodies) == set(urdf.links)
    assert "tcp" in bm.link_bodies and "camera_optical_frame" in bm.link_bodies
    assert m.opt.timestep == pytest.approx(0.002)
    assert m.opt.cone == mujoco.mjtCone.mjCONE_ELLIPTIC
    assert m.opt.impratio == pytest.approx(10)
    assert m.opt.integrator == mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    assert m.vis.quality.offsamples == 0
    assert m.nu == 13  # 6 x (position + velocity) + gripper
    # the actuator force on each arm joint is clamped to the URDF effort
    for jn in mb.ARM_JOINTS:
        j = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, jn)
        assert m.jnt_actfrcrange[j][1] == pytest.approx(urdf.joints[jn].effort)
    # arm links are gravity compensated
    for link in ("shoulder_link", "upper_arm_link", "wrist_3_link", "gripper_base_link"):
        assert m.body_gravcomp[bm.link_bodies[link]] == 1.0
    # finger pads carry the contact parameters that make grasps hold
    for geoms in bm.finger_geoms.values():
        assert geoms
        for g in geoms:
            assert m.geom_condim[g] == 4
            np.testing.assert_allclose(m.geom_friction[g], [1.5, 0.02, 0.0001])
            np.testing.assert_allclose(m.geom_solref[g], [0.01, 1.0])
            np.testing.assert_allclose(m.geom_solimp[g][:3], [0.95, 0.99, 0.001])
    # one mimic equality: right finger = left finger
    assert m.neq == 1 and m.eq_type[0] == mujoco.mjtEq.mjEQ_JOINT
    assert bm.camera_id >= 0
    assert m.cam_fovy[bm.camera_id] == pytest.approx(58.0)


def test_table_top_is_at_z0(urdf_path):
    bm = mb.build_model(urdf_path)
    m = bm.model
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    g = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "table/top")
    assert d.geom_xpos[g][2] + m.geom_size[g][2] == pytest.approx(0.0, abs=1e-9)
    assert d.geom_xpos[g][0] - m.geom_size[g][0] == pytest.approx(-0.2)
    assert d.geom_xpos[g][0] + m.geom_size[g][0] == pytest.approx(0.9)


def test_camera_matches_the_optical_frame(urdf_path):
    """MuJoCo camera -z (view direction) = optical +z; MuJoCo +y (up) = optical -y."""
    bm = mb.build_model(urdf_path)
    d = mujoco.MjData(bm.model)
    mujoco.mj_forward(bm.model, d)
    R_opt = d.xmat[bm.camera_body].reshape(3, 3)
    R_cam = d.cam_xmat[bm.camera_id].reshape(3, 3)
    np.testing.assert_allclose(R_cam[:, 2], -R_opt[:, 2], atol=1e-9)
    np.testing.assert_allclose(R_cam[:, 1], -R_opt[:, 1], atol=1e-9)
    np.testing.assert_allclose(R_cam[:, 0], R_opt[:, 0], atol=1e-9)
    # looks down onto the workspace: the optical axis hits the table near x = 0.45
    o, z = d.xpos[bm.camera_body], R_opt[:, 2]
    hit = o + z * (-o[2] / z[2])
    assert 0.3 < hit[0] < 0.6 and abs(hit[1]) < 0.05


def test_home_pose_points_the_gripper_down(urdf_path, scenes_dir):
    sim = Simulator(urdf_path, load_scene(scenes_dir / "pick_block.yaml"))
    p, R = sim.tcp_pose()
    assert p[2] == pytest.approx(0.30, abs=0.01)
    assert R[:, 2] @ np.array([0, 0, -1.0]) > 0.999
    js = sim.joint_state()
    assert js.names == list(mb.ARM_JOINTS) + ["left_finger_joint", "right_finger_joint"]
    assert js.position[6] == pytest.approx(0.045, abs=1e-3)
    assert js.position[7] == pytest.approx(js.position[6], abs=1e-4)
    np.testing.assert_allclose(js.position[:6], HOME_POSITIONS, atol=2e-3)


def test_slow_move_tracks_within_1mm(urdf_path, scenes_dir):
    sim = Simulator(urdf_path, load_scene(scenes_dir / "pick_block.yaml"))
    goal_p = np.array([0.50, 0.15, 0.15])
    q_goal, res = kinematics.solve_ik(sim.bm, goal_p, kinematics.top_down_rotation(math.pi), sim.home)
    assert res < 1e-6
    T = 3.0
    n = 30
    q0 = sim.home
    pts = []
    for i in range(1, n + 1):  # smooth (minimum-jerk) joint path
        s = i / n
        s = 10 * s**3 - 15 * s**4 + 6 * s**5
        pts.append(TrajectoryPoint(T * i / n, list(q0 + s * (q_goal - q0))))
    sim.command_arm(TrajectoryRequest(list(mb.ARM_JOINTS), pts))
    t0 = sim.time
    worst_q, worst_p = 0.0, 0.0
    d_ref = mujoco.MjData(sim.bm.model)
    while sim.time < t0 + T + 0.3:
        sim.step(5)
        q_ref, _ = sim.arm.setpoint(sim.time)
        q = sim.data.qpos[sim.bm.arm_qadr]
        worst_q = max(worst_q, float(np.max(np.abs(q - q_ref))))
        d_ref.qpos[sim.bm.arm_qadr] = q_ref
        mujoco.mj_kinematics(sim.bm.model, d_ref)
        worst_p = max(worst_p, float(np.linalg.norm(d_ref.xpos[sim.bm.tcp_body] - sim.data.xpos[sim.bm.tcp_body])))
    print(f"worst tracking error: tcp {worst_p * 1000:.3f} mm, joint {math.degrees(worst_q):.4f} deg")
    assert worst_p < 1e-3, f"tcp tracking error {worst_p * 1000:.2f} mm"
    assert worst_q < math.radians(0.5), f"joint tracking error {math.degrees(worst_q):.3f} deg"
    np.testing.assert_allclose(sim.tcp_pose()[0], goal_p, atol=1e-3)


def test_gripper_mimic_and_force_limit(urdf_path, scenes_dir):
    sim = Simulator(urdf_path, load_scene(scenes_dir / "pick_block.yaml"))
    sim.command_gripper(TrajectoryRequest(["left_finger_joint"], [TrajectoryPoint(0.5, [0.02], effort=[100.0])]))
    sim.step_for(0.8)
    js = sim.joint_state()
    assert js.position[6] == pytest.approx(0.02, abs=5e-4)
    assert js.position[7] == pytest.approx(0.02, abs=5e-4)
    # effort is clamped to the URDF limit (40 N)
    assert sim.bm.model.actuator_forcerange[sim.bm.gripper_act][1] == pytest.approx(40.0)


def test_bad_urdf_is_a_clear_error(tmp_path):
    with pytest.raises(UrdfError, match="not found"):
        mb.build_model(tmp_path / "missing.urdf")
    bad = tmp_path / "bad.urdf"
    bad.write_text("<robot name='x'><link name='a'>")
    with pytest.raises(UrdfError, match="not valid XML"):
        mb.build_model(bad)
    empty = tmp_path / "empty.urdf"
    empty.write_text("<robot name='x'><link name='a'/></robot>")
    with pytest.raises(UrdfError, match="shoulder_pan_joint"):
        mb.build_model(empty)
