<?xml version="1.0"?>
<!-- The Aff-Grasp cell robot: a 6-DoF arm with a parallel-jaw gripper and the cell's fixed RGB-D camera.
     The one description of the robot: the MuJoCo sim bridge loads it and the Rust nodes parse it.
     Frames follow REP-103 (x forward, y left, z up; optical frames z forward, x right, y down).
     Units: metres, kilograms, radians, seconds, newtons. Geometry is primitive shapes (no meshes). -->
<robot name="affgrasp_arm">
  <material name="arm"><color rgba="0.75 0.75 0.78 1"/></material>
  <material name="joint"><color rgba="0.2 0.2 0.25 1"/></material>
  <material name="grip"><color rgba="0.15 0.15 0.15 1"/></material>
  <material name="cam"><color rgba="0.1 0.1 0.1 1"/></material>
  <link name="base_link">
    <inertial><origin xyz="0 0 0.05" rpy="0 0 0"/><mass value="4.0"/><inertia ixx="0.00823333" ixy="0" ixz="0" iyy="0.00823333" iyz="0" izz="0.0098"/></inertial>
    <visual><origin xyz="0 0 0.05" rpy="0 0 0"/><geometry><cylinder radius="0.07" length="0.1"/></geometry><material name="joint"/></visual>
    <collision><origin xyz="0 0 0.05" rpy="0 0 0"/><geometry><cylinder radius="0.07" length="0.1"/></geometry></collision>
  </link>
  <link name="shoulder_link">
    <inertial><origin xyz="0 0 0.05" rpy="0 0 0"/><mass value="3.0"/><inertia ixx="0.0052" ixy="0" ixz="0" iyy="0.0052" iyz="0" izz="0.0054"/></inertial>
    <visual><origin xyz="0 0 0.05" rpy="0 0 0"/><geometry><cylinder radius="0.06" length="0.1"/></geometry><material name="joint"/></visual>
    <collision><origin xyz="0 0 0.05" rpy="0 0 0"/><geometry><cylinder radius="0.06" length="0.1"/></geometry></collision>
  </link>
  <joint name="shoulder_pan_joint" type="revolute">
    <parent link="base_link"/><child link="shoulder_link"/>
    <origin xyz="0 0 0.10" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-2.967" upper="2.967" velocity="2.0" effort="150"/>
    <dynamics damping="1.0" friction="0.0"/>
  </joint>
  <link name="upper_arm_link">
    <inertial><origin xyz="0 0 0.2" rpy="0 0 0"/><mass value="4.0"/><inertia ixx="0.0558333" ixy="0" ixz="0" iyy="0.0558333" iyz="0" izz="0.005"/></inertial>
    <visual><origin xyz="0 0 0.2" rpy="0 0 0"/><geometry><cylinder radius="0.05" length="0.4"/></geometry><material name="arm"/></visual>
    <collision><origin xyz="0 0 0.2" rpy="0 0 0"/><geometry><cylinder radius="0.05" length="0.4"/></geometry></collision>
  </link>
  <joint name="shoulder_lift_joint" type="revolute">
    <parent link="shoulder_link"/><child link="upper_arm_link"/>
    <origin xyz="0 0 0.10" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-2.0" upper="2.0" velocity="2.0" effort="150"/>
    <dynamics damping="1.0" friction="0.0"/>
  </joint>
  <link name="forearm_link">
    <inertial><origin xyz="0 0 0.1" rpy="0 0 0"/><mass value="2.0"/><inertia ixx="0.00746667" ixy="0" ixz="0" iyy="0.00746667" iyz="0" izz="0.0016"/></inertial>
    <visual><origin xyz="0 0 0.1" rpy="0 0 0"/><geometry><cylinder radius="0.04" length="0.2"/></geometry><material name="arm"/></visual>
    <collision><origin xyz="0 0 0.1" rpy="0 0 0"/><geometry><cylinder radius="0.04" length="0.2"/></geometry></collision>
  </link>
  <joint name="elbow_joint" type="revolute">
    <parent link="upper_arm_link"/><child link="forearm_link"/>
    <origin xyz="0 0 0.40" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-2.6" upper="2.6" velocity="2.5" effort="150"/>
    <dynamics damping="1.0" friction="0.0"/>
  </joint>
  <link name="wrist_1_link">
    <inertial><origin xyz="0 0 0.075" rpy="0 0 0"/><mass value="1.0"/><inertia ixx="0.00218125" ixy="0" ixz="0" iyy="0.00218125" iyz="0" izz="0.0006125"/></inertial>
    <visual><origin xyz="0 0 0.075" rpy="0 0 0"/><geometry><cylinder radius="0.035" length="0.15"/></geometry><material name="joint"/></visual>
    <collision><origin xyz="0 0 0.075" rpy="0 0 0"/><geometry><cylinder radius="0.035" length="0.15"/></geometry></collision>
  </link>
  <joint name="wrist_1_joint" type="revolute">
    <parent link="forearm_link"/><child link="wrist_1_link"/>
    <origin xyz="0 0 0.20" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-2.967" upper="2.967" velocity="3.0" effort="28"/>
    <dynamics damping="1.0" friction="0.0"/>
  </joint>
  <link name="wrist_2_link">
    <inertial><origin xyz="0 0 0.04" rpy="0 0 0"/><mass value="0.8"/><inertia ixx="0.000671667" ixy="0" ixz="0" iyy="0.000671667" iyz="0" izz="0.00049"/></inertial>
    <visual><origin xyz="0 0 0.04" rpy="0 0 0"/><geometry><cylinder radius="0.035" length="0.08"/></geometry><material name="joint"/></visual>
    <collision><origin xyz="0 0 0.04" rpy="0 0 0"/><geometry><cylinder radius="0.035" length="0.08"/></geometry></collision>
  </link>
  <joint name="wrist_2_joint" type="revolute">
    <parent link="wrist_1_link"/><child link="wrist_2_link"/>
    <origin xyz="0 0 0.15" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-2.0" upper="2.0" velocity="3.0" effort="28"/>
    <dynamics damping="1.0" friction="0.0"/>
  </joint>
  <link name="wrist_3_link">
    <inertial><origin xyz="0 0 0.01" rpy="0 0 0"/><mass value="0.3"/><inertia ixx="0.000101875" ixy="0" ixz="0" iyy="0.000101875" iyz="0" izz="0.00018375"/></inertial>
    <visual><origin xyz="0 0 0.01" rpy="0 0 0"/><geometry><cylinder radius="0.035" length="0.02"/></geometry><material name="joint"/></visual>
    <collision><origin xyz="0 0 0.01" rpy="0 0 0"/><geometry><cylinder radius="0.035" length="0.02"/></geometry></collision>
  </link>
  <joint name="wrist_3_joint" type="revolute">
    <parent link="wrist_2_link"/><child link="wrist_3_link"/>
    <origin xyz="0 0 0.08" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-2.967" upper="2.967" velocity="3.0" effort="28"/>
    <dynamics damping="1.0" friction="0.0"/>
  </joint>
  <link name="gripper_base_link">
    <inertial><origin xyz="0 0 0.02"/><mass value="0.5"/><inertia ixx="0.000570833" ixy="0" ixz="0" iyy="0.000170833" iyz="0" izz="0.000608333"/></inertial>
    <visual><origin xyz="0 0 0.02"/><geometry><box size="0.05 0.11 0.04"/></geometry><material name="grip"/></visual>
    <collision><origin xyz="0 0 0.02"/><geometry><box size="0.05 0.11 0.04"/></geometry></collision>
  </link>
  <joint name="gripper_mount_joint" type="fixed"><parent link="wrist_3_link"/><child link="gripper_base_link"/><origin xyz="0 0 0.02" rpy="0 0 0"/></joint>
  <link name="left_finger_link">
    <inertial><origin xyz="0 0.006 0.0275"/><mass value="0.05"/><inertia ixx="1.32042e-05" ixy="0" ixz="0" iyy="1.42708e-05" iyz="0" izz="2.26667e-06"/></inertial>
    <visual><origin xyz="0 0.006 0.0275"/><geometry><box size="0.02 0.012 0.055"/></geometry><material name="grip"/></visual>
    <collision><origin xyz="0 0.006 0.0275"/><geometry><box size="0.02 0.012 0.055"/></geometry></collision>
  </link>
  <joint name="left_finger_joint" type="prismatic">
    <parent link="gripper_base_link"/><child link="left_finger_link"/>
    <origin xyz="0 0 0.04" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="0.0" upper="0.045" velocity="0.1" effort="40"/>
    <dynamics damping="2.0" friction="0.0"/>
  </joint>
  <link name="right_finger_link">
    <inertial><origin xyz="0 -0.006 0.0275"/><mass value="0.05"/><inertia ixx="1.32042e-05" ixy="0" ixz="0" iyy="1.42708e-05" iyz="0" izz="2.26667e-06"/></inertial>
    <visual><origin xyz="0 -0.006 0.0275"/><geometry><box size="0.02 0.012 0.055"/></geometry><material name="grip"/></visual>
    <collision><origin xyz="0 -0.006 0.0275"/><geometry><box size="0.02 0.012 0.055"/></geometry></collision>
  </link>
  <joint name="right_finger_joint" type="prismatic">
    <parent link="gripper_base_link"/><child link="right_finger_link"/>
    <origin xyz="0 0 0.04" rpy="0 0 0"/><axis xyz="0 -1 0"/>
    <limit lower="0.0" upper="0.045" velocity="0.1" effort="40"/>
    <dynamics damping="2.0" friction="0.0"/>
    <mimic joint="left_finger_joint" multiplier="1" offset="0"/>
  </joint>
  <!-- Tool-centre point: between the fingertips, 15 mm above their ends; z along the approach direction. -->
  <link name="tcp"/>
  <joint name="tcp_joint" type="fixed"><parent link="gripper_base_link"/><child link="tcp"/><origin xyz="0 0 0.08" rpy="0 0 0"/></joint>
  <!-- The cell camera on a fixed mast behind the table, looking at the workspace. -->
  <link name="camera_link">
    <inertial><origin xyz="0 0 0"/><mass value="0.3"/><inertia ixx="0.000225" ixy="0" ixz="0" iyy="4.5e-05" iyz="0" izz="0.000225"/></inertial>
    <visual><origin xyz="0 0 0"/><geometry><box size="0.03 0.09 0.03"/></geometry><material name="cam"/></visual>
    <collision><origin xyz="0 0 0"/><geometry><box size="0.03 0.09 0.03"/></geometry></collision>
  </link>
  <joint name="camera_mount_joint" type="fixed"><parent link="base_link"/><child link="camera_link"/><origin xyz="1.0 0 0.80" rpy="0 0.968509 3.141593"/></joint>
  <link name="camera_optical_frame"/>
  <joint name="camera_optical_joint" type="fixed"><parent link="camera_link"/><child link="camera_optical_frame"/><origin xyz="0 0 0" rpy="-1.570796 0 -1.570796"/></joint>
</robot>
