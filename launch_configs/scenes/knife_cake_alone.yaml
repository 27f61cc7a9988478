# Task "cut cake" with the knife alone beside the cake. The accuracy trials' scene
# (launch_configs/trials/accuracy.yaml).
description: "cut the cake with the knife, nothing else on the table"
target: cake_1
objects:
  - {id: knife_1, type: knife, variant: 0, xyz: [0.42, 0.13, 0.0], yaw: 0.3}
  - {id: cake_1, type: cake, variant: 0, xyz: [0.50, -0.12, 0.0], yaw: 0.0}
