# Task "pass the knife": a knife lying flat, a spoon and a person's open hand. A handover holds the
# tool by its functional part, and the blade lies 3 mm high on the table: no finger fits under it,
# so the cell refuses the task at its grasp, before anything moves.
description: "pass the knife"
target: hand_1
objects:
  - {id: knife_1, type: knife, variant: 0, xyz: [0.40, 0.14, 0.0], yaw: 0.0}
  - {id: spoon_1, type: spoon, variant: 0, xyz: [0.64, 0.34, 0.0], yaw: 0.4}
  - {id: hand_1, type: hand, variant: 0, xyz: [0.50, -0.30, 0.0], yaw: 1.5708}
