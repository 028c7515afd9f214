"""The Hydra tree composes for every task and preset, and validation names the bad key."""

from pathlib import Path

import pytest
from tests._helpers import compose_run_config as composed
from omegaconf import OmegaConf

ROOT = Path(__file__).resolve().parents[2]

from torchrl_cvae.pipeline.config import ConfigError, validate

TASKS = sorted(
    p.stem for p in (ROOT / "torchrl_cvae" / "pipeline" / "conf" / "task").glob("*.yaml")
)


@pytest.mark.parametrize("task", TASKS)
@pytest.mark.parametrize("preset", ["paper", "standard", "smoke"])
def test_every_task_and_preset_validates(task, preset):
    cfg = validate(composed(f"task={task}", f"preset={preset}"))
    assert cfg.task.name == task
    if preset == "paper":
        assert cfg.task.max_episode_steps == 150
    if preset == "standard":
        assert cfg.task.max_episode_steps is None  # Gymnasium's registered length


def test_defaults_are_the_papers_inverted_pendulum():
    cfg = validate(composed())
    assert (cfg.task.name, cfg.task.max_episode_steps, cfg.algorithm.name) == (
        "inverted_pendulum",
        150,
        "cvae_mbpo",
    )
    assert cfg.task.rollout_schedule == [1, 15, 1, 1] and cfg.rollout.real_ratio == 0.05
    assert cfg.compile is True  # the smoke preset turns it off
    assert (cfg.model.name, cfg.adaptation.name, cfg.policy.name) == ("cvae", "mmd", "sac")


@pytest.mark.parametrize(
    "algorithm, model, adaptation, policy",
    [
        ("cvae_mbpo", "cvae", "mmd", "sac"),
        ("cvae_no_adapt", "cvae", None, "sac"),
        ("mbpo", "ensemble", None, "sac"),
        ("ampo", "ensemble", "mmd", "sac"),
        ("sac", None, None, "sac"),
        ("ddpg", None, None, "ddpg"),
    ],
)
@pytest.mark.parametrize("preset", ["paper", "smoke"])
def test_each_algorithm_is_its_parts(algorithm, model, adaptation, policy, preset):
    cfg = validate(composed(f"algorithm={algorithm}", f"preset={preset}"))
    assert cfg.algorithm.name == algorithm
    assert (cfg.model and cfg.model.name) == model
    assert (cfg.adaptation and cfg.adaptation.name) == adaptation
    assert cfg.policy.name == policy
    assert (cfg.rollout is None) == (model is None)  # no stray sections from the presets


def test_ampo_adaptation_budget_is_per_task_and_the_rest_is_shared():
    hopper = validate(composed("algorithm=ampo", "task=hopper"))
    pendulum = validate(composed("algorithm=ampo"))
    assert (hopper.adaptation.steps, hopper.adaptation.stop_epoch) == (1000, 45)
    assert (pendulum.adaptation.steps, pendulum.adaptation.batch_size) == (6, 64)
    cvae = validate(composed("algorithm=cvae_mbpo", "task=hopper"))
    assert cvae.adaptation.steps == 50  # the AMPO override is AMPO's alone
    mbpo = validate(composed("algorithm=mbpo", "task=hopper"))
    assert hopper.policy == mbpo.policy == cvae.policy and hopper.rollout == mbpo.rollout


def test_no_value_is_written_twice():
    """Every schema field is MISSING: the YAML tree is the only home of a value."""
    import dataclasses

    from torchrl_cvae.pipeline import schema
    from torchrl_cvae.pipeline.recipes import PART_REGISTRIES

    schemas = [schema.RunConfig, *(part.schema for reg in PART_REGISTRIES for part in reg)]
    schemas += [schema.TaskConfig, schema.RolloutConfig, schema.LoggerConfig]
    for section in schemas:
        for f in dataclasses.fields(section):
            assert f.default in (dataclasses.MISSING, "???", None), (section.__name__, f.name)


@pytest.mark.parametrize(
    "overrides, message",
    [
        (
            ["+policy.not_a_key=1"],
            r"unknown key 'policy.not_a_key'; the keys of policy are \['alpha_init', ",
        ),
        (
            ["+foo=1"],
            r"unknown key 'foo'; the keys of the config are \['adaptation', 'algorithm', ",
        ),
        (
            ["policy.batch_size=large"],
            r"policy.batch_size: Value 'large' of type 'str' could not be converted to Integer",
        ),
        (["total_frames=-10"], r"total_frames=-10 must be >= 1"),
        (["rollout.real_ratio=1.5"], r"rollout.real_ratio=1.5 must be in \[0, 1\]"),
        (
            ["logger.backend=tensorboard"],
            r"logger.backend='tensorboard' is not allowed; choose one of \['csv', 'wandb'\]",
        ),
        (
            ["task.name=walker"],
            r"task.name='walker' is not allowed; choose one of \['hopper', 'inverted_pendulum'",
        ),
        (["eval_every=255"], r"eval_every=255 must be a multiple of frames_per_batch=10"),
        (["task.rollout_schedule=[1,15,0,1]"], r"task.rollout_schedule"),
        (["adaptation.update=decoder"], r"adaptation.update='decoder' is not allowed"),
        (
            ["algorithm=mbpo", "+model.latent_dim=3"],
            r"unknown key 'model.latent_dim'; the keys of model",
        ),
        (
            ["algorithm=mbpo", "model.num_elites=9"],
            r"model.num_elites=9 must be in \[1, model.num_members=7\]",
        ),
        (["algorithm=sac", "model=cvae"], r"a world model \(model=...\) and its rollouts"),
        (["algorithm=sac", "adaptation=mmd"], r"adaptation=mmd needs a world model; algorithm=sac"),
        # An unknown part is a one-line error that names the registered ones.
        (
            ["algorithm=cvae_no_adapt", "model.name=gru"],
            r"^model.name='gru' is not known; choose one of \['cvae', 'ensemble'\].$",
        ),
        (
            ["adaptation.name=coral"],
            r"^adaptation.name='coral' is not known; choose one of \['mmd'\].$",
        ),
        (
            ["policy.name=td3"],
            r"^policy.name='td3' is not known; choose one of \['ddpg', 'sac'\].$",
        ),
        (
            ["gate=macura", "gate.name=pets"],
            r"^gate.name='pets' is not known; choose one of \['m2ac', 'macura'\].$",
        ),
        # algorithm.name is the algorithm, not a free label
        (
            ["algorithm.name=ppo"],
            r"^algorithm.name='ppo' is not allowed; choose one of \['ampo', 'cvae_mbpo', ",
        ),
        (["task.utd_ratio=null"], r"no value for|task.utd_ratio"),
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
        (["policy.num_cells=[0,256]"], r"policy.num_cells=\[0, 256\]: every layer width"),
        (["model.latent_dim=0"], r"model.latent_dim=0 must be >= 1"),
        (["model.max_holdout=1"], r"model.max_holdout=1 must be >= 2"),
        (["max_nonfinite_env_steps=-1"], r"max_nonfinite_env_steps=-1 must be >= 0"),
        (["variant=k 10"], r"variant='k 10' must be a short name of letters, digits and"),
    ],
)
def test_bad_values_name_the_key(overrides, message):
    with pytest.raises(ConfigError, match=message):
        validate(composed(*overrides))


def test_algorithm_name_must_be_the_composed_algorithm():
    # algorithm.name=mbpo on top of algorithm=cvae_mbpo would label a CVAE run "mbpo"
    cfg = composed("algorithm=cvae_mbpo", "algorithm.name=mbpo")
    with pytest.raises(
        ConfigError,
        match=r"algorithm.name='mbpo' but the composed algorithm is algorithm=cvae_mbpo",
    ):
        validate(cfg, algorithm_choice="cvae_mbpo")
    assert validate(composed("algorithm=mbpo"), algorithm_choice="mbpo").algorithm.name == "mbpo"


def test_unknown_task_group_fails_at_compose():
    from hydra.errors import MissingConfigException

    with pytest.raises(MissingConfigException, match="walker"):
        composed("task=walker")


def test_validated_config_is_plain_and_resolved():
    cfg = validate(composed("seed=3"))
    assert "${" not in OmegaConf.to_yaml(cfg)
    assert cfg.run_dir == "runs/inverted_pendulum/cvae_mbpo/seed3"


def test_a_gates_default_signal_is_written_into_the_config():
    assert validate(composed("gate=macura")).gate.signal == "decoder_variance"
    assert validate(composed("gate=m2ac", "algorithm=mbpo")).gate.signal == "gjs"
    assert validate(composed("gate=macura", "gate.signal=latent_gjs")).gate.signal == "latent_gjs"


def test_a_variant_name_is_kept():
    assert validate(composed()).variant is None
    assert validate(composed("variant=k10.dv")).variant == "k10.dv"


def test_a_users_config_directory_composes_the_packaged_configs(tmp_path):
    """The configs ship in the package: a user's own primary config extends them through
    Hydra's package search path, and validates like ours."""
    from hydra import compose, initialize_config_dir

    (tmp_path / "task").mkdir()
    (tmp_path / "task" / "my_pendulum.yaml").write_text(
        "# @package task\ndefaults:\n  - inverted_pendulum\n  - _self_\nutd_ratio: 5\n"
    )
    (tmp_path / "experiment.yaml").write_text(
        "defaults:\n  - cvae_mbpo\n  - override task: my_pendulum\n  - _self_\n"
        "hydra:\n  searchpath:\n    - pkg://torchrl_cvae.pipeline.conf\nseed: 7\n"
    )
    with initialize_config_dir(config_dir=str(tmp_path), version_base="1.3"):
        cfg = validate(compose("experiment", overrides=["algorithm=mbpo"]))
    assert (cfg.seed, cfg.task.utd_ratio, cfg.task.name, cfg.model.name) == (
        7,
        5,
        "inverted_pendulum",
        "ensemble",
    )
