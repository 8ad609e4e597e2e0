"""Roads of the shimmy model: the pulse of eq 79 and the random road of eq 80.

References: the closed-form pulse, adaptive quadrature (scipy.integrate.quad) for the integrals
ξ(t), and the ISO 8608 target PSD G_q(n0)(n/n0)⁻² estimated with Welch's method.
"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy import integrate, signal

import memjax  # noqa: F401  (enables float64)
from memjax.models.shimmy import (
    ISO8608_GQ,
    PulseRoad,
    ShimmyParams,
    iso8608_psd,
    pulse_road,
    random_road,
    stationary_variance,
)


def test_iso_classes():
    expected = {"A": 16, "B": 64, "C": 256, "D": 1024, "E": 4096, "F": 16384, "G": 65536,
                "H": 262144}
    assert {k: round(v * 1e6) for k, v in ISO8608_GQ.items()} == expected
    np.testing.assert_allclose(float(iso8608_psd(0.2, "B")), 64e-6 / 4, rtol=1e-15)
    with pytest.raises(ValueError, match="road_class"):
        random_road(jax.random.key(0), "Z", duration=1.0)


def test_pulse_eq79_and_its_integral():
    """q(t) of eq 79, zero outside [0, l/v]; ξ(t) equals quadrature of q to 1e-12."""
    p = ShimmyParams()
    road = pulse_road(p)
    amp, length, v = 0.08, 5.0, 10.0
    assert float(road.pulse_time) == pytest.approx(0.5)

    def q_ref(t):
        return 0.5 * amp * (1 - np.cos(2 * np.pi * v * t / length)) if 0 <= t <= length / v else 0.0

    for t in (0.0, 0.1, 0.25, 0.4999, 0.5, 0.7, 3.0):
        np.testing.assert_allclose(np.asarray(road.profile(t)), [q_ref(t)] * 2, atol=1e-16)
        ref = integrate.quad(q_ref, 0.0, t, points=[0.5] if t > 0.5 else None, epsabs=1e-15,
                             epsrel=1e-13)[0]
        np.testing.assert_allclose(np.asarray(road.integral(t)), [ref] * 2, rtol=1e-12,
                                   atol=1e-16)
    # a delayed, one-sided pulse
    road2 = PulseRoad(amplitude=amp, length=length, speed=v, delay=1.0, gains=(1.0, 0.0))
    np.testing.assert_allclose(np.asarray(road2.profile(1.25)), [amp, 0.0], atol=1e-16)
    np.testing.assert_allclose(np.asarray(road2.integral(5.0)), [0.5 * amp * 0.5, 0.0],
                               rtol=1e-14)
    with pytest.raises(ValueError, match="length"):
        PulseRoad(amplitude=amp, length=-1.0, speed=v)


@pytest.fixture(scope="module")
def short_road():
    return random_road(jax.random.key(1), "B", speed=20.0, duration=0.05, dt=1e-3)


def test_interpolant_and_exact_integral(short_road):
    """At the nodes the profile is the sample; ξ is the exact integral of the piecewise linear
    interpolant (quadrature with the kinks as break points, 1e-12 relative); both continuous."""
    road = short_road
    h = np.asarray(road.heights)
    times = np.asarray(road.times)
    np.testing.assert_allclose(np.asarray(jax.vmap(road.profile)(road.times)).T, h, atol=1e-18)
    for side in (0, 1):
        def interp(t, side=side):
            return np.interp(t, times, h[side])

        for t in (0.0004, 0.0123, 0.031, 0.05, 0.06):
            ref = integrate.quad(interp, 0.0, t, points=times[(times > 0) & (times < t)],
                                 limit=200, epsabs=1e-17, epsrel=1e-13)[0]
            if t > times[-1]:
                ref = integrate.quad(interp, 0.0, times[-1], points=times[1:-1], limit=200,
                                     epsabs=1e-17, epsrel=1e-13)[0] + h[side, -1] * (t - times[-1])
            np.testing.assert_allclose(float(road.integral(t)[side]), ref, rtol=1e-12,
                                       atol=1e-17)
    for tk in (0.01, 0.02, 0.049):
        for f in (road.profile, road.integral):
            np.testing.assert_allclose(np.asarray(f(tk - 1e-12)), np.asarray(f(tk + 1e-12)),
                                       atol=1e-10 * np.max(np.abs(h)) + 1e-15)


def test_seeds_and_tracks():
    """Same key, same road; another key, another road; independent or identical tracks."""
    kw = dict(speed=20.0, duration=0.5)
    a = random_road(jax.random.key(3), "C", **kw)
    b = random_road(jax.random.key(3), "C", **kw)
    c = random_road(jax.random.key(4), "C", **kw)
    same = random_road(jax.random.key(3), "C", independent=False, **kw)
    np.testing.assert_array_equal(np.asarray(a.heights), np.asarray(b.heights))
    assert not np.allclose(np.asarray(a.heights), np.asarray(c.heights))
    assert not np.allclose(np.asarray(a.heights[0]), np.asarray(a.heights[1]))
    np.testing.assert_array_equal(np.asarray(same.heights[0]), np.asarray(same.heights[1]))
    assert a.heights.shape == (2, 501) and a.duration == pytest.approx(0.5)


@pytest.fixture(scope="module", params=[10.0, 30.0])
def long_roads(request):
    v = request.param
    roads = [random_road(jax.random.key(k), "B", speed=v, duration=200.0) for k in range(4)]
    return v, np.concatenate([np.asarray(r.heights) for r in roads])


def test_psd_matches_iso8608(long_roads):
    """Welch PSD (8 tracks × 200 s at 1 kHz, 16 s segments), octave by octave up to 100 Hz:
    within 5 % of the filter's own PSD ``n0² G_q v/(f0² + f²)`` (the estimate scatters by
    ~1-3 % per octave) and within 10 % of the ISO target ``G_q(n0)(n/n0)⁻²/v``. The two differ
    by the low cut-off f0 = n00 v: by ≤ 1.2 % from 1 Hz up at 10 m/s, by ≤ 2.7 % from 2 Hz up
    at 30 m/s (hence the lower band edge there)."""
    v, tracks = long_roads
    f, pxx = signal.welch(tracks, fs=1000.0, nperseg=2**14, axis=-1)
    pxx = pxx.mean(axis=0)
    gq, n0, n00 = 64e-6, 0.1, 0.011
    f0 = n00 * v
    iso_temporal = np.asarray(iso8608_psd(f / v, "B", n0)) / v
    filter_psd = n0**2 * gq * v / (f0**2 + f**2)
    f_low = 1.0 if v < 20 else 2.0
    edges = f_low * 2.0 ** np.arange(0, 8)
    edges = edges[edges <= 100.0]
    for lo, hi in zip(edges[:-1], edges[1:]):
        band = (f >= lo) & (f < hi)
        np.testing.assert_allclose(pxx[band].mean() / filter_psd[band].mean(), 1.0, rtol=0.05)
        np.testing.assert_allclose(pxx[band].mean() / iso_temporal[band].mean(), 1.0, rtol=0.10)


def test_exact_discretisation_variance():
    """Var q_k = s²(1 − φ^{2k}) exactly (s² = π n0² G_q/(2 n00), φ = exp(−2π n00 v dt)):
    2 × 1000 independent roads, sample variance within 8 % (its standard error is 3.2 %)."""
    v, dt = 20.0, 1e-3
    keys = jax.random.split(jax.random.key(7), 1000)
    heights = jax.vmap(lambda k: random_road(k, "B", speed=v, duration=3.0, dt=dt).heights)(keys)
    h = np.asarray(heights).reshape(-1, heights.shape[-1])
    s2 = float(stationary_variance(64e-6, 0.1, 0.011))
    np.testing.assert_allclose(s2, np.pi * 0.01 * 64e-6 / 0.022, rtol=1e-14)
    phi = np.exp(-2 * np.pi * 0.011 * v * dt)
    for k in (100, 700, 3000):
        expected = s2 * (1 - phi ** (2 * k))
        np.testing.assert_allclose(h[:, k].var(), expected, rtol=0.08)
    assert np.all(h[:, 0] == 0.0)


def test_reparameterised_gradient():
    """Heights are √G_q × (noise fixed by the key): d rms/d G_q = rms/(2 G_q) to 1e-12."""
    key = jax.random.key(5)

    def rms(gq):
        road = random_road(key, speed=20.0, duration=1.0, gq=gq)
        return jnp.sqrt(jnp.mean(road.heights**2))

    g = float(jax.grad(rms)(64e-6))
    np.testing.assert_allclose(g, float(rms(64e-6)) / (2 * 64e-6), rtol=1e-12)
    dv = jax.grad(lambda v: jnp.sum(random_road(key, speed=v, duration=1.0).heights))(20.0)
    assert np.isfinite(float(dv))


def test_road_class_has_one_spelling_in_two_forms():
    """A letter and its index give the same G_q (ISO 8608: 16e-6 · 4^k m³) and the same road."""
    from memjax.models.shimmy import ISO8608_GQ, random_road, road_class_gq

    for k, letter in enumerate("ABCDEFGH"):
        assert float(road_class_gq(letter)) == ISO8608_GQ[letter] == 16e-6 * 4.0**k
        np.testing.assert_allclose(road_class_gq(k), ISO8608_GQ[letter], rtol=1e-15)
    key = jax.random.key(3)
    a = random_road(key, "C", speed=20.0, duration=0.5)
    b = random_road(key, 2, speed=20.0, duration=0.5)
    np.testing.assert_array_equal(a.heights, b.heights)
    with pytest.raises(ValueError, match="road_class must be one of A, B"):
        road_class_gq("Z")
    with pytest.raises(ValueError, match=r"road_class index must be in \[0, 7\]"):
        road_class_gq(9)
