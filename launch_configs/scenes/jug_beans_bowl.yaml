# Generalization: "pour the beans into the bowl" from a measuring jug of 16 beans, a kind of tool no
# model was trained on, beside the bowl.
description: "pour the beans from a jug into the bowl"
target: bowl_1
objects:
  - {id: jug_1, type: jug, variant: 0, xyz: [0.40, 0.17, 0.0], yaw: 0.0, contents: {type: bean, count: 16}}
  - {id: bowl_1, type: bowl, variant: 0, xyz: [0.56, -0.10, 0.0], yaw: 0.0}
