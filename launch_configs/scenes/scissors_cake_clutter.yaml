# Task "cut the cake with the scissors" among clutter: the scissors, a knife (which affords cutting
# better), a spoon, three distractors and the cake. The robustness trials' scene.
description: "cut the cake with the scissors, beside a knife, a spoon and three distractors"
target: cake_1
objects:
  - {id: scissors_1, type: scissors, variant: 0, xyz: [0.42, 0.14, 0.0], yaw: 0.3}
  - {id: knife_1, type: knife, variant: 0, xyz: [0.36, -0.28, 0.0], yaw: -0.2}
  - {id: spoon_1, type: spoon, variant: 2, xyz: [0.66, -0.24, 0.0], yaw: 0.8}
  - {id: block_1, type: block, variant: 1, xyz: [0.62, 0.25, 0.0], yaw: 0.5}
  - {id: ball_1, type: ball, variant: 1, xyz: [0.30, 0.02, 0.0], yaw: 0.0}
  - {id: box_1, type: box, variant: 1, xyz: [0.72, 0.02, 0.0], yaw: 0.2}
  - {id: cake_1, type: cake, variant: 0, xyz: [0.52, -0.08, 0.0], yaw: 0.0}
