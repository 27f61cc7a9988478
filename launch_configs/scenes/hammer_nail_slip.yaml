# Task "pound nail" where the hammer slips out of the gripper in use: once it has been held for
# 9 s (the sim's ground truth), the sim lays it back on the table 4 cm from where it lay. The
# fingers close on nothing; the cell backs off, looks again, grasps the hammer where it now lies
# and makes the strikes it had not made (regrasp in the middle of a primitive).
description: "pound the nail with the hammer, which slips out of the gripper in use"
target: board_1
slip: {object: hammer_1, after_held_s: 9.0, by: [0.0, 0.04, 0.0]}
objects:
  - {id: hammer_1, type: hammer, variant: 0, xyz: [0.40, 0.14, 0.0], yaw: 0.0}
  - {id: spoon_1, type: spoon, variant: 0, xyz: [0.36, -0.20, 0.0], yaw: -0.4}
  - {id: board_1, type: board_with_nail, variant: 0, xyz: [0.55, -0.08, 0.0], yaw: 0.2}
