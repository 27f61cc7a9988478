# The simulated cell: the MuJoCo sim bridge (camera, robot, /clock) and the primitive executor.
# Shared by the scenarios (pick_demo.yaml, ...), which include it; runs alone too:
#   affgrasp_launch launch_configs/cell_sim.yaml scene:=launch_configs/scenes/pick_block.yaml
description: The simulated cell, sim bridge and primitive executor.
arguments:
  urdf: {default: "$(dirname)/../urdf/affgrasp_arm.urdf", description: "the robot description, read by the sim and the executor alike"}
  scene: {default: "$(dirname)/scenes/pick_block.yaml", description: "scene YAML for the sim bridge (objects, target)"}
  seed: {default: "0", description: "scene jitter seed; 0 keeps the scene file's own seed"}
  rate: {default: "15.0", description: "camera rate, Hz (a float: 10.0, not 10)"}
  camera_model: {default: "$(env AFFGRASP_CAMERA_MODEL ideal)", description: "ideal: the bare renders (depth 32FC1 m); rgbd: what a real RGB-D camera delivers (noise, holes, exposure; depth 16UC1 mm; docs/camera.md)"}
  camera_extrinsic_error: {default: "[0.003, -0.002, 0.002, 0.004, -0.003, 0.002]", description: "with camera_model rgbd: where the camera really is in the optical frame the URDF gives, [x y z m, roll pitch yaw rad]; the cell is not told"}
  real_time_factor: {default: "1.0", description: "sim time per wall time (a float; 0.0: as fast as the simulator can)"}
  sim_nice: {default: "19", description: "CPU niceness of the simulator (0-19): the simulated world yields the cores to the cell's nodes"}
  sim_idle: {default: "true", description: "run the simulator under SCHED_IDLE: it gets a core only when the cell's nodes leave it idle"}
  object_choice: {default: "gat", description: "who chooses the object to use: gat (the GAT's affordance score) or classifier (the detector's classifier alone: a baseline)"}
  camera_pose: {default: "$(env AFFGRASP_CAMERA_POSE urdf)", description: "whose camera pose the executor's scene uses: urdf, or calibrated (camera_calibrator's, which perception.yaml runs)"}
  exact_task_parsing: {default: "false", description: "the executor reads tasks by the exact parser alone, without the sentence encoder (less memory; unknown phrasings are refused)"}
nodes:
  - name: sim_bridge
    python_module: sim_bridge
    parameters:
      urdf_path: "$(arg urdf)"
      scene: "$(arg scene)"
      seed: "$(arg seed)"                 # int; not 0: overrides the scene's `seed` (sim_bridge/scene.py)
      real_time_factor: "$(arg real_time_factor)"  # the nodes time on /clock: faster than 1 shortens trials
      camera_rate_hz: "$(arg rate)"       # Hz; 15 is the most rclpy -> Rust delivers without loss at
                                          # 640x480 RELIABLE (shared/notes/dds.md: 20-30 Hz lost 10-50 %)
      camera_model: "$(arg camera_model)"  # rgbd: sim_bridge/rgbd_sensor.py
      camera_extrinsic_error: "$(arg camera_extrinsic_error)"  # 3 mm and 0.2 deg: a good hand-eye calibration
      nice: "$(arg sim_nice)"             # above 0 the sim's renderer and physics yield the cores to perception
      cpu_idle: "$(arg sim_idle)"         # SCHED_IDLE: a waking perception thread takes the core at once
    environment:
      # The source tree's package, also where it is not pip-installed.
      PYTHONPATH: "$(dirname)/../nodes/sim_bridge:$(dirname)/../libs/affgrasp_objects"
      # Fast DDS default socket buffers drop most Rust -> rclpy images; 4 MB receive them all
      # (shared/notes/dds.md, "Large messages").
      FASTDDS_BUILTIN_TRANSPORTS: "DEFAULT?sockets_size=4MB"
      MUJOCO_GL: osmesa                   # headless rendering, no display (shared/notes/platform.md)
  - name: primitive_executor
    executable: primitive_executor
    parameters:
      urdf_path: "$(arg urdf)"
      object_choice: "$(arg object_choice)"  # the GAT chooses (gat), or the classifier alone (a baseline)
      exact_task_parsing: "$(arg exact_task_parsing)"
      depth_profile: "$(arg camera_model)"  # the depth it gets: ideal, or rgbd (smoothed; docs/camera.md)
      camera_pose: "$(arg camera_pose)"
      use_sim_time: true                  # the sim bridge publishes /clock
  - name: state_publisher                 # as robot_state_publisher: /robot_description, /tf_static, /tf
    executable: state_publisher
    respawn: true
    parameters:
      urdf_path: "$(arg urdf)"
      publish_frequency: 20.0             # Hz, most /tf messages a second (joint states come at 100)
      use_sim_time: true
