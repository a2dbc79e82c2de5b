"""Resample policies: when to resample, composable with ``&`` and ``|`` (after Beluga)."""

from __future__ import annotations

from dataclasses import dataclass

__all__ = [
    "AllOf",
    "AnyOf",
    "EssBelow",
    "EveryN",
    "OnMotion",
    "PolicyState",
    "ResamplePolicy",
    "make_policy",
]


@dataclass(frozen=True)
class PolicyState:
    """What a policy may look at: whether the robot moved, the ESS and the update counter."""

    moved: bool
    ess: float
    n_particles: int
    update_index: int


class ResamplePolicy:
    """A predicate on PolicyState; combine with ``a & b`` (both) and ``a | b`` (either)."""

    def __call__(self, s: PolicyState) -> bool:
        """Return True when the filter should resample now."""
        raise NotImplementedError

    def __and__(self, other: ResamplePolicy) -> ResamplePolicy:
        return AllOf((self, other))

    def __or__(self, other: ResamplePolicy) -> ResamplePolicy:
        return AnyOf((self, other))


@dataclass(frozen=True)
class OnMotion(ResamplePolicy):
    """Resample only after the robot moved (Thrun 4.2.4: no resampling while standing still)."""

    def __call__(self, s: PolicyState) -> bool:
        """Return True when the robot moved since the last update."""
        return s.moved


@dataclass(frozen=True)
class EssBelow(ResamplePolicy):
    """Resample when ESS < fraction x N (Liu & Chen 1995; AMCL's selective resampling)."""

    fraction: float = 0.5

    def __call__(self, s: PolicyState) -> bool:
        """Return True when the effective sample size fell below fraction x N."""
        return s.ess < self.fraction * s.n_particles


@dataclass(frozen=True)
class EveryN(ResamplePolicy):
    """Resample on every n-th update (AMCL's resample_interval)."""

    n: int = 1

    def __call__(self, s: PolicyState) -> bool:
        """Return True on updates whose index is a multiple of n."""
        return s.update_index % max(self.n, 1) == 0


@dataclass(frozen=True)
class AllOf(ResamplePolicy):
    """Resample when every part agrees."""

    parts: tuple[ResamplePolicy, ...]

    def __call__(self, s: PolicyState) -> bool:
        """Return True when all parts return True."""
        return all(p(s) for p in self.parts)


@dataclass(frozen=True)
class AnyOf(ResamplePolicy):
    """Resample when any part asks for it."""

    parts: tuple[ResamplePolicy, ...]

    def __call__(self, s: PolicyState) -> bool:
        """Return True when any part returns True."""
        return any(p(s) for p in self.parts)


def make_policy(
    on_motion: bool = True, ess_fraction: float | None = 0.5, every_n: int = 1
) -> ResamplePolicy:
    """Return OnMotion & EssBelow(ess_fraction) & EveryN(every_n), leaving out disabled parts."""
    parts: list[ResamplePolicy] = []
    if on_motion:
        parts.append(OnMotion())
    if ess_fraction is not None:
        parts.append(EssBelow(ess_fraction))
    if every_n > 1:
        parts.append(EveryN(every_n))
    return AllOf(tuple(parts))
