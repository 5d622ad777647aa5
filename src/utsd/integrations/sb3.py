"""A utsd teacher for any stable-baselines3 (or sb3-contrib) algorithm: :class:`TeacherCallback`
over the envs of :class:`TeacherSB3VecEnv`.

::

    from stable_baselines3 import PPO
    from utsd.integrations.sb3 import TeacherCallback, TeacherSB3VecEnv

    env = TeacherSB3VecEnv("bitflip", n_envs=8, seed=0)      # the teacher sets its θ
    model = PPO("MlpPolicy", env, seed=env.student_seed)
    model.learn(env.max_timesteps, callback=TeacherCallback("dr", "bitflip"))

The callback measures the untrained student when learning starts and sets the teacher's first
θ. Before each rollout it checks whether B steps have been trained on θ; if so it measures the
validation set with the model's greedy policy (``model.policy.predict(obs,
deterministic=True)``), tells the teacher and switches every env to the next θ, as ``utsd
run`` does between two ``learn(B)`` calls of its SB3 student. When the sequence ends
(competence, or H environments) learning stops. The same teacher, seed and student settings
therefore give the sequence and scores of ``utsd run`` (for algorithms whose schedules do not
depend on the length of one ``learn`` call, e.g. PPO with a constant learning rate).

The env alone is also the wrapper for a loop of one's own over SB3 models::

    env.attach(model)                       # measure with this model, switch its observations
    env.start()
    while not env.done:
        model.learn(env.budget, reset_num_timesteps=False)
        env.validate()
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
import torch
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper

from utsd.domains import EnvFamily
from utsd.errors import UTSDError
from utsd.integrations.envs import ThetaVec, env_family
from utsd.integrations.loop import MakeEnv, Policy, TeacherLoop, resolve_family
from utsd.runtime.seeding import derive_seed


def model_policy(model: Any) -> Policy:
    """The greedy policy of an SB3 model, as utsd's SB3 student measures it."""

    def act(obs: np.ndarray) -> np.ndarray:
        with torch.no_grad():
            actions, _ = model.policy.predict(obs, deterministic=True)
        return actions

    return act


class TeacherSB3VecEnv(VecEnv):
    """``n_envs`` envs of ``family`` at the teacher's current θ, as an SB3 ``VecEnv``.

    ``family``: an :class:`EnvFamily` or a domain name; ``seed``: the run seed (``utsd run
    --seed``); ``student_seed``: the envs' seed, by default ``utsd run``'s student seed for
    ``seed`` (seed the model with it, ``seed=env.student_seed``, to train as ``utsd run``
    does); ``make_env``: the user's own ``make_env(theta)``; ``teacher``: the teacher, here or
    in :class:`TeacherCallback` (the other arguments are :class:`TeacherLoop`'s).

    Before the teacher has set its first θ, ``reset`` gives placeholder observations (zeros)
    and ``step`` refuses: the envs are only stepped once the teacher has chosen.
    """

    def __init__(
        self,
        family: EnvFamily | str,
        n_envs: int = 1,
        *,
        seed: int = 0,
        student_seed: int | None = None,
        make_env: MakeEnv | None = None,
        teacher: Any = None,
        validation_set: Any = "default",
        mdp: Mapping[str, Any] | None = None,
        student: str = "external",
        teacher_options: Mapping[str, Any] | None = None,
    ):
        fam = resolve_family(family)
        if fam is None:
            raise UTSDError("TeacherSB3VecEnv needs the family (an EnvFamily or a domain name)")
        self.family = fam
        self.run_seed = seed
        self.student_seed = derive_seed(seed, "student") if student_seed is None else student_seed
        self.vec = ThetaVec(env_family(fam, make_env), n_envs, self.student_seed)
        self.loop: TeacherLoop | None = None
        self.model: Any = None
        self._actions: np.ndarray | None = None
        super().__init__(self.vec.num_envs, fam.observation_space, fam.action_space)
        if teacher is not None:
            self.set_teacher(
                teacher,
                validation_set=validation_set,
                mdp=mdp,
                student=student,
                teacher_options=teacher_options,
            )

    # ----------------------------------------------------------------- the teacher
    def set_teacher(
        self,
        teacher: Any,
        *,
        seed: int | None = None,
        validation_set: Any = "default",
        mdp: Mapping[str, Any] | None = None,
        student: str = "external",
        teacher_options: Mapping[str, Any] | None = None,
    ) -> TeacherLoop:
        """Let ``teacher`` choose this env's θ (once)."""
        if self.loop is not None:
            raise UTSDError("this env has its teacher already: give the teacher once")
        self.loop = TeacherLoop(
            teacher,
            self.family,
            seed=self.run_seed if seed is None else seed,
            env_family=self.vec.family,
            validation_set=validation_set,
            mdp=mdp,
            student=student,
            teacher_options=teacher_options,
        )
        return self.loop

    def _loop(self) -> TeacherLoop:
        if self.loop is None:
            raise UTSDError(
                "this env has no teacher: give TeacherSB3VecEnv(..., teacher=...) or "
                "learn with callback=TeacherCallback(teacher, family)"
            )
        return self.loop

    def attach(self, model: Any) -> None:
        """Measure the student with ``model``'s greedy policy, and hand it the first
        observations of every new θ (as utsd's SB3 student does)."""
        self.model = model
        self._loop().policy = model_policy(model)

    @property
    def done(self) -> bool:
        return self.loop is not None and self.loop.done

    @property
    def validation_due(self) -> bool:
        return self.loop is not None and self.loop.due

    @property
    def budget(self) -> int:
        return self._loop().budget

    @property
    def max_timesteps(self) -> int:
        """H · B, or the family's if no teacher is set yet: enough for a whole sequence where B
        is a multiple of the model's rollout (learning stops earlier at competence)."""
        if self.loop is not None:
            return self.loop.max_steps
        mdp = self.family.defaults().mdp
        return int(mdp["horizon"]) * int(mdp["budget"])

    @property
    def theta(self) -> Any:
        return None if self.loop is None else self.loop.theta_json

    def summary(self) -> dict[str, Any]:
        return self._loop().summary()

    def _switch(self, theta) -> np.ndarray | None:
        if theta is None:
            return None
        obs = self.vec.switch(theta)
        if self.model is not None:
            self.model._last_obs = obs
            self.model._last_episode_starts = np.ones(self.num_envs, dtype=bool)
        return obs

    def start(self, policy: Policy | None = None) -> np.ndarray | None:
        """Measure the untrained student, set the first θ; its first observations."""
        return self._switch(self._loop().start(policy))

    def validate(self, policy: Policy | None = None) -> np.ndarray | None:
        """Measure, tell, switch to the next θ; its first observations (None at the end)."""
        steps = None if self.model is None else int(self.model.num_timesteps)
        return self._switch(self._loop().validate(policy, student_steps=steps))

    # ----------------------------------------------------------------- VecEnv API
    def reset(self) -> np.ndarray:
        if self.loop is None or not self.loop.started:
            space = self.observation_space
            return np.zeros((self.num_envs, *space.shape), dtype=space.dtype)
        return self.vec.reset()

    def step_async(self, actions: np.ndarray) -> None:
        loop = self._loop()
        if not loop.started:
            raise UTSDError(
                "the teacher has not chosen a θ yet: learn with callback=TeacherCallback(...), "
                "or call env.start() first"
            )
        if loop.done and self.model is None:
            raise UTSDError("the teacher's sequence is over (env.done): stop training")
        self._actions = actions

    def step_wait(self):
        if self._loop().done:
            # SB3 takes one step before a callback can stop it: a step that changes nothing
            # (its transition is never trained on)
            n, space = self.num_envs, self.observation_space
            obs = np.zeros((n, *space.shape), dtype=space.dtype)
            return obs, np.zeros(n, np.float32), np.zeros(n, bool), [{} for _ in range(n)]
        obs, rewards, dones, infos = self.vec.step(self._actions)
        self._loop().count(self.num_envs)
        return obs, rewards, dones, infos

    def seed(self, seed: int | None = None) -> Any:
        return self.vec.seed(seed)

    def close(self) -> None:
        self.vec.close()

    def get_attr(self, attr_name: str, indices=None) -> list[Any]:
        return self.vec.inner.get_attr(attr_name, indices)

    def set_attr(self, attr_name: str, value: Any, indices=None) -> None:
        self.vec.inner.set_attr(attr_name, value, indices)

    def env_method(self, method_name: str, *args, indices=None, **kwargs) -> list[Any]:
        return self.vec.inner.env_method(method_name, *args, indices=indices, **kwargs)

    def env_is_wrapped(self, wrapper_class, indices=None) -> list[bool]:
        return self.vec.inner.env_is_wrapped(wrapper_class, indices)


def teacher_env_of(model: Any) -> TeacherSB3VecEnv:
    """The model's :class:`TeacherSB3VecEnv`, or one line saying why it has none."""
    env = model.get_env()
    if isinstance(env, TeacherSB3VecEnv):
        return env
    inner, chain = env, []
    while isinstance(inner, VecEnvWrapper):
        chain.append(type(inner).__name__)
        inner = inner.venv
    if isinstance(inner, TeacherSB3VecEnv):
        raise UTSDError(
            f"TeacherCallback: the model's TeacherSB3VecEnv is wrapped in {', '.join(chain)}; "
            "the teacher switches θ under the model, so give the model the env itself"
        )
    kind = type(env).__name__ if env is not None else "None"
    raise UTSDError(
        f"TeacherCallback: {type(model).__name__}'s env is a {kind}, "
        "not a teacher's env: build the model on "
        "utsd.integrations.sb3.TeacherSB3VecEnv(family, n_envs=...)"
    )


class TeacherCallback(BaseCallback):
    """``model.learn(total_timesteps, callback=TeacherCallback(teacher, family))``: the teacher
    chooses the sequence of the model's :class:`TeacherSB3VecEnv`; learning stops when it ends.

    ``teacher``: a teacher's name, a trained teacher's checkpoint directory, a loaded teacher
    or a session (or None where the env was built with its teacher); ``family``: checked
    against the env's; ``seed``: the run seed (default the env's). After learning,
    :meth:`summary` is the sequence's record, as the ask/tell session's summary.
    """

    def __init__(
        self,
        teacher: Any = None,
        family: EnvFamily | str | None = None,
        *,
        seed: int | None = None,
        validation_set: Any = "default",
        mdp: Mapping[str, Any] | None = None,
        student: str = "external",
        teacher_options: Mapping[str, Any] | None = None,
        verbose: int = 0,
    ):
        super().__init__(verbose)
        self.teacher, self.family = teacher, family
        self.seed = seed
        self.options = {
            "validation_set": validation_set,
            "mdp": mdp,
            "student": student,
            "teacher_options": teacher_options,
        }
        self.env: TeacherSB3VecEnv | None = None
        self._stop = False

    def _init_callback(self) -> None:
        env = teacher_env_of(self.model)
        if env is self.env:  # a later learn() call of the same model
            return
        if self.family is not None:
            fam = resolve_family(self.family)
            if fam.name != env.family.name:
                raise UTSDError(
                    f"TeacherCallback: the family is {fam.name!r}, the model's env is "
                    f"{env.family.name!r}'s"
                )
        if env.loop is None:
            if self.teacher is None:
                raise UTSDError(
                    "TeacherCallback: give the teacher, TeacherCallback(teacher, family), or "
                    "build the env with teacher=..."
                )
            env.set_teacher(self.teacher, seed=self.seed, **self.options)
        elif self.teacher is not None:
            raise UTSDError(
                "TeacherCallback: the env has its own teacher; give the teacher to one of them"
            )
        env.attach(self.model)
        self.env = env

    @property
    def loop(self) -> TeacherLoop:
        if self.env is None or self.env.loop is None:
            raise UTSDError("TeacherCallback: learning has not started yet")
        return self.env.loop

    @property
    def done(self) -> bool:
        return self.env is not None and self.env.done

    def summary(self) -> dict[str, Any]:
        return self.loop.summary()

    def _record(self) -> None:
        rows = self.loop.rows
        if rows:
            self.logger.record("teacher/validation_score", rows[-1]["validation_score"])
            self.logger.record("teacher/sequence_length", len(rows))
            if rows[-1].get("test_score") is not None:
                self.logger.record("teacher/test_score", rows[-1]["test_score"])

    def _validate(self) -> None:
        self.env.validate()
        self._record()
        if self.verbose:
            row = self.loop.rows[-1]
            print(
                f"teacher step {row['step']}: θ = {row['theta']}, validation "
                f"{row['validation_score']:.3f}"
            )

    def _on_training_start(self) -> None:
        loop = self.loop
        if not loop.started:
            self.env.start()
        self._stop = loop.done

    def _on_rollout_start(self) -> None:
        loop = self.loop
        if loop.due:
            self._validate()
        self._stop = loop.done

    def _on_step(self) -> bool:
        return not self._stop

    def _on_training_end(self) -> None:
        loop = self.loop
        if loop.due:
            self._validate()
        self._stop = loop.done
        if not loop.done and self.verbose:
            print(
                f"learning ended after {len(loop.rows)} "
                "environment(s), before the teacher's sequence did: learn on with "
                "reset_num_timesteps=False"
            )
