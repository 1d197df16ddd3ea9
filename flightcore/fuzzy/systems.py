"""The thesis's fuzzy gain schedulers as scikit-fuzzy Mamdani systems (Section 4.4.2).

Per axis two one-input systems:
  * |e| -> Kp, Ki, Kd with four triangular sets ZR, PS, PM, PB and rules ZR->ZR ... PB->PB
    (Table 4.1);
  * |S| -> k1, k2 with five triangular sets VS, S, M, L, VL and rules VS->VS ... VL->VL
    (Table 4.2).
Min implication (clipped consequents), max aggregation, centroid defuzzification: scikit-fuzzy's
defaults, which is what the thesis's MATLAB Fuzzy Logic Designer does too.

These systems are the reference definition (inspect, plot, change them here); they are far too
slow for a 1 kHz loop (~1.6 ms per compute), so the control loop uses `flightcore.fuzzy.fast`,
which is checked against them.
"""

from __future__ import annotations

import math
import warnings
from typing import Any

import numpy as np

from flightcore.fuzzy.config import MamdaniSpec, Variable


def universe(var: Variable, points: int) -> np.ndarray:
    """Uniform grid over the variable's universe, with every set peak added to it exactly."""
    return np.union1d(np.linspace(var.lo, var.hi, points), np.asarray(var.peaks, dtype=float))


def _terms(fvar: Any, var: Variable, grid: np.ndarray) -> None:  # fvar: a skfuzzy variable
    import skfuzzy as fuzz

    for label, abc in zip(var.labels, var.triangles()):
        fvar[label] = fuzz.trimf(grid, list(abc))


def build_system(spec: MamdaniSpec, points: int) -> Any:  # a skfuzzy ControlSystem (untyped)
    """scikit-fuzzy `ControlSystem` for one scheduler (identity rule base)."""
    # skfuzzy.control imports networkx (declared in pyproject.toml; skfuzzy itself does not).
    from skfuzzy import control as ctrl

    antecedent = ctrl.Antecedent(universe(spec.input, points), spec.input.name)
    _terms(antecedent, spec.input, antecedent.universe)
    consequents = []
    for out in spec.outputs:
        c = ctrl.Consequent(universe(out, points), out.name, defuzzify_method="centroid")
        _terms(c, out, c.universe)
        consequents.append(c)
    rules = [
        ctrl.Rule(antecedent[label], tuple(c[label] for c in consequents), label=label)
        for label in spec.input.labels
    ]
    return ctrl.ControlSystem(rules)


class SkfuzzyScheduler:
    """One scheduler run through `ControlSystemSimulation` (the slow reference)."""

    def __init__(self, spec: MamdaniSpec, points: int) -> None:
        from skfuzzy import control as ctrl

        self.spec = spec
        self.system = build_system(spec, points)
        # clip_to_bounds (the default) saturates inputs beyond the universe, like ours.
        self.sim = ctrl.ControlSystemSimulation(self.system, clip_to_bounds=True)

    def evaluate(self, x: float) -> tuple[float, ...]:
        if math.isnan(x):
            raise ValueError(f"fuzzy scheduler {self.spec.name}: input {self.spec.input.name} is NaN")
        self.sim.input[self.spec.input.name] = float(x)
        with warnings.catch_warnings():
            # skfuzzy 0.5 calls np.maximum(a, b, out) positionally (NumPy >= 2.4 warns).
            warnings.simplefilter("ignore", DeprecationWarning)
            self.sim.compute()
        return tuple(float(self.sim.output[n]) for n in self.spec.output_names)
