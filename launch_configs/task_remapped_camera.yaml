# Scenario: task_demo.yaml with the camera on other topic names, as in a cell whose camera driver
# publishes under its own namespace. The file's remappings reach every node it includes: the sim
# bridge publishes there, and every node that reads the camera reads there.
#   affgrasp_launch launch_configs/task_remapped_camera.yaml [camera:=/wrist_camera] [task:="pound the nail" scene:=...]
description: The cell in simulation doing a task, with the camera's topics remapped.
arguments:
  task: {default: "cut cake", description: "the task string, as on /affgrasp/task"}
  scene: {default: "$(dirname)/scenes/knife_cake.yaml", description: "scene YAML for the sim bridge"}
  camera: {default: "/wrist_camera", description: "the namespace the camera's topics move to"}
remappings:
  /camera/color/image_raw: "$(arg camera)/color/image_raw"
  /camera/color/camera_info: "$(arg camera)/color/camera_info"
  /camera/depth/image_raw: "$(arg camera)/depth/image_raw"
  /camera/depth/camera_info: "$(arg camera)/depth/camera_info"
include:
  - file: "$(dirname)/task_demo.yaml"
    arguments: {task: "$(arg task)", scene: "$(arg scene)"}
