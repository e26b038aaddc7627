"""Shared fixtures: the default generated intersection, built once per test session.

Building it runs netconvert, so a test that uses `default_scenario` is marked `sumo`."""

from __future__ import annotations

from pathlib import Path

import pytest

from harl_aim.scenario import Scenario, ScenarioConfig, build_scenario


@pytest.fixture(scope="session")
def default_scenario(tmp_path_factory: pytest.TempPathFactory) -> Scenario:
    folder: Path = tmp_path_factory.mktemp("default_scenario")
    return build_scenario(ScenarioConfig(), folder, end_time=60.0, seed=1)
