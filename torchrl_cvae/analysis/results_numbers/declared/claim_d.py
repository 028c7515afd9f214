"""Claim (d) (``docs/results/claim-d.md``)."""

from __future__ import annotations

from torchrl_cvae.analysis.results_numbers import Table, f2
from torchrl_cvae.analysis.results_numbers.declared.claim_c import tsne_report
from torchrl_cvae.analysis.results_numbers.declared.common import CLAIM_D, IP, SW


def declared() -> list:
    def row(f, experiment, name):
        t = tsne_report(f, experiment, name)
        return [
            f2(t["cvae_mbpo"]["knn_r2_latent"]),
            f2(t["cvae_no_adapt"]["knn_r2_latent"]),
            f"{f2(t['cvae_mbpo']['knn_r2_state'])} and {f2(t['cvae_no_adapt']['knn_r2_state'])}",
            "",
        ]

    return [
        Table(
            CLAIM_D,
            "| task, seed 0 | from the latent means, `cvae_mbpo` | from the latent means, "
            "`cvae_no_adapt` | from the states | file |",
            lambda f: {
                "InvertedPendulum, 5,000 env steps (14-d latent, 4-d state)": row(
                    f, IP, "inverted_pendulum"
                ),
                "Swimmer, 6,500 env steps (8-d state)": row(f, SW, "swimmer"),
            },
            "figures/latent_tsne_*_seed0.json (knn_r2_latent, knn_r2_state)",
        ),
    ]
