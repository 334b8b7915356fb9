# Not a method: privileged frontier choice (objnav_jax.agent.oracle), least path to the frontier plus the
# true geodesic from it to the goal. Its SPL is the headroom of frontier selection over nearest frontier.
# Built-in procedural simulator, habitat-lab's objectnav_hm3d agent and sensors at 160x120.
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
  num_scenes: 20
  episodes_per_scene: 10
  seed: 0
map:
  size_cells: 600       # 600 x 600 cells of 5 cm = 30 m x 30 m
  resolution_m: 0.05
  num_channels: 20
  value_decay: 0.1      # d in V_{t+1} = cos_sim + (1 - d) V_t
agent:
  selector: oracle
  max_frontiers: 32
  min_frontier_size: 5      # cells
  reselect_every_steps: 40
  goal_reached_m: 0.5       # metres (map)
  stuck_steps: 12
  stop_distance_m: 0.8      # metres (map) from the agent to the nearest mapped target cell
  caption_frames: 5         # paper: five frames per caption
  planner_dilation_m: 0.2   # metres: 4 cells, the agent radius (0.18 m) rounded up to whole 5 cm cells
  seed: 0
detection:
  mode: gt                  # gt | noisy | detector (scripts/table1.py has the noisy values)
  miss_rate: 0.0
  false_positive_rate: 0.0
  offset_m: 0.0
eval:
  success_rule: habitat
  success_distance_m: 0.1
  num_pictures: 4
