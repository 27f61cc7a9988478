# Scenario: the simulated cell picks a block; the launch ends when pick_client is done.
#   affgrasp_launch launch_configs/pick_demo.yaml [scene:=...] [seed:=3] [rate:=10.0]
# (a float needs its decimal point: rclpy refuses an integer for a double parameter)
description: The cell in simulation picking a block.
arguments:
  scene: {default: "$(dirname)/scenes/pick_block.yaml", description: "scene YAML for the sim bridge"}
  seed: {default: "0", description: "scene jitter seed; 0 keeps the scene file's own seed"}
  rate: {default: "15.0", description: "camera rate, Hz (a float: 10.0, not 10)"}
include:
  - file: "$(dirname)/cell_sim.yaml"
    arguments: {scene: "$(arg scene)", seed: "$(arg seed)", rate: "$(arg rate)"}
nodes:
  - name: pick_client                   # the demo's driver (tools/pick_client): one pick, then exits
    executable: pick_client
    shutdown_on_exit: true                # its exit 0 ends the demo with 0; a failure ends it with 3
    parameters:
      position: [0.45, 0.0, 0.035]        # m, tool-centre point in base_link: the top grasp of the
                                          # block in scenes/pick_block.yaml (see its comment)
      timeout_s: 120.0                    # s, the whole pick
      use_sim_time: true                  # the sim bridge publishes /clock
