# Task "pound the nail" with the hammer alone beside the board. The accuracy trials' scene.
description: "pound the nail with the hammer, nothing else on the table"
target: board_1
objects:
  - {id: hammer_1, type: hammer, variant: 0, xyz: [0.40, 0.14, 0.0], yaw: 0.0}
  - {id: board_1, type: board_with_nail, variant: 0, xyz: [0.55, -0.08, 0.0], yaw: 0.2}
