# GAT v5 candidate: the v4 config (v3's augmentation) trained on the train_dr2 domain: train_dr's
# textures plus blotches, scratches, diamonds and plasma (none of AED-sim's kinds). v4, trained on
# train_dr, lifted AED-sim from 64.25 to 68.83 mIoU; the textures were the change.
#   GAT_CONFIG=gat_mobilenet_v5 GAT_MODEL=gat_mobilenetv2_sim_v5 \
#       GAT_RESULTS=training/results/v5 bash scripts/train.sh data train export eval
data:
  train_domain: train_dr2     # the crops it trains on (datagen/domains.py; scripts/train.sh renders them)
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
