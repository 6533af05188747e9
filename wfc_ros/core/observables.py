"""Observable sets of the SDMD lift, eqs. (15)-(16): one object per set, one formula each.

    z = psi(omega, v) = [omega, 1/v, omega/v, exp(-alpha x(omega, v)), omega^2]

The sets differ only in the argument x of the exponential term: "paper" is eq. (16) as
printed (x = omega v), "inverse" uses x = v / omega, the form the exponential cp curve
suggests (e^(-c5 / lambda_i) with lambda proportional to omega / v). numpy only.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np

N_LIFT = 5


@dataclass(frozen=True)
class ObservableSet:
    name: str
    exprs: tuple          # the four observables after omega, as written in model files
    argument: Callable    # x(omega, v) of the exponential term
    exponent: Callable    # -alpha x(omega, v), in this set's own order of operations

    def lift(self, omega, v, alpha: float) -> np.ndarray:
        """Lifted states z (N, 5) for rotor speeds omega [pu] and winds v [m/s]."""
        w = np.atleast_1d(np.asarray(omega, float))
        v = np.atleast_1d(np.asarray(v, float))
        return np.column_stack([w, 1.0 / v, w / v, np.exp(self.exponent(w, v, alpha)), w * w])

    def lift_one(self, omega: float, v: float, alpha: float) -> list:
        """lift() of one sample, as plain floats (the recursive fit's per-sample path)."""
        w = float(omega)
        return [w, 1.0 / v, w / v, math.exp(self.exponent(w, v, alpha)), w * w]

    def typical_argument(self, omega, v) -> float:
        """Median of x over a window: candidate alphas are scaled by its inverse."""
        return float(np.median(self.argument(np.asarray(omega, float), np.asarray(v, float))))


OBSERVABLE_SETS = {
    "paper": ObservableSet("paper", ("1/v", "w/v", "exp(-a*w*v)", "w^2"),
                           lambda w, v: w * v, lambda w, v, a: -a * w * v),
    "inverse": ObservableSet("inverse", ("1/v", "w/v", "exp(-a*v/w)", "w^2"),
                             lambda w, v: v / w, lambda w, v, a: -a * v / w),
}


def observable_set(name: str) -> ObservableSet:
    try:
        return OBSERVABLE_SETS[name]
    except KeyError:
        raise ValueError(f"unknown observable set {name!r}; known: {sorted(OBSERVABLE_SETS)}") from None


def unit_groups(sets) -> list:
    """[(ObservableSet, index)] of units that share a set (index a slice when all do): the
    grouping lift_grouped uses, computed once per model change, not per step."""
    sets = np.asarray(sets)
    names = np.unique(sets)
    if len(names) == 1:
        return [(OBSERVABLE_SETS[str(names[0])], slice(None))]
    return [(OBSERVABLE_SETS[str(n)], np.flatnonzero(sets == n)) for n in names]


def lift_grouped(omega, v, alpha, groups) -> np.ndarray:
    """lift() of one sample per unit, each unit with its own alpha, units grouped by set."""
    omega, v, alpha = np.asarray(omega), np.asarray(v), np.asarray(alpha)
    z = np.empty((len(omega), N_LIFT))
    for obs, i in groups:
        z[i] = obs.lift(omega[i], v[i], alpha[i])
    return z


def lift_units(omega, v, alpha, sets) -> np.ndarray:
    """lift() of one sample per unit, each unit with its own alpha and observable set name."""
    return lift_grouped(omega, v, alpha, unit_groups(sets))
