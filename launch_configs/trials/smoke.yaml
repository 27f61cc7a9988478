# The trial runner's smoke set (CI): 10 whole tasks, judged from the sim's ground truth.
#   scripts/bench.sh trials launch_configs/trials/smoke.yaml
trials:
  - {task: "cut cake", scene: knife_cake.yaml, affordance: cut, seeds: [1, 2], variants: {knife_1: [1, 2]}}
  - {task: "pound the nail", scene: hammer_nail.yaml, affordance: pound, seeds: [1, 2], variants: {hammer_1: [1]}}
  - {task: "cut the cake with the scissors", scene: scissors_knife_cake.yaml, affordance: cut, tool: scissors_1, seeds: [1]}
  - {task: "pour the beans into the bowl", scene: cup_beans_bowl.yaml, affordance: contain, seeds: [1, 2]}
