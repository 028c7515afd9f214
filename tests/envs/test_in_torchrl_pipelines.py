"""Both world models in TorchRL pipelines other than ours: collectors, planners, seeding,
set_state, and a spec copy from the real env with a transform in front."""

import warnings

import pytest
import torch
from tensordict import TensorDict
from tensordict.nn import TensorDictModule
from torchrl.collectors import Collector
from torchrl.data import Bounded, LazyTensorStorage, TensorDictReplayBuffer, Unbounded
from torchrl.envs import DoubleToFloat, GymEnv, StepCounter, TransformedEnv
from torchrl.modules import CEMPlanner, MPPIPlanner, ValueOperator
from torchrl.objectives.value import TDLambdaEstimator

from tests._helpers import make_tiny_cvae
from torchrl_cvae import CVAEWorldModel, EnsembleWorldModel
from torchrl_cvae.modules import GaussianEnsemble

OBS, ACT = 3, 2


def terminates_far(obs, action, next_obs):
    return next_obs[..., :1].abs() > 1.0  # most imagined branches end within a few steps


def make_world_model(kind, **kwargs):
    model = (
        make_tiny_cvae(OBS, ACT)
        if kind == "cvae"
        else GaussianEnsemble(
            OBS, ACT, num_members=3, num_elites=2, num_cells=(8,), weight_decays=(0.0, 0.0)
        )
    )
    env_class = CVAEWorldModel if kind == "cvae" else EnsembleWorldModel
    return env_class(
        model,
        observation_spec=Unbounded(shape=(OBS,)),
        action_spec=Bounded(-1.0, 1.0, shape=(ACT,)),
        termination_fn=terminates_far,
        **kwargs,
    )


def policy():
    return TensorDictModule(
        lambda o: torch.tanh(o[..., :ACT]), in_keys=["observation"], out_keys=["action"]
    )


def real_buffer(n=64):
    rb = TensorDictReplayBuffer(storage=LazyTensorStorage(n))
    rb.extend(TensorDict(observation=torch.randn(n, OBS) * 0.3, batch_size=[n]))
    return rb


KINDS = pytest.mark.parametrize("kind", ["cvae", "ensemble"])


@KINDS
@pytest.mark.parametrize("as_factory", [False, True])
def test_a_collector_drives_a_world_model_with_a_start_state_source(kind, as_factory):
    env = make_world_model(kind, start_states=real_buffer())
    collector = Collector(
        create_env_fn=(lambda: env) if as_factory else env,
        policy=policy(),
        frames_per_batch=20,
        total_frames=60,
        auto_register_policy_transforms=False,
    )
    batches = list(collector)
    collector.shutdown()
    assert [b.shape for b in batches] == [torch.Size([20])] * 3
    for batch in batches:
        assert {"observation", "action", "done", "terminated"} <= set(batch.keys())
        assert batch["next", "observation"].shape == (20, OBS)
        assert batch["next", "reward"].shape == (20, 1)
    # branches end and restart from the source: every step is a valid model transition
    assert any(bool(b["next", "done"].any()) for b in batches)


@KINDS
def test_a_world_model_without_a_source_says_how_to_give_one(kind):
    env = make_world_model(kind)
    with pytest.raises(ValueError, match=r"start_states=replay_buffer\) or env.set_start_states"):
        env.reset()


@KINDS
def test_explicit_states_win_over_the_source(kind):
    env = make_world_model(kind, start_states=torch.full((5, OBS), 7.0))
    start = TensorDict(observation=torch.zeros(4, OBS), batch_size=[4])
    assert (env.reset(start, set_state=True)["observation"] == 0).all()
    assert (env.reset(start, set_state=False)["observation"] == 7).all()  # drawn, as asked
    assert (env.reset()["observation"] == 7).all()
    assert (env.sample_start_states(6)["observation"] == 7).all()


@KINDS
@pytest.mark.parametrize("planner", ["cem", "mppi"])
def test_planners_return_in_spec_actions_when_branches_terminate(kind, planner):
    # a model the user never reset: every restart comes from its source
    env = make_world_model(kind, start_states=real_buffer())
    common = dict(planning_horizon=6, optim_steps=2, num_candidates=16, top_k=4)
    if planner == "cem":
        module = CEMPlanner(env, **common)
    else:
        value = ValueOperator(torch.nn.Linear(OBS, 1), in_keys=["observation"])
        module = MPPIPlanner(
            env,
            TDLambdaEstimator(gamma=0.99, lmbda=0.95, value_network=value),
            temperature=1.0,
            **common,
        )
    state = TensorDict(observation=torch.full((OBS,), 0.9), batch_size=[])
    with torch.no_grad():
        action = module(state.clone())["action"]
    assert action.shape == (ACT,) and env.action_spec.is_in(action)


def rollout_after_seed(env, seed):
    env.set_seed(seed)
    with torch.no_grad():
        return env.rollout(8, policy(), break_when_any_done=False)


@KINDS
def test_set_seed_makes_rollouts_identical_whatever_the_global_rng(kind):
    env = make_world_model(kind, start_states=real_buffer())
    first = rollout_after_seed(env, 0)
    torch.manual_seed(1234)  # another global stream changes nothing
    assert (rollout_after_seed(env, 0) == first).all()
    assert not (rollout_after_seed(env, 1) == first).all()
    # without set_seed, torch.manual_seed still makes runs reproducible
    env.set_seed(None)
    torch.manual_seed(5)
    a = env.rollout(8, policy(), break_when_any_done=False)
    torch.manual_seed(5)
    assert (env.rollout(8, policy(), break_when_any_done=False) == a).all()


@KINDS
def test_set_state_true_starts_from_the_given_states_without_a_warning(kind):
    env = make_world_model(kind)
    start = TensorDict(observation=torch.zeros(5, OBS), batch_size=[5])
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # TorchRL's set_state FutureWarning among them
        reset = env.reset(start, set_state=True)
        rollout = env.rollout(3, policy(), tensordict=start, set_state=True)
    assert (reset["observation"] == 0).all() and (rollout["observation"][:, 0] == 0).all()
    with pytest.raises(ValueError, match=r"set_state=True\) needs td\['observation'\]"):
        env.reset(TensorDict(batch_size=[5]), set_state=True)


@KINDS
def test_specs_from_the_real_env_keep_the_start_state_spec(kind):
    real = TransformedEnv(GymEnv("Reacher-v5"), DoubleToFloat())
    model = (
        make_tiny_cvae(10, 2)
        if kind == "cvae"
        else GaussianEnsemble(
            10, 2, num_members=3, num_elites=2, num_cells=(8,), weight_decays=(0.0, 0.0)
        )
    )
    env_class = CVAEWorldModel if kind == "cvae" else EnsembleWorldModel
    env = env_class(
        model, observation_spec=Unbounded(shape=(10,)), action_spec=real.action_spec_unbatched
    )
    env.set_specs_from_env(real)
    assert list(env.state_spec.keys()) == ["observation"]
    wrapped = TransformedEnv(env, StepCounter(max_steps=4))
    start = TensorDict(observation=torch.full((3, 10), 0.5), batch_size=[3])
    out = wrapped.reset(start, set_state=True)
    assert (out["observation"] == 0.5).all() and (out["step_count"] == 0).all()
    real.close()


def _cvae_world_model():  # module-level: worker processes build their own copy
    return make_world_model("cvae", start_states=torch.randn(50, OBS) * 0.3)


def _ensemble_world_model():
    return make_world_model("ensemble", start_states=torch.randn(50, OBS) * 0.3)


@pytest.mark.slow  # starts worker processes
@pytest.mark.parametrize("make", [_cvae_world_model, _ensemble_world_model])
@pytest.mark.parametrize("sync", [True, False])
def test_multi_process_collectors_drive_world_models(make, sync):
    from torchrl.collectors import MultiAsyncCollector, MultiSyncCollector

    cls = MultiSyncCollector if sync else MultiAsyncCollector
    actor = TensorDictModule(
        torch.nn.Linear(OBS, ACT), in_keys=["observation"], out_keys=["action"]
    )
    collector = cls(
        [make, make],
        actor,
        frames_per_batch=20,
        total_frames=40,
        auto_register_policy_transforms=False,
    )
    batches = list(collector)
    collector.shutdown()
    assert len(batches) == 2 and all(b.numel() == 20 for b in batches)
    assert all(b["next", "observation"].shape[-1] == OBS for b in batches)
