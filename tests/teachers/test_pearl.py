"""PEARL meta-teacher and the SAC heads: posterior math, valid actions, checkpoints."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch
from gymnasium import spaces

from utsd.domains import make_family
from utsd.errors import UTSDError
from utsd.runtime import setup_process
from utsd.teachers import make_teacher
from utsd.teachers.pearl import kl_to_standard_normal, product_of_gaussians
from utsd.teachers.sac_heads import SAC, SACConfig

setup_process()


def test_product_of_gaussians_matches_closed_form():
    rng = np.random.default_rng(0)
    mu = rng.normal(size=(7, 5))
    var = rng.uniform(0.1, 3.0, size=(7, 5))
    post_mu, post_var = product_of_gaussians(torch.tensor(mu), torch.tensor(var))
    # The product of N(μ_n, σ_n²) densities is ∝ exp(−Σ_n (z − μ_n)²/2σ_n²): complete the
    # square per dimension: precision = Σ 1/σ_n², mean = Σ (μ_n/σ_n²) / precision.
    precision = (1.0 / var).sum(axis=0)
    np.testing.assert_allclose(post_var.numpy(), 1.0 / precision, rtol=1e-10)
    np.testing.assert_allclose(post_mu.numpy(), (mu / var).sum(axis=0) / precision, rtol=1e-10)
    # One factor is its own posterior; two equal factors halve the variance.
    one_mu, one_var = product_of_gaussians(torch.tensor(mu[:1]), torch.tensor(var[:1]))
    np.testing.assert_allclose(one_mu.numpy(), mu[0])
    two_mu, two_var = product_of_gaussians(
        torch.tensor(np.stack([mu[0], mu[0]])), torch.tensor(np.stack([var[0], var[0]]))
    )
    np.testing.assert_allclose(two_var.numpy(), var[0] / 2)
    np.testing.assert_allclose(two_mu.numpy(), mu[0])


def test_kl_is_zero_at_the_prior_and_positive_elsewhere():
    assert float(kl_to_standard_normal(torch.zeros(5), torch.ones(5))) == pytest.approx(0.0)
    kl = kl_to_standard_normal(torch.tensor([0.5, 0.0]), torch.tensor([1.0, 2.0]))
    expected = 0.5 * (0.25 + (2.0 - 1.0 - np.log(2.0)))
    assert float(kl) == pytest.approx(expected)


@pytest.mark.parametrize(
    "space",
    [
        spaces.Discrete(12),
        spaces.Box(np.array([10.0, 1.0], np.float32), np.array([18.0, 6.0], np.float32)),
    ],
)
def test_heads_give_valid_actions_and_finite_losses(space):
    sac = SAC(obs_dim=4, cond_dim=3, space=space, cfg=SACConfig(hidden=(16,)))
    obs = np.random.default_rng(1).uniform(size=(64, 4)).astype(np.float32)
    z = np.zeros((64, 3), np.float32)
    for deterministic in (True, False):
        actions = sac.act(obs, z, deterministic)
        assert len(actions) == 64
        assert all(space.contains(a if isinstance(space, spaces.Box) else int(a)) for a in actions)
    feats = sac.features(sac.act(obs, z, False))
    batch = {
        "obs": torch.tensor(obs),
        "act": torch.tensor(feats),
        "rew": -torch.ones(64),
        "next_obs": torch.tensor(obs),
        "done": torch.zeros(64),
    }
    loss = sac.critic_loss(batch, torch.tensor(z))
    assert torch.isfinite(loss)
    logs = sac.policy_step(batch["obs"], torch.tensor(z))
    assert np.isfinite(logs["actor_loss"]) and logs["alpha"] > 0


TINY = {"hidden": [32, 32], "encoder_hidden": [32], "updates_per_episode": 5}
TINY_MDP = {"budget": 128, "horizon": 2, "eval_episodes": 5}


@pytest.fixture(scope="module")
def trained_dir(tmp_path_factory):
    """A meta-teacher trained for two tiny episodes (shared by the tests of this file)."""
    from utsd.experiments.train import TrainConfig, train_teacher

    root = tmp_path_factory.mktemp("pearl")
    population = root / "tiny.yaml"  # small PPO students: the default population pre-trains DQN
    population.write_text(
        "train:\n  - {algo: ppo, n_envs: 2, n_steps: 32, batch_size: 32}\n"
        "  - {algo: ppo, net: [32, 32], n_envs: 2, n_steps: 32, batch_size: 32}\n"
        "heldout:\n  - {algo: a2c, n_envs: 2}\n"
    )
    out = root / "train"
    config = TrainConfig(
        episodes=2,
        workers=1,
        checkpoint_every=1,
        seed=3,
        population=str(population),
        teacher_options=TINY,
        mdp=TINY_MDP,
    )
    train_teacher(config, out, progress=False)
    return out


def test_save_load_gives_identical_actions_and_posterior(trained_dir, tmp_path):
    from utsd.runtime.checkpoint import resolve_checkpoint

    family = make_family("bitflip")
    ckpt = resolve_checkpoint(trained_dir)
    a, b = make_teacher("meta", family), make_teacher("meta", family)
    a.load(str(ckpt))
    b.load(str(ckpt))
    b.save(str(tmp_path / "again"))
    c = make_teacher("meta", family)
    c.load(str(tmp_path / "again"))
    assert a.contexts and set(a.contexts) == set(c.contexts)
    task = sorted(a.contexts)[0]
    obs = np.random.default_rng(2).uniform(size=(32, a.obs_dim)).astype(np.float32)
    for t in (a, c):
        t._task, t._rows = task, []
    mu_a, var_a = a.posterior()
    mu_c, var_c = c.posterior()
    np.testing.assert_array_equal(mu_a, mu_c)
    np.testing.assert_array_equal(var_a, var_c)
    assert not np.allclose(var_a, 1.0)  # the stored context moved the posterior off the prior
    np.testing.assert_array_equal(
        a.sac.act(obs, np.tile(mu_a, (32, 1)), True), c.sac.act(obs, np.tile(mu_c, (32, 1)), True)
    )
    for key in a.buffers:
        np.testing.assert_array_equal(a.buffers[key].obs, c.buffers[key].obs)


def test_corrupt_or_mismatched_checkpoint_raises_utsd_error(trained_dir, tmp_path):
    import shutil

    from utsd.runtime.checkpoint import resolve_checkpoint

    family = make_family("bitflip")
    ckpt = tmp_path / "copy"
    shutil.copytree(resolve_checkpoint(trained_dir), ckpt)
    with pytest.raises(UTSDError, match="not 'single-task'"):
        make_teacher("single-task", family).load(str(ckpt))
    tensors = ckpt / "tensors.safetensors"
    tensors.write_bytes(tensors.read_bytes()[: len(tensors.read_bytes()) // 2])
    with pytest.raises(UTSDError, match="corrupt"):
        make_teacher("meta", family).load(str(ckpt))
    (ckpt / "meta.json").write_text("{not json")
    with pytest.raises(UTSDError, match="corrupt"):
        make_teacher("meta", family).load(str(ckpt))
    with pytest.raises(UTSDError, match="no teacher checkpoint"):
        resolve_checkpoint(tmp_path)
    meta_ok = {"format": 1, "kind": "meta", "shapes": {}}
    (ckpt / "meta.json").write_text(json.dumps(meta_ok))
    with pytest.raises(UTSDError):
        make_teacher("meta", family).load(str(ckpt))


def test_unknown_teacher_option_is_a_clear_error():
    with pytest.raises(UTSDError, match="bad option"):
        make_teacher("meta", make_family("bitflip"), latent=3)
    with pytest.raises(UTSDError, match="kl_weight"):
        make_teacher("meta", make_family("bitflip"), kl_weight=-1.0)


def _designed(trained_dir, tmp_path, name, seed, **options):
    """The sequence the trained tiny meta-teacher designs for a held-out A2C student."""
    from utsd.experiments.run import RunConfig, execute_run

    config = RunConfig(
        teacher="meta",
        teacher_checkpoint=str(trained_dir),
        seed=seed,
        teacher_options=options,
        student={"algo": "a2c", "n_envs": 2},
        mdp={"budget": 64, "horizon": 4, "eval_episodes": 5},
    )
    return execute_run(config, str(tmp_path / name), progress=False)["sequence"]


def test_eval_latent_is_an_acting_option_that_overrides_the_checkpoint(trained_dir):
    from utsd.runtime.checkpoint import resolve_checkpoint

    family = make_family("bitflip")
    ckpt = str(resolve_checkpoint(trained_dir))
    saved = make_teacher("meta", family)
    saved.load(ckpt)
    assert saved.cfg.eval_latent == "sample"  # the default, as in PEARL's meta-test
    mean = make_teacher("meta", family, eval_latent="mean")
    mean.load(ckpt)
    assert mean.cfg.eval_latent == "mean"
    assert mean.cfg.hidden == saved.cfg.hidden == (32, 32)  # everything else from the checkpoint
    with pytest.raises(UTSDError, match="eval_latent"):
        make_teacher("meta", family, eval_latent="mode")

    # Acting (not training): "mean" gives the posterior mean; "sample" draws around it from
    # the run's generator, so the same generator seed gives the same draws.
    for t in (saved, mean):
        t._task, t._rows, t.training = sorted(saved.contexts)[0], [], False
        t._eval_rng = np.random.default_rng(5)
    mu, var = mean.posterior()
    np.testing.assert_array_equal(mean._latent(), mu)
    first = saved._latent()
    assert not np.allclose(first, mu)
    saved._eval_rng = np.random.default_rng(5)
    np.testing.assert_array_equal(saved._latent(), first)


def test_posterior_sampling_at_test_time_is_reproducible_per_run_seed(trained_dir, tmp_path):
    assert _designed(trained_dir, tmp_path, "a", 4) == _designed(trained_dir, tmp_path, "b", 4)


def test_teacher_option_flag_reaches_a_loaded_teacher(trained_dir, tmp_path):
    import yaml
    from click.testing import CliRunner

    from utsd.cli import main

    base = [
        "run",
        "--teacher",
        "meta",
        "--teacher-checkpoint",
        str(trained_dir),
        "--student",
        "a2c:n_envs=2",
        "--budget",
        "64",
        "--horizon",
        "2",
        "--eval-episodes",
        "5",
        "--no-progress",
    ]
    res = CliRunner().invoke(
        main, [*base, "--teacher-option", "eval_latent=mean", "--out", str(tmp_path / "mean")]
    )
    assert res.exit_code == 0, res.output
    saved = yaml.safe_load((tmp_path / "mean" / "config.yaml").read_text())
    assert saved["teacher_options"] == {"eval_latent": "mean"}
    for bad, message in (
        ("eval_latent=mode", "eval_latent"),
        ("eval_latent", "KEY=VALUE"),
        ("latent=3", "bad option"),
    ):
        res = CliRunner().invoke(
            main, [*base, "--teacher-option", bad, "--out", str(tmp_path / "bad")]
        )
        assert res.exit_code == 2 and message in res.output, res.output
    res = CliRunner().invoke(
        main,
        [
            "compare",
            "--teachers",
            "meta",
            "--teacher-option",
            "eval_latent=mean",
            "--out",
            str(tmp_path / "cmp"),
        ],
    )
    assert res.exit_code == 2 and "NAME.KEY=VALUE" in res.output
