# Task "cut cake" with five objects in view: the knife, a wrong tool (a spoon), two distractors
# and the cake. The latency benchmark's scene and the kept replay bag's (tests/data/scenes).
description: "cut the cake with the knife, a spoon and two distractors beside it"
target: cake_1
objects:
  - {id: knife_1, type: knife, variant: 0, xyz: [0.42, 0.13, 0.0], yaw: 0.3}
  - {id: spoon_1, type: spoon, variant: 1, xyz: [0.62, 0.08, 0.0], yaw: 0.2}
  - {id: block_1, type: block, variant: 1, xyz: [0.55, 0.22, 0.0], yaw: 0.5}
  - {id: bottle_1, type: bottle, variant: 0, xyz: [0.33, -0.22, 0.0], yaw: 0.0}
  - {id: cake_1, type: cake, variant: 0, xyz: [0.50, -0.12, 0.0], yaw: 0.0}
