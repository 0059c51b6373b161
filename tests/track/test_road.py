"""Road surface: the golden-car IRI against references, ISO 8608 generation, coherence, queries."""
from __future__ import annotations

import json

import numpy as np
import pytest

from lmp2drake.track import road as R
from lmp2drake.cli import main
from lmp2drake.track.files import load_track


@pytest.fixture(scope="module")
def zw():
    return load_track("zwartkops")


@pytest.fixture(scope="module")
def rough(zw):
    return R.Road.rough(zw, 2.15, seed=7)


# --- IRI ---------------------------------------------------------------------------------
@pytest.mark.parametrize("wavelength", [1.0, 2.4, 5.0, 15.4, 30.0])
def test_iri_of_a_sine_matches_the_frequency_response(wavelength):
    """Steady state: IRI = (2/pi) * slope amplitude * |H| * moving-average gain (analytic)."""
    dx, A = 0.05, 0.002
    x = np.arange(0.0, 3000.0, dx)
    z = A * np.sin(2 * np.pi * x / wavelength)
    k = 2 * np.pi / wavelength
    expect = 1000 * (2 / np.pi) * A * k * R.golden_car_gain(wavelength) * abs(np.sinc(0.25 / wavelength))
    assert R.iri(z, dx) == pytest.approx(expect, rel=0.01)


def test_golden_car_is_most_sensitive_at_2_4_and_15_4_m():
    """Sayers and Karamihas (1998): the IRI responds most to slope wavelengths 2.4 m and 15.4 m."""
    from scipy.signal import argrelmax

    lam = np.geomspace(1.0, 40.0, 400)
    peaks = lam[argrelmax(R.golden_car_gain(lam))[0]]
    assert len(peaks) == 2
    assert peaks[0] == pytest.approx(2.4, rel=0.06) and peaks[1] == pytest.approx(15.4, rel=0.06)


def test_iri_of_a_straight_grade_is_zero():
    x = np.arange(0.0, 500.0, 0.25)
    assert R.iri(0.03 * x, 0.25) == pytest.approx(0.0, abs=1e-9)


def test_iri_from_psd_agrees_with_the_time_domain_calculator():
    """An independent method: Gaussian expectation over the PSD versus the quarter-car run."""
    vals = [R.iri(R.iso8608_profile(2500.0, 0.1, 16e-6, seed), 0.1) for seed in range(4)]
    assert np.mean(vals) == pytest.approx(R.iri_from_psd(16e-6), rel=0.04)


# --- generation --------------------------------------------------------------------------
def test_make_cli_writes_a_profile_that_measures_its_iri(tmp_path, capsys):
    out = tmp_path / "p.csv"
    assert main(["road", "make", "--iri", "2.15", "--length-m", "2500", "--seed", "3",
                 "--out", str(out), "--json"]) == 0
    made = json.loads(capsys.readouterr().out)
    # ISO 8608: class A spans Gd(n0) up to 32e-6 m^3 (geometric mean 16e-6)
    assert 8e-6 < made["gd_n0_m3"] < 32e-6
    assert main(["road", "iri", str(out), "--json"]) == 0
    measured = json.loads(capsys.readouterr().out)["iri_m_per_km"]
    assert measured == pytest.approx(2.15, abs=0.1)
    # read back at 0.2 m spacing (every second sample): still the same roughness
    z, dx = R.read_profile(out)
    assert R.iri(z[::2], 2 * dx) == pytest.approx(2.15, abs=0.1)


def test_same_seed_same_profile_different_seed_different():
    a, _ = R.make_profile(2.15, 200.0, 1)
    b, _ = R.make_profile(2.15, 200.0, 1)
    c, _ = R.make_profile(2.15, 200.0, 2)
    assert np.array_equal(a, b) and not np.allclose(a, c)


def test_wheel_tracks_have_the_target_iri_and_coherence(zw, rough):
    from scipy.interpolate import CubicSpline

    s, zl, zr = rough.wheel_track_profiles(0.8)
    zc = CubicSpline(np.r_[zw.s, zw.length], np.r_[zw.z, zw.z[0]], bc_type="periodic")(s)
    for z in (zl - zc, zr - zc):
        assert R.iri(z, rough._dx) == pytest.approx(2.15, abs=0.1)
    n, coh = R.coherence(zl - zc, zr - zc, rough._dx, nperseg=2048)
    band = (n > 0.03) & (n < 0.5)
    expect = np.exp(-2 * R.COHERENCE_RHO * n[band] * 1.6)      # magnitude-squared, d = 1.6 m
    assert np.mean(np.abs(coh[band] - expect)) < 0.08
    assert np.mean(coh[(n > 0.02) & (n < 0.05)]) > 0.5 > np.mean(coh[(n > 0.3) & (n < 1.0)])


# --- queries -----------------------------------------------------------------------------
def test_flat_and_smooth_roads(zw):
    flat = R.Road.flat()
    assert flat.height(12.0, -3.0) == 0.0 and flat.height_and_normal(1.0, 2.0) == (0.0, 0.0, 0.0, 1.0)
    smooth = R.Road.smooth(zw)
    i = 1000
    assert smooth.height(float(zw.x[i]), float(zw.y[i])) == pytest.approx(zw.z[i], abs=0.01)
    # across the width the smooth road is level; along it the normal tilts by the grade
    x, y = zw.to_world(float(zw.s[i]), 4.0)
    z, nx, ny, nz = smooth.height_and_normal(float(x), float(y))
    assert z == pytest.approx(zw.z[i], abs=0.01)
    g = zw.grade[i]
    t = np.array([np.cos(zw.heading[i]), np.sin(zw.heading[i])])
    assert nz == pytest.approx(1 / np.sqrt(1 + g * g), abs=1e-4)
    assert float(np.dot([nx, ny], t)) == pytest.approx(-g / np.sqrt(1 + g * g), abs=2e-3)
    assert R.Road.smooth(zw, elevation=False).height(float(x), float(y)) == 0.0


def test_scalar_vector_and_sn_queries_agree(zw, rough):
    rng = np.random.default_rng(1)
    s = rng.uniform(0, zw.length, 300)
    n = rng.uniform(-5, 5, 300)
    x, y = zw.to_world(s, n)
    zv = rough.height_many(x, y)
    zs = np.array([rough.height(float(a), float(b)) for a, b in zip(x, y)])
    sp, npr = zw.project(x, y)
    np.testing.assert_allclose(zs, zv, atol=2e-3)
    np.testing.assert_allclose(rough.height_sn_many(sp, npr), zv, atol=1e-12)


def test_normal_matches_finite_differences(zw, rough):
    x0, y0 = (float(v) for v in zw.to_world(1234.56, 1.1))
    z, nx, ny, nz = rough.height_and_normal(x0, y0)
    h = 0.01
    gx = (rough.height(x0 + h, y0) - rough.height(x0 - h, y0)) / (2 * h)
    gy = (rough.height(x0, y0 + h) - rough.height(x0, y0 - h)) / (2 * h)
    np.testing.assert_allclose([nx / nz, ny / nz], [-gx, -gy], atol=2e-3)
    assert nx * nx + ny * ny + nz * nz == pytest.approx(1.0)


def test_bad_profile_exits_2(tmp_path, capsys):
    p = tmp_path / "p.csv"
    p.write_text("s_m,height\n0,0\n")
    assert main(["road", "iri", str(p)]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and f"{p}:1: columns" in err
    p.write_text("s_m,z_m\n0,0\n0.1,0\n0.3,0\n0.4,0\n")
    assert main(["road", "iri", str(p)]) == 2
    assert "even spacing" in capsys.readouterr().err
    assert main(["road", "make", "--iri", "-1", "--length-m", "100", "--seed", "1",
                 "--out", str(p)]) == 2
    assert "--iri" in capsys.readouterr().err


def test_path_queries_equal_the_point_queries_bit_for_bit(zw, rough):
    """The log's compiled loops (issue 19): Road.height_each is Road.height point by point, and
    Track.project_path is Track.project with the previous s as the hint, to the last bit; a
    lap's worth of points weaving across the road, plus the flat road's z = 0."""
    k = np.arange(0, len(zw.s), 3)
    n = 4.0 * np.sin(0.05 * k)
    x = zw.x[k] - n * np.sin(zw.heading[k])
    y = zw.y[k] + n * np.cos(zw.heading[k])
    z = np.array([rough.height(float(a), float(b)) for a, b in zip(x, y)])
    assert rough.height_each(x, y).tobytes() == z.tobytes()
    assert np.all(R.Road.flat().height_each(x, y) == 0.0)
    s_ref, n_ref, hint = [], [], None
    for a, b in zip(x, y):
        s_k, n_k = zw.project(float(a), float(b), hint)
        s_ref.append(s_k)
        n_ref.append(n_k)
        hint = s_k
    s, n_got = zw.project_path(x, y)
    assert s.tobytes() == np.array(s_ref).tobytes()
    assert n_got.tobytes() == np.array(n_ref).tobytes()
    np.testing.assert_allclose(n_got, n, atol=0.05)    # the offsets the points were built with
