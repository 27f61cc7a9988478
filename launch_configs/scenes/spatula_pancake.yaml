# Task "slide the spatula under the pancake" (or "lift the pancake with the spatula") with the
# spatula beside a pancake and a bottle out of the way. The tool-use tests' support scene.
description: "slide the spatula under the pancake and lift it, a bottle further off"
target: pancake_1
objects:
  - {id: spatula_1, type: spatula, variant: 0, xyz: [0.40, 0.15, 0.0], yaw: 0.3}
  - {id: pancake_1, type: pancake, variant: 0, xyz: [0.52, -0.10, 0.0], yaw: 0.0}
  - {id: bottle_1, type: bottle, variant: 0, xyz: [0.66, 0.22, 0.0], yaw: 0.0}
