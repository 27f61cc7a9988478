# Task "cut cake": a knife, two distractors and the cake.
description: "cut the cake with the knife"
target: cake_1
objects:
  - {id: knife_1, type: knife, variant: 0, xyz: [0.42, 0.13, 0.0], yaw: 0.3}
  - {id: block_1, type: block, variant: 1, xyz: [0.55, 0.22, 0.0], yaw: 0.5}
  - {id: bottle_1, type: bottle, variant: 0, xyz: [0.33, -0.22, 0.0], yaw: 0.0}
  - {id: cake_1, type: cake, variant: 0, xyz: [0.50, -0.12, 0.0], yaw: 0.0}
