# A cluttered table: tools of several affordances among distractors, and a target.
description: "clutter: scoop with the ladle into the bowl"
target: bowl_1
objects:
  - {id: ladle_1, type: ladle, variant: 1, xyz: [0.34, 0.19, 0.0], yaw: 0.0}
  - {id: scissors_1, type: scissors, variant: 0, xyz: [0.32, -0.06, 0.0], yaw: 1.3}
  - {id: screwdriver_1, type: screwdriver, variant: 0, xyz: [0.47, 0.03, 0.0], yaw: -0.6}
  - {id: spatula_1, type: spatula, variant: 2, xyz: [0.60, 0.17, 0.0], yaw: 1.57}
  - {id: ball_1, type: ball, variant: 0, xyz: [0.33, -0.24, 0.0], yaw: 0.0}
  - {id: box_1, type: box, variant: 0, xyz: [0.60, -0.08, 0.0], yaw: 0.4}
  - {id: bowl_1, type: bowl, variant: 0, xyz: [0.46, -0.21, 0.0], yaw: 0.0}
