# Table I's "using object detection" row with a closed-set COCO segmentation model (the paper's kind),
# laid over a selector's config (docs/detection.md; the weights must be in the local hub cache):
#   objnav-jax eval --config configs/selectors/lm.yaml --config configs/detection/mask2former.yaml ...
detection:
  mode: model
  backend: mask2former
  model: facebook/mask2former-swin-large-coco-panoptic   # or a local folder
  threshold: 0.5            # keep instance masks scoring above this
  every_steps: 1            # detect on every step
  device: cuda:0
  dtype: float16
  max_batch_size: 16        # frames per forward pass of the model server
