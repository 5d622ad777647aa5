"""Lunar Lander with per-instance engine powers θ = (MEP, SEP): the env of utsd.domains.lunar.

gymnasium's ``LunarLander`` (``gymnasium/envs/box2d/lunar_lander.py``) reads its engine powers
from the module globals ``MAIN_ENGINE_POWER`` (13.0) and ``SIDE_ENGINE_POWER`` (0.6) inside
``step`` (and ``reset`` ends with a ``step`` of the no-op action). Setting the globals would give
every env of the process the same powers, so :class:`ThetaLunarLander` swaps its own powers into
the globals for the duration of each ``step``/``reset`` and restores the previous values in a
``finally``: envs of different θ stepped alternately in one process each behave exactly as if
alone, and at θ = (13, 0.6) an env is step for step the stock one (tests/domains/test_lunar.py).
The swap is per call, not per thread: do not step these envs from several threads at once.

**A leak in pybox2d, closed here.** Assigning a shape to a ``b2FixtureDef`` (pybox2d 2.3.10)
hands the shape's C++ object to the definition and disowns the Python wrapper, and nothing frees
it afterwards. Every fixture the stock ``reset`` makes (the lander, two legs, the moon's 11 edges)
leaks its shape, 1.6 KB per reset (``benchmarks/lunar_env_memory.py``), so a process that runs
hundreds of thousands of evaluation episodes grows by hundreds of MB. During our ``reset`` (and
our ``step`` when it renders: the flame particles are fixtures too), :func:`owned_fixture_shapes`
makes the assignment keep the shape owned, referenced by its definition: the shape lives as long
as the definition and is freed with it (Box2D copies a definition's shape into each fixture it
makes). The physics is unchanged (the stock-trajectory test), and outside our calls pybox2d
behaves as shipped.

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

from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

import numpy as np
from Box2D import b2FixtureDef
from gymnasium.envs.box2d import lunar_lander as _stock
from gymnasium.utils import EzPickle

#: gymnasium's own engine powers (the stock env's θ).
STOCK_POWERS = (13.0, 0.6)
#: The horizontal extent of the landing pad in observation units (the flags stand at ±0.2).
PAD_HALF_WIDTH = 0.2
#: gymnasium registers LunarLander-v3 with this time limit; :func:`make_lunar_env` keeps it.
MAX_EPISODE_STEPS = 1000


_STOCK_SHAPE = b2FixtureDef.shape


def _set_owned_shape(fixture_def: b2FixtureDef, shape: Any) -> None:
    """pybox2d's setter, then the shape owned again and kept alive by the definition."""
    _STOCK_SHAPE.fset(fixture_def, shape)
    if shape is not None:
        shape.thisown = True
    fixture_def.__dict__["_utsd_shape"] = shape


_OWNED_SHAPE = property(_STOCK_SHAPE.fget, _set_owned_shape, doc=_STOCK_SHAPE.__doc__)


@contextmanager
def owned_fixture_shapes() -> Iterator[None]:
    """Within the block, shapes given to fixture definitions are freed with the definition."""
    previous = b2FixtureDef.__dict__["shape"]
    b2FixtureDef.shape = _OWNED_SHAPE
    try:
        yield
    finally:
        b2FixtureDef.shape = previous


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

    def _swap_in_powers(self) -> tuple[float, float]:
        """Set gymnasium's module-level powers to ours; the previous values, to restore."""
        old = (_stock.MAIN_ENGINE_POWER, _stock.SIDE_ENGINE_POWER)
        _stock.MAIN_ENGINE_POWER = self.main_engine_power
        _stock.SIDE_ENGINE_POWER = self.side_engine_power
        return old

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        old = self._swap_in_powers()
        try:
            with owned_fixture_shapes():
                obs, info = super().reset(seed=seed, options=options)
        finally:
            _stock.MAIN_ENGINE_POWER, _stock.SIDE_ENGINE_POWER = old
        # The stock reset ends with one no-op step (through our step); it is not the student's.
        self.stats = self._fresh_stats()
        self.stats["last_x"] = float(obs[0])
        return obs, info

    def close(self) -> None:
        """The stock close, then the Box2D world freed now.

        The stock env and its contact listener reference each other, so an env dropped after
        use is freed only by Python's cyclic collector, which runs its full collections rarely;
        until then each env's ``b2World`` (about 200 KB with its allocator's blocks) stays
        allocated, and an evaluation that makes a few thousand envs per teacher step holds
        hundreds of MB of them. Closing destroys the bodies, unhooks the listener and drops the
        world, so the memory is back at once. A closed env is not stepped again.
        """
        super().close()
        if getattr(self, "world", None) is not None:
            self._destroy()
            self.world.contactListener = None
            self.world.contactListener_keepref = None
            self.world = None

    def step(self, action):
        old = self._swap_in_powers()
        try:
            if self.render_mode is None:
                obs, reward, terminated, truncated, info = super().step(action)
            else:  # the stock step makes fixtures (flame particles) only when it renders
                with owned_fixture_shapes():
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
