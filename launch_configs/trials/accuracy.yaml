# The paper's accuracy evaluation: each tool with a primitive alone with its target, over its three
# variants and seeds, every object moved up to 2 cm and turned up to 0.2 rad by each seed. The
# other tools of the library join as their primitives land.
#   scripts/bench.sh trials launch_configs/trials/accuracy.yaml --jobs 2
# Each trial runs again as each baseline, on the same scene, seed and layout (tests/bench/trials.py).
baselines: [whole_object, no_depth, classifier_only]
trials:
  - {task: "cut cake", scene: knife_cake_alone.yaml, affordance: cut, seeds: [1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16, 17, 18, 19, 20, 21, 22, 23, 24, 25, 26, 27, 28], variants: {knife_1: [1, 2]}, jitter: {xy: 0.02, yaw: 0.2}}
  - {task: "pound the nail", scene: hammer_nail_alone.yaml, affordance: pound, seeds: [1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16, 17, 18, 19, 20, 21, 22, 23, 24, 25, 26, 27, 28], variants: {hammer_1: [1, 2]}, jitter: {xy: 0.02, yaw: 0.2}}
  - {task: "cut the cake with the scissors", scene: scissors_cake_alone.yaml, affordance: cut, tool: scissors_1, seeds: [1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16, 17, 18, 19, 20, 21, 22, 23, 24, 25, 26, 27, 28], variants: {scissors_1: [1, 2]}, jitter: {xy: 0.02, yaw: 0.2}}
  - {task: "pour the beans into the bowl", scene: cup_beans_bowl_alone.yaml, affordance: contain, seeds: [1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16, 17, 18, 19, 20, 21, 22, 23, 24, 25, 26, 27, 28], variants: {cup_1: [1, 2]}, jitter: {xy: 0.02, yaw: 0.2}}
