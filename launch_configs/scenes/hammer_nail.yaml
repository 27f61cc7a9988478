# Task "pound nail": a hammer, a spoon (wrong tool) and the board with a nail.
description: "pound the nail with the hammer"
target: board_1
objects:
  - {id: hammer_1, type: hammer, variant: 0, xyz: [0.40, 0.14, 0.0], yaw: 0.0}
  - {id: spoon_1, type: spoon, variant: 0, xyz: [0.36, -0.20, 0.0], yaw: -0.4}
  - {id: board_1, type: board_with_nail, variant: 0, xyz: [0.55, -0.08, 0.0], yaw: 0.2}
