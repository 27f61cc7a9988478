# Task "pour the beans into the bowl" among clutter: a mug holding 16 beans, the bowl, a wrong tool
# (a knife), three distractors. The robustness trials' scene.
description: "pour the beans from the cup into the bowl, beside a knife and three distractors"
target: bowl_1
objects:
  - {id: cup_1, type: cup, variant: 0, xyz: [0.40, 0.16, 0.0], yaw: 0.0, contents: {type: bean, count: 16}}
  - {id: bowl_1, type: bowl, variant: 0, xyz: [0.56, -0.10, 0.0], yaw: 0.0}
  - {id: knife_1, type: knife, variant: 0, xyz: [0.30, -0.22, 0.0], yaw: -0.3}
  - {id: block_1, type: block, variant: 0, xyz: [0.64, 0.20, 0.0], yaw: 0.5}
  - {id: bottle_1, type: bottle, variant: 0, xyz: [0.27, 0.02, 0.0], yaw: 0.0}
  - {id: ball_1, type: ball, variant: 0, xyz: [0.68, 0.30, 0.0], yaw: 0.0}
