import pytest
import torch
from tests._helpers import make_tiny_cvae
from tensordict import TensorDict
from torchrl.data import Bounded, LazyTensorStorage, TensorDictReplayBuffer, Unbounded
from torchrl.envs.utils import ExplorationType, check_env_specs, set_exploration_type

from torchrl_cvae import CVAEWorldModel, EnsembleWorldModel
from torchrl_cvae.modules import GaussianEnsemble, make_sac_actor

OBS, ACT, E = 3, 2, 5
SPECS = dict(observation_spec=Unbounded(shape=(OBS,)), action_spec=Bounded(-1.0, 1.0, shape=(ACT,)))


def make_ensemble(**kwargs):
    config = dict(num_members=E, num_elites=3, num_cells=(16,), weight_decays=(1e-4, 1e-4))
    config.update(kwargs)
    return GaussianEnsemble(OBS, ACT, **config)


def make_env(termination_fn=None, ensemble=None, **kwargs):
    return EnsembleWorldModel(
        make_ensemble() if ensemble is None else ensemble,
        termination_fn=termination_fn,
        **SPECS,
        **kwargs,
    )


def make_world_model(kind, termination_fn=None):
    if kind == "cvae":
        return CVAEWorldModel(make_tiny_cvae(OBS, ACT), termination_fn=termination_fn, **SPECS)
    return make_env(termination_fn)


def start_states(*batch):
    return TensorDict(observation=torch.randn(*batch, OBS), batch_size=batch)


def label_members(ens):
    """Member e predicts Δs = r = e (fresh normalisers: standardised = real units)."""
    with torch.no_grad():
        ens.weights[-1].zero_()
        ens.biases[-1].zero_()
        ens.biases[-1][:, 0, : ens.target_dim] = torch.arange(ens.num_members)[:, None].float()
        ens.biases[-1][:, 0, ens.target_dim :] = -1e3


def imagine(env, policy, start, horizon):
    """MBPO's branched rollout as a script would write it: model-agnostic."""
    with torch.no_grad():
        rollout = env.rollout(
            horizon, policy=policy, tensordict=start, break_when_any_done=False, set_state=True
        )
    buffer = TensorDictReplayBuffer(storage=LazyTensorStorage(10_000))
    buffer.extend(rollout.reshape(-1))
    return rollout, buffer


@pytest.mark.parametrize("kind", ["cvae", "ensemble"])
def test_the_same_rollout_code_runs_on_both_world_models(kind):
    def terminate_high(obs, action, next_obs):
        return next_obs[..., :1] > 0.5

    env = make_world_model(kind, terminate_high)
    check_env_specs(env, tensordict=env.reset(start_states(8), set_state=True))
    policy = make_sac_actor(OBS, env.action_spec_unbatched, num_cells=(16,))
    rollout, buffer = imagine(env, policy, start_states(64), 4)
    assert rollout.shape == (64, 4) and len(buffer) == 256
    assert rollout["next", "observation"].shape == (64, 4, OBS)
    assert rollout["next", "reward"].shape == (64, 4, 1)
    done = rollout["next", "done"].squeeze(-1)
    torch.testing.assert_close(done, rollout["next", "observation"][..., 0] > 0.5)
    cont = ~done[:, :-1]
    torch.testing.assert_close(
        rollout["observation"][:, 1:][cont], rollout["next", "observation"][:, :-1][cont]
    )
    assert buffer.sample(8)["next", "observation"].shape == (8, OBS)


class TestEnsembleWorldModel:
    def test_check_env_specs(self):
        env = make_env()
        check_env_specs(env, tensordict=env.reset(start_states(8), set_state=True))
        env = make_env(batch_size=[4])
        check_env_specs(env, tensordict=env.reset(start_states(4), set_state=True))

    @pytest.mark.parametrize("batch", [(), (5,), (2, 3)])
    def test_rollout_shapes(self, batch):
        env = make_env()
        ro = env.rollout(4, tensordict=start_states(*batch), set_state=True)
        assert ro.shape == (*batch, 4)
        assert ro["next", "observation"].shape == (*batch, 4, OBS)
        for key in ["done", "terminated", "truncated"]:
            assert ro["next", key].shape == (*batch, 4, 1) and ro["next", key].dtype == torch.bool
        torch.testing.assert_close(
            ro["next", "observation"][..., :-1, :], ro["observation"][..., 1:, :]
        )

    def test_step_forwards_step_module(self):
        env = make_env()
        td = start_states(6)
        td["action"] = torch.rand(6, ACT) * 2 - 1
        with set_exploration_type(ExplorationType.DETERMINISTIC):
            reset = env.reset(td.clone(), set_state=True).set("action", td["action"])
            torch.manual_seed(4)
            out = env.step(reset)
            torch.manual_seed(4)
            pred = env.ensemble.step_module(td.clone())
        torch.testing.assert_close(out["next", "observation"], pred["prediction", "observation"])
        torch.testing.assert_close(out["next", "reward"], pred["prediction", "reward"])

    @pytest.mark.parametrize("mode", ["sampled", "all"])
    def test_rollouts_use_elites_only(self, mode):
        ens = make_ensemble(rollout_mode=mode)
        label_members(ens)
        ens.set_elites([1, 3, 4])
        env = make_env(ensemble=ens)
        with set_exploration_type(ExplorationType.DETERMINISTIC):
            ro = env.rollout(5, tensordict=start_states(200), set_state=True)
        delta = (ro["next", "observation"] - ro["observation"])[..., 0]
        drawn = delta.round()
        torch.testing.assert_close(delta, drawn)
        assert set(drawn.unique().tolist()) == {1.0, 3.0, 4.0}
        torch.testing.assert_close(ro["next", "reward"][..., 0], drawn)

    def test_sampled_and_all_members_rollouts_agree_under_one_seed(self):
        env = make_env()
        start = start_states(300)
        rollouts = []
        for mode in ("sampled", "all"):
            env.ensemble.rollout_mode = mode
            torch.manual_seed(9)
            rollouts.append(env.rollout(3, tensordict=start.clone(), set_state=True))
        torch.testing.assert_close(
            rollouts[0]["next", "observation"],
            rollouts[1]["next", "observation"],
            rtol=0,
            atol=1e-5,
        )

    def test_same_seed_same_rollout(self):
        env = make_env()
        policy = make_sac_actor(OBS, env.action_spec_unbatched, num_cells=(16,))
        start = start_states(8)
        torch.manual_seed(7)
        a = env.rollout(5, policy=policy, tensordict=start.clone(), set_state=True)
        torch.manual_seed(7)
        b = env.rollout(5, policy=policy, tensordict=start.clone(), set_state=True)
        assert (a == b).all()
        c = env.rollout(5, policy=policy, tensordict=start.clone(), set_state=True)
        assert not torch.equal(a["next", "observation"], c["next", "observation"])

    def test_shares_the_ensemble(self):
        ens = make_ensemble()
        env = make_env(ensemble=ens)
        assert env.ensemble is ens and env.world_model is ens
        label_members(ens)
        ens.set_elites([2, 3, 4])
        with set_exploration_type(ExplorationType.DETERMINISTIC):
            ro = env.rollout(1, tensordict=start_states(50), set_state=True)
        assert ((ro["next", "observation"] - ro["observation"])[..., 0].round() >= 2).all()

    def test_from_env(self):
        from torchrl.envs import DoubleToFloat, GymEnv, TransformedEnv

        real = TransformedEnv(GymEnv("InvertedPendulum-v5"), DoubleToFloat())
        env = EnsembleWorldModel.from_env(
            real, num_members=3, num_elites=2, num_cells=(8,), weight_decays=(1e-4, 1e-4)
        )
        ens = env.ensemble
        assert (ens.observation_dim, ens.action_dim, ens.num_members) == (4, 1, 3)
        torch.testing.assert_close(env.action_spec.space.high, real.action_spec.space.high)
        start = real.reset().select("observation").expand(3).clone()
        assert env.rollout(2, tensordict=start, set_state=True).shape == (3, 2)
        default = EnsembleWorldModel.from_env(real)
        assert (default.ensemble.num_members, default.ensemble.num_elites) == (7, 5)


class TestEnsembleWorldModelErrors:
    def test_reset_without_start_states(self):
        with pytest.raises(ValueError, match="has no start states: give the env a source"):
            make_env().reset()

    def test_wrong_observation_size(self):
        td = TensorDict(observation=torch.randn(4, OBS + 1), batch_size=[4])
        with pytest.raises(
            ValueError, match=r"'observation' must have shape \[\*batch, 3\], got \[4, 4\]"
        ):
            make_env().reset(td, set_state=True)

    def test_missing_action(self):
        env = make_env()
        with pytest.raises(KeyError, match="missing key 'action'"):
            env.step(env.reset(start_states(4), set_state=True))

    def test_not_an_ensemble(self):
        with pytest.raises(TypeError, match="expects a GaussianEnsemble, got CVAE"):
            EnsembleWorldModel(make_tiny_cvae(OBS, ACT), **SPECS)

    def test_spec_mismatch(self):
        with pytest.raises(ValueError, match="do not match the GaussianEnsemble"):
            EnsembleWorldModel(
                make_ensemble(),
                observation_spec=Unbounded(shape=(OBS + 1,)),
                action_spec=Unbounded(shape=(ACT,)),
            )
