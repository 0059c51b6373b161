"""Road surface: track elevation plus seeded random roughness, the IRI, and fast height queries.

Frames and units: world frame W of :mod:`lmp2drake.track.centreline` (x, y, z up, metres); ``s`` along the
centreline and ``n`` lateral, positive LEFT (m). Longitudinal profiles are heights z(s) in
metres at even spacing. IRI in m/km.

- :func:`iri` is the standard quarter-car ("golden car", Sayers 1995 / ASTM E1926) at 80 km/h,
  with the 250 mm moving-average and the 11 m slope initialisation.
- :func:`iso8608_profile` draws a periodic profile from the ISO 8608 PSD
  ``Gd(n) = Gd(n0) (n / n0)^-2`` (n0 = 0.1 cycle/m) with a seed; :func:`make_profile` scales it to
  a target IRI. :func:`iri_from_psd` predicts the IRI of a PSD in the frequency domain (an
  independent check of the time-domain calculator).
- :class:`Road` combines the track elevation with roughness lanes across the width. Adjacent
  lanes (0.8 m apart) are mixed with coherence ``exp(-RHO * n * d)``, so any two lanes d apart have
  that coherence (exponential coherence is Markov across the width).
"""
from __future__ import annotations

import math
from array import array
from functools import lru_cache
from pathlib import Path

import numpy as np

from lmp2drake.core.errors import InputError, read_text_lines
from lmp2drake.core.jit import njit
from lmp2drake.track.centreline import project_point, walk_polyline
from lmp2drake.core import atomic

# golden car, per unit sprung mass (Sayers 1995): k1 = kt/ms, k2 = ks/ms, mu = mu/ms, c = cs/ms
GOLDEN_K1 = 653.0      # 1/s^2
GOLDEN_K2 = 63.3       # 1/s^2
GOLDEN_MU = 0.15       # -
GOLDEN_C = 6.0         # 1/s
IRI_SPEED_M_PER_S = 80.0 / 3.6
IRI_BASE_M = 0.25      # moving-average base length
IRI_INIT_M = 11.0      # initial slope taken over the first 11 m
ISO_N0 = 0.1           # cycle/m, ISO 8608 reference spatial frequency
ISO_N_MIN = 0.011      # cycle/m, ISO 8608 band (wavelengths 90 m ...
ISO_N_MAX = 2.83       # ... to 0.35 m)
COHERENCE_RHO = 4.33   # gamma(n, d) = exp(-RHO n d): 0.5 at n = 0.1 c/m for d = 1.6 m (assumption)
LANE_SPACING_M = 0.8   # lateral spacing of roughness lanes (half a 1.6 m wheel track)
ROAD_DX_M = 0.1        # longitudinal grid spacing of the road
LOOKUP_CELL_M = 2.0    # (x, y) cell size of the nearest-centreline-sample lookup
ROAD_MARGIN_M = 2.0    # surface defined this far beyond the track edges (clamped outside)


# ----------------------------------------------------------------------------------------
# IRI
# ----------------------------------------------------------------------------------------
def _golden_A() -> np.ndarray:
    k1, k2, mu, c = GOLDEN_K1, GOLDEN_K2, GOLDEN_MU, GOLDEN_C
    return np.array([[0.0, 1.0, 0.0, 0.0],
                     [-k2, -c, k2, c],
                     [0.0, 0.0, 0.0, 1.0],
                     [k2 / mu, c / mu, -(k1 + k2) / mu, -c / mu]])


_GOLDEN_B = np.array([0.0, 0.0, 0.0, GOLDEN_K1 / GOLDEN_MU])


@lru_cache(maxsize=32)
def _golden_discrete(dx: float):
    from scipy.linalg import expm

    A = _golden_A()
    Ad = expm(A * (dx / IRI_SPEED_M_PER_S))
    Bd = np.linalg.solve(A, (Ad - np.eye(4)) @ _GOLDEN_B)     # zero-order hold on the slope
    return Ad, Bd


def golden_car_gain(wavelength_m) -> np.ndarray:
    """|(z_s' - z_u') / y'| of the golden car at 80 km/h for a slope sinusoid (frequency domain)."""
    lam = np.atleast_1d(np.asarray(wavelength_m, float))
    A = _golden_A()
    C = np.array([1.0, 0.0, -1.0, 0.0])
    out = np.empty(lam.shape)
    for i, L in enumerate(lam):
        w = 2 * np.pi * IRI_SPEED_M_PER_S / L
        out[i] = abs(C @ np.linalg.solve(1j * w * np.eye(4) - A, _GOLDEN_B))
    return out if np.ndim(wavelength_m) else out[0]


def iri(z_m, dx_m: float, *, source: str = "profile") -> float:
    """International Roughness Index (m/km) of the profile ``z_m`` (m) sampled every ``dx_m`` (m)."""
    z = np.asarray(z_m, float)
    if not (math.isfinite(dx_m) and dx_m > 0):
        raise InputError(f"{source}: spacing: expected a positive spacing, found {dx_m}")
    if dx_m > IRI_BASE_M * 1.2:
        raise InputError(f"{source}: spacing: expected at most {IRI_BASE_M:g} m for the IRI, found {dx_m:g} m")
    if not np.isfinite(z).all():
        bad = int(np.flatnonzero(~np.isfinite(z))[0])
        raise InputError(f"{source}: z_m[{bad}]: expected a finite height, found {z[bad]}")
    k = max(1, int(round(IRI_BASE_M / dx_m)))
    i11 = int(round(IRI_INIT_M / dx_m))
    if len(z) <= max(i11, k) + 1:
        raise InputError(f"{source}: length: expected more than {IRI_INIT_M:g} m of profile, "
                         f"found {len(z) * dx_m:.2f} m")
    slope = (z[k:] - z[:-k]) / (k * dx_m)              # 250 mm moving average, as slope
    Ad, Bd = _golden_discrete(float(dx_m))
    a = Ad.tolist()
    b = Bd.tolist()
    x0 = (z[i11] - z[0]) / IRI_INIT_M
    x1, x2, x3, x4 = x0, 0.0, x0, 0.0
    total = 0.0
    (a11, a12, a13, a14), (a21, a22, a23, a24), (a31, a32, a33, a34), (a41, a42, a43, a44) = a
    b1, b2, b3, b4 = b
    for u in slope.tolist():
        x1, x2, x3, x4 = (a11 * x1 + a12 * x2 + a13 * x3 + a14 * x4 + b1 * u,
                          a21 * x1 + a22 * x2 + a23 * x3 + a24 * x4 + b2 * u,
                          a31 * x1 + a32 * x2 + a33 * x3 + a34 * x4 + b3 * u,
                          a41 * x1 + a42 * x2 + a43 * x3 + a44 * x4 + b4 * u)
        total += abs(x1 - x3)
    return 1000.0 * total / len(slope)


# ----------------------------------------------------------------------------------------
# ISO 8608 profiles
# ----------------------------------------------------------------------------------------
def iso8608_psd(n, gd0_m3: float) -> np.ndarray:
    """One-sided displacement PSD (m^3) at spatial frequency n (cycle/m), waviness w = 2, ISO band."""
    n = np.asarray(n, float)
    with np.errstate(divide="ignore"):
        g = gd0_m3 * (np.maximum(n, 1e-12) / ISO_N0) ** -2.0
    return np.where((n >= ISO_N_MIN) & (n <= ISO_N_MAX), g, 0.0)


def _spectrum(N: int, dx: float, gd0: float, rng: np.random.Generator) -> np.ndarray:
    """Complex rfft coefficients of one periodic realisation (Gaussian, one-sided PSD gd0)."""
    L = N * dx
    n = np.fft.rfftfreq(N, dx)
    amp = np.sqrt(2.0 * iso8608_psd(n, gd0) / L)       # cosine amplitude per bin
    c = (rng.standard_normal(len(n)) + 1j * rng.standard_normal(len(n))) / math.sqrt(2.0)
    return 0.5 * N * amp * c


def iso8608_profile(length_m: float, dx_m: float, gd0_m3: float, seed: int) -> np.ndarray:
    """A periodic random profile (m) of ``length_m`` at ``dx_m`` from the ISO 8608 PSD."""
    N = int(round(length_m / dx_m))
    rng = np.random.default_rng(seed)
    return np.fft.irfft(_spectrum(N, length_m / N, gd0_m3, rng), N)


def iri_from_psd(gd0_m3: float, dx_m: float = ROAD_DX_M) -> float:
    """Expected IRI (m/km) of a Gaussian ISO 8608 profile: sqrt(2/pi) * rms of the golden-car
    output, integrated over the PSD in the frequency domain (independent of :func:`iri`)."""
    n = np.geomspace(ISO_N_MIN, ISO_N_MAX, 4000)
    k = max(1, int(round(IRI_BASE_M / dx_m)))
    b = k * dx_m
    slope_psd = iso8608_psd(n, gd0_m3) * (2 * np.pi * n) ** 2 * np.sinc(n * b) ** 2
    var = np.trapezoid(slope_psd * golden_car_gain(1.0 / n) ** 2, n)
    return 1000.0 * math.sqrt(2.0 / math.pi) * math.sqrt(var)


def make_profile(iri_m_per_km: float, length_m: float, seed: int, dx_m: float = ROAD_DX_M):
    """A periodic ISO 8608 profile scaled so that :func:`iri` gives ``iri_m_per_km``.

    Returns (z_m, gd0_m3): the profile and the PSD level Gd(n0) it corresponds to.
    """
    _check_positive("--iri", iri_m_per_km)
    _check_positive("--length-m", length_m)
    if length_m < 4 * IRI_INIT_M:
        raise InputError(f"--length-m: expected at least {4 * IRI_INIT_M:g} m, found {length_m:g}")
    z = iso8608_profile(length_m, dx_m, 1e-6, seed)
    f = iri_m_per_km / iri(z, length_m / len(z))
    return z * f, 1e-6 * f * f


def _check_positive(key: str, v: float) -> None:
    if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
        raise InputError(f"{key}: expected a positive number, found {v}")


def write_profile(path: str | Path, z_m, dx_m: float, header: dict | None = None) -> Path:
    """Write ``s_m,z_m`` CSV (``#`` comment lines first)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    lines = [f"# {k}: {v}" for k, v in (header or {}).items()] + ["s_m,z_m"]
    lines += [f"{i * dx_m:.4f},{v:.7f}" for i, v in enumerate(np.asarray(z_m, float))]
    atomic.write_text(path, "\n".join(lines) + "\n")
    return path


def read_profile(path: str | Path):
    """Read an ``s_m,z_m`` CSV at even spacing; returns (z_m array, dx_m)."""
    src, lines = read_text_lines(path)
    s, z, header = [], [], False
    for lineno, raw in enumerate(lines, start=1):
        line = raw.strip()
        if not line or line.startswith("#"):
            continue
        if not header:
            cols = [c.strip() for c in line.split(",")]
            if cols != ["s_m", "z_m"]:
                raise InputError(f"{src}:{lineno}: columns: expected s_m,z_m, found {','.join(cols)}")
            header = True
            continue
        tok = line.split(",")
        if len(tok) != 2:
            raise InputError(f"{src}:{lineno}: expected 2 fields, found {len(tok)}")
        try:
            a, b = float(tok[0]), float(tok[1])
        except ValueError:
            raise InputError(f"{src}:{lineno}: expected numbers, found {line!r}") from None
        if not (math.isfinite(a) and math.isfinite(b)):
            raise InputError(f"{src}:{lineno}: expected finite numbers, found {line!r}")
        s.append(a)
        z.append(b)
    if not header:
        raise InputError(f"{src}: columns: expected a header s_m,z_m, found none")
    if len(s) < 3:
        raise InputError(f"{src}: rows: expected at least 3, found {len(s)}")
    s = np.array(s)
    d = np.diff(s)
    dx = float(np.mean(d))
    if dx <= 0 or np.max(np.abs(d - dx)) > 1e-3 * max(dx, 1e-9) + 1e-6:
        i = int(np.argmax(np.abs(d - dx))) + 1
        raise InputError(f"{src}: s_m[{i}]: expected even spacing of {dx:g} m, found a step of {d[i - 1]:g} m")
    return np.array(z), dx


# ----------------------------------------------------------------------------------------
# The road
# ----------------------------------------------------------------------------------------
# Layout of the float parameter vector of the compiled road lookup (``Road.kernel_data()[0]``).
ROAD_FLAT, ROAD_GRID, ROAD_EXTERNAL = 0, 1, 2
(R_KIND, R_Z0, R_GX0, R_GY0, R_INV_CELL, R_NX, R_NY, R_N0, R_INV_DN, R_INV_DX, R_IMAX, R_VMAX,
 R_DS, R_LENGTH) = range(14)
R_EXT = 14      # 4 x (z, nx, ny, nz) per corner, for ROAD_EXTERNAL (filled by the caller)
R_EXT_STRIDE = 4  # (z, nx, ny, nz) of one corner from R_EXT + R_EXT_STRIDE * i
R_SIZE = R_EXT + 4 * R_EXT_STRIDE


def flat_road_kernel_data(z0_m: float):
    """:meth:`Road.kernel_data` of a horizontal plane at ``z0_m``."""
    rf = np.zeros(R_SIZE)
    rf[R_KIND] = ROAD_FLAT
    rf[R_Z0] = z0_m
    return rf, np.full((1, 1), -1, np.int32), np.zeros((2, 2)), np.zeros((6, 1))


@njit
def road_project(x, y, s_hint, use_hint, rf, cells, seg):
    """(ok, s, n) of world (x, y): the cell table (no hint) or the track projection."""
    if not use_hint:
        ix = (x - rf[R_GX0]) * rf[R_INV_CELL]
        iy = (y - rf[R_GY0]) * rf[R_INV_CELL]
        if 0.0 <= ix < rf[R_NX] and 0.0 <= iy < rf[R_NY]:
            k = cells[int(ix), int(iy)]
            if k >= 0:
                ok, s, n = walk_polyline(k, x, y, seg, rf[R_DS], rf[R_LENGTH])
                if ok:
                    return ok, s, n
    return project_point(x, y, s_hint, use_hint, seg, rf[R_DS], rf[R_LENGTH])


@njit
def road_height_normal(x, y, s_hint, use_hint, rf, cells, lanes, seg):
    """(z, nx, ny, nz) at world (x, y): the one implementation of :meth:`Road.height_and_normal`.

    ``rf, cells, lanes, seg`` = :meth:`Road.kernel_data` (or :func:`flat_road_kernel_data`).
    Bilinear in (s, n) on the lane grid; the normal from the surface gradient along the
    centreline segment under the point (lateral slope 0 where n is clamped to the grid).
    """
    if rf[R_KIND] == ROAD_FLAT:
        return rf[R_Z0], 0.0, 0.0, 1.0
    ok, s, n = road_project(x, y, s_hint, use_hint, rf, cells, seg)
    if not ok:
        raise ValueError("road: the point could not be projected onto the track centreline")
    imax = int(rf[R_IMAX])
    vmax = rf[R_VMAX]
    u = s * rf[R_INV_DX]
    i = int(u)
    if i >= imax:
        u -= imax
        i = int(u)
    fu = u - i
    v = (n - rf[R_N0]) * rf[R_INV_DN]
    clamped = v < 0.0 or v > vmax
    v = 0.0 if v < 0.0 else (vmax if v > vmax else v)
    j = int(v)
    fv = v - j
    z00, z01, z10, z11 = lanes[j, i], lanes[j, i + 1], lanes[j + 1, i], lanes[j + 1, i + 1]
    a = z00 + fu * (z01 - z00)
    b = z10 + fu * (z11 - z10)
    z = a + fv * (b - a)
    dzds = ((1.0 - fv) * (z01 - z00) + fv * (z11 - z10)) * rf[R_INV_DX]
    dzdn = 0.0 if clamped else (b - a) * rf[R_INV_DN]
    k = int(s * (1.0 / rf[R_DS]))
    if k >= seg.shape[1]:
        k = 0
    inv = seg[5, k]
    tx, ty = seg[2, k] * inv, seg[3, k] * inv
    gx = dzds * tx - dzdn * ty
    gy = dzds * ty + dzdn * tx
    r = 1.0 / math.sqrt(1.0 + gx * gx + gy * gy)
    return z, -gx * r, -gy * r, r


@njit
def road_heights(x, y, rf, cells, lanes, seg):
    """Height z (m) at each world point (x[k], y[k]) (m): :func:`road_height_normal` without a
    hint, point by point."""
    z = np.empty(len(x))
    for k in range(len(x)):
        z[k] = road_height_normal(x[k], y[k], 0.0, False, rf, cells, lanes, seg)[0]
    return z


class Road:
    """Height and normal of the road surface at world (x, y) or track (s, n) points.

    Built by :meth:`flat`, :meth:`smooth` or :meth:`rough`. The surface is a regular grid in
    (s, n) (``ROAD_DX_M`` by ``LANE_SPACING_M``), interpolated bilinearly; (x, y) -> (s, n) uses a
    precomputed (x, y) cell table of the nearest centreline sample and a short polyline walk.
    Scalar queries take and return Python floats; ``*_many`` take arrays.
    """

    def __init__(self, track=None, *, lanes_z: np.ndarray | None = None, n0: float = 0.0,
                 dn: float = 1.0, dx: float = 1.0, description: str = "flat", seed: int | None = None,
                 iri_m_per_km: float | None = None):
        self.track = track
        self.description = description
        self.random_seed = seed
        self.iri_m_per_km = iri_m_per_km
        self._flat = track is None
        if self._flat:
            self._kernel = flat_road_kernel_data(0.0)
            return
        self.lanes_z = np.asarray(lanes_z, float)                  # (n_lanes, N_s + 1)
        self.lane_n = n0 + dn * np.arange(self.lanes_z.shape[0])
        self._n0, self._inv_dn, self._dx, self._inv_dx = n0, 1.0 / dn, dx, 1.0 / dx
        self._jmax = self.lanes_z.shape[0] - 1
        self._imax = self.lanes_z.shape[1] - 1
        self._vmax = self._jmax - 1e-9
        self._rows = [array("d", r) for r in self.lanes_z]
        self._build_lookup()

    # --- constructors --------------------------------------------------------------------
    @classmethod
    def flat(cls) -> "Road":
        """z = 0 everywhere, normal +z (tests, and the dissertation's flat track)."""
        return cls(None, description="flat")

    @classmethod
    def smooth(cls, track, *, elevation: bool = True) -> "Road":
        """The track's elevation only (or z = 0 on the track with ``elevation=False``)."""
        zc = _fine_elevation(track, elevation)
        n_lo, n_hi = -(track.width_right.max() + ROAD_MARGIN_M), track.width_left.max() + ROAD_MARGIN_M
        lanes = np.vstack([zc, zc])
        return cls(track, lanes_z=lanes, n0=n_lo, dn=n_hi - n_lo, dx=track.length / (len(zc) - 1),
                   description="smooth: track elevation" if elevation else "smooth: flat track")

    @classmethod
    def rough(cls, track, iri_m_per_km: float, seed: int, *, elevation: bool = True) -> "Road":
        """Track elevation plus ISO 8608 roughness at ``iri_m_per_km`` on every lane (seeded)."""
        _check_positive("iri_m_per_km", iri_m_per_km)
        zc = _fine_elevation(track, elevation)
        N = len(zc) - 1
        dx = track.length / N
        j_lo = -int(math.ceil((track.width_right.max() + ROAD_MARGIN_M) / LANE_SPACING_M))
        j_hi = int(math.ceil((track.width_left.max() + ROAD_MARGIN_M) / LANE_SPACING_M))
        rng = np.random.default_rng(seed)
        n = np.fft.rfftfreq(N, dx)
        gamma = np.exp(-COHERENCE_RHO * n * LANE_SPACING_M)
        spec = _spectrum(N, dx, 1e-6, rng)
        lanes = []
        for _ in range(j_lo, j_hi + 1):
            if lanes:
                spec = gamma * spec + np.sqrt(1 - gamma ** 2) * _spectrum(N, dx, 1e-6, rng)
            zr = np.fft.irfft(spec, N)
            zr *= iri_m_per_km / iri(zr, dx)
            lanes.append(np.append(zr, zr[0]) + zc)
        return cls(track, lanes_z=np.array(lanes), n0=j_lo * LANE_SPACING_M, dn=LANE_SPACING_M, dx=dx,
                   description=f"rough: ISO 8608 w=2, IRI {iri_m_per_km:g} m/km per lane, "
                               f"coherence exp(-{COHERENCE_RHO:g} n d), seed {seed}",
                   seed=seed, iri_m_per_km=iri_m_per_km)

    # --- (x, y) -> (s, n) -------------------------------------------------------------------
    def _build_lookup(self) -> None:
        from scipy.spatial import cKDTree

        t = self.track
        reach = max(t.width_left.max(), t.width_right.max()) + ROAD_MARGIN_M + 2 * LOOKUP_CELL_M
        self._gx0 = float(t.x.min() - reach)
        self._gy0 = float(t.y.min() - reach)
        nx = int(math.ceil((t.x.max() + reach - self._gx0) / LOOKUP_CELL_M)) + 1
        ny = int(math.ceil((t.y.max() + reach - self._gy0) / LOOKUP_CELL_M)) + 1
        cx = self._gx0 + (np.arange(nx) + 0.5) * LOOKUP_CELL_M
        cy = self._gy0 + (np.arange(ny) + 0.5) * LOOKUP_CELL_M
        X, Y = np.meshgrid(cx, cy, indexing="ij")
        d, idx = cKDTree(np.column_stack([t.x, t.y])).query(np.column_stack([X.ravel(), Y.ravel()]))
        idx = np.where(d < reach, idx, -1).reshape(nx, ny).astype(np.int32)
        self._nx, self._ny = nx, ny
        self._inv_cell = 1.0 / LOOKUP_CELL_M
        rf = np.zeros(R_SIZE)
        rf[R_KIND] = ROAD_GRID
        rf[R_GX0], rf[R_GY0], rf[R_INV_CELL] = self._gx0, self._gy0, self._inv_cell
        rf[R_NX], rf[R_NY] = nx, ny
        rf[R_N0], rf[R_INV_DN], rf[R_INV_DX] = self._n0, self._inv_dn, self._inv_dx
        rf[R_IMAX], rf[R_VMAX] = self._imax, self._vmax
        rf[R_DS], rf[R_LENGTH] = t.ds, t.length
        self._kernel = (rf, np.ascontiguousarray(idx), np.ascontiguousarray(self.lanes_z),
                        t.kernel_segments)

    def kernel_data(self):
        """(floats, cell table, lanes, track segments): the arrays :func:`road_height_normal` reads."""
        return self._kernel

    def project(self, x: float, y: float, s_hint: float | None = None) -> tuple[float, float]:
        """World (x, y) -> (s, n) in m (n positive left); uses the cell table when no hint."""
        if self._flat:
            return self.track.project(float(x), float(y), s_hint)  # no track: AttributeError
        rf, cells, _, seg = self._kernel
        ok, s, n = road_project(float(x), float(y), 0.0 if s_hint is None else float(s_hint),
                                s_hint is not None, rf, cells, seg)
        return (s, n) if ok else None

    # --- queries ---------------------------------------------------------------------------
    def height_sn(self, s: float, n: float) -> float:
        """Surface height (m) at track coordinates s (m, 0 <= s < length) and n (m, left)."""
        if self._flat:
            return 0.0
        u = s * self._inv_dx
        i = int(u)
        if i >= self._imax:
            u -= self._imax
            i = int(u)
        fu = u - i
        v = (n - self._n0) * self._inv_dn
        v = 0.0 if v < 0.0 else (self._vmax if v > self._vmax else v)
        j = int(v)
        fv = v - j
        r0 = self._rows[j]
        r1 = self._rows[j + 1]
        a = r0[i] + fu * (r0[i + 1] - r0[i])
        b = r1[i] + fu * (r1[i + 1] - r1[i])
        return a + fv * (b - a)

    def height(self, x: float, y: float, s_hint: float | None = None) -> float:
        """Surface height z (m) at world (x, y) (m)."""
        if self._flat:
            return 0.0
        s, n = self.project(x, y, s_hint)
        return self.height_sn(s, n)

    def height_each(self, x, y) -> np.ndarray:
        """:meth:`height` at each world point of the arrays ``x``, ``y`` (m), one by one in a
        compiled loop (the same lookup, so the same values to the last bit; unlike
        :meth:`height_many`, which projects by a k-d tree)."""
        x = np.ascontiguousarray(x, dtype=float)
        y = np.ascontiguousarray(y, dtype=float)
        return road_heights(x, y, *self._kernel)

    def height_and_normal(self, x: float, y: float, s_hint: float | None = None):
        """(z, nx, ny, nz): height (m) and unit upward surface normal in W at world (x, y)."""
        rf, cells, lanes, seg = self._kernel
        return road_height_normal(float(x), float(y), 0.0 if s_hint is None else float(s_hint),
                                  s_hint is not None, rf, cells, lanes, seg)

    def height_sn_many(self, s, n) -> np.ndarray:
        """Vectorised :meth:`height_sn` (arrays in m)."""
        s, n = np.broadcast_arrays(np.asarray(s, float), np.asarray(n, float))
        if self._flat:
            return np.zeros(s.shape)
        u = np.mod(s, self.track.length) * self._inv_dx
        i = np.minimum(u.astype(np.int64), self._imax - 1)
        fu = u - i
        v = np.clip((n - self._n0) * self._inv_dn, 0.0, self._vmax)
        j = v.astype(np.int64)
        fv = v - j
        L = self.lanes_z
        a = L[j, i] + fu * (L[j, i + 1] - L[j, i])
        b = L[j + 1, i] + fu * (L[j + 1, i + 1] - L[j + 1, i])
        return a + fv * (b - a)

    def height_many(self, x, y) -> np.ndarray:
        """Vectorised :meth:`height` at world points (m)."""
        x, y = np.broadcast_arrays(np.asarray(x, float), np.asarray(y, float))
        if self._flat:
            return np.zeros(x.shape)
        s, n = self.track.project(x, y)
        return self.height_sn_many(s, n)

    def wheel_track_profiles(self, offset_m: float = LANE_SPACING_M):
        """(s, z_left, z_right): profiles at n = +offset and -offset (m), even spacing."""
        N = self._imax
        s = np.arange(N) * self._dx
        return s, self.height_sn_many(s, offset_m), self.height_sn_many(s, -offset_m)


def _fine_elevation(track, elevation: bool) -> np.ndarray:
    """Centreline elevation on the ROAD_DX_M grid (periodic cubic spline), closing sample included."""
    from scipy.interpolate import CubicSpline

    N = max(int(round(track.length / ROAD_DX_M)), 10)
    sg = np.arange(N + 1) * (track.length / N)
    if not elevation:
        return np.zeros(N + 1)
    cs = CubicSpline(np.append(track.s, track.length), np.append(track.z, track.z[0]), bc_type="periodic")
    return cs(sg)


def coherence(a, b, dx: float, nperseg: int = 1024):
    """(n cycle/m, magnitude-squared coherence) of two profiles (scipy.signal.coherence)."""
    from scipy.signal import coherence as _coh

    f, c = _coh(a, b, fs=1.0 / dx, nperseg=nperseg)
    return f, c
