# Generalization: "pound the nail" with a wooden mallet, a kind of tool no model was trained on,
# beside the board with the nail.
description: "pound the nail with a mallet"
target: board_1
objects:
  - {id: mallet_1, type: mallet, variant: 0, xyz: [0.40, 0.15, 0.0], yaw: 0.0}
  - {id: board_1, type: board_with_nail, variant: 0, xyz: [0.55, -0.08, 0.0], yaw: 0.2}
