# The perception chain: detector -> gat_segmenter -> grasp_proposer, on the camera topics of the
# sim bridge (or of a real camera driver). Scenarios include it next to cell_sim.yaml:
#   include: [{file: "$(dirname)/cell_sim.yaml"}, {file: "$(dirname)/perception.yaml"}]
# Each node subscribes to its producer's topic by its absolute name (/camera/color/image_raw,
# /detector/detections, /gat_segmenter/affordance_masks): add `remappings` only to rewire.
description: Perception, detection to grasp candidates.
arguments:
  sim_time: {default: "true", description: "follow the sim bridge's /clock (false with a real camera)"}
nodes:
  - name: detector
    executable: detector
    parameters:
      use_sim_time: "$(arg sim_time)"
  - name: gat_segmenter
    executable: gat_segmenter
    parameters:
      use_sim_time: "$(arg sim_time)"
  - name: grasp_proposer
    executable: grasp_proposer
    parameters:
      use_sim_time: "$(arg sim_time)"
