# Task "pour the beans into the bowl" with a mug of 16 beans alone beside the bowl. The accuracy
# trials' scene.
description: "pour the beans from the cup into the bowl, nothing else on the table"
target: bowl_1
objects:
  - {id: cup_1, type: cup, variant: 0, xyz: [0.40, 0.16, 0.0], yaw: 0.0, contents: {type: bean, count: 16}}
  - {id: bowl_1, type: bowl, variant: 0, xyz: [0.56, -0.10, 0.0], yaw: 0.0}
