# Scenario: the cell in simulation does a task: "cut cake" by default. pick_client publishes the
# task string on /affgrasp/task and follows /affgrasp/status; the launch ends when it is done.
#   affgrasp_launch launch_configs/task_demo.yaml [task:="pound the nail" scene:=.../hammer_nail.yaml]
description: The cell in simulation doing a task from a task string.
arguments:
  task: {default: "cut cake", description: "the task string, as on /affgrasp/task"}
  scene: {default: "$(dirname)/scenes/knife_cake.yaml", description: "scene YAML for the sim bridge"}
  seed: {default: "0", description: "scene jitter seed; 0 keeps the scene file's own seed"}
  rate: {default: "15.0", description: "camera rate, Hz (a float; cell_sim.yaml)"}
  gat_model: {default: "$(dirname)/../nodes/gat_segmenter/models/gat_mobilenetv2_sim_v5", description: "the GAT model directory"}
include:
  - file: "$(dirname)/full_cell.yaml"
    arguments: {scene: "$(arg scene)", seed: "$(arg seed)", rate: "$(arg rate)", gat_model: "$(arg gat_model)"}
nodes:
  - name: pick_client                     # the demo's driver (tools/pick_client): one task, then exits
    executable: pick_client
    shutdown_on_exit: true                # its exit 0 ends the demo with 0; a failure ends it with 3
    parameters:
      task: "$(arg task)"
      timeout_s: 240.0                    # s, the whole task, perception to the last stroke
      use_sim_time: true                  # the sim bridge publishes /clock
