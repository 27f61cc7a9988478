# Task "hand me the hammer": a hammer, a spoon and a person's open hand, palm up, reaching in from
# the table's -y side. The robot grasps the hammer by its head and offers the handle to the hand.
description: "hand me the hammer"
target: hand_1
objects:
  - {id: hammer_1, type: hammer, variant: 0, xyz: [0.40, 0.14, 0.0], yaw: 0.0}
  - {id: spoon_1, type: spoon, variant: 0, xyz: [0.64, 0.34, 0.0], yaw: 0.4}
  - {id: hand_1, type: hand, variant: 0, xyz: [0.50, -0.30, 0.0], yaw: 1.5708}
