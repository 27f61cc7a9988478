# The ablation on AED-sim, in the issue's order. Each step trains the base config (the shipped
# model's, gat_mobilenet_v5.yaml, on its training domain) with the listed overrides on a short
# schedule: `iters` iterations of batch 16, the same for every step so that a shared, loaded
# machine does not favour one step (time_budget_min caps each run's wall clock), and is evaluated
# on AED-sim with or without the depth injector. Steps with the same `run` share one training.
# The shipped model had 2814 iterations (52 min). The first ablation (150 iterations on v1's config,
# commit 10c02b3) measured only how fast each variant starts to learn.
base: gat_mobilenet_v5.yaml
iters: 600            # ~21 % of the shipped model's schedule; about an hour for the 9 runs on 2 idle cores
time_budget_min: 20   # a cap per run
paper:  # the paper's ablation (DINOv2 ViT-B/14, AED), mIoU, for the steps that correspond
  baseline: 45.45
  embedder: 48.83
  up4: 51.41
  focal_dice: 53.12
  cosine_no_bg: 56.70
  dfi_train_only: 60.15
  dfi: 64.66
  lora: 68.62
steps:
  - name: baseline
    label: "frozen encoder, linear head, BCE"
    run: baseline
    set: {model.head: linear_bg, model.embedder: false, model.upsample: 1, model.skip: false, model.dfi: false, model.lora: false,
          train.loss: bce}
    eval_depth: false
  - name: embedder
    label: "+ embedder"
    run: embedder
    set: {model.head: linear_bg, model.embedder: true, model.upsample: 1, model.skip: false, model.dfi: false, model.lora: false,
          train.loss: bce}
    eval_depth: false
  - name: up4
    label: "+ up x4 (with the stem skip)"
    run: up4
    set: {model.head: linear_bg, model.embedder: true, model.upsample: 4, model.dfi: false, model.lora: false,
          train.loss: bce}
    eval_depth: false
  - name: focal_dice
    label: "focal + dice"
    run: focal_dice
    set: {model.head: linear_bg, model.embedder: true, model.upsample: 4, model.dfi: false, model.lora: false,
          train.loss: focal_dice}
    eval_depth: false
  - name: cosine_no_bg
    label: "cosine, no background"
    run: cosine_no_bg
    set: {model.head: cosine, model.embedder: true, model.upsample: 4, model.dfi: false, model.lora: false,
          train.loss: focal_dice}
    eval_depth: false
  - name: dfi_train_only
    label: "+ injector (training only)"
    run: dfi
    set: {model.head: cosine, model.embedder: true, model.upsample: 4, model.dfi: true, model.lora: false,
          train.loss: focal_dice}
    eval_depth: false
  - name: dfi
    label: "+ injector"
    run: dfi
    set: {model.head: cosine, model.embedder: true, model.upsample: 4, model.dfi: true, model.lora: false,
          train.loss: focal_dice}
    eval_depth: true
  - name: lora
    label: "+ LoRA (GAT)"
    run: lora
    set: {model.head: cosine, model.embedder: true, model.upsample: 4, model.dfi: true, model.lora: true,
          train.loss: focal_dice}
    eval_depth: true
  - name: scratch_mobilenet
    label: "GAT, MobileNetV2 from scratch"
    run: scratch_mobilenet
    group: pretraining
    set: {model.pretrained: false, model.freeze_encoder: false, model.lora: false}
    eval_depth: true
  - name: scratch_vit
    label: "GAT, ViT-Ti/14 from scratch"
    run: scratch_vit
    group: pretraining
    # no stem skip (it needs MobileNetV2's stride-4 stem); crop sizes that are multiples of the patch (14)
    set: {model.encoder: vit_scratch, model.pretrained: false, model.freeze_encoder: false, model.lora: false,
          model.skip: false, train.sizes: [[168, 0.6], [224, 0.4]]}
    eval_depth: true
