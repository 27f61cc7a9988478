"""Aff-Grasp MuJoCo sim bridge: the cell (arm, gripper, camera, table, objects) simulated headless.

The ROS wiring lives in :mod:`sim_bridge.node`; every other module is plain Python testable
without DDS.
"""
import os

# MuJoCo picks its GL backend when it is first imported: headless OSMesa unless the user chose.
os.environ.setdefault("MUJOCO_GL", "osmesa")

__version__ = "0.1.0"
