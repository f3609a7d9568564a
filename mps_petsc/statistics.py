"""Means of fluctuating signals with a confidence interval from batch means.

A time series sampled at steps (weights Δt) is cut into ``n`` batches of equal
duration; the batch means b_k are close to independent when a batch is much longer
than the signal's correlation time, so the mean's standard error is

    SE = sd(b_k) / √n        (sd with n − 1 in the denominator),

and the 95 % interval is mean ± t_{0.975, n−1} SE (Student's t: with few batches the
normal 1.96 would be too narrow). Reference: Law & Kelton, "Simulation Modeling and
Analysis", §9.5 (batch means). Pure numpy, no solver imports.
"""

from __future__ import annotations

import numpy as np

# Student's t, two-sided 95 %, by degrees of freedom 1..30 (standard tables).
_T975 = [12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228, 2.201, 2.179, 2.160,
         2.145, 2.131, 2.120, 2.110, 2.101, 2.093, 2.086, 2.080, 2.074, 2.069, 2.064, 2.060, 2.056,
         2.052, 2.048, 2.045, 2.042]


def t975(dof: int) -> float:
    """Two-sided 95 % quantile of Student's t with ``dof`` degrees of freedom."""
    return _T975[dof - 1] if dof <= len(_T975) else 1.960


def batch_means(t: np.ndarray, values: np.ndarray, n: int = 5) -> dict:
    """Mean of ``values`` sampled at times ``t`` (equal weights for equal spacing), its
    standard error and 95 % half-width from ``n`` batches of equal duration."""
    t, values = np.asarray(t, float), np.asarray(values, float)
    if len(values) < 2 * n:
        raise ValueError(f"{len(values)} samples are too few for {n} batches")
    edges = np.linspace(t[0], t[-1], n + 1)
    which = np.clip(np.searchsorted(edges, t, side="right") - 1, 0, n - 1)
    means = np.array([values[which == k].mean() for k in range(n)])
    se = means.std(ddof=1) / np.sqrt(n)
    return {"mean": float(values.mean()), "stderr": float(se), "half_width_95": float(t975(n - 1) * se),
            "batches": n, "batch_means": means.tolist()}


def shedding_periods(t: np.ndarray, lift: np.ndarray, smooth: float | None = None,
                     band: tuple[float, float] | None = None) -> dict:
    """Vortex-shedding period of a lift signal over a window, and how many periods the
    window covers.

    Two estimates:

    * spectral: the peak of the lift's power spectrum (mean and linear trend removed,
      uniform resampling, a 5-bin running mean over frequency so one noisy bin does
      not win; the raw maximum within two bins of its peak is taken),
      searched in ``band`` = (f_min, f_max) Hz where given, else above 2/T
      (two periods in the window). Particle pressure noise puts most of a lift's power
      at high frequency (measured on the thesis's square: a third above 16 Hz), so a
      caller that knows the body should pass the band of plausible Strouhal numbers;
    * crossings: the mean spacing of upward crossings about the mean, with hysteresis
      (a crossing counts when the signal rises above +h after having been below −h,
      h = ½ sd of the smoothed signal), after a moving average over ``smooth`` seconds
      (default: a quarter of the spectral period), so that noise adds no crossings.

    ``periods`` is the window's length over the crossing period (the spectral one where
    fewer than two crossings exist, or where the crossings' frequency lies outside
    ``band``); 0 and both periods None where neither estimate exists, as in a window
    shorter than two periods of the band (SPHERIC Test 6's 4 s at St ≈ 0.15, U = D = 1,
    a period of about 7 s). Estimates that disagree say the lift is not
    clearly periodic: both are returned so the reader sees it.
    """
    t, lift = np.asarray(t, float), np.asarray(lift, float)
    span = t[-1] - t[0]
    grid = np.linspace(t[0], t[-1], len(t))
    dt = grid[1] - grid[0]
    raw = np.interp(grid, t, lift)
    raw = raw - np.polyval(np.polyfit(grid, raw, 1), grid)
    raw_power = np.abs(np.fft.rfft(raw)) ** 2
    power = np.convolve(raw_power, np.ones(5) / 5, mode="same")
    freq = np.fft.rfftfreq(len(raw), dt)
    lo, hi = band if band is not None else (2.0 / span, np.inf)
    search = np.nonzero((freq >= max(lo, 2.0 / span)) & (freq <= hi))[0]
    spectral_period = None
    if len(search):
        k = search[np.argmax(power[search])]  # the smoothed peak, then the raw bin
        near = np.arange(max(k - 2, search[0]), min(k + 3, search[-1] + 1))  # at it
        spectral_period = float(1.0 / freq[near[np.argmax(raw_power[near])]])
    if smooth is None:
        # a quarter of the spectral period; where the window holds no two periods of the
        # band, a quarter of the band's shortest period, so that noise adds no crossings
        if spectral_period:
            smooth = 0.25 * spectral_period
        elif band is not None and np.isfinite(band[1]):
            smooth = 0.25 / band[1]
    signal = raw
    if smooth:
        width = max(1, int(round(smooth / dt)))
        signal = np.convolve(raw, np.ones(width) / width, mode="same")
    h = 0.5 * signal.std()
    state = np.where(signal > h, 1, np.where(signal < -h, -1, 0))
    armed = state[state != 0]  # the sequence of excursions beyond ±h
    where = np.nonzero(state)[0]
    up = where[1:][(armed[:-1] < 0) & (armed[1:] > 0)]
    crossing_period = float(np.diff(grid[up]).mean()) if len(up) >= 2 else None
    if crossing_period and band is not None and not band[0] <= 1.0 / crossing_period <= band[1]:
        crossing_period = None  # outside the plausible band: noise, not shedding
    period = crossing_period or spectral_period
    return {"period_crossings": crossing_period, "period_spectrum": spectral_period,
            "crossings": int(len(up)), "periods": float(span / period) if period else 0.0,
            "smooth": smooth}
