# A candidate for the next model, NOT the shipped one (that is gat_mobilenet.yaml): an earlier
# helper's tuning ideas, kept opt-in and untested at the time of writing. Against gat_mobilenet.yaml:
# - the injector's locality prior (model.dfi_locality, dfi.py);
# - LoRA scale alpha/rank = 1 and no LoRA dropout (the paper: alpha 4, rank 8, dropout 0.1 on ViT qkv;
#   dropout costs ~20% of a CPU step here);
# - lr 1.5e-3, focal alpha 0.75 (weight of positives: misses are the main error under domain shift),
#   a 55 min budget and a longer 224 phase;
# - stronger colour augmentation: wider brightness/contrast/saturation, hue rotations of up to half a
#   turn on half the batch, 10% grey images, 20% RGB channel permutations (data.AugConfig; their
#   defaults reproduce the shipped model's augmentation).
#   python -m gat_training train --config configs/gat_mobilenet_tuned.yaml ...
model:
  encoder: mobilenet_v2
  pretrained: true
  freeze_encoder: true
  output_stride: 16
  lora: true
  lora_rank: 8
  lora_alpha: 8.0
  lora_dropout: 0.0
  dfi: true
  dfi_locality: true
  embedder: true
  upsample: 4
  head: cosine
  tau: 0.7
train:
  iters: 100000         # an upper bound: the time budget ends the run
  batch_size: 16
  lr: 0.0015
  warmup: 50
  loss: focal_dice
  focal_weight: 20.0
  focal_alpha: 0.75
  dice_weight: 1.0
  time_budget_min: 55      # wall clock on 2 CPU cores: the schedule follows elapsed time
  sizes: [[160, 0.65], [224, 0.35]]   # crop size per phase (fraction of iterations)
  val_every: 250
  val_count: 200
  ckpt_every: 250
  seed: 0
aug:
  brightness: 0.4
  contrast: 0.4
  saturation: 0.5
  hue: 0.5                 # up to a half turn of hue
  p_hue: 0.5
  p_grey: 0.1
  p_channel_shuffle: 0.2
