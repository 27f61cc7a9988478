# The latency benchmark's scaling curve (tests/bench/task_latency.py, part scaling): "cut cake"
# with 15 objects in view: the knife and the cake where knife_cake_clutter.yaml has them, the
# others spread over the free table (generated once, then kept as they are).
description: "cut the cake with the knife, 15 objects in view"
target: cake_1
objects:
  - {id: knife_1, type: knife, variant: 0, xyz: [0.42, 0.13, 0.0], yaw: 0.3}
  - {id: cake_1, type: cake, variant: 0, xyz: [0.50, -0.12, 0.0], yaw: 0.0}
  - {id: spoon_1, type: spoon, variant: 1, xyz: [0.28, -0.30, 0.0], yaw: 0.2}
  - {id: block_1, type: block, variant: 1, xyz: [0.28, -0.20, 0.0], yaw: 0.0}
  - {id: bottle_1, type: bottle, variant: 0, xyz: [0.28, -0.10, 0.0], yaw: 0.0}
  - {id: ball_1, type: ball, variant: 0, xyz: [0.28, 0.00, 0.0], yaw: 0.0}
  - {id: box_1, type: box, variant: 0, xyz: [0.28, 0.26, 0.0], yaw: 0.0}
  - {id: block_2, type: block, variant: 0, xyz: [0.40, 0.24, 0.0], yaw: 0.0}
  - {id: bottle_2, type: bottle, variant: 1, xyz: [0.44, -0.30, 0.0], yaw: 0.0}
  - {id: ball_2, type: ball, variant: 1, xyz: [0.48, 0.24, 0.0], yaw: 0.0}
  - {id: block_3, type: block, variant: 2, xyz: [0.52, -0.30, 0.0], yaw: 0.0}
  - {id: box_2, type: box, variant: 1, xyz: [0.60, 0.26, 0.0], yaw: 0.0}
  - {id: bottle_3, type: bottle, variant: 2, xyz: [0.62, -0.30, 0.0], yaw: 0.0}
  - {id: ball_3, type: ball, variant: 2, xyz: [0.62, 0.06, 0.0], yaw: 0.0}
  - {id: block_4, type: block, variant: 0, xyz: [0.60, 0.16, 0.0], yaw: 0.0}
