"""GAT training package: simulated affordance data, the GAT model, training, ONNX export, ablation.

Subcommands of ``python -m gat_training`` (see ``--help``): ``generate``, ``train``, ``export``,
``evaluate``, ``ablate``, ``bench``, ``plot``.
"""

# The affordance vocabulary of the paper's release, in this order everywhere (model outputs,
# label PNGs: 0 = background, k = AFFORDANCES[k - 1]).
AFFORDANCES = ("grasp", "cut", "scoop", "pound", "support", "screw", "contain", "stick")
TOOLS = ("knife", "scissors", "spoon", "ladle", "fork", "hammer", "spatula", "shovel", "trowel",
         "screwdriver", "pan", "cup")
IMAGENET_MEAN = (0.485, 0.456, 0.406)
IMAGENET_STD = (0.229, 0.224, 0.225)
