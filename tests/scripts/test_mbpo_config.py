"""The Hydra tree composes for every task and preset, and validation names the bad key."""

import sys
from pathlib import Path

import pytest
from _helpers import compose_run_config as composed
from omegaconf import OmegaConf

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "sota_scripts"))

from mbpo_config import ConfigError, validate  # noqa: E402

TASKS = sorted(p.stem for p in (ROOT / "configs" / "task").glob("*.yaml"))


@pytest.mark.parametrize("task", TASKS)
@pytest.mark.parametrize("preset", ["paper", "standard", "smoke"])
def test_every_task_and_preset_validates(task, preset):
    cfg = validate(composed(f"task={task}", f"preset={preset}"))
    assert cfg.task.name == task
    if preset == "paper":
        assert cfg.task.max_episode_steps == 150
    assert cfg.sac.utd_ratio == cfg.task.utd_ratio


def test_defaults_are_the_papers_inverted_pendulum():
    cfg = validate(composed())
    assert (cfg.task.name, cfg.task.max_episode_steps, cfg.algorithm.name) == (
        "inverted_pendulum",
        150,
        "cvae_mbpo",
    )
    assert cfg.rollout.schedule == [1, 15, 1, 1] and cfg.sac.real_ratio == 0.05
    assert cfg.compile is True  # the smoke preset turns it off


def test_ablation_switches_adaptation_off():
    assert validate(composed("algorithm=cvae_no_adapt")).algorithm.mmd_adaptation is False


@pytest.mark.parametrize(
    "overrides, message",
    [
        (
            ["+sac.not_a_key=1"],
            r"unknown key 'sac.not_a_key'; the keys of sac are \['alpha_init', ",
        ),
        (["+foo=1"], r"unknown key 'foo'; the keys of the config are \['algorithm', "),
        (
            ["sac.batch_size=large"],
            r"sac.batch_size: Value 'large' of type 'str' could not be converted to Integer",
        ),
        (["total_frames=-10"], r"total_frames=-10 must be >= 1"),
        (["sac.real_ratio=1.5"], r"sac.real_ratio=1.5 must be in \[0, 1\]"),
        (
            ["logger.backend=tensorboard"],
            r"logger.backend='tensorboard' is not allowed; choose one of \['csv', 'wandb'\]",
        ),
        (
            ["task.name=walker"],
            r"task.name='walker' is not allowed; choose one of \['hopper', 'inverted_pendulum'",
        ),
        (["eval_every=255"], r"eval_every=255 must be a multiple of frames_per_batch=10"),
        (["rollout.schedule=[1,15,0,1]"], r"rollout.schedule"),
        (["model.mmd.update=decoder"], r"model.mmd.update='decoder' is not allowed"),
        (
            ["total_frames=400"],  # the paper preset explores randomly for 500 steps
            r"total_frames=400 must be >= task.init_random_frames=500: the run would end before",
        ),
        (
            ["preset=smoke", "total_frames=100", "eval_every=200"],
            r"total_frames=100 must be >= eval_every=200: .* an empty metrics.csv",
        ),
        (["model.encoder_cells=[200,0]"], r"model.encoder_cells=\[200, 0\]: every layer width"),
        (["model.decoder_cells=[-1]"], r"model.decoder_cells=\[-1\]: every layer width"),
        (["sac.num_cells=[0,256]"], r"sac.num_cells=\[0, 256\]: every layer width"),
        (["model.latent_dim=0"], r"model.latent_dim=0 must be >= 1"),
        (["model.max_holdout=1"], r"model.max_holdout=1 must be >= 2"),
        (["max_nonfinite_env_steps=-1"], r"max_nonfinite_env_steps=-1 must be >= 0"),
    ],
)
def test_bad_values_name_the_key(overrides, message):
    with pytest.raises(ConfigError, match=message):
        validate(composed(*overrides))


def test_unknown_task_group_fails_at_compose():
    from hydra.errors import MissingConfigException

    with pytest.raises(MissingConfigException, match="walker"):
        composed("task=walker")


def test_validated_config_is_plain_and_resolved():
    cfg = validate(composed("seed=3"))
    assert "${" not in OmegaConf.to_yaml(cfg)
    assert cfg.run_dir == "runs/inverted_pendulum/cvae_mbpo/seed3"
