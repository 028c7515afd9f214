"""SAC's networks evaluated for S seeds at once, from ``[S, ...]`` stacked parameters.

The functions :class:`~torchrl_cvae.trainers.StackedSACUpdater` runs its actors and critics
with: one ``baddbmm`` per layer over the seed dim (and over a seed's critics), the same
arithmetic as a seed's own ``Linear`` layers up to the order of float32 sums. Under bf16 autocast
the matmuls run in bfloat16 and the outputs are handed on as float32, as
:func:`~torchrl_cvae.utils.float32_outputs` and the fused critics of
:class:`~torchrl_cvae.trainers.sac_updater.FusedCriticSACLoss` do in a single run.
"""

from __future__ import annotations

import torch
from torch import nn

__all__ = ["actor_head_layers", "rsample_with_noise", "stacked_actor_head", "stacked_critics"]

Layer = tuple[str, ...] | nn.Module  # the params path of a Linear, or a parameter-free module


def _flat_layers(module: nn.Module, prefix: tuple[str, ...]) -> list[Layer]:
    """The Linear/parameter-free layers of a (nested) ``nn.Sequential``, in call order."""
    layers: list[Layer] = []
    for name, child in module.named_children():
        if isinstance(child, nn.Sequential):
            layers += _flat_layers(child, (*prefix, name))
        elif isinstance(child, nn.Linear) and child.bias is not None:
            layers.append((*prefix, name))
        elif next(child.parameters(), None) is None and next(child.buffers(), None) is None:
            layers.append(child)
        else:
            raise ValueError(f"StackedSACUpdater cannot batch the actor layer {child!r}.")
    return layers


def actor_head_layers(actor: nn.Module) -> list[Layer]:
    """The layers of a :func:`~torchrl_cvae.modules.make_sac_actor` actor's ``observation ->
    (loc, scale)`` module, Linear layers as their params' key prefix in the actor.

    Examples:
        >>> from torchrl.data import Bounded
        >>> from torchrl_cvae.modules import make_sac_actor
        >>> layers = actor_head_layers(make_sac_actor(3, Bounded(-1.0, 1.0, shape=(1,)),
        ...                                           num_cells=(8,)))
        >>> layers[0], type(layers[1]).__name__, type(layers[-1]).__name__
        (('module', '0', 'module', '0', '0'), 'ReLU', 'NormalParamExtractor')
    """
    inner = getattr(actor, "module", None)
    head = inner[0] if isinstance(inner, nn.ModuleList) and len(inner) == 2 else None
    if (
        getattr(head, "in_keys", None) != ["observation"]
        or getattr(head, "out_keys", None) != ["loc", "scale"]
        or not isinstance(getattr(head, "module", None), nn.Sequential)
    ):
        raise ValueError(
            "StackedSACUpdater needs the actor of make_sac_actor (an MLP from observation to "
            "loc and scale, then the distribution)."
        )
    return _flat_layers(head.module, ("module", "0", "module"))


def stacked_actor_head(
    layers: list[Layer], params: dict, obs: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor]:
    """``(loc, scale)``, each ``[S, B, action_dim]`` float32, of S actors on ``obs [S, B, o]``.

    ``params`` maps each Linear's ``(*path, "weight")``/``(*path, "bias")`` to ``[S, out, in]``
    and ``[S, out]`` tensors.
    """
    last = max(i for i, layer in enumerate(layers) if isinstance(layer, tuple))
    h = obs
    for i, layer in enumerate(layers):
        if isinstance(layer, tuple):
            weight, bias = params[(*layer, "weight")], params[(*layer, "bias")]
            h = torch.baddbmm(bias.unsqueeze(-2), h, weight.transpose(-1, -2))
            if i == last:  # float32 loc and scale under bf16 autocast, as float32_outputs
                h = h.float()
        else:
            h = layer(h)
    loc, scale = h
    return loc, scale


def stacked_critics(
    in_keys: list, layers: list, params: dict, inputs: dict[str, torch.Tensor]
) -> torch.Tensor:
    """All seeds' critics: ``[S, N, B]`` float32 values from ``[S, N, ...]`` parameters.

    The fused plan of ``FusedCriticSACLoss`` with a seed dim in front: the input (``inputs``
    concatenated in ``in_keys`` order, ``[S, B, d]``) is shared by a seed's N critics, so their
    first layers are one ``baddbmm`` over the seeds; later layers are one over the S·N critics.
    """
    x = torch.cat([inputs[key] for key in in_keys], -1)
    s, b = x.shape[:2]
    h, n = None, 0
    for layer in layers:
        if not isinstance(layer, tuple):
            h = layer(h)
            continue
        weight, bias = params[(*layer, "weight")], params[(*layer, "bias")]
        if h is None:
            n, out_f, in_f = weight.shape[1:]
            h = torch.baddbmm(
                bias.reshape(s, 1, n * out_f), x, weight.reshape(s, n * out_f, in_f).transpose(1, 2)
            )
            h = h.view(s, b, n, out_f).transpose(1, 2).reshape(s * n, b, out_f)
        else:
            h = torch.baddbmm(bias.reshape(s * n, 1, -1), h, weight.flatten(0, 1).transpose(1, 2))
    # float32 Q values (and so TD targets) under bf16 autocast, as the fused critics
    return h.float().view(s, n, b)


def rsample_with_noise(
    dist: torch.distributions.TransformedDistribution, noise: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor]:
    """``dist``'s reparameterised sample for standard-normal ``noise``, and its log-probability.

    The arithmetic of TorchRL's ``TanhNormal.rsample_and_log_prob`` (what ``SACLoss`` calls),
    with the noise given instead of drawn: the pre-tanh value ``loc + noise * scale`` is scored
    exactly and the transforms' log-Jacobians are summed over the action dim. ``dist`` is a
    transformed ``Independent(Normal)`` with one event dim, as ``make_sac_actor`` builds it.

    Examples:
        >>> from torchrl.modules import TanhNormal
        >>> dist = TanhNormal(torch.zeros(1, 2), torch.ones(1, 2))
        >>> action, log_prob = rsample_with_noise(dist, torch.zeros(1, 2))
        >>> action, log_prob  # tanh(0) = 0; log N(0; 0, 1) twice
        (tensor([[0., 0.]]), tensor([-1.8379]))
    """
    normal = dist.base_dist.base_dist
    preimage = normal.loc + noise * normal.scale
    sample, log_det = preimage, torch.zeros_like(preimage)
    for transform in dist.transforms:
        out = transform(sample)
        log_det = log_det + transform.log_abs_det_jacobian(sample, out)
        sample = out
    return sample, dist.base_dist.log_prob(preimage) - log_det.sum(-1)
