"""Lunar Lander with per-instance engine powers θ = (MEP, SEP): the env of utsd.domains.lunar.

gymnasium's ``LunarLander`` (``gymnasium/envs/box2d/lunar_lander.py``) reads its engine powers
from the module globals ``MAIN_ENGINE_POWER`` (13.0) and ``SIDE_ENGINE_POWER`` (0.6) inside
``step`` (and ``reset`` ends with a ``step`` of the no-op action). Setting the globals would give
every env of the process the same powers, so :class:`ThetaLunarLander` swaps its own powers into
the globals for the duration of each ``step``/``reset`` and restores the previous values in a
``finally``: envs of different θ stepped alternately in one process each behave exactly as if
alone, and at θ = (13, 0.6) an env is step for step the stock one (tests/domains/test_lunar.py).
The swap is per call, not per thread: do not step these envs from several threads at once.

Success is read from the physics, never from ``terminated`` (a crash terminates too). On the
step that ends an episode the env records, and ``info`` carries on every step:

- ``is_success``: *landed between the flags*: the episode terminated because the lander came
  to rest (Box2D put its body to sleep: ``not lander.awake``), its body never touched the
  ground (``game_over`` is False), it did not leave the screen (|x| < 1), and its centre is on
  the pad, |x| ≤ 0.2 (the flags stand at x = ±0.2 in the observation's units: the pad spans
  chunks 4..6 of 11 over a 20-unit-wide world). The stock reward gives +100 for coming to rest
  anywhere, and also when the body crashed in the same step; neither is a success here.
- ``landed``: came to rest without crashing, anywhere (a wider notion, reported in extras).
- ``crashed``: the body touched the ground or the lander left the screen.

It also counts, per episode, the steps, the main-engine firings (discrete action 2; continuous
main throttle > 0, which is when the engine fires) and the side-engine firings (discrete 1 or
3; continuous |lateral| > 0.5), and keeps the last horizontal position: the behaviour
descriptors of the QD validation set (:meth:`utsd.domains.lunar.LunarFamily.behavior`).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium.envs.box2d import lunar_lander as _stock
from gymnasium.utils import EzPickle

#: gymnasium's own engine powers (the stock env's θ).
STOCK_POWERS = (13.0, 0.6)
#: The horizontal extent of the landing pad in observation units (the flags stand at ±0.2).
PAD_HALF_WIDTH = 0.2
#: gymnasium registers LunarLander-v3 with this time limit; :func:`make_lunar_env` keeps it.
MAX_EPISODE_STEPS = 1000


class ThetaLunarLander(_stock.LunarLander):
    """gymnasium's ``LunarLander`` with its own main and side engine powers.

    ``main_engine_power`` and ``side_engine_power`` are the values gymnasium calls
    ``MAIN_ENGINE_POWER`` and ``SIDE_ENGINE_POWER`` (same units; stock 13.0 and 0.6). Every
    other argument is the stock env's. Episode statistics are in :attr:`stats` (reset with
    every episode).
    """

    def __init__(
        self,
        main_engine_power: float = STOCK_POWERS[0],
        side_engine_power: float = STOCK_POWERS[1],
        continuous: bool = False,
        **kwargs: Any,
    ):
        super().__init__(continuous=continuous, **kwargs)
        # Pickle with our own arguments (the stock EzPickle records only the base ones).
        EzPickle.__init__(self, main_engine_power, side_engine_power, continuous, **kwargs)
        self.main_engine_power = float(main_engine_power)
        self.side_engine_power = float(side_engine_power)
        self.stats = self._fresh_stats()

    @staticmethod
    def _fresh_stats() -> dict[str, Any]:
        return {
            "steps": 0,
            "main_firings": 0,
            "side_firings": 0,
            "last_x": 0.0,
            "landed": False,
            "crashed": False,
            "is_success": False,
        }

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        old = (_stock.MAIN_ENGINE_POWER, _stock.SIDE_ENGINE_POWER)
        _stock.MAIN_ENGINE_POWER = self.main_engine_power
        _stock.SIDE_ENGINE_POWER = self.side_engine_power
        try:
            obs, info = super().reset(seed=seed, options=options)
        finally:
            _stock.MAIN_ENGINE_POWER, _stock.SIDE_ENGINE_POWER = old
        # The stock reset ends with one no-op step (through our step); it is not the student's.
        self.stats = self._fresh_stats()
        self.stats["last_x"] = float(obs[0])
        return obs, info

    def step(self, action):
        old = (_stock.MAIN_ENGINE_POWER, _stock.SIDE_ENGINE_POWER)
        _stock.MAIN_ENGINE_POWER = self.main_engine_power
        _stock.SIDE_ENGINE_POWER = self.side_engine_power
        try:
            obs, reward, terminated, truncated, info = super().step(action)
        finally:
            _stock.MAIN_ENGINE_POWER, _stock.SIDE_ENGINE_POWER = old
        stats = self.stats
        stats["steps"] += 1
        if self.continuous:
            a = np.clip(np.asarray(action, dtype=np.float64).reshape(-1), -1.0, 1.0)
            stats["main_firings"] += int(a[0] > 0.0)
            stats["side_firings"] += int(abs(a[1]) > 0.5)
        else:
            stats["main_firings"] += int(action == 2)
            stats["side_firings"] += int(action in (1, 3))
        x = float(obs[0])
        stats["last_x"] = x
        if terminated:
            crashed = bool(self.game_over) or abs(x) >= 1.0
            landed = (not self.lander.awake) and not crashed
            stats["crashed"], stats["landed"] = crashed, landed
            stats["is_success"] = landed and abs(x) <= PAD_HALF_WIDTH
            info["crashed"], info["landed"] = crashed, landed
        info["is_success"] = stats["is_success"]
        return obs, reward, terminated, truncated, info


def make_lunar_env(
    main_engine_power: float, side_engine_power: float, continuous: bool = False
) -> Any:
    """A :class:`ThetaLunarLander` behind gymnasium's ``TimeLimit`` of 1000 steps, as
    ``gymnasium.make("LunarLander-v3")`` builds it."""
    from gymnasium.wrappers import TimeLimit

    env = ThetaLunarLander(main_engine_power, side_engine_power, continuous=continuous)
    return TimeLimit(env, max_episode_steps=MAX_EPISODE_STEPS)
