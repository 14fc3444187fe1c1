"""Experiments: one trained model each, a framework at a radius and horizon, with the window
lengths and n* worked out once (by preprocess, which saves them in preprocess.json)."""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

from ..config import RunConfig
from ..frameworks import get_framework
from . import samples as smp


@dataclass(frozen=True)
class Experiment:
    """One trained model: a framework at a radius and horizon.

    ``history`` (T_h), ``future`` (T_f, steps at the scenes' fps) and ``n_members`` (n*) are
    None until :func:`plan` works them out for the run's scenes.
    """

    framework: str
    radius: float
    horizon_s: float
    history: int | None = None
    future: int | None = None
    n_members: int | None = None

    @property
    def key(self) -> str:
        return f"{get_framework(self.framework).key}_R{self.radius:g}_T{self.horizon_s:g}"

    @property
    def planned(self) -> bool:
        """Whether T_h, T_f and n* are known."""
        return None not in (self.history, self.future, self.n_members)

    def record(self) -> dict[str, Any]:
        """The entry of preprocess.json's "experiments" (without the sample count)."""
        return {
            "experiment": self.key,
            "framework": self.framework,
            "radius_m": self.radius,
            "horizon_s": self.horizon_s,
            "history": self.history,
            "future": self.future,
            "n_members": self.n_members,
        }

    @classmethod
    def from_record(cls, entry: dict[str, Any]) -> Experiment:
        """Inverse of :meth:`record`."""
        return cls(
            entry["framework"],
            float(entry["radius_m"]),
            float(entry["horizon_s"]),
            int(entry["history"]),
            int(entry["future"]),
            int(entry["n_members"]),
        )


def experiments(cfg: RunConfig) -> list[Experiment]:
    """Every (framework, radius, horizon) the config asks for (not yet planned)."""
    return [
        Experiment(fw, float(r), float(h))
        for r in cfg.samples.radii
        for h in cfg.samples.horizons_s
        for fw in cfg.train.frameworks
    ]


def plan(cfg: RunConfig, roles: dict[str, list[Any]], exp: Experiment) -> Experiment:
    """``exp`` with T_h, T_f (at the scenes' fps) and n* worked out for the scenes."""
    if exp.planned:
        return exp
    history = smp.history_steps(cfg, exp.framework)
    fps = smp.run_fps(roles)
    if exp.horizon_s * fps < 1 - 1e-9:
        from ..config import ConfigError

        raise ConfigError(
            f"samples.horizons_s holds {exp.horizon_s:g} s, less than one step of the scenes "
            f"at {fps:g} fps ({1 / fps:g} s): give horizons of at least {1 / fps:g} s"
        )
    future = smp.steps(exp.horizon_s, fps)
    n_members = smp.n_members(cfg, roles, exp.radius, history, future)
    return replace(exp, history=history, future=future, n_members=n_members)


def planned(cfg: RunConfig, roles: dict[str, list[Any]], record: dict | None) -> list[Experiment]:
    """The config's experiments, planned: read from the preprocess record when it was made
    with the same scenes, samples and frameworks, else worked out from the scenes."""
    from ..rundir import experiments_hash

    if record is not None and record.get("experiments_hash") == experiments_hash(cfg):
        return [Experiment.from_record(e) for e in record["experiments"]]
    return plan_all(cfg, roles)


def plan_all(cfg: RunConfig, roles: dict[str, list[Any]]) -> list[Experiment]:
    """Every experiment of the config, planned; refused where two horizons come to the same
    number of steps at the scenes' rate (the same windows, trained twice)."""
    plans = [plan(cfg, roles, exp) for exp in experiments(cfg)]
    seen: dict[tuple, float] = {}
    for exp in plans:
        other = seen.setdefault((exp.framework, exp.radius, exp.future), exp.horizon_s)
        if other != exp.horizon_s:
            from ..config import ConfigError

            raise ConfigError(
                f"samples.horizons_s holds {other:g} s and {exp.horizon_s:g} s, both "
                f"{exp.future} steps at the scenes' {smp.run_fps(roles):g} fps: the same "
                "experiment twice; keep one"
            )
    return plans
