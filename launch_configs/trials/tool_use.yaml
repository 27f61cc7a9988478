# Every task with a primitive today, over the scenes' seeds and the tool's variants.
#   scripts/bench.sh trials launch_configs/trials/tool_use.yaml --jobs 2
trials:
  - {task: "cut cake", scene: knife_cake.yaml, affordance: cut, seeds: [1, 2, 3, 4, 5, 6], variants: {knife_1: [1, 2]}}
  - {task: "cut the cake with the scissors", scene: scissors_knife_cake.yaml, affordance: cut, tool: scissors_1, seeds: [1, 2, 3, 4], variants: {scissors_1: [1, 2]}}
  - {task: "pound the nail", scene: hammer_nail.yaml, affordance: pound, seeds: [1, 2, 3, 4, 5, 6], variants: {hammer_1: [1, 2]}}
  - {task: "pour the beans into the bowl", scene: cup_beans_bowl.yaml, affordance: contain, seeds: [1, 2, 3, 4, 5], variants: {cup_1: [1, 2]}}
  - {task: "slide the spatula under the pancake", scene: spatula_pancake.yaml, affordance: support, seeds: [1, 2, 3, 4, 5], variants: {spatula_1: [1, 2]}}
  - {task: "flip the pancake", scene: spatula_pancake.yaml, affordance: support, criterion: flip, seeds: [1, 2, 3, 4, 5], variants: {spatula_1: [1, 2]}}
