"""Timing a controller inside a diagram: how long each evaluation of its torque takes."""

from __future__ import annotations

import time

from pydrake.systems.framework import LeafSystem


class EvaluationTimer(LeafSystem):
    """Passes the controller's torque through and times each evaluation of it:
    the controller's whole chain is computed when its output is first
    evaluated at a new state (Drake caches it after), so each duration is one
    controller evaluation.

    .. pydrake_system::

        name: EvaluationTimer
        input_ports:
        - actuation
        output_ports:
        - actuation

    - ``actuation`` (n): the torque in, and the same torque out, N m.

    ``durations``: the wall time of every evaluation, s, over every Context
    (a diagnostic, like an integrator's statistics; not state of the system).
    """

    def __init__(self, size: int):
        super().__init__()
        self.durations: list[float] = []
        self._input = self.DeclareVectorInputPort("actuation", size)
        self.DeclareVectorOutputPort(
            "actuation", size, self._calc, prerequisites_of_calc={self._input.ticket()}
        )

    def _calc(self, context, output):
        start = time.perf_counter()
        value = self._input.Eval(context)
        self.durations.append(time.perf_counter() - start)
        output.SetFromVector(value)
