"""NonFiniteGuard: a step with a NaN or inf observation or reward ends the episode."""

import torch
from tensordict import TensorDictBase
from torchrl.envs import DoubleToFloat, GymEnv, StepCounter, TransformedEnv
from torchrl.envs.transforms import Transform

from torchrl_cvae.envs import NonFiniteGuard


class CorruptAt(Transform):
    """Writes NaN into ``key`` of the steps whose (1-based) step count is in ``steps``."""

    def __init__(self, key, steps):
        super().__init__(in_keys=[], out_keys=[])
        self.key, self.steps, self.count = key, set(steps), 0

    def _step(self, tensordict: TensorDictBase, next_tensordict: TensorDictBase):
        self.count += 1
        if self.count in self.steps:
            value = next_tensordict.get(self.key)
            next_tensordict.set(self.key, torch.full_like(value, float("nan")))
        return next_tensordict


def ZERO(td):  # the pendulum stays up for these few steps
    return td.set("action", torch.zeros(*td.batch_size, 1))


def make_env(key, steps):
    env = TransformedEnv(GymEnv("InvertedPendulum-v5"), DoubleToFloat())
    env.append_transform(CorruptAt(key, steps))
    env.append_transform(NonFiniteGuard())
    env.append_transform(StepCounter())
    env.set_seed(0)
    return env


def test_bad_observation_truncates_and_the_next_step_starts_a_new_episode():
    env = make_env("observation", steps=[3])
    rollout = env.rollout(6, ZERO, break_when_any_done=False)
    truncated = rollout["next", "truncated"].squeeze(-1).tolist()
    assert truncated == [False, False, True, False, False, False]
    assert not rollout["next", "terminated"].any()
    # the bad observation is returned (for the caller to drop) but never fed back
    assert torch.isnan(rollout["next", "observation"][2]).all()
    assert torch.isfinite(rollout["observation"]).all()
    assert rollout["step_count"].squeeze(-1).tolist() == [0, 1, 2, 0, 1, 2]


def test_bad_reward_truncates_too():
    env = make_env("reward", steps=[2])
    rollout = env.rollout(4, ZERO, break_when_any_done=False)
    assert rollout["next", "done"].squeeze(-1).tolist() == [False, True, False, False]


def test_a_finite_episode_is_untouched():
    guarded = make_env("reward", steps=[])
    plain = TransformedEnv(GymEnv("InvertedPendulum-v5"), DoubleToFloat())
    plain.append_transform(StepCounter())
    plain.set_seed(0)
    actions = torch.linspace(-1, 1, 20).unsqueeze(-1)

    def policy_for(env):
        it = iter(actions)
        return lambda td: td.set("action", next(it))

    a = guarded.rollout(20, policy_for(guarded), break_when_any_done=False)
    b = plain.rollout(20, policy_for(plain), break_when_any_done=False)
    torch.testing.assert_close(a["next", "observation"], b["next", "observation"])
    torch.testing.assert_close(a["next", "done"], b["next", "done"])
