"""Every shipped config file, and the config example in README.md, loads and validates."""

from __future__ import annotations

import re
from pathlib import Path

import pytest
import yaml

from occfuse.config import load_yaml, parse_section
from occfuse.pipeline.config import load_pipeline
from occfuse.sim.world import CameraSpec, load_world
from occfuse.stages.build_config import BuildConfig

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.parametrize(
    "path", sorted((ROOT / "configs" / "worlds").rglob("*.yaml")), ids=lambda p: p.name
)
def test_world_files_load(path: Path) -> None:
    world = load_world(path)
    assert world.walls or world.obstacles


def test_camera_file_matches_the_office_world() -> None:
    camera = parse_section(CameraSpec, load_yaml(ROOT / "configs" / "cameras" / "office.yaml"))
    assert camera == load_world(ROOT / "configs" / "worlds" / "office.yaml").sensors.camera


def test_main_pipeline_loads() -> None:
    pipe, _ = load_pipeline(ROOT / "configs" / "paper-table1.yaml")
    assert pipe.matrix.situations == ("normal", "doorway", "low_obstacles")
    assert len(pipe.matrix.methods) >= 13


def test_readme_build_config_example_is_valid() -> None:
    text = (ROOT / "README.md").read_text()
    block = re.search(r"A build-grid config file.*?```yaml\n(.*?)```", text, re.S)
    assert block is not None
    config = parse_section(BuildConfig, yaml.safe_load(block.group(1)))
    assert config.grid.resolution == 0.1 and config.laser.topic == "/base_scan"
