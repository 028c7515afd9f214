import pytest
import torch
from tests._helpers import make_tiny_cvae
from tensordict import TensorDict
from tensordict.nn import NormalParamExtractor, TensorDictModule
from torch import nn
from torchrl.data import Bounded, LazyTensorStorage, TensorDictReplayBuffer, Unbounded
from torchrl.envs.utils import ExplorationType, check_env_specs, set_exploration_type
from torchrl.modules import MLP, ProbabilisticActor, TanhNormal

from torchrl_cvae import CVAEWorldModel

OBS, ACT = 3, 2


def make_env(termination_fn=None, cvae=None, **kwargs):
    return CVAEWorldModel(
        make_tiny_cvae(OBS, ACT) if cvae is None else cvae,
        observation_spec=Unbounded(shape=(OBS,)),
        action_spec=Bounded(-1.0, 1.0, shape=(ACT,)),
        termination_fn=termination_fn,
        **kwargs,
    )


def make_actor():
    net = nn.Sequential(
        MLP(in_features=OBS, out_features=2 * ACT, num_cells=[16]), NormalParamExtractor()
    )
    return ProbabilisticActor(
        TensorDictModule(net, in_keys=["observation"], out_keys=["loc", "scale"]),
        in_keys=["loc", "scale"],
        distribution_class=TanhNormal,
        distribution_kwargs={"low": -torch.ones(ACT), "high": torch.ones(ACT)},
        spec=Bounded(-1.0, 1.0, shape=(ACT,)),
    )


def start_states(*batch):
    return TensorDict(observation=torch.randn(*batch, OBS), batch_size=batch)


class TestCVAEWorldModel:
    def test_check_env_specs(self):
        env = make_env()
        check_env_specs(env, tensordict=env.reset(start_states(8), set_state=True))

    def test_check_env_specs_batch_locked(self):
        env = make_env(batch_size=[4])
        check_env_specs(env, tensordict=env.reset(start_states(4), set_state=True))

    @pytest.mark.parametrize("batch", [(), (5,), (2, 3)])
    def test_rollout_shapes_with_a_torchrl_policy(self, batch):
        env = make_env()
        ro = env.rollout(4, policy=make_actor(), tensordict=start_states(*batch), set_state=True)
        assert ro.shape == (*batch, 4)
        assert ro["next", "observation"].shape == (*batch, 4, OBS)
        assert ro["next", "reward"].shape == (*batch, 4, 1)
        for key in ["done", "terminated", "truncated"]:
            assert ro["next", key].shape == (*batch, 4, 1) and ro["next", key].dtype == torch.bool
        # s_{t+1} of step t is the observation of step t + 1
        torch.testing.assert_close(
            ro["next", "observation"][..., :-1, :], ro["observation"][..., 1:, :]
        )

    def test_step_forwards_step_module(self):
        env = make_env()
        td = start_states(6)
        td["action"] = torch.rand(6, ACT) * 2 - 1
        with set_exploration_type(ExplorationType.DETERMINISTIC):
            out = env.step(env.reset(td.clone(), set_state=True).set("action", td["action"]))
            pred = env.cvae.step_module(td.clone())
        torch.testing.assert_close(out["next", "observation"], pred["prediction", "observation"])
        torch.testing.assert_close(out["next", "reward"], pred["prediction", "reward"])

    def test_random_and_deterministic_modes(self):
        env, actor = make_env(), make_actor()
        start = start_states(8)
        with set_exploration_type(ExplorationType.DETERMINISTIC):
            a = env.rollout(3, policy=actor, tensordict=start.clone(), set_state=True)
            b = env.rollout(3, policy=actor, tensordict=start.clone(), set_state=True)
        c = env.rollout(3, policy=actor, tensordict=start.clone(), set_state=True)
        assert torch.equal(a["next", "observation"], b["next", "observation"])
        assert not torch.allclose(a["next", "observation"], c["next", "observation"])

    def test_same_seed_same_rollout(self):
        env, actor = make_env(), make_actor()
        start = start_states(8)
        torch.manual_seed(7)
        a = env.rollout(5, policy=actor, tensordict=start.clone(), set_state=True)
        torch.manual_seed(7)
        b = env.rollout(5, policy=actor, tensordict=start.clone(), set_state=True)
        assert (a == b).all()

    def test_termination_and_partial_resets(self):
        def terminate_high(obs, action, next_obs):
            return next_obs[..., :1] > 0.5

        env = make_env(termination_fn=terminate_high)
        start = start_states(64)
        ro = env.rollout(
            6, policy=make_actor(), tensordict=start, break_when_any_done=False, set_state=True
        )
        assert ro.shape == (64, 6)
        done = ro["next", "done"].squeeze(-1)
        torch.testing.assert_close(done, ro["next", "observation"][..., 0] > 0.5)
        assert done.any() and not done.all()
        assert torch.equal(ro["next", "terminated"], ro["next", "done"])
        assert not ro["next", "truncated"].any()
        cont = ~done[:, :-1]
        # branches that did not terminate continue from their own next state ...
        torch.testing.assert_close(
            ro["observation"][:, 1:][cont], ro["next", "observation"][:, :-1][cont]
        )
        # ... the others restart from one of the caller's start states
        restarted = ro["observation"][:, 1:][~cont]
        assert restarted.shape[0] > 0
        matches = (restarted[:, None, :] == start["observation"][None]).all(-1).any(-1)
        assert matches.all()

    def test_start_states_sliced_from_a_rollout(self):
        env = make_env()
        # dims named [None, "time"]
        first = env.rollout(3, tensordict=start_states(4), set_state=True)
        second = env.rollout(2, tensordict=first.select("observation").reshape(-1), set_state=True)
        assert second.shape == (12, 2)

    def test_rollout_extends_a_replay_buffer(self):
        ro = make_env().rollout(3, policy=make_actor(), tensordict=start_states(5), set_state=True)
        rb = TensorDictReplayBuffer(storage=LazyTensorStorage(100))
        rb.extend(ro.reshape(-1))
        assert len(rb) == 15
        assert rb.sample(4)["next", "observation"].shape == (4, OBS)

    def test_shares_the_cvae_parameters(self):
        cvae = make_tiny_cvae(OBS, ACT)
        env = make_env(cvae=cvae)
        assert env.cvae is cvae  # not a copy: training the CVAE changes the env's predictions
        td = start_states(6)
        td["action"] = torch.zeros(6, ACT)
        with set_exploration_type(ExplorationType.DETERMINISTIC):
            before = env.step(env.reset(td.clone(), set_state=True).set("action", td["action"]))
            with torch.no_grad():
                for param in cvae.parameters():
                    param.add_(0.1)
            after = env.step(env.reset(td.clone(), set_state=True).set("action", td["action"]))
        assert not torch.equal(before["next", "observation"], after["next", "observation"])

    def test_device_argument(self):
        assert make_env(device="cpu").device == torch.device("cpu")

    @pytest.mark.skipif(not torch.cuda.is_available(), reason="needs CUDA")
    def test_device_cuda(self):
        env = make_env(device="cuda")
        assert all(p.is_cuda for p in env.cvae.parameters())
        ro = env.rollout(2, tensordict=start_states(4).to("cuda"), set_state=True)
        assert ro["next", "observation"].is_cuda

    def test_from_env(self):
        from torchrl.envs import DoubleToFloat, GymEnv, TransformedEnv

        real = TransformedEnv(GymEnv("InvertedPendulum-v5"), DoubleToFloat())
        env = CVAEWorldModel.from_env(
            real, latent_dim=3, encoder_cells=(8,), prior_cells=(8,), decoder_cells=(8,)
        )
        assert (
            env.cvae.observation_dim == 4 and env.cvae.action_dim == 1 and env.cvae.latent_dim == 3
        )
        torch.testing.assert_close(env.action_spec.space.high, real.action_spec.space.high)
        start = real.reset().select("observation").expand(3).clone()
        assert env.rollout(2, tensordict=start, set_state=True).shape == (3, 2)


class TestCVAEWorldModelErrors:
    def test_reset_without_start_states(self):
        with pytest.raises(ValueError, match="has no start states: give the env a source"):
            make_env().reset()

    def test_wrong_observation_size(self):
        td = TensorDict(observation=torch.randn(4, OBS + 1), batch_size=[4])
        with pytest.raises(
            ValueError, match=r"'observation' must have shape \[\*batch, 3\], got \[4, 4\]"
        ):
            make_env().reset(td, set_state=True)

    def test_wrong_observation_dtype(self):
        td = TensorDict(observation=torch.randn(4, OBS, dtype=torch.float64), batch_size=[4])
        with pytest.raises(ValueError, match="must have dtype torch.float32, got torch.float64"):
            make_env().reset(td, set_state=True)

    def test_observation_batch_mismatch_is_not_broadcast(self):
        td = TensorDict(observation=torch.randn(4, OBS), batch_size=[])
        with pytest.raises(ValueError, match=r"batch shape \[4\], expected \[\]"):
            make_env().reset(td, set_state=True)

    def test_non_finite_observation(self):
        td = start_states(4)
        td["observation"][1, 2] = float("inf")
        with pytest.raises(ValueError, match="1 non-finite"):
            make_env().reset(td, set_state=True)

    def test_missing_action(self):
        env = make_env()
        td = env.reset(start_states(4), set_state=True)
        with pytest.raises(KeyError, match="missing key 'action'"):
            env.step(td)

    def test_wrong_action_size(self):
        env = make_env()
        td = env.reset(start_states(4), set_state=True).set("action", torch.zeros(4, ACT + 1))
        with pytest.raises(
            ValueError, match=r"'action' must have shape \[\*batch, 2\], got \[4, 3\]"
        ):
            env.step(td)

    @pytest.mark.parametrize("dtype", [torch.int64, torch.float64])
    def test_action_dtype_must_match_the_action_spec(self, dtype):
        env = make_env()
        td = env.reset(start_states(4), set_state=True)
        td.set("action", torch.zeros(4, ACT, dtype=dtype))
        with pytest.raises(
            ValueError, match=f"'action' must have dtype torch.float32, got {dtype}"
        ):
            env.step(td)

    @pytest.mark.parametrize("validate_inputs", [True, False])
    def test_termination_fn_must_return_a_tensor(self, validate_inputs):
        def forgets_to_return(obs, action, next_obs):
            return None

        env = make_env(termination_fn=forgets_to_return, validate_inputs=validate_inputs)
        td = env.reset(start_states(4), set_state=True).set("action", torch.zeros(4, ACT))
        with pytest.raises(
            TypeError,
            match=r"termination_fn 'forgets_to_return' must return a bool tensor of shape "
            r"\[\*batch, 1\] \(here \[4, 1\]\), got NoneType",
        ):
            env.step(td)

    @pytest.mark.parametrize("batch", [(0,), (2, 0)])
    def test_empty_start_batch(self, batch):
        env = make_env()
        with pytest.raises(ValueError, match=r"needs at least one start state, got batch shape"):
            env.reset(start_states(*batch), set_state=True)
        with pytest.raises(ValueError, match="needs at least one start state"):
            env.rollout(3, tensordict=start_states(*batch), set_state=True)

    def test_bad_termination_fn_shape(self):
        env = make_env(termination_fn=lambda o, a, n: n[..., 0] > 0)
        td = env.reset(start_states(4), set_state=True).set("action", torch.zeros(4, ACT))
        with pytest.raises(ValueError, match=r"shape \[4, 1\], got \[4\]"):
            env.step(td)

    def test_spec_mismatch(self):
        with pytest.raises(ValueError, match="do not match the CVAE"):
            CVAEWorldModel(
                make_tiny_cvae(OBS, ACT),
                observation_spec=Unbounded(shape=(OBS + 1,)),
                action_spec=Unbounded(shape=(ACT,)),
            )
