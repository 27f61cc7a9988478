# The cell's one vocabulary: the affordances (the paper's release), which tool affords what, and
# the object library's targets and distractors. Every copy checks itself against this file in a
# test: affgrasp_core (task parsing, the object words), the shipped models' metadata, the GAT
# segmenter, egovideo_labels, the sim bridge's object library, gat_training and egoclips.

# In label order: label k = affordances[k - 1], 0 = background (model outputs, label images).
affordances: [grasp, cut, scoop, pound, support, screw, contain, stick]

# Each tool's functional affordance; every tool also has `grasp`. In the object library's order,
# which is also the target classifier's: its classes are the tools, the targets, the distractors.
tools:
  - [knife, cut]
  - [fork, stick]
  - [spoon, scoop]
  - [ladle, scoop]
  - [spatula, support]
  - [shovel, support]
  - [trowel, support]
  - [screwdriver, screw]
  - [hammer, pound]
  - [scissors, cut]
  - [pan, contain]
  - [cup, contain]

# What tools are used on, and the person's hand of a handover.
targets: [cake, bowl, board_with_nail, loaf, hand, pancake]

# Objects that are in the way.
distractors: [block, ball, bottle, box]
