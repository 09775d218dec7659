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


def test_filling_extends_span_and_reward_is_minus_error():
    env = SpanTrackingEnv(episode_steps=20, control_dt_s=0.005)
    ts = env.reset()
    span0 = ts.observation["span_m"][0]
    for _ in range(20):
        ts = env.step(np.array([0.0]))
    assert ts.observation["span_m"][0] > span0 + 0.02     # valve open to supply: the cell extends
    assert ts.last()
    assert ts.reward == -abs(ts.observation["span_m"][0] - env.target_span_m)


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
