# Table I's "using object detection" row with an open-vocabulary detector asked for our categories by name;
# its boxes become masks through the depth inside each box (docs/detection.md):
#   objnav-jax eval --config configs/selectors/lm.yaml --config configs/detection/owlv2.yaml ...
detection:
  mode: model
  backend: owlv2
  model: google/owlv2-base-patch16-ensemble   # or a local folder
  threshold: 0.2            # OWLv2's sigmoid scores are lower than a closed-set model's
  every_steps: 1
  device: cuda:0
  dtype: float16
  max_batch_size: 16
  box_depth_percentile: 25  # a box's reference depth: this percentile of the depths inside it
  box_depth_band_m: 0.5     # keep the pixels within this many metres of it
