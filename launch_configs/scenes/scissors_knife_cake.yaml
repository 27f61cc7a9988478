# Task "cut the cake with the scissors": scissors and a knife (which affords cutting better), a
# distractor and the cake. A tool the task names is used.
description: "cut the cake with the scissors"
target: cake_1
objects:
  - {id: scissors_1, type: scissors, variant: 0, xyz: [0.42, 0.14, 0.0], yaw: 0.3}
  - {id: knife_1, type: knife, variant: 0, xyz: [0.36, -0.28, 0.0], yaw: -0.2}
  - {id: block_1, type: block, variant: 1, xyz: [0.60, 0.25, 0.0], yaw: 0.5}
  - {id: cake_1, type: cake, variant: 0, xyz: [0.52, -0.08, 0.0], yaw: 0.0}
