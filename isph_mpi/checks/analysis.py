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
