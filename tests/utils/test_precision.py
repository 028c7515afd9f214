"""bf16 mixed precision: each loss under autocast against float32 on fixed inputs, the gradients'
routing, float32 outputs and weights, and every algorithm's smoke run in bf16."""

import pytest
import torch
from tensordict import TensorDict
from torchrl.data import Bounded

from tests._helpers import compose_run_config, grads_of, make_tiny_cvae, make_transitions
from torchrl_cvae.modules import GaussianEnsemble, make_sac_actor, make_sac_qvalue
from torchrl_cvae.objectives import (
    ELBOLoss,
    EnsembleNLLLoss,
    MMDLoss,
    PriorDistillationLoss,
    WorldModelNLLLoss,
)
from torchrl_cvae.trainers import DDPGUpdater, SACUpdater
from torchrl_cvae.utils import autocast

#: bfloat16 keeps 8 bits of mantissa (about 2-3 significant digits) in each matmul; the losses
#: below, float32 outside the matmuls, agree with float32 within this relative tolerance.
RTOL, ATOL = 0.03, 0.01
OBS, ACT = 3, 2


def both(fn):
    """``fn()`` in float32 and under bf16 autocast, from the same random state."""
    torch.manual_seed(0)
    full = fn()
    torch.manual_seed(0)
    with autocast("bf16", "cpu"):
        mixed = fn()
    return full, mixed


def ensemble():
    torch.manual_seed(1)
    return GaussianEnsemble(
        OBS, ACT, num_members=3, num_elites=2, num_cells=(32, 32), weight_decays=(1e-4, 1e-4, 1e-4)
    )


def losses():
    torch.manual_seed(1)
    cvae = make_tiny_cvae(
        OBS, ACT, encoder_cells=(32, 32), prior_cells=(32, 32), decoder_cells=(32,)
    )
    data = make_transitions((64,), OBS, ACT)
    cvae.fit_normalizers(data)
    ens = ensemble()
    ens.fit_normalizers(data)
    pair = TensorDict(real=data, model=data.select("observation", "action")[:48])
    return {
        "elbo": (cvae, ELBOLoss(cvae), data, None),
        "prior_kl": (cvae, PriorDistillationLoss(cvae), data, None),
        "env_nll": (cvae, WorldModelNLLLoss(cvae), data, None),
        "mmd_cvae": (cvae, MMDLoss(cvae, update="prior_and_encoder"), pair, None),
        "mmd_ensemble": (ens, MMDLoss(ens), pair, None),
        "ensemble_nll": (ens, EnsembleNLLLoss(ens), data, None),
    }


@pytest.mark.parametrize(
    "name", ["elbo", "prior_kl", "env_nll", "mmd_cvae", "mmd_ensemble", "ensemble_nll"]
)
def test_each_world_model_loss_under_bf16_matches_float32(name):
    model, loss, data, _ = losses()[name]

    def run():
        model.zero_grad(set_to_none=True)
        out = loss(data.clone())
        value = sum(out[k] for k in out.keys() if k.startswith("loss_"))  # what a trainer sums
        value.backward()
        return value.detach(), grads_of(model)

    (full, full_grads), (mixed, mixed_grads) = both(run)
    assert mixed.dtype == torch.float32  # the reduction stays float32
    torch.testing.assert_close(mixed, full, rtol=RTOL, atol=ATOL)
    assert mixed_grads == full_grads  # the same parameters get a gradient
    assert all(p.dtype == torch.float32 for p in model.parameters())


def policy_batch(n=128):
    gen = torch.Generator().manual_seed(3)
    obs = torch.randn(n, OBS, generator=gen)
    return TensorDict(
        observation=obs,
        action=torch.rand(n, ACT, generator=gen) * 2 - 1,
        next=TensorDict(
            observation=obs + 0.1,
            reward=torch.randn(n, 1, generator=gen),
            done=torch.zeros(n, 1, dtype=torch.bool),
            terminated=torch.zeros(n, 1, dtype=torch.bool),
            batch_size=[n],
        ),
        batch_size=[n],
    )


@pytest.mark.parametrize("algorithm", ["sac", "ddpg"])
def test_policy_losses_under_bf16_match_float32(algorithm):
    from torchrl_cvae.modules import make_ddpg_actor

    spec = Bounded(-1.0, 1.0, shape=(ACT,))

    def run():
        torch.manual_seed(2)
        qvalue = make_sac_qvalue(OBS, ACT, num_cells=(64, 64))
        if algorithm == "sac":
            actor = make_sac_actor(OBS, spec, num_cells=(64, 64))
            updater = SACUpdater(actor, qvalue, action_spec=spec, target_entropy=-2.0)
        else:
            actor = make_ddpg_actor(OBS, spec, num_cells=(64, 64))
            updater = DDPGUpdater(actor, qvalue, action_spec=spec)
        torch.manual_seed(0)
        total, out, _ = updater._compute_loss(policy_batch())
        total.backward()
        grads = {n: p.grad is not None for n, p in updater.loss_module.named_parameters()}
        return total.detach(), out, grads

    (full, full_out, full_grads), (mixed, mixed_out, mixed_grads) = both(run)
    assert mixed.dtype == torch.float32
    torch.testing.assert_close(mixed, full, rtol=RTOL, atol=ATOL)
    for key in full_out.keys():
        if full_out[key].is_floating_point():
            assert mixed_out[key].dtype == torch.float32, key
    assert mixed_grads == full_grads


def test_networks_hand_float32_on_under_bf16():
    spec = Bounded(-1.0, 1.0, shape=(ACT,))
    td = TensorDict(observation=torch.randn(4, OBS), action=torch.rand(4, ACT), batch_size=[4])
    with autocast("bf16", "cpu"):
        out = make_sac_actor(OBS, spec)(td.clone())
        q = make_sac_qvalue(OBS, ACT)(td.clone())["state_action_value"]
        loc, log_var = ensemble()(torch.randn(4, OBS + ACT))
    assert out["loc"].dtype == out["scale"].dtype == q.dtype == torch.float32
    assert loc.dtype == log_var.dtype == torch.float32


def test_a_bad_precision_is_refused():
    with pytest.raises(ValueError, match=r"precision must be one of \('fp32', 'bf16'\)"):
        autocast("fp16", "cpu")
    from torchrl_cvae.pipeline.config import ConfigError, validate

    with pytest.raises(ConfigError, match=r"precision='fp16' is not allowed"):
        validate(compose_run_config("precision=fp16"))


@pytest.mark.slow
@pytest.mark.parametrize("algorithm", ["cvae_mbpo", "cvae_no_adapt", "mbpo", "ampo", "sac", "ddpg"])
def test_every_algorithm_runs_in_bf16_without_nan_and_keeps_float32_weights(tmp_path, algorithm):
    import pandas as pd

    from torchrl_cvae.pipeline.config import validate
    from torchrl_cvae.pipeline.train import train

    run = tmp_path / "run"
    train(
        validate(
            compose_run_config(
                "preset=smoke",
                "total_frames=200",
                "precision=bf16",
                f"algorithm={algorithm}",
                f"run_dir={run}",
            )
        )
    )
    frame = pd.read_csv(run / "metrics.csv")
    assert frame["eval/return_mean"].notna().all()
    # every loss and metric is finite (the times of phases an algorithm has not are empty)
    metrics = frame[
        [c for c in frame.columns if c.startswith(("policy/", "model/")) and c != "model/seconds"]
    ]
    assert metrics.notna().all().all(), metrics.columns[metrics.isna().any()].tolist()
    assert torch.isfinite(torch.tensor(metrics.to_numpy(dtype=float))).all()
    assert (frame["policy/skipped_updates"] == 0).all()
    state = torch.load(run / "checkpoint.pt", weights_only=False)

    def floats(tree):
        if isinstance(tree, torch.Tensor):
            yield tree
        elif isinstance(tree, dict):
            for value in tree.values():
                yield from floats(value)
        elif isinstance(tree, (list, tuple)):
            for value in tree:
                yield from floats(value)

    dtypes = {t.dtype for t in floats(state["parts"]) if t.is_floating_point()}
    assert dtypes == {torch.float32}, dtypes


@pytest.mark.slow
def test_the_compiled_sac_update_runs_under_bf16():
    spec = Bounded(-1.0, 1.0, shape=(ACT,))

    def first_update(compile):
        torch.manual_seed(0)
        updater = SACUpdater(make_sac_actor(OBS, spec), make_sac_qvalue(OBS, ACT),
                             action_spec=spec, target_entropy=-2.0, compile=compile)
        torch.manual_seed(1)
        with autocast("bf16", "cpu"):
            return updater, updater.update(policy_batch(256))

    compiled, out = first_update(True)
    _, eager = first_update(False)
    assert compiled.compiled  # no fallback to eager under autocast
    for key in ("loss_actor", "loss_qvalue", "loss_alpha"):
        torch.testing.assert_close(out[key], eager[key], rtol=RTOL, atol=ATOL)



def test_weights_updated_inside_one_bf16_region_are_used_by_the_next_forward():
    # A phase runs many optimiser steps inside one autocast region. With autocast's cast cache
    # every forward would use the bfloat16 copy of the first step's weights, and nothing would
    # learn (a model-training round stopped early with the error of the zero-change predictor)
    torch.manual_seed(0)
    x, net = torch.randn(256, 4), torch.nn.Linear(4, 1)
    y = x @ torch.tensor([[1.0], [-2.0], [0.5], [3.0]])
    optim = torch.optim.Adam(net.parameters(), lr=0.05)
    with autocast("bf16", "cpu"):
        outputs = []
        for _ in range(100):
            out = net(x)
            outputs.append(out.detach().float())
            loss = (out.float() - y).pow(2).mean()
            optim.zero_grad()
            loss.backward()
            optim.step()
    assert not torch.equal(outputs[0], outputs[1])  # the second forward saw the updated weights
    assert (outputs[-1] - y).pow(2).mean() < 0.05 * (outputs[0] - y).pow(2).mean()


def test_the_bf16_hardware_query_reads_torch_and_fails_loudly_without_it(monkeypatch):
    from torchrl_cvae.utils import cpu_multiplies_bf16

    monkeypatch.setattr(torch.cpu, "_is_avx512_bf16_supported", lambda: False)
    monkeypatch.setattr(torch.cpu, "_is_amx_tile_supported", lambda: False)
    assert cpu_multiplies_bf16() is False
    monkeypatch.setattr(torch.cpu, "_is_amx_tile_supported", lambda: True)
    assert cpu_multiplies_bf16() is True  # AMX alone is enough
    monkeypatch.delattr(torch.cpu, "_is_avx512_bf16_supported")
    with pytest.raises(RuntimeError, match=r"_is_avx512_bf16_supported.*needs updating"):
        cpu_multiplies_bf16()
    # a record of the machine says it cannot tell, rather than stop a float32 run
    from torchrl_cvae.pipeline.provenance import provenance_record
    from torchrl_cvae.utils.precision import cpu_bf16_or_none

    assert cpu_bf16_or_none() is None and provenance_record(resumed=False)["cpu_bf16"] is None


@pytest.mark.parametrize("native", [True, False])
def test_bf16_on_a_cpu_that_emulates_it_warns(monkeypatch, native):
    import warnings

    from torchrl_cvae.utils import precision, warn_if_emulated

    monkeypatch.setattr(precision, "cpu_multiplies_bf16", lambda: native)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # any warning would fail these three
        warn_if_emulated("fp32", "cpu")
        warn_if_emulated("bf16", "meta")  # not a CPU: the query does not apply
        if native:
            warn_if_emulated("bf16", "cpu")
    if not native:
        with pytest.warns(RuntimeWarning, match=r"without AVX-512 BF16 or AMX.*precision=fp32"):
            warn_if_emulated("bf16", "cpu")
