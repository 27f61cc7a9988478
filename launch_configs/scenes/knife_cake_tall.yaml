# Task "cut cake" with a tall bottle (25 cm with its neck) standing between the arm's base and the
# knife's handle: the way from the arm's home to the handle, and on to the cake, passes it. The
# cell sees it in the depth image and goes around it (issue 16's tall-distractor scene).
description: "cut the cake with the knife, a tall bottle between the arm and the knife"
target: cake_1
objects:
  - {id: knife_1, type: knife, variant: 0, xyz: [0.42, 0.13, 0.0], yaw: 0.3}
  - {id: bottle_2, type: bottle, variant: 2, xyz: [0.24, 0.07, 0.0], yaw: 0.0}
  - {id: block_1, type: block, variant: 1, xyz: [0.55, 0.22, 0.0], yaw: 0.5}
  - {id: cake_1, type: cake, variant: 0, xyz: [0.50, -0.12, 0.0], yaw: 0.0}
