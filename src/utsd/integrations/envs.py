"""Gymnasium envs whose environment is the one a utsd teacher chose: :class:`TeacherEnv` (one
env) and :class:`TeacherVecEnv` (``n_envs`` envs stepped together, gymnasium's vector API).

Both build the environment of the teacher's current θ from an :class:`EnvFamily` (or from the
user's ``make_env(theta)``), count the student's steps and, once B steps are trained on θ, say
that a validation pass is due. The pass (:meth:`TeacherVecEnv.validate`) measures the
validation set with the user's policy in the family's batched rollout, tells the teacher and
switches θ; at H, or once the student is competent, the env is :attr:`~TeacherVecEnv.done`.
The teacher is driven through the ask/tell session (:class:`~utsd.integrations.loop.TeacherLoop`),
exactly as ``utsd run`` drives it.

A loop of one's own, with the vector form::

    envs = TeacherVecEnv("dr", "bitflip", n_envs=8, seed=0, policy=act)
    obs, _ = envs.reset()                   # measures the untrained student, sets θ₁
    while not envs.done:
        ...                                 # collect steps with envs.step(actions), update
        if envs.validation_due:
            obs = envs.validate(act)        # measure, tell, next θ (new episodes)

No stable-baselines3 import is needed for them (a family's default vector env is SB3-style
inside, which these envs translate to gymnasium's API).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector.utils import batch_space

from utsd.domains import EnvFamily, Theta
from utsd.errors import UTSDError
from utsd.integrations.loop import (
    MakeEnv,
    OwnEnvFamily,
    Policy,
    TeacherLoop,
    resolve_family,
)
from utsd.runtime.seeding import derive_seed


def env_family(family: EnvFamily | None, make_env: MakeEnv | None) -> EnvFamily | None:
    """The family the student's envs come from: ``family`` itself, or its θ space with the
    user's ``make_env``."""
    if make_env is None or family is None:
        return family
    return OwnEnvFamily(family, make_env)


def session_family(teacher: Any, family: EnvFamily | str | None) -> EnvFamily | None:
    """The family given, else the family of a loaded teacher or session (None: not known
    before the teacher is loaded)."""
    fam = resolve_family(family)
    if fam is None:
        fam = getattr(teacher, "family", None)
    return fam


class ThetaVec:
    """``n_envs`` envs of a family, all set to one θ, built with the seeds of utsd's own SB3
    student for ``student_seed`` (so a model seeded alike trains on the same episodes as in
    ``utsd run``): Domain-Randomized θ until the teacher's first, then the teacher's θ in
    every env. The family's vector env is SB3-style (auto-reset in the same step)."""

    def __init__(self, family: EnvFamily, n_envs: int, student_seed: int):
        if isinstance(n_envs, bool) or not isinstance(n_envs, int | np.integer) or n_envs < 1:
            raise UTSDError(f"n_envs={n_envs!r} must be a positive integer")
        self.family, self.num_envs = family, int(n_envs)
        rng = np.random.default_rng(student_seed)
        thetas = [family.sample(rng) for _ in range(self.num_envs)]
        self.inner = family.make_vec(thetas, seed=int(rng.integers(2**31 - 1)))
        #: The first observations of the envs just switched to a new θ, until they are stepped.
        self.fresh: np.ndarray | None = None

    def switch(self, theta: Theta) -> np.ndarray:
        """Every env to θ, new episodes; their first observations."""
        self.fresh = self.inner.set_thetas([theta] * self.num_envs)
        return self.fresh

    def reset(self) -> np.ndarray:
        """New episodes; right after a switch, the switch's (no second reset, so the envs'
        random streams stay those of ``utsd run``)."""
        if self.fresh is not None:
            return self.fresh
        return self.inner.reset()

    def seed(self, seed: int | None) -> Any:
        return self.inner.seed(seed)

    def step(self, actions: np.ndarray):
        """SB3-style ``(obs, rewards, dones, infos)``."""
        self.fresh = None
        self.inner.step_async(actions)
        return self.inner.step_wait()

    def close(self) -> None:
        self.inner.close()


class TeacherVecEnv(gym.vector.VectorEnv):
    """``n_envs`` envs at the teacher's current θ, with gymnasium's vector API.

    ``teacher``: a teacher's name (``human``, ``dr``, ...), a trained teacher's checkpoint
    directory, ``utsd.load_teacher(...)`` or a started session; ``family``: an
    :class:`EnvFamily` or a domain name (default: the teacher's); ``seed``: the run seed, as
    ``utsd run --seed`` (the teacher's stream; the envs' is ``student_seed``, by default
    ``utsd run``'s student seed for it); ``policy``: the default policy to measure the student
    with (``obs (N, ...) -> actions (N, ...)``; ``batched=False`` for ``obs -> action``);
    ``make_env``: the user's own ``make_env(theta)`` (θ as the family's JSON value) instead of
    the family's; ``validation_set``, ``mdp``, ``student``, ``teacher_options``: as for
    :meth:`~utsd.experiments.design.DesignTeacher.start`.

    Episodes auto-reset in the step that ends them (gymnasium's same-step mode): the returned
    observation is the next episode's first, ``infos["final_obs"]`` holds the last (where
    ``infos["_final_obs"]``), and ``infos["episode"]`` the return ``r`` and length ``l``.
    """

    metadata = {"autoreset_mode": gym.vector.AutoresetMode.SAME_STEP}

    def __init__(
        self,
        teacher: Any,
        family: EnvFamily | str | None = None,
        *,
        n_envs: int = 1,
        seed: int = 0,
        student_seed: int | None = None,
        policy: Policy | None = None,
        batched: bool = True,
        make_env: MakeEnv | None = None,
        validation_set: Any = "default",
        mdp: Mapping[str, Any] | None = None,
        student: str = "external",
        teacher_options: Mapping[str, Any] | None = None,
    ):
        fam = session_family(teacher, family)
        own = env_family(fam, make_env)
        self.loop = TeacherLoop(
            teacher,
            fam,
            seed=seed,
            policy=policy,
            batched=batched,
            env_family=own,
            validation_set=validation_set,
            mdp=mdp,
            student=student,
            teacher_options=teacher_options,
        )
        if own is None:
            own = env_family(self.loop.family, make_env)
            self.loop.env_family = own
        self.family = self.loop.family
        self.student_seed = derive_seed(seed, "student") if student_seed is None else student_seed
        self.vec = ThetaVec(own, n_envs, self.student_seed)
        self.num_envs = self.vec.num_envs
        self.single_observation_space = self.family.observation_space
        self.single_action_space = self.family.action_space
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self._returns = np.zeros(self.num_envs)
        self._lengths = np.zeros(self.num_envs, dtype=np.int64)
        self._obs: np.ndarray | None = None

    # ----------------------------------------------------------------- state
    @property
    def session(self):
        """The ask/tell session the teacher is driven through."""
        return self.loop.session

    @property
    def budget(self) -> int:
        return self.loop.budget

    @property
    def done(self) -> bool:
        """The teacher's sequence is over (competent, or H environments trained)."""
        return self.loop.done

    @property
    def validation_due(self) -> bool:
        """B steps trained on the current θ: call :meth:`validate` (at the end of the
        current rollout, after the update)."""
        return self.loop.due

    @property
    def theta(self) -> Any:
        """The current θ (the family's JSON value), None before the first and after the last."""
        return self.loop.theta_json

    def summary(self) -> dict[str, Any]:
        return self.loop.summary()

    # ----------------------------------------------------------------- gymnasium API
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        """New episodes at the current θ; the first reset measures the untrained student with
        the policy (``options={"policy": fn}`` or the env's) and sets the teacher's first θ."""
        if seed is not None:
            self.vec.seed(int(seed))
        policy = (options or {}).get("policy")
        if not self.loop.started:
            theta = self.loop.start(policy)
            obs = self.vec.switch(theta) if theta is not None else self.vec.reset()
        elif self.loop.due:
            raise UTSDError("a validation pass is due: call envs.validate(policy), not reset()")
        else:
            obs = self.vec.reset()
        self._returns[:] = 0.0
        self._lengths[:] = 0
        self._obs = obs
        return obs, {}

    def step(self, actions):
        loop = self.loop
        if not loop.started:
            raise UTSDError("call envs.reset() first: it measures the untrained student")
        if loop.done:
            raise UTSDError("the teacher's sequence is over (envs.done): stop training")
        # stepping on while a pass is due finishes the loop's rollout on θ (utsd's own SB3
        # student trains whole rollouts too); the steps are counted
        obs, rewards, dones, infos = self.vec.step(np.asarray(actions))
        loop.count(self.num_envs)
        rewards = np.asarray(rewards, dtype=np.float64)
        dones = np.asarray(dones, dtype=bool)
        limit = np.array([bool(i.get("TimeLimit.truncated", False)) for i in infos])
        terminations, truncations = dones & ~limit, dones & limit
        self._returns += rewards
        self._lengths += 1
        info: dict[str, Any] = {}
        if dones.any():
            final = np.zeros_like(obs)
            for i in np.flatnonzero(dones):
                final[i] = infos[i].get("terminal_observation", obs[i])
            info["final_obs"], info["_final_obs"] = final, dones.copy()
            info["episode"] = {
                "r": np.where(dones, self._returns, 0.0),
                "l": np.where(dones, self._lengths, 0),
            }
            info["_episode"] = dones.copy()
            success = np.array([bool(i.get("is_success", False)) for i in infos])
            info["is_success"], info["_is_success"] = success & dones, dones.copy()
            self._returns[dones] = 0.0
            self._lengths[dones] = 0
        if loop.due:
            info["validation_due"] = True
        self._obs = obs
        return obs, rewards, terminations, truncations, info

    def validate(self, policy: Policy | None = None) -> np.ndarray | None:
        """The validation pass: measure the student with ``policy`` (default the env's), tell
        the teacher, switch every env to the next θ; return their first observations (once
        the sequence is over, the last observations, and :attr:`done` is True)."""
        theta = self.loop.validate(policy)
        self._returns[:] = 0.0
        self._lengths[:] = 0
        self._obs = self._obs if theta is None else self.vec.switch(theta)
        return self._obs

    def close_extras(self, **kwargs: Any) -> None:
        vec = getattr(self, "vec", None)  # None where __init__ failed
        if vec is not None:
            vec.close()


class TeacherEnv(gym.Env):
    """One env at the teacher's current θ (a plain ``gymnasium.Env``).

    The arguments are :class:`TeacherVecEnv`'s. The step that completes B steps on θ ends the
    episode (``truncated``, ``info["validation_due"]``); the next :meth:`reset` runs the
    validation pass with the env's policy (or :meth:`validate` runs it with another) and
    starts an episode of the next θ. Once the sequence is over, :attr:`done` is True and
    ``reset`` refuses.
    """

    metadata = {"render_modes": []}

    def __init__(
        self,
        teacher: Any,
        family: EnvFamily | str | None = None,
        *,
        seed: int = 0,
        student_seed: int | None = None,
        policy: Policy | None = None,
        batched: bool = True,
        make_env: MakeEnv | None = None,
        validation_set: Any = "default",
        mdp: Mapping[str, Any] | None = None,
        student: str = "external",
        teacher_options: Mapping[str, Any] | None = None,
    ):
        fam = session_family(teacher, family)
        self.loop = TeacherLoop(
            teacher,
            fam,
            seed=seed,
            policy=policy,
            batched=batched,
            env_family=env_family(fam, make_env),
            validation_set=validation_set,
            mdp=mdp,
            student=student,
            teacher_options=teacher_options,
        )
        if fam is None:
            self.loop.env_family = env_family(self.loop.family, make_env)
        self.family = self.loop.family
        self.observation_space = self.family.observation_space
        self.action_space = self.family.action_space
        seed_ = derive_seed(seed, "student") if student_seed is None else student_seed
        self._seeds = np.random.default_rng(seed_)
        self._env: gym.Env | None = None

    @property
    def session(self):
        return self.loop.session

    @property
    def done(self) -> bool:
        return self.loop.done

    @property
    def validation_due(self) -> bool:
        return self.loop.due

    @property
    def theta(self) -> Any:
        return self.loop.theta_json

    def summary(self) -> dict[str, Any]:
        return self.loop.summary()

    def _build(self, theta: Theta | None) -> None:
        if self._env is not None:
            self._env.close()
        self._env = None if theta is None else self.loop.env_family.make_env(theta)

    def validate(self, policy: Policy | None = None) -> Any:
        """The validation pass (measure, tell, next θ); the new θ, None once the sequence is
        over. The next :meth:`reset` starts an episode of it."""
        self._build(self.loop.validate(policy))
        return self.loop.theta_json

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        if seed is not None:
            self._seeds = np.random.default_rng(seed)
        policy = (options or {}).get("policy")
        if not self.loop.started:
            self._build(self.loop.start(policy))
        elif self.loop.due:
            self.validate(policy)
        if self.loop.done:
            raise UTSDError("the teacher's sequence is over (env.done): stop training")
        return self._env.reset(seed=int(self._seeds.integers(2**31 - 1)))

    def step(self, action):
        if self._env is None or self.loop.done:
            over = "the teacher's sequence is over (env.done)"
            raise UTSDError(over if self.loop.done else "call reset() first")
        if self.loop.due:
            raise UTSDError("a validation pass is due: call reset() (or validate(policy)) first")
        obs, reward, terminated, truncated, info = self._env.step(action)
        info = dict(info)
        if self.loop.count(1):
            truncated = truncated or not terminated
            info["validation_due"] = True
        info["theta"] = self.loop.theta_json
        return obs, reward, terminated, truncated, info

    def close(self) -> None:
        if self._env is not None:
            self._env.close()
            self._env = None
