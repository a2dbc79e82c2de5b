"""A planar view of a ROS TF tree: static and timed edges, chains between frames, lookups.

Each edge is a child frame's pose in its parent projected to the plane (x, y, yaw) plus
whether the child is upside down (its z axis points down: roll or pitch pi). A chain composes
the edges from the child up to the ancestor; below an upside-down edge the child's planar
pose is mirrored (y and yaw negated), which is the exact planar image of the rotation about
x. Timed edges (``/tf``) are looked up at a stamp: the edge's own sample at that stamp when
there is one, else linear interpolation between its neighbouring samples (shortest arc in
yaw), clamped at its ends, as tf2 does within its buffer.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from mcl.types import F64, I64

__all__ = [
    "IDENTITY",
    "Chain",
    "Pose2D",
    "TfTree",
    "compose",
    "interpolate_poses",
    "inverse",
    "is_upside_down",
    "planar_pose",
    "yaw_rad",
]

Pose2D = tuple[float, float, float]
IDENTITY: Pose2D = (0.0, 0.0, 0.0)


def _wrap(angle_rad: float) -> float:
    """Return ``angle_rad`` wrapped to [-pi, pi)."""
    return (angle_rad + math.pi) % (2 * math.pi) - math.pi


def _unit(qx: float, qy: float, qz: float, qw: float) -> tuple[float, float, float, float]:
    """Return the quaternion scaled to unit length (as given when it is one to 1e-12)."""
    n = qx * qx + qy * qy + qz * qz + qw * qw
    if abs(n - 1.0) <= 1e-12 or not n > 0.0:
        return qx, qy, qz, qw
    s = 1.0 / math.sqrt(n)
    return qx * s, qy * s, qz * s, qw * s


def yaw_rad(qx: float, qy: float, qz: float, qw: float) -> float:
    """Return the yaw (rotation about z, ZYX convention) of a quaternion of any length."""
    qx, qy, qz, qw = _unit(qx, qy, qz, qw)
    return math.atan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))


def is_upside_down(qx: float, qy: float, qz: float, qw: float) -> bool:
    """Return whether a quaternion turns the z axis downwards (a laser mounted upside down)."""
    qx, qy, qz, qw = _unit(qx, qy, qz, qw)
    return bool(1.0 - 2.0 * (qx * qx + qy * qy) < 0.0)


def planar_pose(p: tuple[float, ...]) -> tuple[Pose2D, bool]:
    """Return the planar pose of (x, y, z, qx, qy, qz, qw) and whether it is upside down."""
    return (float(p[0]), float(p[1]), yaw_rad(*p[3:7])), is_upside_down(*p[3:7])


def compose(a: Pose2D, b: Pose2D, a_flipped: bool = False) -> Pose2D:
    """Return the planar pose ``a * b`` (b expressed in a's frame; mirrored if a is flipped)."""
    if a_flipped:
        b = (b[0], -b[1], -b[2])
    c, s = math.cos(a[2]), math.sin(a[2])
    return (a[0] + c * b[0] - s * b[1], a[1] + s * b[0] + c * b[1], _wrap(a[2] + b[2]))


def inverse(a: Pose2D, flipped: bool = False) -> Pose2D:
    """Return the planar inverse of ``a`` (of a mirrored frame when ``flipped``)."""
    c, s = math.cos(a[2]), math.sin(a[2])
    if flipped:  # p = R M q + t  ->  q = R M p - R M t (M R(-yaw) = R(yaw) M)
        return (-(c * a[0] + s * a[1]), -(s * a[0] - c * a[1]), a[2])
    return (-(c * a[0] + s * a[1]), s * a[0] - c * a[1], _wrap(-a[2]))


def _row(a: F64) -> Pose2D:
    """Return a pose row (3,) as a tuple."""
    return (float(a[0]), float(a[1]), float(a[2]))


def interpolate_poses(t_ns: I64, odom_t_ns: I64, odom_pose: F64) -> F64:
    """Return poses (N, 3) at ``t_ns`` interpolated in sorted odometry samples (clamped at ends).

    x and y are linear in time, yaw follows the shorter arc; the result's yaw is in [-pi, pi).
    """
    t = np.asarray(t_ns, dtype=np.int64)
    if len(odom_t_ns) == 1:
        return np.tile(odom_pose[0], (len(t), 1))
    i = np.clip(np.searchsorted(odom_t_ns, t, side="right"), 1, len(odom_t_ns) - 1)
    t0, t1 = odom_t_ns[i - 1], odom_t_ns[i]
    span = (t1 - t0).astype(np.float64)
    a = np.clip(np.where(span > 0, (t - t0) / np.where(span > 0, span, 1.0), 0.0), 0.0, 1.0)
    p0, p1 = odom_pose[i - 1], odom_pose[i]
    dyaw = (p1[:, 2] - p0[:, 2] + math.pi) % (2 * math.pi) - math.pi
    out = np.empty((len(t), 3))
    out[:, :2] = p0[:, :2] + a[:, None] * (p1[:, :2] - p0[:, :2])
    out[:, 2] = (p0[:, 2] + a * dyaw + math.pi) % (2 * math.pi) - math.pi
    return out


@dataclass
class _Timed:
    """One ``/tf`` edge's samples: stamp -> planar pose, and whether the child is flipped."""

    samples: dict[int, Pose2D] = field(default_factory=dict)
    flipped: bool = False
    _sorted: tuple[I64, F64] | None = None

    def at(self, t_ns: I64) -> list[Pose2D]:
        """Return the edge's pose at each stamp: its own sample there, else interpolated."""
        if self._sorted is None:
            t = np.array(sorted(self.samples), dtype=np.int64)
            self._sorted = (t, np.array([self.samples[int(k)] for k in t]).reshape(-1, 3))
        times, poses = self._sorted
        missing = [int(k) for k in t_ns if int(k) not in self.samples]
        between: dict[int, Pose2D] = {}
        if missing:
            rows = interpolate_poses(np.array(missing, dtype=np.int64), times, poses)
            between = {
                k: (float(r[0]), float(r[1]), float(r[2]))
                for k, r in zip(missing, rows, strict=True)
            }
        return [self.samples.get(int(k)) or between[int(k)] for k in t_ns]


@dataclass(frozen=True)
class Chain:
    """The edges from a child frame up to an ancestor: (parent, child, static) each."""

    edges: tuple[tuple[str, str, bool], ...]

    @property
    def static(self) -> bool:
        """Return whether every edge of the chain is static."""
        return all(static for _, _, static in self.edges)


class TfTree:
    """The transforms of a bag: static edges by child, timed edges by (parent, child)."""

    def __init__(self) -> None:
        self.static: dict[str, tuple[str, Pose2D, bool]] = {}
        self.timed: dict[tuple[str, str], _Timed] = {}
        self._timed_parent: dict[str, str] = {}

    def add_static(self, parent: str, child: str, pose: Pose2D, flipped: bool) -> None:
        """Add (or replace) the static edge parent -> child."""
        self.static[child] = (parent, pose, flipped)

    def add_timed(self, parent: str, child: str, t_ns: int, pose: Pose2D, flipped: bool) -> None:
        """Add one sample of the timed edge parent -> child."""
        edge = self.timed.get((parent, child))
        if edge is None:
            edge = self.timed[(parent, child)] = _Timed(flipped=flipped)
            self._timed_parent.setdefault(child, parent)
        edge.samples[t_ns] = pose

    def is_empty(self) -> bool:
        """Return whether the bag holds no transform at all."""
        return not self.static and not self.timed

    def frames(self) -> set[str]:
        """Return every frame named by an edge."""
        out = {c for c in self.static} | {p for p, _, _ in self.static.values()}
        return out | {f for pair in self.timed for f in pair}

    def describe(self) -> str:
        """Return the edges on one line: ``static a->b, ...; /tf c->d, ...``."""
        static = ", ".join(sorted(f"{p}->{c}" for c, (p, _, _) in self.static.items()))
        timed = ", ".join(sorted(f"{p}->{c}" for p, c in self.timed))
        parts = [f"static {static}" if static else "", f"/tf {timed}" if timed else ""]
        return "; ".join(p for p in parts if p) or "none"

    def _parent(self, child: str) -> tuple[str, bool] | None:
        """Return the parent of ``child`` and whether the edge is static (static first)."""
        if child in self.static:
            return self.static[child][0], True
        parent = self._timed_parent.get(child)
        return (parent, False) if parent is not None else None

    def _up(self, child: str) -> list[tuple[str, str, bool]]:
        """Return the edges from ``child`` up to the root of its tree (cycles cut)."""
        edges: list[tuple[str, str, bool]] = []
        seen, frame = {child}, child
        while (up := self._parent(frame)) is not None and up[0] not in seen:
            edges.append((up[0], frame, up[1]))
            seen.add(up[0])
            frame = up[0]
        return edges

    def chain(self, ancestor: str, child: str) -> Chain | None:
        """Return the chain from ``child`` up to ``ancestor``, or None if it is not above."""
        edges = self._up(child)
        for k, (parent, _, _) in enumerate(edges):
            if parent == ancestor:
                return Chain(tuple(edges[: k + 1]))
        return None

    def _edge_poses(self, parent: str, child: str, static: bool, t_ns: I64) -> list[Pose2D]:
        """Return an edge's pose at each stamp."""
        if static:
            return [self.static[child][1]] * len(t_ns)
        return self.timed[(parent, child)].at(t_ns)

    def _flipped(self, parent: str, child: str, static: bool) -> bool:
        """Return whether an edge's child is upside down."""
        return self.static[child][2] if static else self.timed[(parent, child)].flipped

    def compose_chain(self, chain: Chain, t_ns: I64) -> tuple[F64, bool]:
        """Return the child's poses (S, 3) in the ancestor at each stamp and whether it is flipped.

        A single timed edge gives its samples unchanged; otherwise the edges are composed from
        the child upwards.
        """
        t_ns = np.asarray(t_ns, dtype=np.int64)
        if len(chain.edges) == 1 and not chain.static:
            parent, child, _ = chain.edges[0]
            rows = self._edge_poses(parent, child, False, t_ns)
            return np.array(rows, dtype=np.float64).reshape(-1, 3), self._flipped(
                parent, child, False
            )
        poses = [IDENTITY] * len(t_ns)
        flipped = False
        for parent, child, static in chain.edges:
            step_flipped = self._flipped(parent, child, static)
            steps = self._edge_poses(parent, child, static, t_ns)
            if static:
                first = poses[0] if poses else IDENTITY
                if all(p is first for p in poses):  # one pose for every stamp: compose once
                    one = compose(steps[0], first, step_flipped) if poses else IDENTITY
                    poses = [one] * len(poses)
                    flipped = flipped != step_flipped
                    continue
            poses = [compose(s, p, step_flipped) for s, p in zip(steps, poses, strict=True)]
            flipped = flipped != step_flipped
        return np.array(poses, dtype=np.float64).reshape(-1, 3), flipped

    def relative(self, base: str, child: str, t_ns: I64) -> tuple[F64, bool, bool] | None:
        """Return the poses (S, 3) of ``child`` in ``base`` at the stamps, flipped, all static.

        ``base`` may be above ``child`` or beside it (a common ancestor); None when the two
        frames are not connected.
        """
        chain = self.chain(base, child)
        if chain is not None:
            poses, flipped = self.compose_chain(chain, t_ns)
            return poses, flipped, chain.static
        up_child, up_base = self._up(child), self._up(base)
        above_child = [child] + [p for p, _, _ in up_child]
        above_base = [base] + [p for p, _, _ in up_base]
        common = next((f for f in above_child if f in above_base), None)
        if common is None:
            return None
        to_child = self.chain(common, child) if common != child else Chain(())
        to_base = self.chain(common, base) if common != base else Chain(())
        assert to_child is not None and to_base is not None
        child_poses, child_flip = self._compose_or_identity(to_child, t_ns)
        base_poses, base_flip = self._compose_or_identity(to_base, t_ns)
        out = np.empty((len(t_ns), 3))
        for k in range(len(t_ns)):
            inv = inverse(_row(base_poses[k]), base_flip)
            out[k] = compose(inv, _row(child_poses[k]), base_flip)
        return out, child_flip != base_flip, to_child.static and to_base.static

    def _compose_or_identity(self, chain: Chain, t_ns: I64) -> tuple[F64, bool]:
        """Return a chain's poses, identity for an empty chain."""
        if not chain.edges:
            return np.zeros((len(t_ns), 3)), False
        return self.compose_chain(chain, t_ns)

    def odometry(self, odom: str, base: str) -> tuple[I64, F64] | None:
        """Return the pose samples of ``base`` in ``odom``: times (M,) and poses (M, 3).

        The samples are at the stamps of the chain's timed edges (usually one: odom -> base);
        None when there is no chain or it holds no timed edge.
        """
        chain = self.chain(odom, base)
        if chain is None or chain.static:
            return None
        stamps: set[int] = set()
        for parent, child, static in chain.edges:
            if not static:
                stamps.update(self.timed[(parent, child)].samples)
        t = np.array(sorted(stamps), dtype=np.int64)
        poses, _ = self.compose_chain(chain, t)
        return t, poses
