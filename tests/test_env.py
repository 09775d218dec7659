"""dm_env spec checks on the span-tracking environment, with a short episode."""

import numpy as np
import pytest
from absl.testing import absltest
from dm_env import test_utils

from pammorph_mj.sim.env import SpanTrackingEnv


class SpanTrackingEnvTest(test_utils.EnvironmentTestMixin, absltest.TestCase):

    def make_object_under_test(self):
        return SpanTrackingEnv(episode_steps=5, control_dt_s=0.005)

    def make_action_sequence(self):
        for v in (0.0, 10.0, 4.8, 2.0) * 4:
            yield np.array([v])


@pytest.mark.parametrize("skin,kpa", [("fd", 9.58), ("reduced", 0.0), ("fe", 9.58)])
def test_filling_extends_span_and_reward_is_minus_error(skin, kpa):
    env = SpanTrackingEnv(episode_steps=20, control_dt_s=0.005, skin=skin, skin_pressure_kpa=kpa)
    assert env._sim.skin == skin
    ts = env.reset()
    span0 = ts.observation["span_m"][0]
    for _ in range(20):
        ts = env.step(np.array([0.0]))
    assert ts.observation["span_m"][0] > span0 + 0.02     # valve open to supply: the cell extends
    assert ts.last()
    assert ts.reward == -abs(ts.observation["span_m"][0] - env.target_span_m)
    assert all(w == 0 for w in env._sim.warnings().values())


def test_default_env_runs_the_loaded_converged_skin():
    env = SpanTrackingEnv(episode_steps=2, skin_pressure_kpa=9.58)
    assert env._sim.skin == "fe" and env._sim.skin_rom is not None
    env.reset()
    env.step(np.array([0.0]))
    assert env._sim.skin_deflections()["rib_deflection_m"] > 0      # the load sags the skin
    with pytest.raises(Exception, match="skin='reduced' carries no pressure"):
        SpanTrackingEnv(skin="reduced", skin_pressure_kpa=1.0)


@pytest.mark.parametrize("v", [-0.1, 10.5, float("nan")])
def test_action_outside_spec_raises_not_clipped(v):
    from pammorph_mj.core.errors import ParameterError
    env = SpanTrackingEnv(episode_steps=3, control_dt_s=0.005)
    env.reset()
    with pytest.raises(ParameterError, match=r"action=.*outside \[0, 10\] V"):
        env.step(np.array([v]))
    env.step(np.array([10.0]))   # the bounds themselves are accepted


if __name__ == "__main__":
    absltest.main()
