# GAT v3 candidate: gat_mobilenet_v2.yaml plus augmentation aimed at the kinds of shift AED-sim
# has (tinted light, cast shadows, unseen surface patterns; data.AugConfig p_tint, p_shadow,
# p_pattern), none of AED-sim's own textures, palettes or lights. v2 on AED-sim: 63.2 mIoU at
# tau 0.7 (train-domain val 76.2): the gap is the domain shift.
# Result (2347 iterations in 52 min, beside the cell's tests; tau 0.6 from val): AED-sim 65.02 mIoU
# against v2's 64.25, within a seed's spread: not shipped (training/README.md).
model:
  encoder: mobilenet_v2
  pretrained: true
  freeze_encoder: true
  output_stride: 16
  lora: true
  lora_rank: 8
  lora_alpha: 4.0
  lora_dropout: 0.0
  dfi: true
  dfi_locality: false
  embedder: true
  upsample: 4
  skip: true
  head: cosine
  tau: 0.7
train:
  iters: 100000         # an upper bound: the time budget ends the run
  batch_size: 16
  lr: 0.001
  warmup: 50
  loss: focal_dice
  focal_weight: 20.0
  focal_alpha: 0.75
  dice_weight: 1.0
  time_budget_min: 52      # 2 CPU cores: the iteration count shrinks to fit
  sizes: [[160, 0.6], [224, 0.4]]   # crop size per phase (fraction of the schedule)
  val_every: 500
  val_count: 200
  ckpt_every: 250
  seed: 0
aug:
  brightness: 0.4
  contrast: 0.4
  saturation: 0.5
  hue: 0.5
  p_hue: 0.5
  p_grey: 0.1
  p_channel_shuffle: 0.2
  p_tint: 0.5
  tint: 0.25
  p_shadow: 0.3
  p_pattern: 0.3
