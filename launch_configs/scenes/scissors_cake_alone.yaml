# Task "cut the cake with the scissors" with the scissors alone beside the cake. The accuracy
# trials' scene.
description: "cut the cake with the scissors, nothing else on the table"
target: cake_1
objects:
  - {id: scissors_1, type: scissors, variant: 0, xyz: [0.42, 0.14, 0.0], yaw: 0.3}
  - {id: cake_1, type: cake, variant: 0, xyz: [0.52, -0.08, 0.0], yaw: 0.0}
