# The perception chain: detector -> gat_segmenter -> grasp_proposer, on the camera topics of the
# sim bridge (or of a real camera driver). Scenarios include it next to cell_sim.yaml:
#   include: [{file: "$(dirname)/cell_sim.yaml"}, {file: "$(dirname)/perception.yaml"}]
# The three perception nodes respawn when they die (after 1 s, doubling while they keep failing):
# the task that was using one fails at its stage naming the lost service; the next task succeeds.
# The executor calls the three nodes' services stage by stage for a task; their topics
# (/detector/detections, /gat_segmenter/affordance_masks, /grasp_proposer/grasp_candidates) show
# each result to anyone who listens.
description: Perception, detection to grasp candidates.
arguments:
  camera_model: {default: "$(env AFFGRASP_CAMERA_MODEL ideal)", description: "the depth the detector gets: ideal (a simulator's exact renders) or rgbd (a real RGB-D camera's; docs/camera.md)"}
  camera_pose: {default: "$(env AFFGRASP_CAMERA_POSE urdf)", description: "whose camera pose the nodes use: urdf (the URDF's mount as it is) or calibrated (camera_calibrator's, found from the table and the arm in view; it runs and logs what it finds either way)"}
  sim_time: {default: "true", description: "follow the sim bridge's /clock (false with a real camera)"}
  urdf: {default: "$(dirname)/../urdf/affgrasp_arm.urdf", description: "the robot description (camera pose, gripper geometry)"}
  target_model: {default: "$(dirname)/../nodes/detector/models/target_classifier", description: "the detector's target classifier (ONNX + metadata.json)"}
  gat_model: {default: "$(dirname)/../nodes/gat_segmenter/models/gat_mobilenetv2_sim_v5", description: "the GAT model directory (ONNX + metadata.json)"}
  gat_depth: {default: "true", description: "run GAT's depth feature injector (false: RGB only, the injector dropped)"}
  gat_threads: {default: "2", description: "ONNX Runtime intra-op threads of the GAT segmenter"}
  gat_precision: {default: "int8", description: "the GAT model's file: int8 (quantised, the model folder's default) or fp32"}
  gat_min_score: {default: "0.75", description: "least GAT score for an object to be chosen (0..1)"}
  gat_skip_non_tools: {default: "true", description: "no GAT crop for a candidate the classifier surely names as no tool (a target or distractor kind)"}
  grasp_area: {default: "part", description: "where grasps are sampled: part (the graspable part) or whole_object (both parts: the trials' grasp-only baseline)"}
  detector_precision: {default: "int8", description: "the detector's target classifier file: int8 (quantised) or fp32"}
  gat_spin: {default: "true", description: "the GAT segmenter's idle ONNX Runtime threads spin-wait for work during a run (false: they sleep)"}
  warmup_crops: {default: "8", description: "detector and segmenter run their models at start-up for batches of 1..N crops (0: no warm-up)"}
nodes:
  - name: camera_calibrator               # with the arm at rest: the camera's pose from the table and the arm it sees
    executable: camera_calibrator
    respawn: true
    parameters:
      urdf_path: "$(arg urdf)"
      use_sim_time: "$(arg sim_time)"
  - name: detector
    executable: detector
    respawn: true
    parameters:
      urdf_path: "$(arg urdf)"
      model_dir: "$(arg target_model)"
      precision: "$(arg detector_precision)"
      warmup_crops: "$(arg warmup_crops)"
      depth_profile: "$(arg camera_model)"  # rgbd: fitted table, smoothed depth (docs/camera.md)
      camera.pose: "$(arg camera_pose)"
      use_sim_time: "$(arg sim_time)"
  - name: gat_segmenter
    executable: gat_segmenter
    respawn: true
    parameters:
      urdf_path: "$(arg urdf)"
      model_dir: "$(arg gat_model)"
      use_depth: "$(arg gat_depth)"       # run the depth feature injector (the full GAT)
      min_score: "$(arg gat_min_score)"   # least score for an object to be chosen
      skip_non_tools: "$(arg gat_skip_non_tools)"  # no crop for a bottle named surely
      precision: "$(arg gat_precision)"   # int8 (quantised) or fp32
      threads: "$(arg gat_threads)"       # ONNX Runtime intra-op threads
      spin_wait: "$(arg gat_spin)"        # idle intra-op threads spin (faster on free cores, costly on busy ones)
      warmup_crops: "$(arg warmup_crops)" # the first task as fast as the next ones
      camera.pose: "$(arg camera_pose)"
      use_sim_time: "$(arg sim_time)"
  - name: grasp_proposer
    executable: grasp_proposer
    respawn: true
    parameters:
      urdf_path: "$(arg urdf)"
      grasp_area: "$(arg grasp_area)"     # the graspable part (the cell), or the whole object (a baseline)
      depth_profile: "$(arg camera_model)"  # rgbd: smoothed depth, heights from the table seen around the part
      camera.pose: "$(arg camera_pose)"
      use_sim_time: "$(arg sim_time)"
  - name: debug_overlay                   # a look at it: detections, masks, grasps over the RGB frame
    executable: debug_overlay
    required: false                       # a debugging aid: its death does not stop the cell
    parameters:
      urdf_path: "$(arg urdf)"
      rate_hz: 5.0                        # Hz, most overlays per second on /debug_overlay/image
      camera_pose: "$(arg camera_pose)"
      use_sim_time: "$(arg sim_time)"
