# The paper's generalization evaluation: kinds of tool that no model was trained on and that the
# object library lacks (affgrasp_objects.held_out_types: cleaver, mallet, jug), each alone with
# its target, every object moved up to 2 cm and turned up to 0.2 rad by each seed.
#   scripts/bench.sh trials launch_configs/trials/generalization.yaml --jobs 2
# Each trial runs again as each baseline, on the same scene, seed and layout (tests/bench/trials.py).
baselines: [whole_object, no_depth, classifier_only]
trials:
  - {task: "cut cake", scene: cleaver_cake.yaml, affordance: cut, seeds: [1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12], variants: {cleaver_1: [1, 2]}, jitter: {xy: 0.02, yaw: 0.2}}
  - {task: "pound the nail", scene: mallet_nail.yaml, affordance: pound, seeds: [1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11], variants: {mallet_1: [1, 2]}, jitter: {xy: 0.02, yaw: 0.2}}
  - {task: "pour the beans into the bowl", scene: jug_beans_bowl.yaml, affordance: contain, seeds: [1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11], variants: {jug_1: [1, 2]}, jitter: {xy: 0.02, yaw: 0.2}}
