# One 4 x 4 x 6 cm wooden block (0.1 kg) square to the robot: a top-down grasp with the tcp at its
# centre (0.45, 0.0, 0.03) m (the position trial_outcome reports), fingers closing along y, lifts it.
description: "pick the block"
objects:
  - {id: block_1, type: block, variant: 0, xyz: [0.45, 0.0, 0.0], yaw: 0.0}
