# The shipped model: GAT on a frozen ImageNet MobileNetV2 (LoRA on its pointwise convolutions),
# depth feature injector at the 4 stages, embedder MLP, x4 upsampling, cosine similarity against
# 8 learnable affordance embeddings, no background class (tau), focal + dice loss.
# This file is the config the first model, gat_mobilenetv2_sim_v1 (in git history: commit 88b99ca
# shipped it; removed when v2 replaced it), was trained with. Keep it so: the shipped model's config
# is gat_mobilenet_v2.yaml; changes for a new model go in a new config and a new model folder.
model:
  encoder: mobilenet_v2
  pretrained: true
  freeze_encoder: true
  output_stride: 16
  lora: true
  lora_rank: 8
  lora_alpha: 4.0
  lora_dropout: 0.1
  dfi: true
  dfi_locality: false      # the shipped model predates the injector's locality prior (dfi.py)
  embedder: true
  upsample: 4
  head: cosine
  tau: 0.7
train:
  iters: 100000         # an upper bound: the time budget ends the run
  batch_size: 16
  lr: 0.001
  warmup: 50
  loss: focal_dice
  focal_weight: 20.0
  focal_alpha: 0.5
  dice_weight: 1.0
  time_budget_min: 50      # 2 CPU cores: the iteration count shrinks to fit
  sizes: [[160, 0.7], [224, 0.3]]   # crop size per phase (fraction of iterations)
  val_every: 250
  val_count: 200
  ckpt_every: 250
  seed: 0
