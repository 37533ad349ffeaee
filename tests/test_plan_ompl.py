"""Check against a well-known implementation: our RRT* against OMPL's RRT* on static 3-D problems.

Both planners get the same wall-clock budget on the same problems (boxes and spheres in a 10 m
cube, path-length cost, exact goal state); the claim checked is that our tree's path cost is within
10 % of OMPL's (median over seeds). OMPL is a test-only dependency (``pip install ompl``).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from specfuse.plan import CostWeights, Goal, RrtConfig, SpaceTimeRrtStar, ThreatMap

ompl = pytest.importorskip("ompl", reason="OMPL's Python bindings (pip install ompl) are not installed")
from ompl import base as ob  # noqa: E402
from ompl import geometric as og  # noqa: E402
from ompl import util as ou  # noqa: E402

BUDGET_S = 0.3
SEEDS = (1, 2, 3)
BOUNDS = (0.0, 10.0)


def _problems() -> dict[str, dict]:
    rng = np.random.default_rng(7)
    return {
        "spheres": dict(
            boxes=[],
            spheres=[((5, 5, 5), 2.0), ((3, 7, 4), 1.2), ((7, 3, 6), 1.2), ((5, 2, 3), 1.0), ((2, 4, 7), 1.0), ((8, 7, 3), 1.0)],
            start=(1, 1, 1), goal=(9, 9, 9),
        ),
        "wall_with_window": dict(
            boxes=[((5, 2.5, 5), (0.3, 2.5, 5)), ((5, 8.25, 5), (0.3, 1.75, 5)), ((5, 6.0, 2.0), (0.3, 0.5, 2.0)),
                   ((5, 6.0, 8.0), (0.3, 0.5, 2.0))],
            spheres=[], start=(1, 5, 5), goal=(9, 5, 5),
        ),
        "random_spheres": dict(
            boxes=[], spheres=[(tuple(rng.uniform(2, 8, 3)), float(rng.uniform(0.6, 1.4))) for _ in range(10)],
            start=(1, 1, 1), goal=(9, 9, 9),
        ),
    }  # fmt: skip


def _ompl_cost(pb: dict, seed: int) -> float:
    ou.setLogLevel(ou.LOG_NONE)
    ou.RNG.setSeed(seed)
    space = ob.RealVectorStateSpace(3)
    bounds = ob.RealVectorBounds(3)
    bounds.setLow(BOUNDS[0])
    bounds.setHigh(BOUNDS[1])
    space.setBounds(bounds)
    si = ob.SpaceInformation(space)
    spheres = [(c[0], c[1], c[2], r * r) for c, r in pb["spheres"]]
    boxes = [(c[0] - h[0], c[0] + h[0], c[1] - h[1], c[1] + h[1], c[2] - h[2], c[2] + h[2]) for c, h in pb["boxes"]]

    def valid(s) -> bool:  # plain arithmetic: numpy per state is several times slower here
        x, y, z = s[0], s[1], s[2]
        for cx, cy, cz, r2 in spheres:
            if (x - cx) ** 2 + (y - cy) ** 2 + (z - cz) ** 2 < r2:
                return False
        for x0, x1, y0, y1, z0, z1 in boxes:
            if x0 < x < x1 and y0 < y < y1 and z0 < z < z1:
                return False
        return True

    si.setStateValidityChecker(valid)
    si.setStateValidityCheckingResolution(0.002)  # 3.5 cm steps along motions
    si.setup()
    start, goal = space.allocState(), space.allocState()
    for i in range(3):
        start[i], goal[i] = pb["start"][i], pb["goal"][i]
    pdef = ob.ProblemDefinition(si)
    pdef.setStartAndGoalStates(start, goal, 1e-3)
    pdef.setOptimizationObjective(ob.PathLengthOptimizationObjective(si))
    planner = og.RRTstar(si)
    planner.setProblemDefinition(pdef)
    planner.setup()
    planner.solve(BUDGET_S)
    return pdef.getSolutionPath().length() if pdef.hasExactSolution() else math.inf


def _our_cost(pb: dict, seed: int) -> float:
    tm = ThreatMap.static(boxes=[(np.array(c, float), np.array(h, float)) for c, h in pb["boxes"]],
                          spheres=[(np.array(c, float), r) for c, r in pb["spheres"]])  # fmt: skip
    cfg = RrtConfig(space_time=False, weights=CostWeights(0.0, 1.0, 0.0), time_budget_s=BUDGET_S,
                    max_iterations=10**6, improve_iterations=10**6, max_nodes=10**5, step_m=3.0)  # fmt: skip
    res = SpaceTimeRrtStar(cfg).solve(0.0, np.array(pb["start"], float), np.zeros(3), tm, Goal.fixed(pb["goal"], 0.05),
                                      np.random.default_rng(seed), bounds=(np.full(3, BOUNDS[0]), np.full(3, BOUNDS[1])))  # fmt: skip
    if not res.solved:
        return math.inf
    assert tm.sweep(res.path[:-1, 1:], 0.0, res.path[1:, 1:], 0.0, 400).min() >= 0.0
    return float(np.linalg.norm(np.diff(res.path[:, 1:], axis=0), axis=1).sum())  # the tree's raw path


@pytest.mark.parametrize("name", sorted(_problems()))
def test_path_cost_within_ten_percent_of_ompl_rrtstar(name):
    pb = _problems()[name]
    ours = float(np.median([_our_cost(pb, s) for s in SEEDS]))
    theirs = float(np.median([_ompl_cost(pb, s) for s in SEEDS]))
    print(f"{name}: ours {ours:.3f} m, OMPL RRT* {theirs:.3f} m after {BUDGET_S} s")
    assert math.isfinite(theirs) and math.isfinite(ours)
    assert ours <= 1.10 * theirs
