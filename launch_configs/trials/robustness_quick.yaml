# A quick look at the baselines: 3 of robustness.yaml's 15 seeds per task, the cell and its three
# baselines on the same scenes, seeds and layouts (48 trials, about 20 minutes on 2 cores).
#   scripts/bench.sh trials launch_configs/trials/robustness_quick.yaml --jobs 2
baselines: [whole_object, no_depth, classifier_only]
trials:
  - {task: "cut cake", scene: knife_cake_clutter.yaml, affordance: cut, seeds: [1, 2, 3], jitter: {xy: 0.02, yaw: 0.2}}
  - {task: "pound the nail", scene: hammer_nail_clutter.yaml, affordance: pound, seeds: [1, 2, 3], jitter: {xy: 0.02, yaw: 0.2}}
  - {task: "cut the cake with the scissors", scene: scissors_cake_clutter.yaml, affordance: cut, tool: scissors_1, seeds: [1, 2, 3], jitter: {xy: 0.02, yaw: 0.2}}
  - {task: "pour the beans into the bowl", scene: cup_beans_bowl_clutter.yaml, affordance: contain, seeds: [1, 2, 3], jitter: {xy: 0.02, yaw: 0.2}}
