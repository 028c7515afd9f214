"""TorchRL transforms in front of a LearnedModelEnv (a CVAEWorldModel with untrained weights)."""

import pytest
import torch
from tests._helpers import make_tiny_cvae
from tensordict import TensorDict
from tensordict.nn import TensorDictModule
from torchrl.data import Bounded, Unbounded
from torchrl.envs import (
    Compose,
    DoubleToFloat,
    InitTracker,
    ObservationNorm,
    RewardSum,
    StepCounter,
    TransformedEnv,
)
from torchrl.envs.utils import ExplorationType, check_env_specs, set_exploration_type

from torchrl_cvae import CVAEWorldModel

OBS, ACT, B = 3, 2, 4
LOC, SCALE = torch.tensor([1.0, -2.0, 0.5]), torch.tensor([2.0, 0.5, 4.0])


def make_env(dtype=torch.float32, **kwargs):
    return CVAEWorldModel(
        make_tiny_cvae(OBS, ACT).to(dtype),
        observation_spec=Unbounded(shape=(OBS,), dtype=dtype),
        action_spec=Bounded(-1.0, 1.0, shape=(ACT,), dtype=dtype),
        reward_spec=Unbounded(shape=(1,), dtype=dtype),
        **kwargs,
    )


def start_states(*batch, dtype=torch.float32):
    return TensorDict(observation=torch.randn(*batch, OBS, dtype=dtype), batch_size=batch)


def action_of(obs):
    return torch.tanh(obs[..., :ACT])


def policy(in_key="observation", seen=None):
    """A deterministic policy; it records the observations it is given in ``seen``."""

    def act(obs):
        if seen is not None:
            seen.append(obs.detach().clone())
        return action_of(obs)

    return TensorDictModule(act, in_keys=[in_key], out_keys=["action"])


def model_step(env, obs, action):
    """s' predicted by the world model itself, outside the env."""
    td = TensorDict(observation=obs, action=action, batch_size=obs.shape[:-1])
    return env.cvae.step_module(td)["prediction", "observation"]


def standardise(obs):
    return (obs - LOC) / SCALE


def affine(obs):
    return obs * SCALE + LOC


def in_pool(obs, start):
    return (obs[:, None, :] == start["observation"][None]).all(-1).any(-1)


class TestStepCounter:
    def test_truncates_and_restarts_from_the_pool(self):
        env = TransformedEnv(make_env(), StepCounter(max_steps=3))
        start = start_states(8)
        ro = env.rollout(10, policy(), tensordict=start, break_when_any_done=False, set_state=True)
        assert ro.shape == (8, 10)
        truncated = ro["next", "truncated"].squeeze(-1)
        expected = torch.zeros(10, dtype=torch.bool)
        expected[[2, 5, 8]] = True  # steps 3, 6 and 9
        assert (truncated == expected).all()
        assert torch.equal(ro["next", "done"], ro["next", "truncated"])
        assert not ro["next", "terminated"].any()
        step_count = torch.tensor([0, 1, 2] * 3 + [0])
        assert (ro["step_count"].squeeze(-1) == step_count).all()
        # truncated branches restart from the caller's start states, the others continue
        after = ro["observation"][:, 1:]
        assert in_pool(after[:, expected[:-1]].reshape(-1, OBS), start).all()
        torch.testing.assert_close(
            after[:, ~expected[:-1]], ro["next", "observation"][:, :-1][:, ~expected[:-1]]
        )

    def test_stops_the_rollout_at_max_steps(self):
        env = TransformedEnv(make_env(), StepCounter(max_steps=3))
        ro = env.rollout(10, policy(), tensordict=start_states(8), set_state=True)
        assert ro.shape == (8, 3) and ro["next", "truncated"][:, -1].all()


class TestRewardSum:
    def test_episode_reward_is_the_cumulative_reward_of_the_episode(self):
        # batch-locked: see test_unbatched_env_with_a_batched_start
        env = TransformedEnv(
            make_env(batch_size=[B]), Compose(StepCounter(max_steps=3), RewardSum())
        )
        ro = env.rollout(
            7, policy(), tensordict=start_states(B), break_when_any_done=False, set_state=True
        )
        reward, done = ro["next", "reward"], ro["next", "done"]
        expected, total = [], torch.zeros(B, 1)
        for t in range(7):
            total = total + reward[:, t]
            expected.append(total)
            total = torch.where(done[:, t], 0.0, total)
        torch.testing.assert_close(ro["next", "episode_reward"], torch.stack(expected, 1))
        assert (ro["episode_reward"][:, [0, 3, 6]] == 0).all()


class TestObservationNorm:
    @pytest.mark.parametrize(
        "kwargs, in_key, normalise",
        [
            # normalise in place: in_keys_inv gives the world model back the raw observation
            (dict(in_keys_inv=["observation"], standard_normal=True), "observation", standardise),
            # normalise into a new key: the rollout's "observation" stays raw
            (dict(out_keys=["observation_norm"]), "observation_norm", affine),
        ],
        ids=["in_place_standard_normal", "out_key_affine"],
    )
    def test_policy_sees_normalised_model_gets_raw(self, kwargs, in_key, normalise):
        base = make_env()
        norm = ObservationNorm(loc=LOC, scale=SCALE, in_keys=["observation"], **kwargs)
        env = TransformedEnv(base, norm)
        start, seen = start_states(B), []
        with set_exploration_type(ExplorationType.DETERMINISTIC), torch.no_grad():
            ro = env.rollout(3, policy(in_key, seen), tensordict=start.clone(), set_state=True)
            # by hand: the world model steps raw states, the policy acts on normalised ones
            raw = [start["observation"]]
            for _ in range(3):
                raw.append(model_step(base, raw[-1], action_of(normalise(raw[-1]))))
        raw = torch.stack(raw, 1)
        torch.testing.assert_close(torch.stack(seen, 1), normalise(raw[:, :-1]))
        torch.testing.assert_close(ro[in_key], normalise(raw[:, :-1]))
        torch.testing.assert_close(ro["next", in_key], normalise(raw[:, 1:]))
        if in_key != "observation":
            torch.testing.assert_close(ro["observation"], raw[:, :-1])


class TestDoubleToFloat:
    def test_float32_policy_in_front_of_a_float64_world_model(self):
        base = make_env(dtype=torch.float64)
        env = TransformedEnv(base, DoubleToFloat())
        assert env.observation_spec["observation"].dtype == torch.float32
        assert env.action_spec.dtype == env.reward_spec.dtype == torch.float32
        start, seen = start_states(B, dtype=torch.float64), []  # the world model's own dtype
        with set_exploration_type(ExplorationType.DETERMINISTIC), torch.no_grad():
            ro = env.rollout(2, policy(seen=seen), tensordict=start.clone(), set_state=True)
            first = model_step(base, start["observation"], action_of(start["observation"]))
        assert all(obs.dtype == torch.float32 for obs in seen)
        for key in ["observation", "action", ("next", "observation"), ("next", "reward")]:
            assert ro[key].dtype == torch.float32, key
        # the float32 action was cast back to float64 for the model
        torch.testing.assert_close(ro["next", "observation"][:, 0], first.float())

    def test_is_a_no_op_in_front_of_a_float32_world_model(self):
        env = TransformedEnv(make_env(), DoubleToFloat())
        start = start_states(B)
        ro = env.rollout(2, policy(), tensordict=start.clone(), set_state=True)
        assert ro["next", "observation"].dtype == torch.float32
        torch.testing.assert_close(ro["observation"][:, 0], start["observation"])


@pytest.mark.xfail(
    raises=RuntimeError,
    reason="TorchRL 0.14: RewardSum._reset and InitTracker._reset make their missing entries "
    "(first reset, and every partial reset) with the env's batch_size, [] here, not the "
    "tensordict's: behind them the world model needs batch_size=[B] until this passes.",
)
@pytest.mark.parametrize("transform", [RewardSum, InitTracker])
def test_unbatched_env_with_a_batched_start(transform):
    env = TransformedEnv(make_env(), Compose(StepCounter(max_steps=2), transform()))
    env.rollout(3, policy(), tensordict=start_states(B), break_when_any_done=False, set_state=True)


@pytest.mark.parametrize("index", [(Ellipsis, -1), (slice(None), 0)], ids=["last", "first"])
@pytest.mark.parametrize("batch_locked", [False, True])
def test_start_states_sliced_from_a_transformed_rollout(index, batch_locked):
    if batch_locked:
        env = TransformedEnv(
            make_env(batch_size=[B]), Compose(InitTracker(), StepCounter(max_steps=5), RewardSum())
        )
    else:
        env = TransformedEnv(make_env(), StepCounter(max_steps=5))
    first = env.rollout(3, policy(), tensordict=start_states(B), set_state=True)
    sliced = first[index]  # holds that step's step_count (and is_init, episode_reward) too
    second = env.rollout(2, policy(), tensordict=sliced, set_state=True)
    assert second.shape == (B, 2)
    torch.testing.assert_close(second["observation"][:, 0], sliced["observation"])
    # a reset restarts the transforms' state as well
    assert (second["step_count"][:, 0] == 0).all()
    if batch_locked:
        assert second["is_init"][:, 0].all() and (second["episode_reward"][:, 0] == 0).all()


def test_start_states_with_a_named_time_dim():
    env = make_env()
    # dims named [None, "time"]
    first = env.rollout(3, policy(), tensordict=start_states(B), set_state=True)
    second = env.rollout(2, policy(), tensordict=first.select("observation"), set_state=True)
    assert second.shape == (B, 3, 2)


TRANSFORMS = {
    "StepCounter": lambda: StepCounter(max_steps=2),
    "RewardSum": lambda: RewardSum(),
    "ObservationNorm-in-place": lambda: ObservationNorm(
        loc=LOC, scale=SCALE, in_keys=["observation"], in_keys_inv=["observation"]
    ),
    "ObservationNorm-out-key": lambda: ObservationNorm(
        loc=LOC, scale=SCALE, in_keys=["observation"], out_keys=["obs_norm"], standard_normal=True
    ),
    "DoubleToFloat": lambda: DoubleToFloat(),
    "InitTracker": lambda: InitTracker(),
    "Compose": lambda: Compose(InitTracker(), StepCounter(max_steps=2), RewardSum()),
}


# These need a batch-locked env: see test_unbatched_env_with_a_batched_start.
SIZED_BY_THE_ENV_BATCH = {"RewardSum", "InitTracker", "Compose"}


@pytest.mark.parametrize(
    "name, batch_locked",
    [(name, True) for name in TRANSFORMS]
    + [(name, False) for name in TRANSFORMS if name not in SIZED_BY_THE_ENV_BATCH],
)
@pytest.mark.parametrize("dtype", [torch.float32, torch.float64], ids=["float32", "float64"])
def test_check_env_specs(name, batch_locked, dtype):
    env = TransformedEnv(
        make_env(dtype=dtype, batch_size=[B] if batch_locked else None), TRANSFORMS[name]()
    )
    start = start_states(B, dtype=dtype)
    # "both" also runs the rollout on through StepCounter's truncations and partial resets
    check_env_specs(env, tensordict=env.reset(start, set_state=True), break_when_any_done="both")
