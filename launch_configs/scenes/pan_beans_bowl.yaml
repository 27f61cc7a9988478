# Task "pour the beans into the bowl" with a frying pan holding 30 beans, the bowl, a spoon (a
# wrong tool) and a bottle.
description: "pour the beans from the pan into the bowl"
target: bowl_1
objects:
  - {id: pan_1, type: pan, variant: 0, xyz: [0.36, 0.22, 0.0], yaw: 3.1416, contents: {type: bean, count: 30}}
  - {id: bowl_1, type: bowl, variant: 0, xyz: [0.56, -0.12, 0.0], yaw: 0.0}
  - {id: spoon_1, type: spoon, variant: 0, xyz: [0.30, -0.25, 0.0], yaw: -0.3}
  - {id: bottle_1, type: bottle, variant: 0, xyz: [0.70, 0.18, 0.0], yaw: 0.0}
