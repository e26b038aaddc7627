import pytest

from harl_aim.config import override
from harl_aim.errors import UsageError
from harl_aim.evaluate import RunConfig
from harl_aim.scenario import ScenarioConfig


def test_defaults_are_the_papers():
    cfg = ScenarioConfig()
    assert cfg.flow == 450.0 and cfg.hv_share == 0.8 and cfg.speed_limit == 15.0
    assert RunConfig().step_length == 0.1 and RunConfig().warmup == 300.0


@pytest.mark.parametrize(("kwargs", "message"), [
    ({"flow": -5.0}, "--flow must be in (0, 3600] veh/lane/h (got -5)"),
    ({"hv_share": 1.5}, "--hv-share must be in [0, 1] (got 1.5)"),
    ({"approach_length": 100.0}, "--approach-length must be in [160, 2000] m (got 100)"),
])
def test_out_of_range_names_flag_range_and_value(kwargs, message):
    with pytest.raises(UsageError) as exc:
        ScenarioConfig(**kwargs)
    assert str(exc.value) == message


def test_duration_zero_and_nan_are_refused():
    with pytest.raises(UsageError, match="--duration must be"):
        RunConfig(duration=0.0)
    with pytest.raises(UsageError, match="finite"):
        RunConfig(duration=float("nan"))


def test_unknown_key_is_an_error_not_a_silent_merge():
    with pytest.raises(UsageError, match="unknown setting"):
        override(ScenarioConfig(), flw=900.0)
    assert override(ScenarioConfig(), flow=900.0).flow == 900.0


def test_an_integer_bound_is_written_in_full():
    with pytest.raises(UsageError) as exc:
        RunConfig(seed=2 ** 31)
    assert str(exc.value) == "--seed must be in [0, 2147483648) (got 2147483648)"
