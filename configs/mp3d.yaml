# The paper's method on habitat-sim with Matterport3D ObjectNav v1 (habitat-lab's
# benchmark/nav/objectnav/objectnav_mp3d.yaml agent and task). Needs habitat-sim (conda) and the
# data under data/ (docs/habitat.md). Reproduce Table I's single-floor setting with
#   --set dataset.skip_multi_floor=true
sim:
  backend: habitat
  width: 640            # pixels (objectnav_mp3d.yaml)
  height: 480           # pixels
  hfov_deg: 79.0
  camera_height_m: 0.88
  min_depth_m: 0.5
  max_depth_m: 5.0
  agent_radius_m: 0.18
  agent_height_m: 0.88
  forward_step_m: 0.25
  turn_angle_deg: 30.0
  max_steps: 500
  num_envs: 4           # one habitat_sim.Simulator per slot
  scenes_dir: ../data/scene_datasets          # episode scene_id is resolved against this
  scene_dataset_config: ""   # "default": scenes_dir/mp3d/<scan>/<scan>.glb with its .house file
  gpu_device_id: 0
dataset:
  path: ../data/datasets/objectnav/mp3d/v1/val/val.json.gz   # split file; episodes in content/
  skip_multi_floor: false   # true: drop episodes whose goals are all on another floor
  floor_height_m: 1.0       # start vs view point height gap that means another floor
map:
  size_cells: 600       # 600 x 600 cells of 5 cm = 30 m x 30 m
  resolution_m: 0.05
  num_channels: auto    # 4 + the categories the goals need: 30 (MP3D's 21 goal categories, ids up to 26)
  value_decay: 0.1      # d in V_{t+1} = cos_sim + (1 - d) V_t
agent:
  selector: vlm         # the paper: the VLM picks the next frontier
  caption_frames: 5     # the paper: five images per caption
detection:
  mode: gt              # the paper's best row: ground-truth semantics from the simulator
vlm:
  backend: transformers
  model: llava-hf/llava-1.5-7b-hf   # LLaVA (paper ref. [30]); any local LLaVA checkpoint path works
  dtype: float16
  device: cuda
eval:
  success_rule: habitat         # habitat-lab: stop within 0.1 m of a view point;
  success_distance_m: 0.1       # "paper": stop within paper_success_distance_m of the object
  paper_success_distance_m: 1.0
