# The paper's robustness evaluation: each task's right tool among a wrong tool and three or four
# distractors, every object moved up to 2 cm and turned up to 0.2 rad by each seed.
#   scripts/bench.sh trials launch_configs/trials/robustness.yaml --jobs 2
# Each trial runs again as each baseline, on the same scene, seed and layout (tests/bench/trials.py).
baselines: [whole_object, no_depth, classifier_only]
trials:
  - {task: "cut cake", scene: knife_cake_clutter.yaml, affordance: cut, seeds: [1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15], jitter: {xy: 0.02, yaw: 0.2}}
  - {task: "pound the nail", scene: hammer_nail_clutter.yaml, affordance: pound, seeds: [1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15], jitter: {xy: 0.02, yaw: 0.2}}
  - {task: "cut the cake with the scissors", scene: scissors_cake_clutter.yaml, affordance: cut, tool: scissors_1, seeds: [1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15], jitter: {xy: 0.02, yaw: 0.2}}
  - {task: "pour the beans into the bowl", scene: cup_beans_bowl_clutter.yaml, affordance: contain, seeds: [1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15], jitter: {xy: 0.02, yaw: 0.2}}
