"""Simulated egocentric clips for the egovideo_labels pipeline (training/egovideo_labels).

``python -m egoclips generate --out DIR --videos N --seed S --split tune|test`` renders first-person
videos of a hand proxy that takes a tool from a table and uses it on a target, and writes:

    frames/<video_id>/frame_<10 digits>.jpg    RGB frames, 1-based numbers (EPIC-KITCHENS-100 layout)
    narrations.csv                             EPIC-KITCHENS-100 narration columns
    detections/<video_id>.jsonl                one JSON object per frame: hand and object boxes
                                               (format: training/egovideo_labels/README.md)
    gt/<video_id>/frame_<10 digits>.png        uint8 part labels of the tool: 0 = anything else,
                                               k = AFFORDANCES[k - 1]; never read by the pipeline
    gt/index.json                              per video: tool, variant, target, true contact frames,
                                               the noise that was injected
"""

# The affordance vocabulary (as gat_training and the sim bridge), label k = AFFORDANCES[k - 1].
AFFORDANCES = ("grasp", "cut", "scoop", "pound", "support", "screw", "contain", "stick")
TOOLS = ("knife", "scissors", "spoon", "ladle", "fork", "hammer", "spatula", "shovel", "trowel",
         "screwdriver", "pan", "cup")
