# Task "cut cake" where the knife is moved 8 cm across its handle once the arm first moves (after
# the cell saw it, before its grasp closes): the first grasp closes on nothing, and the cell
# releases, backs off, looks again and grasps the knife where it now lies (grasp recovery).
description: "cut the cake with the knife, which is moved away before the first grasp"
target: cake_1
disturb: {object: knife_1, by: [0.024, -0.076, 0.0]}
objects:
  - {id: knife_1, type: knife, variant: 0, xyz: [0.42, 0.13, 0.0], yaw: 0.3}
  - {id: block_1, type: block, variant: 1, xyz: [0.55, 0.22, 0.0], yaw: 0.5}
  - {id: bottle_1, type: bottle, variant: 0, xyz: [0.33, -0.22, 0.0], yaw: 0.0}
  - {id: cake_1, type: cake, variant: 0, xyz: [0.50, -0.12, 0.0], yaw: 0.0}
