# The built-in procedural simulator with habitat-lab's objectnav_hm3d agent and sensors,
# at 160x120 for speed on a CPU (set sim.width=640, sim.height=480 for the paper's size).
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
  scenes_dir: ../data/scenes/procedural   # relative to this file: the repository's data/
dataset:
  path: ""              # empty: generate scenes and episodes from the seed below
  num_scenes: 20
  episodes_per_scene: 10
  seed: 0
map:
  size_cells: 600       # 600 x 600 cells of 5 cm = 30 m x 30 m
  resolution_m: 0.05
  num_channels: auto    # 4 + the category ids the goals need: 20 (22 with dataset.extra_categories=cushion)
  value_decay: 0.1      # d in V_{t+1} = cos_sim + (1 - d) V_t
agent:
  selector: value
detection:
  mode: gt
eval:
  success_rule: habitat
  success_distance_m: 0.1
