from tests._helpers import make_tiny_cvae
from torchrl_cvae.modules import GaussianEnsemble
from torchrl_cvae.objectives import (
    ELBOLoss,
    EnsembleNLLLoss,
    MMDLoss,
    PriorDistillationLoss,
    TransitionKeys,
    WorldModelNLLLoss,
)


def make_ensemble():
    return GaussianEnsemble(
        3, 2, num_members=2, num_elites=1, num_cells=(8,), weight_decays=(0.0, 0.0)
    )


def test_every_world_model_loss_reads_the_same_default_keys():
    losses = [cls(make_tiny_cvae()) for cls in (ELBOLoss, PriorDistillationLoss, WorldModelNLLLoss)]
    losses += [EnsembleNLLLoss(make_ensemble()), MMDLoss(make_tiny_cvae())]
    for loss in losses:
        assert isinstance(loss.tensor_keys, TransitionKeys), type(loss).__name__
        assert (loss.tensor_keys.observation, loss.tensor_keys.next_observation) == (
            "observation",
            ("next", "observation"),
        )
    assert MMDLoss(make_tiny_cvae()).tensor_keys.real == "real"  # its own keys on top


def test_remapping_one_loss_leaves_the_others_and_the_defaults_alone():
    cvae = make_tiny_cvae()
    remapped, other = ELBOLoss(cvae), ELBOLoss(cvae)
    remapped.set_keys(reward="r")
    ensemble = EnsembleNLLLoss(make_ensemble())
    ensemble.set_keys(action="act")
    assert (remapped.tensor_keys.reward, other.tensor_keys.reward) == ("r", ("next", "reward"))
    assert (ensemble.tensor_keys.action, remapped.tensor_keys.action) == ("act", "action")
    assert TransitionKeys().reward == ("next", "reward")
