# The whole cell graph in simulation: sim bridge and executor (cell_sim.yaml) with the perception
# chain (perception.yaml). The task-level scenarios build on it.
#   affgrasp_launch launch_configs/full_cell.yaml [scene:=...] [seed:=3]
description: The whole cell in simulation, sim bridge to executor.
arguments:
  scene: {default: "$(dirname)/scenes/knife_cake.yaml", description: "scene YAML for the sim bridge"}
  seed: {default: "0", description: "scene jitter seed; 0 keeps the scene file's own seed"}
  rate: {default: "15.0", description: "camera rate, Hz (a float; cell_sim.yaml)"}
  camera_model: {default: "$(env AFFGRASP_CAMERA_MODEL ideal)", description: "ideal: the bare renders; rgbd: a real RGB-D camera's noise, holes and 16UC1 depth (cell_sim.yaml)"}
  real_time_factor: {default: "1.0", description: "sim time per wall time (a float; 0.0: as fast as it can; cell_sim.yaml)"}
  sim_nice: {default: "19", description: "CPU niceness of the simulator (0-19; cell_sim.yaml)"}
  sim_idle: {default: "true", description: "run the simulator under SCHED_IDLE (cell_sim.yaml)"}
  gat_spin: {default: "true", description: "let the GAT segmenter's idle ONNX Runtime threads spin-wait (perception.yaml)"}
  gat_threads: {default: "2", description: "ONNX Runtime intra-op threads of the GAT segmenter (perception.yaml)"}
  gat_precision: {default: "int8", description: "the GAT model's file: int8 or fp32 (perception.yaml)"}
  warmup_crops: {default: "8", description: "model warm-up of detector and segmenter at start-up (perception.yaml)"}
  gat_model: {default: "$(dirname)/../nodes/gat_segmenter/models/gat_mobilenetv2_sim_v5", description: "the GAT model directory"}
  gat_depth: {default: "true", description: "run GAT's depth feature injector (false: RGB only; perception.yaml)"}
  grasp_area: {default: "part", description: "grasps on the graspable part, or whole_object (perception.yaml)"}
  gat_min_score: {default: "0.75", description: "least GAT score for an object to be chosen (perception.yaml)"}
  gat_skip_non_tools: {default: "true", description: "no GAT crop for a candidate the classifier surely names as no tool (perception.yaml)"}
  object_choice: {default: "gat", description: "who chooses the object: gat, or classifier (cell_sim.yaml)"}
  exact_task_parsing: {default: "false", description: "tasks read by the exact parser alone, no sentence encoder (cell_sim.yaml)"}
  camera_pose: {default: "$(env AFFGRASP_CAMERA_POSE urdf)", description: "whose camera pose every node uses: urdf, or calibrated (camera_calibrator's; perception.yaml)"}
include:
  - file: "$(dirname)/cell_sim.yaml"
    arguments: {scene: "$(arg scene)", seed: "$(arg seed)", rate: "$(arg rate)", real_time_factor: "$(arg real_time_factor)",
                  camera_model: "$(arg camera_model)",
                  sim_nice: "$(arg sim_nice)",
                  sim_idle: "$(arg sim_idle)", object_choice: "$(arg object_choice)",
                  exact_task_parsing: "$(arg exact_task_parsing)", camera_pose: "$(arg camera_pose)"}
  - file: "$(dirname)/perception.yaml"
    arguments: {camera_model: "$(arg camera_model)", camera_pose: "$(arg camera_pose)", gat_model: "$(arg gat_model)", gat_threads: "$(arg gat_threads)", gat_precision: "$(arg gat_precision)",
                  warmup_crops: "$(arg warmup_crops)", gat_spin: "$(arg gat_spin)",
                  gat_depth: "$(arg gat_depth)", grasp_area: "$(arg grasp_area)",
                  gat_min_score: "$(arg gat_min_score)", gat_skip_non_tools: "$(arg gat_skip_non_tools)"}
