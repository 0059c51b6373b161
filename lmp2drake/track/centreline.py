"""The :class:`Track` centreline: a closed curve sampled evenly in the world frame W.

Frames and units: W is the local ENU frame at the first GPS point (pymap3d), rotated about z
so the start heading is +x; z up; metres. ``s`` is the distance along the centreline from the
start line in the driving direction; the lateral offset ``n`` is positive to the LEFT of the
driving direction. Heading is in radians from +x, counter-clockwise positive, unwrapped (a
clockwise lap ends near -2 pi). Curvature is 1/m, positive turning left; grade is dz/ds (-).

Tracks are made by :func:`lmp2drake.track.build.build_track` from a reader's trace and stored
by :mod:`lmp2drake.track.files`. The compiled projection kernels here (:func:`walk_polyline`,
:func:`project_point`) are shared with the road kernel.
"""
from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from lmp2drake.core.errors import InputError
from lmp2drake.core.jit import njit

MIN_POINTS = 20                 # fewest points (input) or samples (track file) accepted
CORNER_RADIUS_M = 150.0         # a corner is where the radius is below this ...
CORNER_MIN_LENGTH_M = 10.0      # ... for at least this long; same-hand runs closer than
CORNER_MERGE_GAP_M = 15.0       # this are merged into one corner


class TrackPoint(NamedTuple):
    """Centreline quantities at distance ``s`` (W frame, metres, radians, 1/m)."""

    x: np.ndarray | float
    y: np.ndarray | float
    z: np.ndarray | float
    heading: np.ndarray | float
    curvature: np.ndarray | float
    grade: np.ndarray | float
    width_left: np.ndarray | float
    width_right: np.ndarray | float


@njit
def walk_polyline(k, x, y, seg, ds, length):
    """(ok, s, n) of world (x, y) by walking the centreline polyline from segment ``k``.

    ``seg`` is :attr:`Track.kernel_segments` (rows x, y, ex, ey, 1/|e|^2, 1/|e|); at most 64
    steps, ``ok`` False when the walk does not settle. Compiled; the road kernel calls it.
    """
    px = seg[0]
    py = seg[1]
    ex = seg[2]
    ey = seg[3]
    inv2 = seg[4]
    N = seg.shape[1]
    last = 0
    ok = False
    t = 0.0
    dx = 0.0
    dy = 0.0
    for _ in range(64):
        dx = x - px[k]
        dy = y - py[k]
        t = (dx * ex[k] + dy * ey[k]) * inv2[k]
        if t < 0.0:
            if last == 1:            # convex side of a vertex: the vertex itself
                t = 0.0
                ok = True
                break
            k = k - 1 if k > 0 else N - 1
            last = -1
        elif t > 1.0:
            if last == -1:
                k = k + 1 if k < N - 1 else 0
                t = 0.0
                dx = x - px[k]
                dy = y - py[k]
                ok = True
                break
            k = k + 1 if k < N - 1 else 0
            last = 1
        else:
            ok = True
            break
    if not ok:
        return False, 0.0, 0.0
    s = (k + t) * ds
    return True, (s if s < length else s - length), (ex[k] * dy - ey[k] * dx) * seg[5, k]


@njit
def nearest_sample(x, y, seg):
    """Index of the centreline sample nearest to (x, y) (exhaustive; ``seg`` as above)."""
    px = seg[0]
    py = seg[1]
    best = np.inf
    kb = 0
    for k in range(seg.shape[1]):
        dx = px[k] - x
        dy = py[k] - y
        d2 = dx * dx + dy * dy
        if d2 < best:
            best = d2
            kb = k
    return kb


@njit
def project_point(x, y, s_hint, use_hint, seg, ds, length):
    """(ok, s, n): :meth:`Track.project` of one point (walk from the hint, else the nearest sample)."""
    N = seg.shape[1]
    if use_hint:
        k = int((s_hint % length) * (1.0 / ds))
        if k >= N:
            k = 0
        ok, s, n = walk_polyline(k, x, y, seg, ds, length)
        if ok:
            return ok, s, n
    return walk_polyline(nearest_sample(x, y, seg), x, y, seg, ds, length)


@njit
def project_path_points(x, y, seg, ds, length):
    """(count projected, s, n) of a path of world points (m): :func:`project_point` of each
    with the previous s as the hint (none for the first); stops at the first failure."""
    m = len(x)
    s_out = np.zeros(m)
    n_out = np.zeros(m)
    hint = 0.0
    for k in range(m):
        ok, s, n = project_point(x[k], y[k], hint, k > 0, seg, ds, length)
        if not ok:
            return k, s_out, n_out
        s_out[k] = s
        n_out[k] = n
        hint = s
    return m, s_out, n_out


class Track:
    """A closed centreline sampled evenly (about 1 m) in the world frame W.

    Arrays (length N, sample i at ``s = i * ds``, ``ds = length / N``): ``s, x, y, z, heading,
    curvature, grade, width_left, width_right``. The loop closes: sample N would equal sample 0.
    """

    def __init__(self, *, s, x, y, z, heading, curvature, grade, width_left, width_right,
                 length: float, name: str = "", meta: dict | None = None):
        self.s = np.asarray(s, float)
        self.x = np.asarray(x, float)
        self.y = np.asarray(y, float)
        self.z = np.asarray(z, float)
        self.heading = np.asarray(heading, float)
        self.curvature = np.asarray(curvature, float)
        self.grade = np.asarray(grade, float)
        self.width_left = np.asarray(width_left, float)
        self.width_right = np.asarray(width_right, float)
        self.length = float(length)
        self.name = name
        self.meta = dict(meta or {})
        n = len(self.s)
        self.ds = self.length / n
        # closed copies for periodic interpolation: sample N == sample 0 (heading + total turn)
        self._turn = float(np.round((self.heading[-1] - self.heading[0]) / (2 * np.pi)) * 2 * np.pi)
        self._closed = {k: np.append(getattr(self, k), getattr(self, k)[0]) for k in
                        ("x", "y", "z", "curvature", "grade", "width_left", "width_right")}
        self._closed["heading"] = np.append(self.heading, self.heading[0] + self._turn)
        self._s_closed = np.append(self.s, self.length)
        # plain-Python copies for the scalar hot path of project()
        self._px = self.x.tolist()
        self._py = self.y.tolist()
        ex = np.roll(self.x, -1) - self.x
        ey = np.roll(self.y, -1) - self.y
        seg2 = ex * ex + ey * ey
        self._pex = ex.tolist()
        self._pey = ey.tolist()
        self._pinv2 = (1.0 / seg2).tolist()
        self._pseg = np.sqrt(seg2).tolist()
        self._pinvseg = (1.0 / np.sqrt(seg2)).tolist()
        self._n = n
        self._inv_ds = 1.0 / self.ds
        self._kdtree = None
        # the same segment data as one (6, N) array for the compiled projection (walk_polyline)
        self.kernel_segments = np.ascontiguousarray(
            np.vstack([self.x, self.y, ex, ey, 1.0 / seg2, 1.0 / np.sqrt(seg2)]))

    def __len__(self) -> int:
        return len(self.s)

    @property
    def clockwise(self) -> bool:
        return self._turn < 0

    @property
    def closed(self) -> bool:
        """A circuit (laps can be counted), unless the file says ``# closed: false`` (a
        point-to-point stage) or its last sample is more than 3 samples from its first."""
        flag = str(self.meta.get("closed", "true")).strip().lower()
        gap = math.hypot(self.x[-1] - self.x[0], self.y[-1] - self.y[0])
        return flag not in ("false", "no", "0") and gap <= 3.0 * self.ds

    def sector_lines(self) -> list[float]:
        """Distances (m from the start line) of the sector lines: the file's
        ``# sector_lines_m: a b ...`` (increasing, inside (0, length)), else thirds."""
        raw = self.meta.get("sector_lines_m", "").strip()
        if not raw:
            return [self.length / 3.0, 2.0 * self.length / 3.0]
        where = f"track {self.name!r}: sector_lines_m"
        try:
            lines = [float(t) for t in raw.replace(",", " ").split()]
        except ValueError:
            raise InputError(f"{where}: expected distances in m, found {raw!r}") from None
        if not all(0.0 < a < self.length for a in lines) or any(b <= a for a, b in zip(lines, lines[1:])):
            raise InputError(f"{where}: expected increasing distances inside (0, {self.length:.1f}) m, "
                             f"found {raw!r}")
        return lines

    def wrap(self, s):
        """``s`` folded into [0, length)."""
        return np.mod(s, self.length)

    def interp(self, s) -> TrackPoint:
        """Centreline quantities at ``s`` (m, any real, periodic); linear between samples."""
        sw = np.mod(np.asarray(s, float), self.length)
        turns = np.floor_divide(np.asarray(s, float), self.length)
        vals = {k: np.interp(sw, self._s_closed, v) for k, v in self._closed.items()}
        vals["heading"] = vals["heading"] + turns * self._turn
        if np.ndim(s) == 0:
            vals = {k: float(v) for k, v in vals.items()}
        return TrackPoint(**vals)

    def to_world(self, s, n):
        """World (x, y) of the point at distance ``s`` and left offset ``n`` (m)."""
        p = self.interp(s)
        return p.x - np.sin(p.heading) * n, p.y + np.cos(p.heading) * n

    # --- projection ----------------------------------------------------------------------
    def _walk(self, k: int, x: float, y: float):
        """(s, n) of (x, y) by walking the polyline from segment k (<= 64 steps), or None."""
        ok, s, n = walk_polyline(int(k), float(x), float(y), self.kernel_segments, self.ds,
                                 self.length)
        return (s, n) if ok else None

    def project_path(self, x, y):
        """(s, n) arrays (m) of the world points (x[k], y[k]) taken in order as a path: each
        projected as :meth:`project` with the previous point's s as the hint (the first
        without), in a compiled loop. Raises ValueError when a point cannot be projected."""
        x = np.ascontiguousarray(x, dtype=float)
        y = np.ascontiguousarray(y, dtype=float)
        ok, s, n = project_path_points(x, y, self.kernel_segments, self.ds, self.length)
        if ok < len(x):
            raise ValueError(f"track {self.name!r}: point {ok} of the path "
                             f"({x[ok]:.1f}, {y[ok]:.1f}) m could not be projected")
        return s, n

    def project(self, x, y, s_hint: float | None = None):
        """World (x, y) -> (s, n): distance along and left offset from the centreline (m).

        With a scalar point and ``s_hint`` (the previous s) the search walks the polyline from
        the hint, which is fast and follows the car locally. Arrays are handled vectorised.
        A scalar point that cannot be projected gives None.
        """
        if (type(x) is float or isinstance(x, (int, float, np.floating))) and \
                (type(y) is float or isinstance(y, (int, float, np.floating))):
            ok, s, n = project_point(float(x), float(y), 0.0 if s_hint is None else float(s_hint),
                                     s_hint is not None, self.kernel_segments, self.ds,
                                     self.length)
            return (s, n) if ok else None
        return self._project_many(np.asarray(x, float), np.asarray(y, float))

    def _nearest_index(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        if self._kdtree is None:
            from scipy.spatial import cKDTree   # late: only array projection needs scipy
            self._kdtree = cKDTree(np.column_stack([self.x, self.y]))
        _, idx = self._kdtree.query(np.column_stack([x.ravel(), y.ravel()]))
        return idx.reshape(x.shape)

    def _project_many(self, x: np.ndarray, y: np.ndarray):
        x, y = np.broadcast_arrays(x, y)
        k0 = self._nearest_index(x, y)
        N = len(self.x)
        ex = np.roll(self.x, -1) - self.x
        ey = np.roll(self.y, -1) - self.y
        inv2 = 1.0 / (ex * ex + ey * ey)
        best_d2 = np.full(x.shape, np.inf)
        best_s = np.zeros(x.shape)
        best_n = np.zeros(x.shape)
        for k in ((k0 - 1) % N, k0):
            t = np.clip(((x - self.x[k]) * ex[k] + (y - self.y[k]) * ey[k]) * inv2[k], 0.0, 1.0)
            qx = self.x[k] + t * ex[k]
            qy = self.y[k] + t * ey[k]
            d2 = (x - qx) ** 2 + (y - qy) ** 2
            n = (ex[k] * (y - self.y[k]) - ey[k] * (x - self.x[k])) * np.sqrt(inv2[k])
            better = d2 < best_d2
            best_d2 = np.where(better, d2, best_d2)
            best_s = np.where(better, (k + t) * self.ds, best_s)
            best_n = np.where(better, n, best_n)
        return np.mod(best_s, self.length), best_n

    # --- summary -------------------------------------------------------------------------
    def corners(self) -> list[dict]:
        """Corners: runs where radius < CORNER_RADIUS_M for >= CORNER_MIN_LENGTH_M (same-hand
        runs closer than CORNER_MERGE_GAP_M merged). Each: start/end/apex s (m), min radius (m),
        hand ('left'/'right'), numbered from the start line."""
        k = self.curvature
        tight = np.abs(k) > 1.0 / CORNER_RADIUS_M
        sign = np.sign(k)
        N = len(k)
        if tight.all() or not tight.any():
            return []
        # rotate so index 0 is outside a corner, find runs, then map back
        off = int(np.argmin(tight))
        idx = (np.arange(N) + off) % N
        runs = []
        i = 0
        while i < N:
            j = idx[i]
            if tight[j]:
                start = i
                while i < N and tight[idx[i]] and sign[idx[i]] == sign[j]:
                    i += 1
                runs.append([start, i - 1, sign[j]])
            else:
                i += 1
        merged = []
        for r in runs:
            if merged and r[2] == merged[-1][2] and (r[0] - merged[-1][1]) * self.ds < CORNER_MERGE_GAP_M:
                merged[-1][1] = r[1]
            else:
                merged.append(r)
        if len(merged) > 1 and merged[0][2] == merged[-1][2] and \
                (merged[0][0] + N - merged[-1][1]) * self.ds < CORNER_MERGE_GAP_M:
            merged[0][0] = merged[-1][0] - N
            merged.pop()
        out = []
        for a, b, sg in merged:
            if (b - a + 1) * self.ds < CORNER_MIN_LENGTH_M:
                continue
            ii = (np.arange(a, b + 1) + off) % N
            apex = ii[int(np.argmax(np.abs(k[ii])))]
            out.append({"start_s_m": float(self.s[ii[0]]), "end_s_m": float(self.s[ii[-1]]),
                        "apex_s_m": float(self.s[apex]), "min_radius_m": float(1.0 / abs(k[apex])),
                        "hand": "left" if sg > 0 else "right"})
        out.sort(key=lambda c: c["apex_s_m"])
        for i, c in enumerate(out, start=1):
            c["turn"] = i
        return out

    def info(self) -> dict:
        """Summary figures (m, %, counts) for ``lmp2drake track info``."""
        corners = self.corners()
        zr = float(self.z.max() - self.z.min())
        return {
            "name": self.name,
            "length_m": self.length,
            "direction": "clockwise" if self.clockwise else "counter-clockwise",
            "elevation_range_m": zr,
            "elevation_min_m": float(self.z.min()),
            "elevation_max_m": float(self.z.max()),
            "max_grade_pct": float(np.max(np.abs(self.grade)) * 100.0),
            "n_corners": len(corners),
            "corner_definition": (f"a run of radius < {CORNER_RADIUS_M:g} m at least "
                                  f"{CORNER_MIN_LENGTH_M:g} m long; same-hand runs less than "
                                  f"{CORNER_MERGE_GAP_M:g} m apart count as one"),
            "corners": corners,
            "source": self.meta.get("source", ""),
            "processing": self.meta.get("processing", ""),
        }
