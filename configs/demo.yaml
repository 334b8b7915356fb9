# make demo: the best offline method on the built-in simulator, a short run.
sim:
  backend: procedural
  width: 160            # pixels
  height: 120           # pixels
  hfov_deg: 79.0
  camera_height_m: 0.88
  min_depth_m: 0.5
  max_depth_m: 5.0
  agent_radius_m: 0.18
  forward_step_m: 0.25
  turn_angle_deg: 30.0
  max_steps: 500
  num_envs: 16
  scenes_dir: data/scenes/procedural
dataset:
  path: ""              # empty: generate scenes and episodes from the seed below
  num_scenes: 4
  episodes_per_scene: 4
  seed: 1000
map:
  size_cells: 600       # 600 x 600 cells of 5 cm = 30 m x 30 m
  resolution_m: 0.05
  num_channels: 20
  value_decay: 0.1      # d in V_{t+1} = cos_sim + (1 - d) V_t
agent:
  selector: lm          # the best SPL on the development seed 0 and on the held-out Table I (generator 3)
detection:
  mode: gt
eval:
  success_rule: habitat
  success_distance_m: 0.1
