"""The benchmark's arithmetic: summaries over repetitions, fits, spreads, state differences."""

import statistics
from dataclasses import dataclass


@dataclass
class Summary:
    """One figure over the repetitions of a measurement.

    Parameters
    ----------
    median, min, max : float
        Over the repetitions.
    n : int
        How many repetitions.
    """

    median: float
    min: float
    max: float
    n: int

    def scaled(self, factor: float = 100.0) -> "Summary":
        """The same figure in other units (default: a fraction as %)."""
        return Summary(self.median * factor, self.min * factor, self.max * factor, self.n)


def summary(values: list[float]) -> Summary:
    """Median, min and max of `values` (at least one).

    Parameters
    ----------
    values : list of float
        One value per repetition.

    Returns
    -------
    Summary
    """
    return Summary(statistics.median(values), min(values), max(values), len(values))


def fmt(s: Summary | None, digits: int = 1) -> str:
    """A summary as the report shows it: `median [min, max]`, `x (n=1)`, or `-` for none.

    Parameters
    ----------
    s : Summary or None
        The figure.
    digits : int
        Decimals.

    Returns
    -------
    str
    """
    if s is None:
        return "-"
    if s.n == 1:
        return f"{s.median:.{digits}f} (n=1)"
    return f"{s.median:.{digits}f} [{s.min:.{digits}f}, {s.max:.{digits}f}]"


def max_diff(a: list[float], b: list[float]) -> float:
    """Largest absolute difference of two equally long vectors (a plant state, say)."""
    return max(abs(x - y) for x, y in zip(a, b, strict=True))


def spread(values: list[float]) -> float:
    """max/min - 1."""
    return max(values) / min(values) - 1.0


@dataclass
class AffineFit:
    """Least-squares y = intercept + slope x, and the largest |residual| / y over the points:
    'linear within 10 %' means max_relative_residual <= 0.10 (a superlinear cost would leave
    the points)."""

    slope: float
    intercept: float
    max_relative_residual: float


def affine_fit(xs: list[float], ys: list[float]) -> AffineFit:
    """The least-squares line through the points (xs, ys).

    Parameters
    ----------
    xs, ys : list of float
        At least two distinct xs.

    Returns
    -------
    AffineFit
    """
    n = len(xs)
    mx, my = sum(xs) / n, sum(ys) / n
    slope = (sum((x - mx) * (y - my) for x, y in zip(xs, ys))
             / sum((x - mx) ** 2 for x in xs))
    intercept = my - slope * mx
    worst = max(abs(y - (intercept + slope * x)) / y for x, y in zip(xs, ys))
    return AffineFit(slope, intercept, worst)


@dataclass
class FitSummary:
    """The affine fits of every repetition, and each of their figures over repetitions."""

    per_repetition: list[AffineFit]
    max_relative_residual: Summary
    slope: Summary
    intercept: Summary


def fit_summary(found: list[AffineFit]) -> FitSummary:
    """Summaries over repetitions of the fits in `found`.

    Parameters
    ----------
    found : list of AffineFit
        One per repetition.

    Returns
    -------
    FitSummary
    """
    return FitSummary(found, summary([f.max_relative_residual for f in found]),
                      summary([f.slope for f in found]), summary([f.intercept for f in found]))
