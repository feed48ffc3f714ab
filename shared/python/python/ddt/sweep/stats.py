"""The statistics of a sweep's report, rliable's (Agarwal et al., "Deep RL at the edge of the
statistical precipice", NeurIPS 2021), written against its definitions and vectorised (rliable
resamples in a Python loop: minutes for a report of a few hundred intervals):

- the interquartile mean (IQM) of a (runs x tasks) score matrix: the mean of the middle 50% of
  all its scores, ``scipy.stats.trim_mean(scores, 0.25, axis=None)`` (rliable's
  ``metrics.aggregate_iqm``): ``int(0.25 * n)`` scores cut from each end;
- 95% stratified bootstrap confidence intervals: each resample draws, for every task
  independently, as many runs as it has with replacement; the interval is the 2.5th and 97.5th
  percentiles of the statistic over the resamples (rliable's ``get_interval_estimates`` with
  ``method="percentile"``). A group's cell at one x is one task, so there the stratified
  bootstrap is the plain one over its seeds.

``tests/test_sweep.py`` checks both against rliable itself.
"""
import numpy as np

RESAMPLES = 50_000


def iqm(scores):
    """IQM of all of ``scores`` (any shape)."""
    x = np.sort(np.asarray(scores, dtype=np.float64).ravel())
    cut = int(0.25 * x.size)
    return float(x[cut:x.size - cut].mean())


def _iqm_rows(samples):
    """IQM of each row of ``samples`` (reps, n)."""
    n = samples.shape[1]
    cut = int(0.25 * n)
    return np.sort(samples, axis=1)[:, cut:n - cut].mean(axis=1)


def stratified_bootstrap_iqm(scores, reps=RESAMPLES, seed=0, size=0.95):
    """(IQM, low, high) of a (runs x tasks) matrix (a 1-D array: one task)."""
    m = np.asarray(scores, dtype=np.float64)
    if m.ndim == 1:
        m = m[:, None]
    runs, tasks = m.shape
    rng = np.random.default_rng(seed)
    cols = [m[rng.integers(0, runs, size=(reps, runs)), t] for t in range(tasks)]
    stats = _iqm_rows(np.concatenate(cols, axis=1))
    lo, hi = np.percentile(stats, [100 * (1 - size) / 2, 100 * (1 + size) / 2])
    return iqm(m), float(lo), float(hi)


def interval(values, reps=RESAMPLES, seed=0):
    """(mean, IQM, IQM's 95% interval low, high) of one group's runs (missing ones left out);
    None without runs."""
    x = np.asarray([v for v in values if v is not None and np.isfinite(v)], dtype=np.float64)
    if x.size == 0:
        return None
    point, lo, hi = stratified_bootstrap_iqm(x, reps=reps, seed=seed)
    return float(x.mean()), point, lo, hi
