"""TotalLoss and CompiledCall: the world-model trainers' (optionally compiled) training losses."""

import warnings

import pytest
import torch
from tests._helpers import make_tiny_cvae, make_transitions

from torchrl_cvae import GaussianEnsemble
from torchrl_cvae.objectives import ELBOLoss
from torchrl_cvae.trainers import (
    CompiledCall,
    CVAEModelTrainer,
    EnsembleModelTrainer,
    TotalLoss,
)


class CountingBackend:
    """A torch.compile backend that runs the captured graph eagerly and counts the graphs."""

    def __init__(self):
        self.graphs = 0

    def __call__(self, gm, example_inputs):
        self.graphs += 1
        return gm.forward


def tiny_ensemble():
    return GaussianEnsemble(
        3, 2, num_members=3, num_elites=2, num_cells=(16,), weight_decays=(1e-4, 1e-4)
    )


def fitted_cvae():
    cvae = make_tiny_cvae()
    cvae.fit_normalizers(make_transitions((64,)))
    return cvae


def test_total_loss_is_the_sum_of_the_loss_entries():
    torch.manual_seed(0)
    cvae = fitted_cvae()
    batch = make_transitions((16,))
    loss = ELBOLoss(cvae)
    torch.manual_seed(1)
    out = loss(batch)
    torch.manual_seed(1)
    total = TotalLoss(loss)(batch)
    expected = out["loss_reconstruction"] + out["loss_kl"] + out["loss_bounds"]
    torch.testing.assert_close(total, expected)
    assert not TotalLoss(loss).compiled


def test_only_the_first_batch_shape_runs_compiled_in_one_graph():
    torch._dynamo.reset()
    backend = CountingBackend()
    total = TotalLoss(ELBOLoss(fitted_cvae()), compile={"backend": backend})
    for rows in (16, 16, 5, 16):  # the 5-row batch is an epoch's short last batch
        total(make_transitions((rows,))).backward()
    # one graph: the loss' input checks do not split it, and the short batch did not recompile
    assert backend.graphs == 1 and total.compiled


@pytest.mark.parametrize("trainer_cls", [CVAEModelTrainer, EnsembleModelTrainer])
def test_compiled_trainers_do_not_recompile_between_rounds(trainer_cls):
    # The normalisers are refit every round and the best weights loaded back: neither may
    # invalidate the compiled graphs (a recompilation costs tens of seconds with inductor).
    torch._dynamo.reset()
    backend = CountingBackend()
    if trainer_cls is CVAEModelTrainer:
        model, phases = make_tiny_cvae(), 3  # ELBO, distillation, NLL fine-tuning
    else:
        model, phases = tiny_ensemble(), 1
    trainer = trainer_cls(model, max_epochs=2, batch_size=32, compile={"backend": backend})
    trainer.train(make_transitions((200,)))
    assert backend.graphs == phases
    trainer.train(make_transitions((300,)))
    assert backend.graphs == phases


@pytest.mark.parametrize("trainer_cls", [CVAEModelTrainer, EnsembleModelTrainer])
def test_a_compiled_round_matches_an_eager_one(trainer_cls):
    # aot_eager: through AOTAutograd's joint graph, as inductor is, without a C++ compile
    torch._dynamo.reset()
    data = make_transitions((200,))
    models = []
    for compile in (False, {"backend": "aot_eager"}):
        torch.manual_seed(0)
        if trainer_cls is CVAEModelTrainer:
            model = make_tiny_cvae()
        else:
            model = tiny_ensemble()
        trainer_cls(model, max_epochs=2, batch_size=32, compile=compile).train(data)
        models.append(model.state_dict())
    for key, value in models[0].items():
        torch.testing.assert_close(models[1][key], value, rtol=1e-4, atol=1e-5, msg=key)


def test_compiled_call_falls_back_to_eager_with_one_warning():
    def broken_backend(gm, example_inputs):
        raise RuntimeError("no C++ compiler here")

    torch._dynamo.reset()
    square = CompiledCall(
        lambda x: x * x, compile={"backend": broken_backend}, what="a square", fallback="eager"
    )
    with pytest.warns(RuntimeWarning, match=r"of a square failed \(RuntimeError: no C\+\+"):
        assert square(torch.tensor(3.0)).item() == 9.0
    assert not square.compiled
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # once, not at every call
        assert square(torch.tensor(2.0)).item() == 4.0


def test_a_signals_stop_during_the_compilation_is_raised_not_compiled_around():
    # submitit's requeue exit, arriving while the backend compiles and reported as the backend's
    # failure: the call stops the process instead of running eagerly on (tests/utils/test_exits.py).
    def interrupted_backend(gm, example_inputs):
        try:
            raise SystemExit(144)
        except SystemExit:
            raise RuntimeError("the compiler's exit failed on it") from None

    torch._dynamo.reset()
    square = CompiledCall(
        lambda x: x * x, compile={"backend": interrupted_backend}, what="a square", fallback="eager"
    )
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no fallback warning either
        with pytest.raises(SystemExit) as exited:
            square(torch.tensor(3.0))
    assert exited.value.code == 144


def test_compiled_trainer_still_refuses_non_finite_data():
    # Compiled losses skip their own finiteness checks; the trainer's up-front check remains.
    trainer = CVAEModelTrainer(make_tiny_cvae(), max_epochs=1, compile={"backend": "eager"})
    data = make_transitions((64,))
    data["next", "reward"][3] = float("nan")
    with pytest.raises(ValueError, match="non-finite"):
        trainer.train(data)


def test_an_eager_loss_still_checks_its_inputs():
    bad = make_transitions((8,))
    bad["observation"][0, 0] = float("inf")
    with pytest.raises(ValueError, match="non-finite"):
        TotalLoss(ELBOLoss(fitted_cvae()))(bad)
