"""Order tracking of run-ups and run-downs: the order map (Campbell diagram) and resonance crossings.

A gear mesh excites its structure at the mesh frequency and its harmonics, the *mesh orders*::

    f_mesh(t) = z1 n(t) / 60          [Hz]   (n: pinion speed [rpm], z1: pinion teeth)
    f_k(t)    = k f_mesh(t)           order k = 1, 2, 3, ...

In a run-up each order sweeps through the natural frequencies of the structure; where the ray
f = k f_mesh meets a natural frequency f_n the response peaks: a *resonance crossing* at the speed
n_k = 60 f_n / (k z1).

Order-tracked amplitude (complex demodulation in the mesh-angle domain).  With the mesh phase in
cycles tau(t) = z1 phi1(t) / (2 pi) (phi1 the pinion angle), the amplitude of order k about the
mesh cycle tau_c is::

    A_k(tau_c) = 2 | integral (x - xbar) exp(-2 pi i k tau) w(tau - tau_c) dtau | / integral w dtau

with w a Hann window M cycles long (M an integer, so every other integer order falls on a zero of
the window's transform) and xbar the window's weighted quadratic trend in tau (a slowly varying
mean load does not leak into the orders).  For
x = a cos(2 pi k tau + psi) it returns a exactly, at any sweep rate, because it follows the phase
of the order instead of a fixed frequency.  M follows the speed: M = f_mesh t_window rounded to
an even number of cycles, clipped to [min_cycles, max_cycles], so that the window is about
``t_window`` long (even, so that the half orders k +- 1/2, the background estimate of
:func:`find_crossings`, also fall on zeros of the window's transform).

The Campbell map is a spectrogram of the signal (Hann windows of ``t_window``, a linear trend
removed per window) whose frames are placed at the pinion speed of their centre times.

Crossings are found from the data (:func:`find_crossings`): near each speed where a ray meets a
natural frequency of the linearised structure (``model.natural_frequencies``), a local maximum of
A_k against speed that stands out of the curve, is not negligible, and stands out of the
non-order response (the amplitude at the half orders k -+ 1/2), located to a fraction of a grid
step by a parabola through the three highest points.  Speeds and amplitudes are magnitudes.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Mapping, Sequence

import numpy as np

RPM = 60.0 / (2.0 * math.pi)  # rad/s -> rpm

#: readable names of the DOF kinds of model.dof_names (kind_body, e.g. theta_pinion, y_gear_L)
_KIND_LABEL = {"theta": "rotation", "x": "x", "y": "y", "z": "axial", "thx": "tilt x", "thy": "tilt y"}


def _dof_label(name: str) -> str:
    kind, _, body = name.partition("_")
    return f"{body.replace('_', ' ')} {_KIND_LABEL.get(kind, kind)}"


# ----------------------------------------------------------------------------------------- modes

def modes(model) -> list[dict]:
    """Natural frequencies of the linearised structure with what moves in each mode.

    Returns, in ascending frequency (rigid-body mode dropped), dicts with ``mode_hz``,
    ``mesh_energy_fraction`` (share of the modal strain energy stored in the mesh spring: ~1 for
    the torsional mesh mode, 0 for a bearing mode the mesh force does not load) and ``dofs``
    (the DOFs carrying at least 20 % of the modal kinetic energy, largest first).  Frequencies come
    from ``model.natural_frequencies``; the shapes from ``model.linear_matrices`` when available
    (fields None otherwise).
    """
    from . import model as _model
    f_hz = np.asarray(_model.natural_frequencies(model), float) / (2.0 * math.pi)
    out = [{"mode_hz": float(f), "mesh_energy_fraction": None, "dofs": None} for f in f_hz]
    try:
        from scipy.linalg import eigh
        M, Kmat = _model.linear_matrices(model)
        _, K0 = _model.linear_matrices(model, k_total=0.0)
        w2, V = eigh(Kmat, M)
        names = model.dof_names
        keep = np.argsort(w2)[1:]
        if keep.size != f_hz.size:
            return out
        Km = Kmat - K0
        for d, i in zip(out, keep):
            v = V[:, i]
            e_tot = float(v @ Kmat @ v)
            d["mesh_energy_fraction"] = float(np.clip(v @ Km @ v / e_tot, 0.0, 1.0)) if e_tot > 0 else 0.0
            ke = np.diag(M) * v * v
            ke = ke / ke.sum()
            order = np.argsort(ke)[::-1]
            d["dofs"] = [str(names[j]) for j in order if ke[j] >= 0.2]
    except Exception:  # noqa: BLE001 - shapes are extra information; frequencies suffice
        pass
    return out


def mode_label(m: Mapping) -> str:
    """Short description of a mode from :func:`modes`: '2217 Hz, mesh (pinion rotation)'."""
    s = f"{m['mode_hz']:.0f} Hz"
    dofs = m.get("dofs")
    if dofs:
        s += " " + " + ".join(_dof_label(d) for d in dofs[:2])
    mef = m.get("mesh_energy_fraction")
    if mef is not None:
        s += f", {100 * mef:.0f} % mesh energy"
    return s


# ----------------------------------------------------------------------------------------- tracking

def mesh_cycles(t: np.ndarray, z1: int, phi: np.ndarray | None = None,
                w: np.ndarray | None = None) -> np.ndarray:
    """Mesh phase in cycles, z1 phi1 / (2 pi), from the pinion angle phi (or by integrating the
    speed w [rad/s] over t when no angle is given)."""
    t = np.asarray(t, float)
    if phi is None:
        if w is None:
            raise ValueError("mesh_cycles needs the pinion angle phi or the speed w")
        w = np.asarray(w, float)
        phi = np.concatenate([[0.0], np.cumsum(0.5 * (w[1:] + w[:-1]) * np.diff(t))])
    return z1 * np.asarray(phi, float) / (2.0 * math.pi)


@dataclass
class OrderTrack:
    """Order-tracked amplitudes of one or more signals over a run (see the module docs)."""
    t: np.ndarray                 # centre times of the evaluation windows [s]
    speed_rpm: np.ndarray         # |pinion speed| at those times [rpm]
    f_mesh: np.ndarray            # mesh frequency at those times [Hz]
    orders: tuple[int, ...]
    amplitude: dict[str, np.ndarray]  # signal -> (len(orders), len(t)) 0-peak amplitudes
    cycles: np.ndarray            # window length in mesh cycles at each centre
    z1: int
    #: signal -> (len(orders), len(t)): RMS of the amplitudes at the half orders k - 1/2 and
    #: k + 1/2, the level of what is not an order near order k (broadband or non-order response)
    background: dict[str, np.ndarray] = field(default_factory=dict)

    def amp(self, signal: str, order: int) -> np.ndarray:
        return self.amplitude[signal][self.orders.index(order)]


def order_track(t, signals: Mapping[str, np.ndarray], z1: int, phi=None, w=None,
                orders: Sequence[int] = (1, 2, 3), n_points: int = 400, t_window: float = 0.02,
                min_cycles: int = 4, max_cycles: int = 64) -> OrderTrack:  # even cycle counts
    """Amplitudes of the mesh orders of each signal against time and pinion speed.

    t: sample times [s] (need not be uniform); signals: name -> samples; z1: pinion teeth;
    phi: pinion angle [rad] (or w: pinion speed [rad/s], integrated); orders: mesh orders.
    The centres are spaced uniformly in time over the part of the run where a whole window of at
    least ``min_cycles`` mesh cycles, at most 4 t_window long, fits in the record.
    """
    t = np.asarray(t, float)
    if t.ndim != 1 or t.size < 16:
        raise ValueError("order_track needs at least 16 samples")
    tau = mesh_cycles(t, z1, phi, w)
    if tau[-1] < tau[0]:  # reverse rotation: the phase decreases; the amplitudes do not care
        tau = -tau
    tau = np.maximum.accumulate(tau)
    fm = np.gradient(tau, t)  # mesh frequency [Hz]
    # trapezoid weights in the mesh-angle domain
    dtau = np.empty_like(tau)
    dtau[1:-1] = 0.5 * (tau[2:] - tau[:-2])
    dtau[0] = 0.5 * (tau[1] - tau[0])
    dtau[-1] = 0.5 * (tau[-1] - tau[-2])
    # smoothed mesh frequency for the window lengths (a mesh cycle is not resolved at low speed)
    n_s = max(1, int(round(t_window / max(np.median(np.diff(t)), 1e-300))))
    fm_s = np.convolve(np.pad(fm, (n_s // 2, n_s - 1 - n_s // 2), mode="edge"), np.ones(n_s) / n_s,
                       mode="valid")
    cand = np.linspace(t[0], t[-1], 4 * n_points)
    fc = np.interp(cand, t, fm_s)
    M = np.clip(2 * np.round(fc * t_window / 2), min_cycles, max_cycles)
    tc_tau = np.interp(cand, t, tau)
    ok = (M / np.maximum(fc, 1e-300) <= 4 * t_window) & (tc_tau - M / 2 >= tau[0]) & \
         (tc_tau + M / 2 <= tau[-1])
    if not ok.any():
        raise ValueError("order_track: the run is too slow or too short for a window of "
                         f"{min_cycles} mesh cycles within {4 * t_window:g} s")
    i0, i1 = np.flatnonzero(ok)[[0, -1]]
    tcs = np.linspace(cand[i0], cand[i1], n_points)
    cen = np.interp(tcs, t, tau)
    Mc = np.clip(2 * np.round(np.interp(tcs, t, fm_s) * t_window / 2), min_cycles, max_cycles)
    orders = tuple(int(k) for k in orders)
    xs = {name: np.asarray(x, float) for name, x in signals.items()}
    amp = {name: np.zeros((len(orders), n_points)) for name in xs}
    bg = {name: np.zeros((len(orders), n_points)) for name in xs}
    no = len(orders)
    kk = np.concatenate([np.asarray(orders, float), np.asarray(orders, float) - 0.5,
                         np.asarray(orders, float) + 0.5])[:, None]
    lo = np.searchsorted(tau, cen - Mc / 2, side="left")
    hi = np.searchsorted(tau, cen + Mc / 2, side="right")
    # each window's time and mesh frequency: their means with the window's weights (uniform in
    # mesh angle), the speed its amplitudes belong to
    t_c = np.interp(cen, tau, t)
    f_c = np.interp(cen, tau, fm)
    for j in range(n_points):
        sl = slice(lo[j], hi[j])
        u = (tau[sl] - cen[j]) / Mc[j]  # -1/2 .. 1/2
        wgt = (0.5 + 0.5 * np.cos(2 * math.pi * u)) * dtau[sl]
        sw = wgt.sum()
        if sw <= 0:
            for name in xs:
                amp[name][:, j] = np.nan
                bg[name][:, j] = np.nan
            continue
        t_c[j] = (wgt @ t[sl]) / sw
        f_c[j] = (wgt @ fm[sl]) / sw
        E = np.exp(-2j * math.pi * kk * tau[sl][None, :])  # (orders, samples)
        # the window's weighted quadratic trend in tau is removed (a slowly varying mean load)
        P = np.vstack([np.ones_like(u), u, u * u])
        G = (P * wgt) @ P.T
        for name, x in xs.items():
            xv = x[sl]
            try:
                c = np.linalg.solve(G, (P * wgt) @ xv)
                xv = xv - c @ P
            except np.linalg.LinAlgError:
                xv = xv - (wgt @ xv) / sw
            A = 2.0 * np.abs(E @ (wgt * xv)) / sw
            amp[name][:, j] = A[:no]
            bg[name][:, j] = np.sqrt(0.5 * (A[no:2 * no] ** 2 + A[2 * no:] ** 2))
    return OrderTrack(t=t_c, speed_rpm=60.0 * f_c / z1, f_mesh=f_c, orders=orders, amplitude=amp,
                      cycles=Mc, z1=int(z1), background=bg)


# ----------------------------------------------------------------------------------------- map

@dataclass
class CampbellMap:
    """Spectrogram frames placed at the pinion speed of their centre times."""
    t: np.ndarray          # frame centre times [s]
    speed_rpm: np.ndarray  # pinion speed at those times [rpm]
    f: np.ndarray          # frequencies [Hz]
    amplitude: dict[str, np.ndarray]  # signal -> (len(t), len(f)) amplitude spectrum (0-peak)


def stft(x, fs: float, nperseg: int, noverlap: int, nfft: int):
    """Short-time Fourier transform of the real signal x: frames of nperseg samples every
    nperseg - noverlap, each with its least-squares line removed, a periodic Hann window and an
    nfft-point FFT, scaled by 1/sum(window); (f, frame centre times from 0, Z of shape
    (len(f), frames)).  The same numbers as scipy.signal.stft(x, fs, "hann", nperseg, noverlap,
    nfft, detrend="linear", boundary=None, padded=False) (to 1e-14, tested) without importing
    scipy.signal (about 1 s)."""
    from numpy.lib.stride_tricks import sliding_window_view
    step = nperseg - noverlap
    frames = sliding_window_view(x, nperseg)[::step]
    k = np.arange(nperseg, dtype=float)
    kc = k - k.mean()
    seg = frames - frames.mean(axis=1, keepdims=True) - np.outer(frames @ kc / (kc @ kc), kc)
    win = 0.5 - 0.5 * np.cos(2.0 * np.pi * k / nperseg)
    Z = np.fft.rfft(seg * win, n=nfft, axis=1) / win.sum()
    tt = (np.arange(frames.shape[0]) * step + 0.5 * nperseg) / fs
    return np.fft.rfftfreq(nfft, 1.0 / fs), tt, Z.T


def campbell_map(t, signals: Mapping[str, np.ndarray], speed_rpm, t_window: float = 0.025,
                 overlap: float = 0.875, f_max: float | None = None, pad: int = 4) -> CampbellMap:
    """Amplitude spectrogram of each signal (uniformly sampled at t) against pinion speed."""
    t = np.asarray(t, float)
    dt = float(np.median(np.diff(t)))
    if np.max(np.abs(np.diff(t) - dt)) > 1e-6 * dt:
        raise ValueError("campbell_map needs uniformly sampled signals")
    fs = 1.0 / dt
    nper = int(min(max(16, round(t_window * fs)), t.size))
    nfft = int(2 ** math.ceil(math.log2(nper * max(pad, 1))))
    out, f, tt = {}, None, None
    for name, x in signals.items():
        f, tt, Z = stft(np.asarray(x, float), fs, nper, int(overlap * nper), nfft)
        # stft scales by 1/sum(window): |Z| is half the 0-peak amplitude of a sinusoid
        A = 2.0 * np.abs(Z.T)
        if f_max is not None:
            keep = f <= f_max
            A = A[:, keep]
        out[name] = A
    if f_max is not None:
        f = f[f <= f_max]
    tt = tt + t[0]
    return CampbellMap(t=tt, speed_rpm=np.interp(tt, t, np.asarray(speed_rpm, float)), f=f, amplitude=out)


# ----------------------------------------------------------------------------------------- crossings

def _peak_refine(x: np.ndarray, y: np.ndarray, i: int) -> tuple[float, float]:
    """Vertex of the parabola through the points i-1, i, i+1 (abscissa, value)."""
    if i <= 0 or i >= len(x) - 1:
        return float(x[i]), float(y[i])
    x0, x1, x2 = x[i - 1:i + 2]
    y0, y1, y2 = y[i - 1:i + 2]
    den = (x0 - x1) * (x0 - x2) * (x1 - x2)
    if den == 0:
        return float(x1), float(y1)
    a = (x2 * (y1 - y0) + x1 * (y0 - y2) + x0 * (y2 - y1)) / den
    b = (x2 * x2 * (y0 - y1) + x1 * x1 * (y2 - y0) + x0 * x0 * (y1 - y2)) / den
    if a >= 0:
        return float(x1), float(y1)
    xv = -b / (2 * a)
    if not (min(x0, x2) <= xv <= max(x0, x2)):
        return float(x1), float(y1)
    c = y0 - a * x0 * x0 - b * x0
    return float(xv), float(a * xv * xv + b * xv + c)


def _local_peak(x: np.ndarray, a: np.ndarray, n_c: float, tol: float, min_drop: float,
                min_drop_other: float) -> tuple[float, float] | None:
    """The largest local maximum of a(x) with |x / n_c - 1| <= tol that stands out: it falls by at
    least ``min_drop`` of its value on one side and ``min_drop_other`` on the other, within
    +-3 tol of n_c (the search window's edges are not peaks).  Returns (x, value) refined by a
    parabola, or None."""
    sel = np.flatnonzero(np.abs(x / n_c - 1.0) <= tol)
    if sel.size < 3:
        return None
    best = None
    for i in sel:
        if i <= 0 or i >= len(a) - 1 or not (a[i] >= a[i - 1] and a[i] >= a[i + 1]) or a[i] <= 0:
            continue
        if best is not None and a[i] <= a[best]:
            continue
        wide = np.abs(x / n_c - 1.0) <= 3 * tol
        left = a[wide & (np.arange(len(a)) < i)]
        right = a[wide & (np.arange(len(a)) > i)]
        if left.size == 0 or right.size == 0:
            continue
        drops = sorted(((a[i] - left.min()) / a[i], (a[i] - right.min()) / a[i]))
        if drops[1] >= min_drop and drops[0] >= min_drop_other:
            best = i
    return None if best is None else _peak_refine(x, a, best)


def find_crossings(track: OrderTrack, mode_list: Sequence[Mapping] | Sequence[float],
                   signals: Sequence[str] | None = None, mode_tol: float = 0.05,
                   min_drop: float = 0.3, min_drop_other: float = 0.05, min_fraction: float = 0.02,
                   min_snr: float = 10.0, peak_window: float = 0.02) -> list[dict]:
    """Resonance crossings found from the order-tracked amplitudes.

    For every order k and natural frequency f_n whose ray crossing n_c = 60 f_n / (k z1) lies in
    the run, the order-k amplitude of each signal (``signals``, default all; the first one leads)
    is searched for a peak within +-``mode_tol`` of n_c (relative) that stands out (it falls by
    ``min_drop`` of its value on one side and ``min_drop_other`` on the other, see
    :func:`_local_peak`) and reaches ``min_fraction`` of the largest amplitude of that signal
    over all tracked orders in the run (2 %: -34 dB; weaker crossings are not reported), and
    ``min_snr`` times the background at the half orders k +- 1/2 there (10: 20 dB; the order must
    stand out of the non-order response -- a broadband excitation such as a random profile error
    gives ratios near 1 and no crossings).  A peak claimed by several modes belongs to the nearest
    one.  Each
    crossing: ``speed_rpm`` (the peak's), ``order``, ``frequency_hz`` (= order z1 speed / 60),
    ``mode_hz``, ``offset`` (frequency_hz / mode_hz - 1: a run-up passes a resonance before its
    response peaks, so offsets are mostly positive), ``found_in`` (the signal), and
    ``peak_<signal>`` for every tracked signal: its largest order-k amplitude within
    +-``peak_window`` of the crossing speed (0-peak, SI units).
    """
    ml = [m if isinstance(m, Mapping) else {"mode_hz": float(m)} for m in mode_list]
    names = list(signals) if signals is not None else list(track.amplitude)
    x_all = track.speed_rpm
    lo_n, hi_n = float(np.nanmin(x_all)), float(np.nanmax(x_all))
    found: dict[tuple[int, float], dict] = {}  # (order, speed) -> crossing
    a_max = {s: float(np.nanmax(track.amplitude[s])) for s in names}  # over all orders
    for k in track.orders:
        for j, m in enumerate(ml):
            n_c = 60.0 * m["mode_hz"] / (k * track.z1)
            if not (lo_n <= n_c <= hi_n):
                continue
            for s in names:
                a = np.asarray(track.amp(s, k), float)
                good = np.isfinite(a)
                if good.sum() < 5:
                    continue
                pk = _local_peak(x_all[good], a[good], n_c, mode_tol, min_drop, min_drop_other)
                if pk is None or pk[1] < min_fraction * a_max[s]:
                    continue
                n = pk[0]
                b = track.background.get(s)
                if b is not None:
                    b_k = float(np.interp(n, x_all[good], b[track.orders.index(k)][good]))
                    snr = pk[1] / b_k if b_k > 0 else math.inf
                    if snr < min_snr:
                        continue
                f = k * track.z1 * n / 60.0
                c = {"speed_rpm": float(n), "order": int(k), "frequency_hz": float(f),
                     "mode_hz": float(m["mode_hz"]), "offset": float(f / m["mode_hz"] - 1.0),
                     "found_in": s}
                if b is not None:
                    c["order_to_background"] = float(snr)
                for key in ("mesh_energy_fraction", "dofs"):
                    if m.get(key) is not None:
                        c["mode_" + key] = m[key]
                key = None
                for (kk, nn), old in found.items():  # the same peak claimed by another mode
                    if kk == k and abs(nn / n - 1.0) < 0.25 * mode_tol:
                        key = (kk, nn)
                if key is not None:
                    if abs(found[key]["offset"]) > abs(c["offset"]):
                        found.pop(key)
                    else:
                        break
                if any(cc["order"] == k and cc["mode_hz"] == c["mode_hz"] for cc in found.values()):
                    break
                found[(k, n)] = c
                break  # the leading signal that shows the crossing
    out = sorted(found.values(), key=lambda c: c["speed_rpm"])
    for c in out:
        sel = np.abs(track.speed_rpm / c["speed_rpm"] - 1.0) <= peak_window
        for s in track.amplitude:
            a = track.amp(s, c["order"])[sel]
            c["peak_" + s] = float(np.nanmax(a)) if a.size else float("nan")
    return out


def rays_crossing(mode_hz: Sequence[float], orders: Sequence[int], z1: int, rpm_min: float,
                  rpm_max: float) -> list[dict]:
    """Where the order rays meet the natural frequencies inside [rpm_min, rpm_max] (geometry only,
    no data): [{"order", "mode_hz", "speed_rpm"}]."""
    out = []
    for k in orders:
        for f in mode_hz:
            n = 60.0 * f / (k * z1)
            if rpm_min <= n <= rpm_max:
                out.append({"order": int(k), "mode_hz": float(f), "speed_rpm": float(n)})
    return sorted(out, key=lambda c: c["speed_rpm"])


# ----------------------------------------------------------------------------------------- runs

def is_speed_sweep(w: np.ndarray, min_ratio: float = 0.3, monotone: float = 0.9) -> bool:
    """True for a run-up or run-down: |speed| changes by at least ``min_ratio`` of its maximum and
    moves in one direction over at least ``monotone`` of its total variation."""
    w = np.abs(np.asarray(w, float))
    if w.size < 16 or not np.all(np.isfinite(w)) or w.max() <= 0:
        return False
    n = max(1, w.size // 200)
    ws = np.convolve(w, np.ones(n) / n, mode="valid")
    d = np.diff(ws)
    tv = np.abs(d).sum()
    return bool(np.ptp(ws) >= min_ratio * w.max() and tv > 0 and abs(d.sum()) >= monotone * tv)


@dataclass
class RunupAnalysis:
    """Order map, order-tracked amplitudes and crossings of one run (see :func:`analyse_runup`)."""
    track: OrderTrack
    campbell: CampbellMap
    modes: list[dict]
    crossings: list[dict]
    z1: int
    units: dict[str, str] = field(default_factory=dict)
    labels: dict[str, str] = field(default_factory=dict)
    sample_rate: float = math.nan  # of the analysed record [Hz]

    def summary(self) -> dict:
        """JSON-ready: crossings (``peak_<signal>`` keys as given), modes, orders, settings."""
        return {"crossings": self.crossings, "modes": self.modes, "orders": list(self.track.orders),
                "z_pinion": self.z1, "sample_rate_hz": self.sample_rate,
                "speed_range_rpm": [float(np.min(self.track.speed_rpm)), float(np.max(self.track.speed_rpm))],
                "units": dict(self.units)}

    def save_npz(self, path) -> None:
        d = {"track_t": self.track.t, "track_speed_rpm": self.track.speed_rpm,
             "track_f_mesh": self.track.f_mesh, "track_cycles": self.track.cycles,
             "orders": np.asarray(self.track.orders), "z1": np.asarray(self.z1),
             "map_t": self.campbell.t, "map_speed_rpm": self.campbell.speed_rpm, "map_f": self.campbell.f}
        for s, a in self.track.amplitude.items():
            d[f"track_{s}"] = a
        for s, a in self.campbell.amplitude.items():
            d[f"map_{s}"] = a.astype(np.float32)
        np.savez_compressed(path, **d)


def analyse_runup(t, signals: Mapping[str, np.ndarray], z1: int, mode_list, phi=None, w=None,
                  orders: Sequence[int] = (1, 2, 3), t_window: float = 0.02, n_points: int = 400,
                  f_max: float | None = None, units: Mapping[str, str] | None = None,
                  labels: Mapping[str, str] | None = None, **crossing_kw) -> RunupAnalysis:
    """Order tracking, Campbell map and resonance crossings of a uniformly sampled run.

    ``mode_list``: :func:`modes` of the model (or plain frequencies [Hz]); ``phi``/``w``: the
    pinion angle [rad] / speed [rad/s] at t (the angle is preferred).  The first signal leads the
    crossing search (see :func:`find_crossings`).
    """
    t = np.asarray(t, float)
    trk = order_track(t, signals, z1, phi=phi, w=w, orders=orders, n_points=n_points,
                      t_window=t_window)
    if w is None:
        tau = mesh_cycles(t, z1, phi=phi)
        w = np.gradient(tau, t) * 2 * math.pi / z1
    speed = np.abs(np.asarray(w, float)) * RPM
    fs = 1.0 / float(np.median(np.diff(t)))
    cm = campbell_map(t, signals, speed, t_window=max(t_window, 16 / fs),
                      f_max=min(f_max or fs / 2, fs / 2))
    ml = [m if isinstance(m, Mapping) else {"mode_hz": float(m)} for m in mode_list]
    cr = find_crossings(trk, ml, **crossing_kw)
    return RunupAnalysis(track=trk, campbell=cm, modes=[dict(m) for m in ml], crossings=cr, z1=int(z1),
                         units=dict(units or {}), labels=dict(labels or {}), sample_rate=fs)


def modes_of(params: Mapping) -> list[dict]:
    """:func:`modes` of the model built from resolved parameters (a case's dict)."""
    import warnings
    from .model import build_model
    with warnings.catch_warnings():  # e.g. the ISO fit-range note: the run itself reported it
        warnings.simplefilter("ignore")
        return modes(build_model(dict(params)))


def analyse_run(t, data: Mapping[str, np.ndarray], params: Mapping, signals: Sequence[str] = ("F_mesh", "dte"),
                **kw) -> RunupAnalysis | None:
    """:func:`analyse_runup` of a library or FMU run given as arrays named like the library's outputs
    (``t``, ``w_pinion``, ``phi_pinion`` if available, and the ``signals``), with the natural
    frequencies of the model of ``params``.  None when the run is not a run-up/run-down
    (:func:`is_speed_sweep`), or its sampling does not resolve three mesh orders (reason logged)."""
    import logging
    log = logging.getLogger(__name__)
    t = np.asarray(t, float)
    w = np.asarray(data["w_pinion"], float)
    if not is_speed_sweep(w):
        log.debug("order map skipped: the pinion speed does not sweep (not a run-up or run-down)")
        return None
    z1 = int(params["z_pinion"])
    fs = 1.0 / float(np.median(np.diff(t)))
    f_mesh_max = z1 * float(np.max(np.abs(w))) / (2 * math.pi)
    orders = tuple(k for k in kw.pop("orders", (1, 2, 3)) if 2.0 * k * f_mesh_max < fs)
    if not orders:
        log.warning("order map skipped: the sample rate %.4g Hz does not resolve the mesh frequency "
                    "(up to %.4g Hz); use a smaller output interval", fs, f_mesh_max)
        return None
    f_top = max(orders) * f_mesh_max
    phi = data.get("phi_pinion") if hasattr(data, "get") else None
    sig = {s: np.asarray(data[s], float) for s in signals}
    ml = modes_of(params)
    f_max = min(fs / 2.0, 1.25 * max([f_top] + [m["mode_hz"] for m in ml]))
    try:
        return analyse_runup(t, sig, z1, ml, phi=None if phi is None else np.asarray(phi, float), w=w,
                             orders=orders, f_max=f_max, **kw)
    except ValueError as e:
        log.info("order map skipped: %s", e)
        return None
