# Generalization: "cut cake" with a meat cleaver, a kind of tool no model was trained on
# (affgrasp_objects.held_out_types), beside the cake. launch_configs/trials/generalization.yaml.
description: "cut the cake with a cleaver"
target: cake_1
objects:
  - {id: cleaver_1, type: cleaver, variant: 0, xyz: [0.42, 0.15, 0.0], yaw: 0.3}
  - {id: cake_1, type: cake, variant: 0, xyz: [0.50, -0.12, 0.0], yaw: 0.0}
