"""The Panda's random problems (or another shipped arm's), one fit each: how
many run, how many are refused and why, and the fit and run times.

    python benchmarks/panda_problems.py [COUNT] [SEED] [ARM]

ARM is a name of swerve.analysis.arm_problems.ARMS (default: panda), e.g.
spatial_arm_links for the spatial arm with a sphere anywhere along its links.

Each problem is one draw of swerve.analysis.arm_problems for the Panda (a
sphere on its forearm, panda_link5, at a pose near home; a reference through
that pose): fitted, checked and, where the checks pass, run with governed.
Needs the robots extra (pip install "swerve[robots]").
"""

from __future__ import annotations

import collections
import re
import sys
import time

import numpy as np

from swerve.analysis import arm_problems
from swerve.analysis.bench import refusal_reason
from swerve.diagrams.run import SimulationError, simulate
from swerve.diagrams.scenario_file import scenario_from_dict


def main(count: int = 20, seed: int = 0, arm: str = "panda") -> None:
    space = arm_problems.ARMS[arm]
    n = len(space.low)
    # Each problem draws until its first sphere and reference that reach the
    # fit (the start and goal inside the limits and clear of the sphere).
    reasons: collections.Counter = collections.Counter()
    planes: collections.Counter = collections.Counter()  # the candidate planes' refusals
    best: list = []  # per refused fit: the largest k bound any candidate allowed, and why
    fits, runs = [], []
    for index in range(count):
        why: list = []
        start = time.perf_counter()
        data = arm_problems.draw_arm_problem(index, seed, space, n, why, fits=1)
        fits.append(time.perf_counter() - start)
        cheap = [w for w in why if "region" not in w.split(" = ")[0]]
        if data is None:
            reasons[refusal_reason(why[-1])] += 1
            planes.update(_candidate_reasons(why[-1]))
            if _best_bound(why[-1]) is not None:
                best.append((index, *_best_bound(why[-1])))
            print(
                f"{index}: refused in {fits[-1]:.1f} s ({len(cheap)} draws redrawn before the "
                f"fit): {why[-1][:300]}",
                flush=True,
            )
            continue
        start = time.perf_counter()
        try:
            s = simulate(scenario_from_dict(data)).summary
        except SimulationError as err:
            s = err.result.summary
        runs.append(time.perf_counter() - start)
        failed = f" (failed: {s.failure})" if s.failure else ""
        print(
            f"{index}: ran{failed} in {runs[-1]:.1f} s: peak/V_max "
            f"{max(s.max_joint_rate) / data['control']['vmax']:.3f}, min clearance "
            f"{s.min_clearance_m:.4f} m, final error {s.final_error_rad:.4f} rad",
            flush=True,
        )
    print(f"\n{count} problems: {len(runs)} ran, {count - len(runs)} refused")
    for reason, n in reasons.most_common():
        print(f"  {n} x {reason}")
    if planes:
        print("the refused fits' candidate planes, by reason:")
        for reason, n in planes.most_common():
            print(f"  {n} x {reason}")
    if best:
        print("the refused fits' best candidate (the largest k bound; k > 1.2 needs 1.22):")
        for index, bound, why in sorted(best, key=lambda b: -b[1]):
            print(f"  problem {index}: {bound:.3f} ({why})")
    print(f"draw and fit: median {np.median(fits):.1f} s, max {max(fits):.1f} s")
    if runs:
        print(f"run: median {np.median(runs):.1f} s")


def _candidate_reasons(message: str) -> collections.Counter:
    """The candidate planes' refusals a plane fit's refusal lists ("16
    candidate planes: 3 x why; 2 x why ..."), without the figure each allows."""
    out: collections.Counter = collections.Counter()
    _, _, listed = message.partition("candidate planes: ")
    for part in listed.rsplit("): ", 1)[0].split("; "):
        n, x, why = part.partition(" x ")
        if x and n.strip().isdigit():
            why = why.split(" allows")[0].replace("no k > 1.2 (", "no k > 1.2: ")
            out[why] += int(n)
    return out


def _best_bound(message: str):
    """(the largest bound on k a refused fit's candidates allowed, what set
    it), or None where no candidate reached a bound."""
    found = re.findall(r"no k > [0-9.]+ \((.+?) allows (-?[0-9.]+)\)", message)
    if not found:
        return None
    why, bound = max(found, key=lambda f: float(f[1]))
    return float(bound), why


if __name__ == "__main__":
    main(*(int(a) for a in sys.argv[1:3]), *sys.argv[3:4])
