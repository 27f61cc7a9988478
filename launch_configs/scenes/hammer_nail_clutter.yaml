# Task "pound the nail" among clutter: the hammer, a wrong tool (a spoon), three distractors and the
# board with the nail. The robustness trials' scene (launch_configs/trials/robustness.yaml).
description: "pound the nail with the hammer, a spoon and three distractors beside it"
target: board_1
objects:
  - {id: hammer_1, type: hammer, variant: 0, xyz: [0.40, 0.14, 0.0], yaw: 0.0}
  - {id: spoon_1, type: spoon, variant: 0, xyz: [0.36, -0.22, 0.0], yaw: -0.4}
  - {id: block_1, type: block, variant: 2, xyz: [0.64, 0.18, 0.0], yaw: 0.3}
  - {id: box_1, type: box, variant: 2, xyz: [0.70, -0.12, 0.0], yaw: 1.4}
  - {id: bottle_1, type: bottle, variant: 1, xyz: [0.30, 0.00, 0.0], yaw: 0.0}
  - {id: board_1, type: board_with_nail, variant: 0, xyz: [0.53, -0.08, 0.0], yaw: 0.2}
