"""How fast utsd trains and evaluates students, against the plain SB3 loop, in one run.

Three pipelines teach the same student spec (the family's calibrated PPO defaults unless
``--student`` overrides them) the human-designed Bit-Flipping sequence, one teacher episode per
seed: ``--budget`` steps on each of the first ``--horizon`` tasks, with a measurement of the
validation + test sets (``--eval-episodes`` greedy episodes per env) before the first task and
after every task, as the teacher MDP does.

- ``plain``: the loop an SB3 user writes: one ``PPO`` model; for each θ a ``DummyVecEnv`` of
  single gymnasium envs (``family.make_env``), ``model.set_env``,
  ``model.learn(B, reset_num_timesteps=False)``, then ``evaluate_policy`` once per validation
  env and once per test env;
- ``utsd-sb3``: utsd's path with the same SB3 algorithm: ``SB3Student`` on the natively batched
  ``BitFlipVecEnv`` and one batched rollout per measurement (``run_sequence``);
- ``utsd-batched``: ``--population`` students of the same spec in utsd's population-batched
  backend (PPO or DQN), taught in lockstep by ``VecTeacherMDP``; its wall time per teacher
  episode is the population's wall time divided by the population size (one core).

Seeds of ``plain`` and ``utsd-sb3`` are interleaved so both see the same machine load. The
learning check compares final normalized test scores (scored by the family on the same fixed
episodes for every pipeline, outside the timed region) with Mann-Whitney U and Welch t-tests.
Then: evaluation speed-up (per-env ``evaluate_policy`` vs one batched rollout), 1 vs 2 worker
processes through ``runtime.executor``, peak memory per worker, and the ceiling: steps/s of the
bare forward/backward passes a PPO update needs at the same sizes.

    python benchmarks/bench_students.py                # the full benchmark (docs/results.md)
    python benchmarks/bench_students.py --quick        # a ~2-minute smoke run
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
import warnings
from typing import Any

import numpy as np
import torch
from scipy import stats
from stable_baselines3.common.evaluation import evaluate_policy
from stable_baselines3.common.vec_env import DummyVecEnv

from utsd.domains import make_family
from utsd.experiments.run import run_sequence
from utsd.runtime import derive_seed, setup_process
from utsd.runtime.executor import ProcessExecutor
from utsd.runtime.memory import peak_rss_mib
from utsd.students import SB3Student, parse_spec, resolve_algorithm
from utsd.students.batched import (
    PPOPopulation,
    batched_adam_step,
    clip_coefficients,
    make_population,
    towers_forward,
)
from utsd.students.ppo_ops import ppo_gradients
from utsd.students.sb3 import AbsoluteLinearEpsilon
from utsd.teacher_mdp import TeacherMDPConfig
from utsd.teachers import make_teacher
from utsd.vec_teacher_mdp import VecTeacherMDP

FINAL_EPISODES = 100  # episodes per test env of the final normalized score (not timed)
FINAL_SEED = 777


def final_test_score(family, policy) -> float:
    """Mean normalized score on the test set, on fixed episodes shared by every pipeline."""
    result = family.rollout(policy, family.test_set(), FINAL_EPISODES, FINAL_SEED)
    return float(family.score(result).mean())


def sb3_greedy(model):
    def act(obs: np.ndarray) -> np.ndarray:
        with torch.no_grad():
            return model.policy.predict(obs, deterministic=True)[0]

    return act


# --------------------------------------------------------------------------- pipelines
def plain_episode(job: dict[str, Any]) -> dict[str, Any]:
    """One teacher episode in the plain SB3 loop (with denormals flushed, as every utsd
    process, unless the job says otherwise: an SB3 user's process keeps them)."""
    setup_process(1)
    torch.set_flush_denormal(job.get("plain_flush_denormal", True))
    try:
        return _plain_episode(job)
    finally:
        torch.set_flush_denormal(True)


def _plain_episode(job: dict[str, Any]) -> dict[str, Any]:
    family = make_family(job["domain"])
    spec = parse_spec(job["student"], family.student_defaults).with_seed(job["seed"])
    sequence = family.human_sequence()[: job["horizon"]]
    val, test = family.default_validation_set(), family.test_set()
    cls = resolve_algorithm(spec.algo)

    def vec_for(theta):
        return DummyVecEnv([lambda: family.make_env(theta)] * spec.n_envs)

    start, cpu_start = time.perf_counter(), time.process_time()
    model = cls(
        "MlpPolicy",
        vec_for(sequence[0]),
        learning_rate=spec.lr,
        seed=spec.seed,
        policy_kwargs={"net_arch": list(spec.net)},
        device="cpu",
        verbose=0,
        **dict(spec.hyper),
    )
    if spec.explore_steps is not None:  # the spec's ε schedule over the whole sequence
        model.exploration_schedule = AbsoluteLinearEpsilon(
            model, model.exploration_initial_eps, model.exploration_final_eps, spec.explore_steps
        )
    train_s = eval_s = train_cpu = 0.0

    def measure() -> None:
        for theta in val + test:
            env = DummyVecEnv([lambda theta=theta: family.make_env(theta)])
            env.seed(job["eval_seed"])
            evaluate_policy(model, env, n_eval_episodes=job["eval_episodes"], deterministic=True)

    t = time.perf_counter()
    measure()
    eval_s += time.perf_counter() - t
    for theta in sequence:
        t, c = time.perf_counter(), time.process_time()
        env = vec_for(theta)
        env.seed(derive_seed(spec.seed, "env", int(theta[0])))
        model.set_env(env)
        model.learn(job["budget"], reset_num_timesteps=False)
        train_s += time.perf_counter() - t
        train_cpu += time.process_time() - c
        t = time.perf_counter()
        measure()
        eval_s += time.perf_counter() - t
    wall, cpu = time.perf_counter() - start, time.process_time() - cpu_start
    return {
        "wall_s": wall,
        "cpu_s": cpu,
        "train_s": train_s,
        "train_cpu_s": train_cpu,
        "eval_s": eval_s,
        "steps": int(model.num_timesteps),
        "final_test_score": final_test_score(family, sb3_greedy(model)),
        "peak_rss_mib": peak_rss_mib(),
    }


def utsd_sb3_episode(job: dict[str, Any]) -> dict[str, Any]:
    """One teacher episode through utsd's teacher MDP with an SB3Student."""
    setup_process(1)
    family = make_family(job["domain"])
    spec = parse_spec(job["student"], family.student_defaults).with_seed(job["seed"])
    cfg = TeacherMDPConfig(
        budget=job["budget"],
        horizon=job["horizon"],
        eval_episodes=job["eval_episodes"],
        eval_seed=job["eval_seed"],
        epsilon=0.0,
    )
    start, cpu_start = time.perf_counter(), time.process_time()
    student = SB3Student(family, spec)
    teacher = make_teacher("human", family)
    summary = run_sequence(family, teacher, student, cfg, seed=job["seed"])
    wall, cpu = time.perf_counter() - start, time.process_time() - cpu_start
    return {
        "wall_s": wall,
        "cpu_s": cpu,
        "steps": summary["student_steps"],
        "final_test_score": final_test_score(family, student.policy()),
        "peak_rss_mib": peak_rss_mib(),
    }


def utsd_batched_population(job: dict[str, Any]) -> dict[str, Any]:
    """``population`` teacher episodes in lockstep with the batched backend."""
    setup_process(1)
    family = make_family(job["domain"])
    spec = parse_spec(job["student"], family.student_defaults)
    cfg = TeacherMDPConfig(
        budget=job["budget"],
        horizon=job["horizon"],
        eval_episodes=job["eval_episodes"],
        eval_seed=job["eval_seed"],
        epsilon=0.0,
    )
    seeds = [derive_seed(s, "batched") for s in range(job["population"])]
    start, cpu_start = time.perf_counter(), time.process_time()
    pop = make_population(family, spec, seeds)
    # Training time is timed around the population's learn calls, as the plain loop's is
    # around model.learn.
    train = {"wall": 0.0, "cpu": 0.0}
    population_learn = pop.learn

    def timed_learn(thetas, steps):
        t, c = time.perf_counter(), time.process_time()
        try:
            return population_learn(thetas, steps)
        finally:
            train["wall"] += time.perf_counter() - t
            train["cpu"] += time.process_time() - c

    pop.learn = timed_learn
    vec = VecTeacherMDP(family, pop, family.default_validation_set(), cfg)
    vec.reset()
    actions = [family.encode(t) for t in family.human_sequence()[: job["horizon"]]]
    for a in actions:
        vec.step([a] * pop.size)
    wall, cpu = time.perf_counter() - start, time.process_time() - cpu_start
    # The measurement share of the time: one more measurement of every member, timed.
    t, c = time.perf_counter(), time.process_time()
    vec.reset()
    measure_s, measure_cpu = time.perf_counter() - t, time.process_time() - c
    return {
        "wall_s": wall,
        "cpu_s": cpu,
        "steps": int(pop.steps.sum()),
        "train_s": train["wall"],
        "train_cpu_s": train["cpu"],
        "eval_s": measure_s * (len(actions) + 1),
        "eval_cpu_s": measure_cpu * (len(actions) + 1),
        "final_test_scores": [final_test_score(family, pop.policy(i)) for i in range(pop.size)],
        "peak_rss_mib": peak_rss_mib(),
    }


# --------------------------------------------------------------------------- parts
def evaluation_speedup(family, spec, episodes: int, repeats: int) -> dict[str, Any]:
    """Per-env ``evaluate_policy`` on validation + test vs one batched rollout, same student."""
    student = SB3Student(family, spec)
    student.learn(family.human_sequence()[0], spec.n_envs * 64)
    thetas = family.default_validation_set() + family.test_set()
    per_env, batched = [], []  # (wall, CPU) seconds per repeat
    for _ in range(repeats):
        t, c = time.perf_counter(), time.process_time()
        for theta in thetas:
            env = DummyVecEnv([lambda theta=theta: family.make_env(theta)])
            env.seed(0)
            evaluate_policy(student.model, env, n_eval_episodes=episodes, deterministic=True)
        per_env.append((time.perf_counter() - t, time.process_time() - c))
        t, c = time.perf_counter(), time.process_time()
        student.evaluate(thetas, episodes, seed=0)
        batched.append((time.perf_counter() - t, time.process_time() - c))
    pe = [statistics.median(x) for x in zip(*per_env)]
    ba = [statistics.median(x) for x in zip(*batched)]
    return {
        "envs": len(thetas),
        "episodes_per_env": episodes,
        "evaluate_policy_s": pe,
        "batched_rollout_s": ba,
        "speedup_wall": pe[0] / ba[0],
        "speedup_cpu": pe[1] / ba[1],
    }


def _warm_worker(job: dict[str, Any]) -> int:
    """A tiny episode (imports, first torch calls), then a pause so each worker takes one."""
    utsd_sb3_episode({**job, "seed": 0, "budget": 64, "horizon": 1, "eval_episodes": 1})
    time.sleep(1.0)
    return 0


def worker_scaling(job: dict[str, Any], jobs: int) -> dict[str, Any]:
    """Teacher episodes/hour (utsd-sb3) with 1 and 2 worker processes.

    ``cold``: the pool is started inside the timed region, as a one-off ``map`` pays it;
    ``warm``: the workers were started and ran one tiny episode each before timing, as in a
    long run (``with ProcessExecutor(...)`` keeps one pool for every batch).
    """
    out: dict[str, Any] = {}
    for workers in (1, 2):
        batch = [{**job, "seed": 100 + i} for i in range(jobs)]
        t = time.perf_counter()
        results = [r for _, r in ProcessExecutor(workers).map(utsd_sb3_episode, batch)]
        cold = time.perf_counter() - t
        with ProcessExecutor(workers) as ex:
            list(ex.map(_warm_worker, [job] * workers))
            t = time.perf_counter()
            warm_results = [r for _, r in ex.map(utsd_sb3_episode, batch)]
            warm = time.perf_counter() - t
        out[f"workers_{workers}"] = {
            "episodes": jobs,
            "wall_s": cold,
            "warm_wall_s": warm,
            "episodes_per_hour": 3600.0 * jobs / cold,
            "warm_episodes_per_hour": 3600.0 * jobs / warm,
            "peak_rss_mib_max": max(r["peak_rss_mib"] for r in results + warm_results),
        }
    for kind in ("", "warm_"):
        out[f"{kind}ratio_2_vs_1"] = (
            out["workers_2"][f"{kind}episodes_per_hour"]
            / out["workers_1"][f"{kind}episodes_per_hour"]
        )
    return out


def lockstep_worker_scaling(job: dict[str, Any], batches: int, population: int) -> dict[str, Any]:
    """Teacher episodes/hour of batched training rounds (``train-teacher`` with the batched
    backend): ``batches`` lockstep batches of ``population`` students, each a job for
    ``lockstep_job`` acting with a fresh meta-teacher, on 1 and on 2 warm workers."""
    from utsd.experiments.jobs import lockstep_job
    from utsd.teachers import make_teacher

    family = make_family(job["domain"])
    teacher = make_teacher("meta", family)
    validation = family.default_validation_set()
    teacher.build(len(validation))
    mdp = {
        "budget": job["budget"],
        "horizon": job["horizon"],
        "eval_episodes": job["eval_episodes"],
        "eval_seed": job["eval_seed"],
    }
    jobs = [
        {
            "domain": job["domain"],
            "domain_options": {},
            "teacher": "meta",
            "teacher_options": {},
            "policy_state": teacher.policy_state(),
            "student": parse_spec(job["student"], family.student_defaults).to_dict(),
            "mdp": mdp,
            "validation_set": validation,
            "student_seeds": [derive_seed(b, "student", i) for i in range(population)],
            "episode_seeds": [derive_seed(b, "episode", i) for i in range(population)],
        }
        for b in range(batches)
    ]
    out: dict[str, Any] = {"batches": batches, "population": population}
    for workers in (1, 2):
        with ProcessExecutor(workers) as ex:
            list(ex.map(_warm_worker, [job] * workers))
            t = time.perf_counter()
            list(ex.map(lockstep_job, jobs))
            wall = time.perf_counter() - t
        out[f"workers_{workers}"] = {
            "wall_s": wall,
            "episodes_per_hour": 3600.0 * batches * population / wall,
        }
    out["ratio_2_vs_1"] = (
        out["workers_2"]["episodes_per_hour"] / out["workers_1"]["episodes_per_hour"]
    )
    return out


def _time(fn, repeats: int) -> float:
    """CPU seconds per call (the machine may be shared: wall time would count others' work)."""
    fn()
    t = time.process_time()
    for _ in range(repeats):
        fn()
    return (time.process_time() - t) / repeats


def ceiling(family, spec, population: int, repeats: int) -> dict[str, Any]:
    """Student steps/s if a PPO student cost only its forward/backward passes, gradient
    clipping and Adam steps.

    Per rollout of n_steps · n_envs steps: n_steps forward passes on n_envs observations, and
    n_epochs · ⌈n_steps · n_envs / batch_size⌉ minibatch updates (forward, backward, Adam).
    ``single``: one torch MLP pair (policy and value towers) per student, as SB3 builds it;
    ``batched``: utsd's stacked towers for ``population`` students at once, with the backend's
    hand-derived gradients and flat fused Adam; ``batched_autograd``: the same stacked towers
    differentiated by autograd (the backend before its gradients were written out).
    """
    hyper = {"n_steps": 2048, "batch_size": 64, "n_epochs": 10, **dict(spec.hyper)}
    obs_dim = int(np.prod(family.observation_space.shape))
    n_act = int(family.action_space.n)
    per_rollout = hyper["n_steps"] * spec.n_envs
    updates = hyper["n_epochs"] * -(-per_rollout // hyper["batch_size"])
    bs = hyper["batch_size"]

    def mlp(out: int) -> torch.nn.Sequential:
        sizes = [obs_dim, *spec.net]
        layers: list[torch.nn.Module] = []
        for a, b in zip(sizes[:-1], sizes[1:]):
            layers += [torch.nn.Linear(a, b), torch.nn.Tanh()]
        return torch.nn.Sequential(*layers, torch.nn.Linear(sizes[-1], out))

    pi, vf = mlp(n_act), mlp(1)
    opt = torch.optim.Adam([*pi.parameters(), *vf.parameters()], lr=spec.lr, eps=1e-5)
    x_mb, x_env = torch.rand(bs, obs_dim), torch.rand(spec.n_envs, obs_dim)

    def single_update() -> None:
        opt.zero_grad()
        (pi(x_mb).logsumexp(-1).mean() + vf(x_mb).mean()).backward()
        torch.nn.utils.clip_grad_norm_([*pi.parameters(), *vf.parameters()], 0.5)
        opt.step()

    def single_forward() -> None:
        with torch.no_grad():
            pi(x_env), vf(x_env)

    pop = PPOPopulation(family, spec, list(range(population)))
    xb_mb = torch.rand(population, bs, obs_dim)
    xb_env = torch.rand(population, spec.n_envs, obs_dim)
    ab_mb = torch.randint(0, n_act, (population, bs))
    zeros = torch.zeros(population, bs)
    every = torch.arange(population)

    def batched_update() -> None:  # what PPOPopulation does per minibatch
        with torch.no_grad():
            grads = ppo_gradients(
                xb_mb, ab_mb, zeros, zeros + 1.0, zeros, pop.params, 0.2, 0.0, 0.5
            )
            pop.apply_gradients(every, True, 0.5, pop.flat_gradients(grads))

    auto_update = _autograd_update(
        pop.params,
        lambda w: (lambda out: out[0].logsumexp(-1).mean(-1) + out[1].mean(-1))(
            towers_forward(xb_mb, w)
        ),
        0.5,
        spec.lr,
        1e-5,
    )

    def batched_forward() -> None:
        with torch.no_grad():
            towers_forward(xb_env, pop.params)

    t_forward = hyper["n_steps"] * _time(batched_forward, repeats)
    t_single = updates * _time(single_update, repeats) + hyper["n_steps"] * _time(
        single_forward, repeats
    )
    t_batched = updates * _time(batched_update, repeats) + t_forward
    t_auto = updates * _time(auto_update, repeats) + t_forward
    return {
        "single_steps_per_s": per_rollout / t_single,
        "batched_steps_per_s": population * per_rollout / t_batched,
        "batched_autograd_steps_per_s": population * per_rollout / t_auto,
        "population": population,
    }


def _autograd_update(weights, loss_fn, max_norm: float, lr: float, eps: float):
    """One batched update the way autograd does it: stacked leaf copies of ``weights``, the
    summed per-member loss ``loss_fn(leaves)`` (one value per member) backward, per-member
    clipping and the batched Adam step."""
    leaves = [w.detach().clone().requires_grad_(True) for w in weights]
    m = [torch.zeros_like(w) for w in leaves]
    v = [torch.zeros_like(w) for w in leaves]
    step = torch.zeros(leaves[0].shape[0])

    def update() -> None:
        for w in leaves:
            w.grad = None
        loss_fn(leaves).sum().backward()
        with torch.no_grad():
            grads = [w.grad for w in leaves]
            coef = clip_coefficients(grads, max_norm)
            grads = [g * coef.view((-1,) + (1,) * (g.dim() - 1)) for g in grads]
            step.add_(1.0)
            batched_adam_step(leaves, grads, m, v, step, lr, eps=eps)

    return update


def dqn_ceiling(family, spec, population: int, repeats: int) -> dict[str, Any]:
    """Student steps/s if a DQN student cost only, per env step, one Q forward on its envs'
    observations and one update (online and target forward on a minibatch, Huber loss,
    backward, clipping, Adam): ``single`` as SB3 builds it, ``batched`` for ``population``
    students in utsd's stacked Q-networks."""
    from utsd.students.dqn_ops import dqn_gradients, huber_loss, q_forward

    hyper = {"batch_size": 32, **dict(spec.hyper)}
    obs_dim = int(np.prod(family.observation_space.shape))
    n_act = int(family.action_space.n)
    bs = hyper["batch_size"]

    def mlp() -> torch.nn.Sequential:
        sizes = [obs_dim, *spec.net]
        layers: list[torch.nn.Module] = []
        for a, b in zip(sizes[:-1], sizes[1:]):
            layers += [torch.nn.Linear(a, b), torch.nn.ReLU()]
        return torch.nn.Sequential(*layers, torch.nn.Linear(sizes[-1], n_act))

    q, q_target = mlp(), mlp()
    opt = torch.optim.Adam(q.parameters(), lr=spec.lr)
    x_mb, x_env = torch.rand(bs, obs_dim), torch.rand(spec.n_envs, obs_dim)
    a_mb = torch.randint(0, n_act, (bs, 1))

    def single_step() -> None:
        with torch.no_grad():
            q(x_env).argmax(-1)
            y = q_target(x_mb).max(-1).values
        loss = torch.nn.functional.smooth_l1_loss(q(x_mb).gather(1, a_mb).squeeze(1), y)
        opt.zero_grad()
        loss.backward()
        torch.nn.utils.clip_grad_norm_(q.parameters(), 10.0)
        opt.step()

    pop = make_population(family, spec, list(range(population)))
    xb_mb = torch.rand(population, bs, obs_dim)
    xb_env = torch.rand(population, spec.n_envs, obs_dim)
    ab_mb = torch.randint(0, n_act, (population, bs))
    every = torch.arange(population)

    def act_and_target() -> torch.Tensor:
        with torch.no_grad():
            q_forward(xb_env, pop.params).argmax(-1)
            return q_forward(xb_mb, pop.target).max(-1).values

    def batched_step() -> None:  # what DQNPopulation does per env step
        y = act_and_target()
        with torch.no_grad():
            grads = dqn_gradients(xb_mb, ab_mb, y, pop.params)
            pop.apply_gradients(every, True, 10.0, pop.flat_gradients(grads))

    y_fixed = act_and_target()
    auto = _autograd_update(
        pop.params,
        lambda w: huber_loss(
            q_forward(xb_mb, w).gather(-1, ab_mb.unsqueeze(-1)).squeeze(-1), y_fixed
        ),
        10.0,
        spec.lr,
        1e-8,
    )

    def batched_autograd_step() -> None:
        act_and_target()
        auto()

    return {
        "single_steps_per_s": spec.n_envs / _time(single_step, repeats),
        "batched_steps_per_s": population * spec.n_envs / _time(batched_step, repeats),
        "batched_autograd_steps_per_s": population
        * spec.n_envs
        / _time(batched_autograd_step, repeats),
        "population": population,
    }


def compare(a: list[float], b: list[float]) -> dict[str, float]:
    return {
        "mann_whitney_p": float(stats.mannwhitneyu(a, b).pvalue),
        "welch_t_p": float(stats.ttest_ind(a, b, equal_var=False).pvalue),
    }


def describe(xs: list[float]) -> str:
    return (
        f"mean {np.mean(xs):.3f} ± {np.std(xs, ddof=1) if len(xs) > 1 else 0:.3f} "
        f"(n={len(xs)}): " + " ".join(f"{x:.2f}" for x in sorted(xs))
    )


# --------------------------------------------------------------------------- main
def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--domain", default="bitflip")
    ap.add_argument("--student", default="ppo", help="student spec (family defaults fill in)")
    ap.add_argument("--budget", type=int, default=5000, help="student steps per task (B)")
    ap.add_argument("--horizon", type=int, default=12, help="tasks per teacher episode (H)")
    ap.add_argument("--eval-episodes", type=int, default=100)
    ap.add_argument("--seeds", type=int, default=10, help="teacher episodes per pipeline")
    ap.add_argument("--population", type=int, default=16, help="batched students at once")
    ap.add_argument("--worker-jobs", type=int, default=4, help="episodes per worker-count run")
    ap.add_argument("--ceiling-repeats", type=int, default=50)
    ap.add_argument("--skip", default="", help="comma list of: episodes,eval,workers,ceiling")
    ap.add_argument(
        "--quick",
        action="store_true",
        help="B=1024, H=4, 10 eval episodes, 4 seeds, population 8, 2 worker jobs",
    )
    ap.add_argument(
        "--plain-denormals",
        choices=("flush", "keep"),
        default="flush",
        help="the plain loop with denormal floats flushed to zero, as utsd's "
        "processes run (default), or kept, as a plain SB3 process runs",
    )
    ap.add_argument("--json", help="also write the results to this JSON file")
    if "--quick" in (sys.argv[1:] if argv is None else argv):  # explicit flags still win
        ap.set_defaults(
            budget=1024,
            horizon=4,
            eval_episodes=10,
            seeds=4,
            population=8,
            worker_jobs=2,
            ceiling_repeats=10,
        )
    args = ap.parse_args(argv)
    skip = set(filter(None, args.skip.split(",")))
    setup_process(1)
    # evaluate_policy warns that our plain envs have no Monitor; they need none.
    warnings.filterwarnings("ignore", message="Evaluation environment is not wrapped")
    family = make_family(args.domain)
    spec = parse_spec(args.student, family.student_defaults)
    job = {
        "domain": args.domain,
        "student": spec.to_string(),
        "budget": args.budget,
        "horizon": args.horizon,
        "eval_episodes": args.eval_episodes,
        "eval_seed": 12345,
        "plain_flush_denormal": args.plain_denormals == "flush",
    }
    results: dict[str, Any] = {"args": vars(args), "student": spec.to_string()}
    print(
        f"student {spec.to_string()}; B={args.budget}, H={args.horizon}, "
        f"{args.eval_episodes} eval episodes per env; torch threads {torch.get_num_threads()}; "
        f"plain loop denormals: {args.plain_denormals}"
    )

    if "episodes" not in skip:
        plain, ours = [], []
        for seed in range(args.seeds):
            plain.append(plain_episode({**job, "seed": seed}))
            ours.append(utsd_sb3_episode({**job, "seed": seed}))
            print(
                f"  seed {seed}: plain {plain[-1]['wall_s']:.1f}s "
                f"(train {plain[-1]['train_s']:.1f}s, eval {plain[-1]['eval_s']:.1f}s), "
                f"utsd-sb3 {ours[-1]['wall_s']:.1f}s",
                flush=True,
            )
        pop = utsd_batched_population({**job, "population": args.population})
        p_, n_ = args.population, len(plain)

        def per_episode(rows: list[dict[str, Any]], key: str) -> float:
            return float(np.mean([r[key] for r in rows]))

        t_plain, c_plain = per_episode(plain, "wall_s"), per_episode(plain, "cpu_s")
        t_ours, c_ours = per_episode(ours, "wall_s"), per_episode(ours, "cpu_s")
        t_batched, c_batched = pop["wall_s"] / p_, pop["cpu_s"] / p_
        train_sps = {
            "plain_wall": sum(r["steps"] for r in plain) / sum(r["train_s"] for r in plain),
            "plain_cpu": sum(r["steps"] for r in plain) / sum(r["train_cpu_s"] for r in plain),
            "utsd_batched_wall": pop["steps"] / pop["train_s"],
            "utsd_batched_cpu": pop["steps"] / pop["train_cpu_s"],
        }
        s_plain = [r["final_test_score"] for r in plain]
        s_ours = [r["final_test_score"] for r in ours]
        s_batched = pop["final_test_scores"]
        results["episodes"] = {
            "plain": plain,
            "utsd_sb3": ours,
            "utsd_batched": pop,
            "seconds_per_episode": {
                "plain": [t_plain, c_plain],
                "utsd_sb3": [t_ours, c_ours],
                "utsd_batched": [t_batched, c_batched],
            },
            "ratio_wall": {"utsd_sb3": t_plain / t_ours, "utsd_batched": t_plain / t_batched},
            "ratio_cpu": {"utsd_sb3": c_plain / c_ours, "utsd_batched": c_plain / c_batched},
            "train_steps_per_s": train_sps,
            "learning": {
                "utsd_sb3_vs_plain": compare(s_plain, s_ours),
                "utsd_batched_vs_plain": compare(s_plain, s_batched),
            },
        }
        print(
            f"\nTeacher episodes, one process each ({n_} seeds; batched: {p_} students at "
            "once, time divided by {p_}); wall s | CPU s per episode, episodes/h by wall | "
            "by CPU, ratio to plain by wall | by CPU".replace("{p_}", str(p_))
        )
        for name, (t, c) in (
            ("plain SB3 loop", (t_plain, c_plain)),
            ("utsd-sb3", (t_ours, c_ours)),
            (f"utsd-batched x{p_}", (t_batched, c_batched)),
        ):
            print(
                f"  {name:18s} {t:7.1f} | {c:7.1f}   {3600 / t:7.1f} | {3600 / c:7.1f}   "
                f"{t_plain / t:6.2f}x | {c_plain / c:6.2f}x"
            )
        print(
            f"  student training steps/s (wall | CPU): plain {train_sps['plain_wall']:.0f} | "
            f"{train_sps['plain_cpu']:.0f}; utsd-batched x{p_} "
            f"{train_sps['utsd_batched_wall']:.0f} | {train_sps['utsd_batched_cpu']:.0f} "
            f"({train_sps['utsd_batched_wall'] / train_sps['plain_wall']:.1f}x | "
            f"{train_sps['utsd_batched_cpu'] / train_sps['plain_cpu']:.1f}x)"
        )
        print("  final normalized test score")
        print(f"    plain        {describe(s_plain)}")
        print(f"    utsd-sb3     {describe(s_ours)}")
        print(f"    utsd-batched {describe(s_batched)}")
        for name, c in results["episodes"]["learning"].items():
            print(
                f"    {name}: Mann-Whitney U p = {c['mann_whitney_p']:.3f}, "
                f"Welch t p = {c['welch_t_p']:.3f}"
            )
        print(
            f"  peak memory: plain/utsd-sb3 process {peak_rss_mib():.0f} MiB "
            f"(after all runs in it)",
            flush=True,
        )

    if "eval" not in skip:
        ev = evaluation_speedup(family, spec.with_seed(0), args.eval_episodes, repeats=3)
        results["evaluation"] = ev
        print(
            f"\nEvaluation of one student on validation + test ({ev['envs']} envs × "
            f"{ev['episodes_per_env']} episodes)"
        )
        print(
            f"  evaluate_policy per env {ev['evaluate_policy_s'][0]:.3f} s wall, "
            f"{ev['evaluate_policy_s'][1]:.3f} s CPU; one batched rollout "
            f"{ev['batched_rollout_s'][0]:.4f} s wall, {ev['batched_rollout_s'][1]:.4f} s CPU: "
            f"{ev['speedup_wall']:.0f}x | {ev['speedup_cpu']:.0f}x",
            flush=True,
        )

    if "workers" not in skip:
        ws = worker_scaling({**job}, args.worker_jobs)
        results["workers"] = ws
        print(f"\nWorker processes (utsd-sb3, {args.worker_jobs} episodes each)")
        for w in (1, 2):
            r = ws[f"workers_{w}"]
            print(
                f"  {w} worker(s): cold pool {r['wall_s']:.1f} s "
                f"({r['episodes_per_hour']:.1f} episodes/h), warm pool {r['warm_wall_s']:.1f} s "
                f"({r['warm_episodes_per_hour']:.1f} episodes/h), peak memory per worker "
                f"{r['peak_rss_mib_max']:.0f} MiB"
            )
        print(
            f"  2 vs 1: {ws['ratio_2_vs_1']:.2f}x cold, {ws['warm_ratio_2_vs_1']:.2f}x warm",
            flush=True,
        )
        if spec.algo.lower() in ("ppo", "dqn"):
            ls = lockstep_worker_scaling({**job}, 2, args.population)
            results["lockstep_workers"] = ls
            print(
                f"Worker processes (batched training rounds: 2 lockstep batches of "
                f"{args.population} students, a fresh meta-teacher acting)"
            )
            for w in (1, 2):
                r = ls[f"workers_{w}"]
                print(
                    f"  {w} worker(s): {r['wall_s']:.1f} s, {r['episodes_per_hour']:.0f} episodes/h"
                )
            print(f"  2 vs 1: {ls['ratio_2_vs_1']:.2f}x", flush=True)

    algo = spec.algo.lower()
    if "ceiling" not in skip and algo not in ("ppo", "dqn"):
        print("\nCeiling: measured for PPO and DQN students only; skipped")
    elif "ceiling" not in skip:
        fn = ceiling if algo == "ppo" else dqn_ceiling
        ce = fn(family, spec, args.population, args.ceiling_repeats * (20 if algo == "dqn" else 1))
        results["ceiling"] = ce
        print(
            f"\nCeiling: bare forward/backward + clipping + Adam of {algo.upper()} at these "
            "sizes (no env, no rollout bookkeeping)"
        )
        print(
            f"  one student (torch modules, autograd, torch.optim.Adam) "
            f"{ce['single_steps_per_s']:.0f} steps/s; {ce['population']} batched students: "
            f"autograd {ce['batched_autograd_steps_per_s']:.0f} steps/s, hand-derived "
            f"gradients as the backend computes them {ce['batched_steps_per_s']:.0f} steps/s"
        )
        if "episodes" in results:
            tr = results["episodes"]["train_steps_per_s"]
            print(
                f"  by CPU time: plain loop at {tr['plain_cpu'] / ce['single_steps_per_s']:.0%}"
                f" of the one-student ceiling; utsd-batched at "
                f"{tr['utsd_batched_cpu'] / ce['batched_steps_per_s']:.0%} of the batched one"
            )

    if args.json:
        with open(args.json, "w") as fh:
            json.dump(results, fh, indent=1, default=float)
    return 0


if __name__ == "__main__":
    sys.exit(main())
