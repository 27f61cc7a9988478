# Perception replayed from a recorded scene, with no sim: the bag player feeds the camera topics
# and /clock of a rosbag2 bag to the perception chain (perception.yaml). A probe or the executor's
# task runner then calls the perception services on the recorded frames.
#   affgrasp_launch launch_configs/replay_perception.yaml [bag:=DIR] [gat_depth:=false] [gat_threads:=2] [gat_precision:=fp32] [detector_precision:=fp32] [warmup_crops:=8]
description: Perception on a recorded scene, bag player to grasp candidates.
arguments:
  bag: {default: "$(dirname)/../tests/data/scenes/knife_cake_clutter", description: "rosbag2 directory with the camera topics and /clock"}
  rate: {default: "1.0", description: "playback rate factor"}
  gat_model: {default: "$(dirname)/../nodes/gat_segmenter/models/gat_mobilenetv2_sim_v5", description: "the GAT model directory"}
  gat_depth: {default: "true", description: "run GAT's depth feature injector"}
  gat_threads: {default: "2", description: "ONNX Runtime intra-op threads of the GAT segmenter"}
  gat_precision: {default: "int8", description: "the GAT model's file: int8 or fp32"}
  detector_precision: {default: "int8", description: "the detector's target classifier file: int8 or fp32"}
  warmup_crops: {default: "8", description: "model warm-up at start-up, batches of 1..N crops (0: none)"}
  camera_model: {default: "ideal", description: "the camera the bag was recorded with, for the nodes' depth profile: the kept bags are ideal renders"}
  camera_pose: {default: "urdf", description: "the camera pose the nodes use: urdf, as the kept bags were recorded; calibrated runs camera_calibrator on the bag's first still frame, which differs from launch to launch"}
nodes:
  - name: affgrasp_bag_player
    executable: affgrasp_bag
    args: [play, "$(arg bag)", --loop, --rate, "$(arg rate)"]   # plays the bag's own /clock
include:
  - file: "$(dirname)/perception.yaml"
    arguments: {gat_model: "$(arg gat_model)", gat_depth: "$(arg gat_depth)", gat_threads: "$(arg gat_threads)",
                  gat_precision: "$(arg gat_precision)", detector_precision: "$(arg detector_precision)", warmup_crops: "$(arg warmup_crops)",
                  camera_model: "$(arg camera_model)", camera_pose: "$(arg camera_pose)"}
