"""The typed config: YAML files load into frozen dataclasses; bad files fail with one line."""

from __future__ import annotations

import dataclasses
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from objnav_jax.config import Config, ConfigError, config_to_dict, dump_config, load_config, parse_config

REPO = Path(__file__).resolve().parents[1]
CONFIGS = sorted((REPO / "configs").rglob("*.yaml"))


def _write(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "c.yaml"
    p.write_text(text)
    return p


@pytest.mark.parametrize("path", CONFIGS, ids=lambda p: str(p.relative_to(REPO / "configs")))
def test_every_shipped_config_loads(path: Path) -> None:
    cfg = load_config(path)
    assert isinstance(cfg, Config)


def test_defaults_follow_habitat_objectnav_hm3d() -> None:
    cfg = load_config(None)
    assert cfg.sim.hfov_deg == 79.0
    assert cfg.sim.camera_height_m == 0.88
    assert (cfg.sim.min_depth_m, cfg.sim.max_depth_m) == (0.5, 5.0)
    assert cfg.sim.agent_radius_m == 0.18
    assert cfg.sim.forward_step_m == 0.25 and cfg.sim.turn_angle_deg == 30.0
    assert cfg.sim.max_steps == 500
    assert cfg.eval.success_distance_m == 0.1
    assert (cfg.map.size_cells, cfg.map.resolution_m, cfg.map.num_channels) == (600, 0.05, "auto")
    from objnav_jax.agent.map_config import map_spec

    assert map_spec(cfg).num_channels == 20  # auto, on the built-in homes: 4 + the sixteen


def test_config_is_frozen_and_hashable() -> None:
    cfg = load_config(None)
    with pytest.raises(dataclasses.FrozenInstanceError):
        cfg.sim.width = 3  # type: ignore[misc]
    assert hash(cfg.map) == hash(load_config(None).map)


def test_overrides_parse_yaml_scalars() -> None:
    cfg = load_config(None, ["sim.width=640", "agent.selector=nearest", "map.value_decay=0.25", "eval.progress=false"])
    assert cfg.sim.width == 640 and cfg.agent.selector == "nearest"
    assert cfg.map.value_decay == 0.25 and cfg.eval.progress is False


def test_int_is_accepted_for_float_but_not_the_reverse() -> None:
    assert load_config(None, ["sim.hfov_deg=90"]).sim.hfov_deg == 90.0
    with pytest.raises(ConfigError, match=r"sim\.width: expected int"):
        load_config(None, ["sim.width=1.5"])


@pytest.mark.parametrize(
    "text, message",
    [
        ("sim:\n  widht: 3\n", r"c\.yaml: sim\.widht: unknown key"),
        ("simm:\n  width: 3\n", r"c\.yaml: simm: unknown section"),
        ("sim:\n  width: wide\n", r"c\.yaml: sim\.width: expected int, got 'wide'"),
        ("sim:\n  width: -3\n", r"c\.yaml: sim\.width: -3 is out of range"),
        ("agent:\n  selector: greedy\n", r"c\.yaml: agent\.selector: unknown selector 'greedy'"),
        ("sim:\n  min_depth_m: 6.0\n", r"min_depth_m must be below"),
        ("sim: [1, 2]\n", r"c\.yaml: sim: expected a mapping"),
        ("sim:\n  width: [\n", r"c\.yaml: line \d+ not valid YAML"),
        ("vlm:\n  backend: transformers\n", r"vlm\.model is required"),
        ("vlm:\n  replicas: 0\n", r"c\.yaml: vlm\.replicas: 0 is out of range"),
        ("ray:\n  gpus_per_worker: -0.5\n", r"c\.yaml: ray\.gpus_per_worker: -0\.5 is out of range"),
        ("vlm:\n  base_url: [http://127.0.0.1:8000/v1, 127.0.0.1:8001/v1]\n",
         r"vlm\.base_url: '127\.0\.0\.1:8001/v1' is not an http:// or https:// URL"),
        ("vlm:\n  base_url: [http://a/v1, 7]\n", r"c\.yaml: vlm\.base_url: expected"),
        ("vlm:\n  base_url: [http://a/v1, http://a/v1]\n", r"vlm\.base_url: the list names a server twice"),
    ],
)
def test_bad_configs_name_the_file_and_key(tmp_path: Path, text: str, message: str) -> None:
    with pytest.raises(ConfigError, match=message) as info:
        load_config(_write(tmp_path, text))
    assert "\n" not in str(info.value)


def test_base_url_list_round_trips(tmp_path: Path) -> None:
    urls = ["http://127.0.0.1:8000/v1", "http://127.0.0.1:8001/v1"]
    cfg = load_config(None, [f"vlm.base_url=[{', '.join(urls)}]", "vlm.backend=openai", "vlm.api_model=m"])
    assert cfg.vlm.base_url == tuple(urls) and hash(cfg)
    dump_config(cfg, tmp_path / "config.yaml")
    assert yaml.safe_load((tmp_path / "config.yaml").read_text())["vlm"]["base_url"] == urls
    assert parse_config(yaml.safe_load((tmp_path / "config.yaml").read_text())) == cfg
    one = load_config(None, [f"vlm.base_url={urls[0]}"])
    assert one.vlm.base_url == urls[0]


def test_bad_override_is_an_error() -> None:
    with pytest.raises(ConfigError, match="section.key=value"):
        load_config(None, ["sim.width"])
    with pytest.raises(ConfigError, match="unknown key"):
        load_config(None, ["sim.nope=1"])


def test_resolved_config_round_trips(tmp_path: Path) -> None:
    cfg = load_config(None, ["sim.width=320", "dataset.seed=7"])
    dump_config(cfg, tmp_path / "config.yaml")
    again = parse_config(yaml.safe_load((tmp_path / "config.yaml").read_text()))
    assert again == cfg
    assert config_to_dict(again)["dataset"]["seed"] == 7


@pytest.mark.parametrize(
    "text, needle",
    [
        ("sim:\n  widht: 3\n", "sim.widht: unknown key"),
        ("sim:\n  width: 0\n", "sim.width: 0 is out of range"),
        ("agent:\n  selector: lm\n  rollout: jit\n", "agent.rollout=jit runs the selectors that choose on the device"),
        ("agent:\n  selector: nearest\n  rollout: jit\ndetection:\n  mode: noisy\n", "needs detection.mode=gt"),
    ],
)
def test_cli_exits_2_with_one_line_and_no_traceback(tmp_path: Path, text: str, needle: str) -> None:
    cfg = _write(tmp_path, text)
    proc = subprocess.run(
        [sys.executable, "-m", "objnav_jax", "eval", "--config", str(cfg), "--out", str(tmp_path / "out")],
        capture_output=True,
        text=True,
        cwd=REPO,
        timeout=120,
    )
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0]
    assert "Traceback" not in proc.stderr
    assert not (tmp_path / "out").exists()


def test_empty_override_sets_the_empty_string() -> None:
    """``--set sim.scene_dataset_config=`` is "" (habitat-sim's "default"), not null (was: "expected str, got None")."""
    cfg = load_config(REPO / "configs" / "hm3d.yaml", ["sim.scene_dataset_config="])
    assert cfg.sim.scene_dataset_config == ""
    with pytest.raises(ConfigError, match="sim.width"):
        load_config(None, ["sim.width="])  # an int key still refuses it, naming the key


def test_a_typo_in_set_names_set_and_the_key_meant() -> None:
    """Was: reported as an error of the YAML file, with no suggestion."""
    with pytest.raises(ConfigError) as err:
        load_config(REPO / "configs" / "selectors" / "value.yaml", ["agent.value_distance_wieght=0.5"])
    text = str(err.value)
    assert text.startswith("--set agent.value_distance_wieght: unknown key")
    assert "did you mean 'value_distance_weight'?" in text and "value.yaml" not in text


def test_a_typo_in_a_file_names_the_file_and_the_key_meant(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match=r"c\.yaml: map\.value_decai: unknown key \(did you mean 'value_decay'\?"):
        load_config(_write(tmp_path, "map:\n  value_decai: 0.5\n"))
    with pytest.raises(ConfigError, match=r"c\.yaml: agnet: unknown section \(did you mean 'agent'\?"):
        load_config(_write(tmp_path, "agnet:\n  seed: 1\n"))


def test_relative_paths_are_read_against_the_config_files_folder(tmp_path: Path, monkeypatch) -> None:
    """Was: against the working directory, so a run from elsewhere found no files."""
    study = tmp_path / "study"
    (study / "configs").mkdir(parents=True)
    (study / "configs" / "base.yaml").write_text("sim:\n  scenes_dir: ../scenes\ndataset:\n  path: ../eps/a.json.gz\n")
    (study / "configs" / "run.yaml").write_text("base: base.yaml\nvlm:\n  prompts_file: my_prompts.yaml\n")
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)
    cfg = load_config(study / "configs" / "run.yaml", ["vlm.cache_dir=here"])
    assert cfg.sim.scenes_dir == str(study / "scenes")
    assert cfg.dataset.path == str(study / "eps" / "a.json.gz")
    assert cfg.vlm.prompts_file == str(study / "configs" / "my_prompts.yaml")
    assert cfg.vlm.cache_dir == str(elsewhere / "here")  # --set: against the working directory
    shipped = load_config(REPO / "configs" / "procedural.yaml")
    assert shipped.sim.scenes_dir == str(REPO / "data" / "scenes" / "procedural")  # not elsewhere/data


def test_the_packaged_prompts_are_found_from_any_folder(tmp_path: Path, monkeypatch) -> None:
    """Was: ``vlm.target_descriptions_file=configs/target_descriptions.yaml: file not found``."""
    from objnav_jax.models.prompts import load_prompts, load_target_descriptions

    monkeypatch.chdir(tmp_path)
    cfg = load_config(REPO / "configs" / "selectors" / "lm.yaml")
    assert "{" in load_prompts(cfg.vlm.prompts_file).describe_target
    assert load_target_descriptions(cfg.vlm.target_descriptions_file)["bed"]


def test_configs_compose_base_then_each_config_then_set(tmp_path: Path) -> None:
    (tmp_path / "base.yaml").write_text("sim:\n  width: 100\n  height: 80\nmap:\n  value_decay: 0.1\n")
    (tmp_path / "mid.yaml").write_text("base: base.yaml\nsim:\n  width: 120\n")
    (tmp_path / "top.yaml").write_text("sim:\n  height: 90\n")
    cfg = load_config([tmp_path / "mid.yaml", tmp_path / "top.yaml"], ["map.value_decay=0.3"])
    assert (cfg.sim.width, cfg.sim.height, cfg.map.value_decay) == (120, 90, 0.3)
    (tmp_path / "loop.yaml").write_text("base: mid2.yaml\n")
    (tmp_path / "mid2.yaml").write_text("base: loop.yaml\n")
    with pytest.raises(ConfigError, match=r"loop\.yaml: base: a cycle"):
        load_config(tmp_path / "loop.yaml")
    with pytest.raises(ConfigError, match=r"top\.yaml: base: .*nope\.yaml: config file not found"):
        (tmp_path / "top.yaml").write_text("base: nope.yaml\n")
        load_config(tmp_path / "top.yaml")


def test_the_selector_configs_are_small_overlays_of_one_base() -> None:
    for path in sorted((REPO / "configs" / "selectors").glob("*.yaml")):
        lines = [ln for ln in path.read_text().splitlines() if ln.strip() and not ln.lstrip().startswith("#")]
        assert lines[0] == "base: ../procedural.yaml" and len(lines) <= 12, path.name
    noisy = load_config([REPO / "configs" / "selectors" / "lm.yaml", REPO / "configs" / "detection" / "noisy.yaml"])
    assert noisy.agent.selector == "lm" and noisy.detection.mode == "noisy" and noisy.detection.miss_rate == 0.3


def test_the_dead_detection_keys_are_gone(tmp_path: Path) -> None:
    for key in ("detector_path", "detector_threshold"):
        with pytest.raises(ConfigError, match=f"detection.{key}: unknown key"):
            load_config(None, [f"detection.{key}=x"])
