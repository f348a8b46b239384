"""Small statistics used by the paper reports: binomial confidence intervals and 2x2 chi-square tests.

Everything here works on plain counts (successes out of n trials), so the functions can be checked
against published numbers without any DataFrame around them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from . import stats_memo

# scipy is imported only to compute a result that neither this process nor the report directory has kept
# (`scooplab.report.stats_memo`): scipy.stats costs ~1 s of a report, scipy.special ~0.4 s.

if TYPE_CHECKING:
    import pandas as pd

__all__ = ["wilson_interval", "chi2_2x2", "format_p", "significance_stars"]


def _special():
    from scipy import special

    return special


ALPHA = 0.05  # the significance level of every test a report marks


def _check_counts(successes: int, n: int, what: str = "") -> None:
    if n < 0 or successes < 0 or successes > n:
        raise ValueError(f"invalid counts{what}: {successes} successes out of {n}")


def wilson_interval(successes: int, n: int, confidence: float = 0.95) -> tuple[float, float]:
    """Wilson score interval for a binomial proportion.

    The same formula as ``statsmodels.stats.proportion.proportion_confint(method="wilson")``:
    centre ``(p + z^2 / 2n) / (1 + z^2 / n)``, half-width
    ``z / (1 + z^2 / n) * sqrt(p (1 - p) / n + z^2 / 4n^2)``, with ``z`` the two-sided normal quantile.

    Args:
        successes: number of successes, ``0 <= successes <= n``.
        n: number of trials.
        confidence: two-sided confidence level in (0, 1).

    Returns:
        ``(low, high)`` as proportions in [0, 1]; ``(nan, nan)`` when ``n == 0``.

    Raises:
        ValueError: on negative counts, ``successes > n`` or a confidence outside (0, 1).
    """
    if not 0.0 < confidence < 1.0:
        raise ValueError(f"confidence must be in (0, 1), got {confidence}")
    successes, n = int(successes), int(n)
    _check_counts(successes, n)
    if n == 0:
        return (math.nan, math.nan)
    q = 1.0 - (1.0 - confidence) / 2.0
    (z,) = stats_memo.value("ndtri", (q,), lambda: (_special().ndtri(q),))  # = scipy.stats.norm.ppf, bit for bit
    p = successes / n
    z2 = z * z
    denom = 1.0 + z2 / n
    centre = (p + z2 / (2.0 * n)) / denom
    half = z / denom * math.sqrt(p * (1.0 - p) / n + z2 / (4.0 * n * n))
    low = 0.0 if successes == 0 else max(0.0, centre - half)
    high = 1.0 if successes == n else min(1.0, centre + half)
    return (low, high)


def chi2_2x2(s1: int, n1: int, s2: int, n2: int, *, yates: bool = True) -> tuple[float, float]:
    """Chi-square test of independence on a 2x2 table (group x success/failure).

    The table is ``[[s1, n1 - s1], [s2, n2 - s2]]``; the test is
    :func:`scipy.stats.chi2_contingency` with one degree of freedom, Yates' continuity correction by
    default (the correction scipy applies is clipped so it never exceeds ``|observed - expected|``;
    identical rates give chi2 = 0, p = 1), computed here with scipy's own arithmetic so that the report does
    not import scipy.stats (tests/test_stats.py checks the results equal bit for bit).

    Args:
        s1: successes in group 1.
        n1: trials in group 1.
        s2: successes in group 2.
        n2: trials in group 2.
        yates: apply Yates' continuity correction.

    Returns:
        ``(chi2, p)``; ``(nan, nan)`` when the test is undefined: an empty group, or a zero margin
        (no successes at all or no failures at all, e.g. both rates 0 %).

    Raises:
        ValueError: on negative counts or more successes than trials.
    """
    s1, n1, s2, n2 = int(s1), int(n1), int(s2), int(n2)
    _check_counts(s1, n1, " (group 1)")
    _check_counts(s2, n2, " (group 2)")
    if n1 == 0 or n2 == 0 or s1 + s2 == 0 or s1 + s2 == n1 + n2:
        return (math.nan, math.nan)
    # scipy.stats.chi2_contingency's arithmetic, step for step (the same floats): expected = row sum x
    # column sum / total; Yates moves each observed count towards its expectation by min(0.5, |diff|);
    # chi2 = sum (observed - expected)^2 / expected; p = chi2.sf(chi2, 1) = chdtrc(1, chi2)
    observed = np.array([[s1, n1 - s1], [s2, n2 - s2]], dtype=float)
    expected = observed.sum(axis=1, keepdims=True) * observed.sum(axis=0, keepdims=True) / observed.sum()
    if yates:
        diff = expected - observed
        observed = observed + np.minimum(0.5, np.abs(diff)) * np.sign(diff)
    chi2 = float(((observed - expected) ** 2 / expected).sum())
    (p,) = stats_memo.value("chdtrc1", (chi2,), lambda: (_special().chdtrc(1, chi2),))
    return (chi2, p)


def significance_stars(p: float) -> str:
    """The paper's asterisk convention: ``"**"`` for p < 0.01, ``"*"`` for p < 0.05, else ``""``.

    Args:
        p: a p-value (NaN gives ``""``).

    Returns:
        The stars string.
    """
    if p is None or not np.isfinite(p):
        return ""
    if p < 0.01:
        return "**"
    if p < 0.05:
        return "*"
    return ""


def format_p(p: float | None) -> str:
    """A p-value printed like the paper's Table I: ``"<0.001**"``, ``"0.030*"``, ``"0.554"``, ``"NA"``.

    Args:
        p: the p-value, or None / NaN when the test is undefined.

    Returns:
        The formatted string.
    """
    if p is None or not np.isfinite(p):
        return "NA"
    body = "<0.001" if p < 0.001 else f"{p:.3f}"
    return body + significance_stars(p)


def fisher_p(s1: int, n1: int, s2: int, n2: int) -> float:
    """Two-sided Fisher exact p of successes ``s1/n1`` vs ``s2/n2``; NaN when a group is empty."""
    if not n1 or not n2:
        return math.nan
    s1, n1, s2, n2 = int(s1), int(n1), int(s2), int(n2)

    def compute() -> tuple[float]:
        from scipy import stats

        return (stats.fisher_exact([[s1, n1 - s1], [s2, n2 - s2]])[1],)

    return stats_memo.value("fisher", (s1, n1, s2, n2), compute)[0]


@dataclass(frozen=True)
class Counts:
    """Outcome counts of a group of trials.

    Attributes:
        successes: trials with outcome ``success``.
        n: successes + failures (the denominator of the success rate).
        errors: trials with any other outcome (``error``, ``aborted``, ...), excluded from ``n``.
    """

    successes: int
    n: int
    errors: int

    @property
    def total(self) -> int:
        """All trials of the group, errors included."""
        return self.n + self.errors

    @property
    def rate(self) -> float:
        """Success proportion in [0, 1]; NaN when ``n == 0``."""
        return self.successes / self.n if self.n else math.nan

    @property
    def pct(self) -> float:
        """Success rate in percent; NaN when ``n == 0``."""
        return 100.0 * self.rate

    def wilson_pct(self) -> tuple[float, float]:
        """Wilson 95 % interval of the success rate, in percent."""
        lo, hi = wilson_interval(self.successes, self.n)
        return (100.0 * lo, 100.0 * hi)

    def describe(self) -> str:
        """E.g. ``"93.5% (129/138)"`` or ``"n/a (0 trials)"``."""
        if not self.n:
            return f"n/a (0 of {self.total} trials valid)" if self.errors else "n/a (no trials)"
        return f"{self.pct:.1f}% ({self.successes}/{self.n})"


def counts(df: pd.DataFrame) -> Counts:
    """Outcome counts of the prepared trials in ``df``.

    Args:
        df: trials with boolean columns ``success``, ``valid`` (success or failure) and ``is_error``.

    Returns:
        The :class:`Counts`.
    """
    return Counts(int(df["success"].sum()), int(df["valid"].sum()), int(df["is_error"].sum()))


def holm(ps: list[float], alpha: float = ALPHA) -> int:
    """How many of the (finite) p-values Holm's step-down procedure rejects at `alpha`."""
    finite = sorted(p for p in ps if p is not None and math.isfinite(p))
    m = len(finite)
    for i, p in enumerate(finite):
        if p > alpha / (m - i):
            return i
    return m
