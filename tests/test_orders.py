"""Order tracking and resonance crossings (gearmesh_fmu.orders) on synthetic run-ups with known
orders, a known resonance and a listed mode that is not excited."""
from __future__ import annotations

import math

import numpy as np
import pytest

from gearmesh_fmu import orders as O

Z1 = 29
F_R, XI = 700.0, 0.03      # the resonance in the synthetic response
F_QUIET = 1800.0           # a listed natural frequency the synthetic signal does not respond at
AMPS = {1: 100.0, 2: 30.0, 3: 10.0}


def _frf(f):
    """Quasi-static single-mode amplification at frequency f (peak at F_R sqrt(1 - 2 XI^2))."""
    r = f / F_R
    return 1.0 / np.sqrt((1 - r * r) ** 2 + (2 * XI * r) ** 2)


def _runup(reverse=False, fs=20000.0, rpm_end=3000.0, noise=0.2):
    """Pinion 0 -> rpm_end in 1 s (or back down): times, angle, speed, response (orders 1-3 through
    the resonance, on a rising mean load, with white noise)."""
    t = np.arange(0.0, 1.0 + 0.5 / fs, 1.0 / fs)
    a = 2 * math.pi * rpm_end / 60.0  # rad/s^2
    if reverse:
        w = a * (1.0 - t)
        phi = a * (t - 0.5 * t * t)
    else:
        w = a * t
        phi = 0.5 * a * t * t
    tau = Z1 * phi / (2 * math.pi)
    f_mesh = Z1 * w / (2 * math.pi)
    x = 2e4 + 5e3 * t ** 2
    for k, amp in AMPS.items():
        x = x + amp * _frf(k * f_mesh) * np.cos(2 * math.pi * k * tau + 0.3 * k)
    x = x + np.random.default_rng(1).normal(0.0, noise, t.size)
    return t, phi, w, x


@pytest.mark.parametrize("reverse,use_angle", [(False, True), (False, False), (True, True)])
def test_crossings_of_a_synthetic_run_up_are_found(reverse, use_angle):
    t, phi, w, x = _runup(reverse)
    a = O.analyse_runup(t, {"x": x}, Z1, [F_R, F_QUIET], phi=phi if use_angle else None, w=w)
    cr = a.crossings
    # each order passes the resonance once; the mode at 1800 Hz is crossed by orders 2 and 3
    # inside the run but the signal does not respond there: no crossing
    assert sorted(c["order"] for c in cr) == [1, 2, 3], cr
    for c in cr:
        k = c["order"]
        f_peak = F_R * math.sqrt(1.0 - 2.0 * XI * XI)
        assert c["mode_hz"] == F_R
        assert c["speed_rpm"] == pytest.approx(60.0 * f_peak / (k * Z1), rel=0.01)
        assert c["frequency_hz"] == pytest.approx(F_R, rel=0.01)
        assert c["frequency_hz"] == pytest.approx(k * Z1 * c["speed_rpm"] / 60.0, rel=1e-12)
        # the amplitude at the peak: the synthetic order amplitude through the resonance, smoothed
        # by the ~20 ms window over a peak ~2 XI wide
        assert 0.5 * AMPS[k] * _frf(f_peak) < c["peak_x"] <= 1.01 * AMPS[k] * _frf(f_peak)
        assert c["order_to_background"] > 10.0


def test_order_amplitudes_away_from_the_resonance_are_the_synthetic_ones():
    t, phi, w, x = _runup(noise=0.02)  # order 3 falls to 0.3 at 3000 rpm
    tr = O.order_track(t, {"x": x}, Z1, phi=phi)
    assert tr.orders == (1, 2, 3)
    assert np.all(np.diff(tr.speed_rpm) > 0)
    assert tr.speed_rpm[0] < 200 and tr.speed_rpm[-1] > 2900
    for k, amp in AMPS.items():
        f = k * tr.f_mesh
        far = np.abs(f / F_R - 1.0) > 0.4  # the window does not reach the resonance
        quiet = np.all([np.abs(j * tr.f_mesh / F_R - 1.0) > 0.4 for j in AMPS], axis=0)
        expected = amp * _frf(f[far])
        # within 3 %: the amplitude varies along a window (H over +-60 Hz at order 3 near 300 rpm)
        assert np.max(np.abs(tr.amp("x", k)[far] / expected - 1.0)) < 0.03, k
        # little at the half orders (leakage of the orders through the window and the trend
        # removal): clean orders stand out of the background by more than the 10 the crossing
        # search asks for
        assert np.max(tr.background["x"][tr.orders.index(k)][quiet] / (amp * _frf(f[quiet]))) < 0.05
    # the tracked speed is the speed of the run (centre of each window)
    assert tr.speed_rpm == pytest.approx(np.interp(tr.t, t, w) * 60 / (2 * math.pi), rel=2e-3, abs=0.5)


def test_campbell_map_shows_the_orders_at_their_frequencies():
    t, phi, w, x = _runup()
    speed = w * 60 / (2 * math.pi)
    cm = O.campbell_map(t, {"x": x}, speed, t_window=0.025, f_max=3000.0)
    df = cm.f[1] - cm.f[0]
    inner = (cm.speed_rpm > 400) & (cm.speed_rpm < 2800)
    f_mesh = Z1 * cm.speed_rpm / 60.0
    # below 1.5 f_mesh the strongest line is order 1
    for i in np.flatnonzero(inner):
        sel = cm.f < 1.5 * f_mesh[i]
        f_top = cm.f[sel][np.argmax(cm.amplitude["x"][i][sel])]
        assert abs(f_top - f_mesh[i]) <= 2 * df + 0.025 * 1450.0  # resolution + sweep in a window


def test_broadband_response_gives_no_crossings():
    """A response of random (non-order) content at the order level: peaks of the order curves near
    the ray crossings are not resonance crossings (order-to-background ratio near 1)."""
    t, phi, w, x0 = _runup(noise=0.0)
    rng = np.random.default_rng(7)
    fs = 1.0 / (t[1] - t[0])
    from scipy.signal import butter, sosfiltfilt
    noise = sosfiltfilt(butter(4, [200.0, 3000.0], btype="band", fs=fs, output="sos"),
                        rng.normal(0.0, 1.0, t.size))
    x = 2e4 + 300.0 * noise / noise.std() + 0.05 * (x0 - 2e4 - 5e3 * t ** 2)
    a = O.analyse_runup(t, {"x": x}, Z1, [F_R, F_QUIET, 322.0, 635.0], phi=phi, w=w)
    assert a.crossings == []
    # ... while the same orders clean, at the same level, do cross
    b = O.analyse_runup(t, {"x": x0}, Z1, [F_R, F_QUIET, 322.0, 635.0], phi=phi, w=w)
    assert {(c["order"], c["mode_hz"]) for c in b.crossings} == {(1, F_R), (2, F_R), (3, F_R)}


def test_speed_sweep_detection():
    t = np.linspace(0, 1, 2001)
    assert O.is_speed_sweep(300.0 * t)
    assert O.is_speed_sweep(300.0 * (1 - t))
    assert not O.is_speed_sweep(100.0 + 0.1 * np.sin(40 * t))      # steady speed
    assert not O.is_speed_sweep(300.0 * np.sin(math.pi * t))        # up and down again


def test_modes_of_the_reference_model():
    from gearmesh_fmu import model as M
    from gearmesh_fmu.parameters import resolve
    m = M.build_model(resolve("reference_run"))
    ml = O.modes(m)
    f = M.natural_frequencies(m) / (2 * math.pi)
    assert [d["mode_hz"] for d in ml] == pytest.approx(list(f), rel=1e-12)
    # the torsional mesh mode (highest) stores most of its strain energy in the mesh spring; the
    # bearing modes far less
    mef = [d["mesh_energy_fraction"] for d in ml]
    assert mef[-1] > 0.8 and max(mef[:-1]) < 0.2
    assert ml[-1]["dofs"][0] == "theta_pinion"


@pytest.mark.parametrize("nper,overlap,nfft", [(500, 0.875, 2048), (64, 0.5, 64), (101, 0.9, 512)])
def test_stft_is_scipys(nper, overlap, nfft):
    """orders.stft (numpy; the Campbell maps) against scipy.signal.stft with the same options."""
    from scipy import signal as sps
    from gearmesh_fmu.orders import stft
    rng = np.random.default_rng(nper)
    fs = 20000.0
    n = 4001
    x = np.cumsum(rng.normal(size=n)) + 50.0 * np.sin(2 * np.pi * 300.0 * np.arange(n) / fs) + 3.0
    nov = int(overlap * nper)
    f1, t1, Z1 = sps.stft(x, fs=fs, window="hann", nperseg=nper, noverlap=nov, nfft=nfft,
                          detrend="linear", boundary=None, padded=False)
    f2, t2, Z2 = stft(x, fs, nper, nov, nfft)
    assert Z1.shape == Z2.shape
    assert np.array_equal(f1, f2) and np.allclose(t1, t2, rtol=0, atol=1e-12)
    assert np.max(np.abs(Z1 - Z2)) < 1e-13 * np.max(np.abs(Z1))
