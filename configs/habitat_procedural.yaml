# The built-in homes on the real habitat-sim: a dataset written by
#   objnav-jax export-habitat --config configs/procedural.yaml --scenes K --per-scene M --seed S --out DIR
# run with  --set dataset.path=DIR/objectnav/val/val.json.gz
# Scene ids are relative to DIR (found beside the episode file), and DIR's one
# *.scene_dataset_config.json is used, so neither needs setting. The same episode file runs on
# the built-in simulator with --config configs/procedural.yaml and the same dataset.path.
sim:
  backend: habitat
  width: 160            # pixels (640 x 480 is objectnav_hm3d.yaml's)
  height: 120
  hfov_deg: 79.0
  camera_height_m: 0.88
  min_depth_m: 0.5
  max_depth_m: 5.0
  agent_radius_m: 0.18
  agent_height_m: 0.88
  forward_step_m: 0.25
  turn_angle_deg: 30.0
  max_steps: 500
  num_envs: 4           # one habitat_sim.Simulator per slot, all in this process
  scenes_dir: ""        # empty: scene ids are relative to the dataset root
  scene_dataset_config: ""   # empty: the dataset root's *.scene_dataset_config.json
  gpu_device_id: 0      # falls back to -1 (EGL device 0, e.g. llvmpipe) where no NVIDIA GPU exists
  # the navmesh of the exported homes at 1 cm voxels: it keeps exactly the 0.18 m agent radius
  # from obstacles (habitat-sim's 5 cm cells round it up to 0.2 m) and stands 1 cm above the
  # floor (its 20 cm cells lift the agent, and its camera, by 0.2 m after the first step)
  navmesh_cell_size_m: 0.01
  navmesh_cell_height_m: 0.01
dataset:
  path: ""              # set to DIR/objectnav/val/val.json.gz
map:
  size_cells: 600
  resolution_m: 0.05
  num_channels: auto    # 4 + the category ids the goals need: 20 (22 with dataset.extra_categories=cushion)
  value_decay: 0.1
agent:
  selector: nearest
detection:
  mode: gt
eval:
  success_rule: habitat
  success_distance_m: 0.1
