# The latency benchmark's scaling curve (tests/bench/task_latency.py, part scaling): "cut cake"
# with 2 objects in view: the knife and the cake where knife_cake_clutter.yaml has them, the
# others spread over the free table (generated once, then kept as they are).
description: "cut the cake with the knife, 2 objects in view"
target: cake_1
objects:
  - {id: knife_1, type: knife, variant: 0, xyz: [0.42, 0.13, 0.0], yaw: 0.3}
  - {id: cake_1, type: cake, variant: 0, xyz: [0.50, -0.12, 0.0], yaw: 0.0}
