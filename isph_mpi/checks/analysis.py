"""Comparing series: a run's CSV files, measured gauge records, errors and leading waves.

Used by the scripts in ``postprocess/`` and by the validation tests; plain numpy, no MPI.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np


def read_series(path):
    """A CSV series written by :class:`isph_mpi.simulation.monitors.Monitors`: (column names, array)."""
    lines = [ln for ln in Path(path).read_text().splitlines() if ln and not ln.startswith("#")]
    names = lines[0].split(",")
    data = np.array([[float(v) for v in ln.split(",")] for ln in lines[1:]], ndmin=2)
    return names, data


def on_times(t_model, y_model, t):
    """The model series linearly interpolated onto the times ``t`` (NaN outside its range)."""
    return np.interp(t, t_model, y_model, left=np.nan, right=np.nan)


def rms(a):
    """Root mean square of the finite entries of ``a``; NaN when there are none."""
    a = np.asarray(a, dtype=float)
    a = a[np.isfinite(a)]
    return float(np.sqrt(np.mean(a * a))) if len(a) else float("nan")


def r_squared(model, measured):
    """Coefficient of determination of a model series against a measured one on the same
    times: ``R^2 = 1 - SS_res/SS_tot``, ``SS_res = sum (model - measured)^2``, ``SS_tot =
    sum (measured - mean(measured))^2``, over the samples where both are finite. 1 is a perfect
    match, 0 no better than the record's mean, negative worse. Zhou & Teng (2010), Table 3, score
    their models at gauge g2 by it."""
    m, d = np.asarray(model, dtype=float), np.asarray(measured, dtype=float)
    ok = np.isfinite(m) & np.isfinite(d)
    m, d = m[ok], d[ok]
    ss_tot = float(np.sum((d - d.mean()) ** 2)) if len(d) else 0.0
    if ss_tot == 0.0:
        return float("nan")
    return 1.0 - float(np.sum((m - d) ** 2)) / ss_tot


def running_median(y, half=2):
    """The median over ``2 half + 1`` samples centred on each finite sample (NaNs skipped, NaN
    where the sample itself is NaN): drops the one-sample spikes of a film or a drop in a
    run-up series."""
    y = np.asarray(y, float)
    ok = np.isfinite(y)
    return np.array([np.median(y[max(0, i - half):i + half + 1][ok[max(0, i - half):i + half + 1]]) if ok[i]
                     else np.nan for i in range(len(y))])


def first_crest_above(t, eta, threshold=0.005):
    """Time and height of the first local maximum above ``threshold`` (m), or (None, None): the
    Heinrich leading crest. :func:`leading_waves` is the scale-free measure for small waves."""
    for k in range(1, len(eta) - 1):
        if eta[k] > threshold and eta[k] >= eta[k - 1] and eta[k] >= eta[k + 1]:
            return float(t[k]), float(eta[k])
    return None, None


def leading_waves(t, eta, fraction=0.3):
    """The leading trough and the leading crest of a gauge record.

    A wave is a run of samples of one sign beyond ``fraction`` of the record's largest |eta|; the
    leading trough (crest) is the extreme of the first such negative (positive) run. Returns
    ``{"trough": (t, eta) or None, "crest": (t, eta) or None}``.
    """
    t, eta = np.asarray(t, float), np.asarray(eta, float)
    ok = np.isfinite(eta)
    t, eta = t[ok], eta[ok]
    out = {"trough": None, "crest": None}
    if len(eta) == 0:
        return out
    level = fraction * np.max(np.abs(eta))
    for name, sign in (("trough", -1.0), ("crest", 1.0)):
        beyond = sign * eta > level
        if not beyond.any():
            continue
        k0 = int(np.argmax(beyond))
        k1 = k0
        while k1 + 1 < len(eta) and sign * eta[k1 + 1] > 0:  # the run goes on until the sign changes
            k1 += 1
        k = k0 + int(np.argmax(sign * eta[k0:k1 + 1]))
        out[name] = (float(t[k]), float(eta[k]))
    return out


def compare_gauge(t_data, eta_data, t_model, eta_model, t_range):
    """Errors of a model gauge against a measured one over ``t_range`` (same units).

    Returns a dict: RMS of (model - measured), its ratio to the largest measured |eta|, the
    coefficient of determination ``r2`` (:func:`r_squared`) at the measured times, and for
    the leading trough and crest the measured and modelled (time, eta), the amplitude error
    relative to the measured amplitude and the time error.
    """
    sel = (t_data >= t_range[0] - 1e-9) & (t_data <= t_range[1] + 1e-9)
    td, ed = t_data[sel], eta_data[sel]
    em = on_times(t_model, eta_model, td)
    peak = float(np.max(np.abs(ed)))
    res = {"rms": rms(em - ed), "max_abs_measured": peak, "r2": r_squared(em, ed)}
    res["rms_over_max"] = res["rms"] / peak if peak > 0 else float("nan")
    msel = (t_model >= t_range[0] - 1e-9) & (t_model <= t_range[1] + 1e-9)
    wd = leading_waves(td, ed)
    wm = leading_waves(t_model[msel], eta_model[msel])
    for name in ("trough", "crest"):
        d, m = wd[name], wm[name]
        entry = {"measured": d, "model": m}
        if d and m:
            entry["amplitude_error"] = (m[1] - d[1]) / abs(d[1])
            entry["time_error_s"] = m[0] - d[0]
        res["leading_" + name] = entry
    return res


def best_shift(t_data, y_data, t_model, y_model, t_range, max_shift=0.2, step=0.005):
    """The time shift ``s`` of the model that minimises RMS(model(t + s) - measured(t)) over
    ``t_range``: how late (s > 0) or early the model is. A diagnostic of timing, never a
    correction: returns ``(s, rms at s)``."""
    sel = (t_data >= t_range[0] - 1e-9) & (t_data <= t_range[1] + 1e-9)
    td, yd = t_data[sel], y_data[sel]
    best = (0.0, float("inf"))
    for s in np.arange(-max_shift, max_shift + 0.5 * step, step):
        e = rms(on_times(t_model, y_model, td + s) - yd)
        if e < best[1]:
            best = (float(s), e)
    return best


# wall-pressure series (docs/notes/wall_pressure_measurement.md) --------------------------------
# A series is taken as the piecewise-linear curve through its samples, whatever their spacing (a
# probe sampled every step has as many spacings as steps): integrals, means and the box filter are
# exact for that curve.

def _antiderivative(t, y, tau):
    """The integral of the piecewise-linear ``y(t)`` from ``t[0]`` to each ``tau`` (clipped to
    the series' range), exact."""
    t, y = np.asarray(t, dtype=float), np.asarray(y, dtype=float)
    seg = np.concatenate([[0.0], np.cumsum(0.5 * (y[1:] + y[:-1]) * np.diff(t))])
    tau = np.clip(np.asarray(tau, dtype=float), t[0], t[-1])
    k = np.clip(np.searchsorted(t, tau, side="right") - 1, 0, len(t) - 2)
    dt = t[k + 1] - t[k]
    u = tau - t[k]
    slope = np.where(dt > 0, (y[k + 1] - y[k]) / np.where(dt > 0, dt, 1.0), 0.0)
    return seg[k] + y[k] * u + 0.5 * slope * u * u


def impulse(t, y, lo, hi):
    """The integral of the series over ``lo <= t <= hi`` (its part inside the series' range):
    with ``y = p/(rho g H)`` and ``t`` in t sqrt(g/H), the wall's pressure impulse in those units
    (Lobovsky p1 over [2.3, 3.2]: measured 1.07)."""
    return float(_antiderivative(t, y, hi) - _antiderivative(t, y, lo))


def time_mean(t, y, lo, hi):
    """The time-weighted mean of the series over ``lo <= t <= hi`` (clipped to its range; NaN
    if that is empty), not the mean of the samples, which weights short steps more."""
    a, b = max(lo, float(t[0])), min(hi, float(t[-1]))
    return impulse(t, y, a, b) / (b - a) if b > a else float("nan")


def box_filter(t, y, width):
    """The series' running mean over a window ``width`` wide centred on each sample (clipped to
    the series' range at its ends), as a sensor that averages over ``width`` in time reads it;
    peers filter over 0.01 t sqrt(g/H)."""
    t = np.asarray(t, dtype=float)
    a = np.maximum(t - 0.5 * width, t[0])
    b = np.minimum(t + 0.5 * width, t[-1])
    with np.errstate(invalid="ignore", divide="ignore"):
        out = (_antiderivative(t, y, b) - _antiderivative(t, y, a)) / (b - a)
    return np.where(b > a, out, np.asarray(y, dtype=float))


def window_max(t, y, lo, hi):
    """``[the largest sample over lo <= t <= hi, its t]`` (NaNs if no sample is there): the first
    impact's maximum when the window holds the first impact only (Buchner [2.5, 3.2],
    Lobovsky [2.3, 3.2] in t sqrt(g/H))."""
    t, y = np.asarray(t, dtype=float), np.asarray(y, dtype=float)
    sel = np.flatnonzero((t >= lo) & (t <= hi))
    if len(sel) == 0:
        return [float("nan"), float("nan")]
    k = sel[int(np.argmax(y[sel]))]
    return [float(y[k]), float(t[k])]


def resample_like_probes(t, y, interval, start=None):
    """What a probe sampled every ``interval`` would have written, from a series sampled more
    often (every step): at each due time ``start + k interval`` the first sample at or after it,
    as :meth:`isph_mpi.simulation.monitors.Monitors.sample` takes them (each sample once).
    Returns ``(t, y)``."""
    t, y = np.asarray(t, dtype=float), np.asarray(y, dtype=float)
    t0 = t[0] if start is None else start
    due = t0 + interval * np.arange(int(np.floor((t[-1] - t0) / interval + 1e-9)) + 1)
    k = np.unique(np.searchsorted(t, due - 1e-12, side="left"))
    k = k[k < len(t)]
    return t[k], y[k]
