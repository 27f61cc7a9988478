# GAT v2 (nodes/gat_segmenter/models/gat_mobilenetv2_sim_v2): the v1 architecture
# (gat_mobilenet.yaml) plus what v1's AED-sim analysis asked for (training/README.md):
# - model.skip: the stride-4 stem features fused into the upsampled embedding (gat.StemSkip), for
#   the edges of thin parts that the 14x14 grid loses (52 % of v1's edge pixels were missed);
# - stronger colour augmentation (hue rotations up to half a turn on half the batch, wider jitter,
#   grey images, RGB channel permutations) for the texture / palette / light shift of AED-sim;
# - focal alpha 0.75 (misses outnumbered false alarms 29 % to 1.2 % of foreground in v1);
# - no LoRA dropout (~25 % of a CPU step), a longer 224 phase (the size it runs at).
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
