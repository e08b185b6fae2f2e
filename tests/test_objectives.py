"""The three objectives against scipy.stats.norm closed forms, both z-score conventions."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.stats import norm

from rlpomcp.errors import UsageError
from rlpomcp.objectives import (
    OBJECTIVE_NAMES,
    OBJECTIVES,
    ZSCORES,
    Objective,
    entropy,
    expected_improvement,
    probability_of_improvement,
)
from rlpomcp.planner._kernels import EI_CODE, ENTROPY_CODE, PAPER_ZCODE, PI_CODE, objective_value

#: Hand-picked (mean, var, best): above, below and at the incumbent, tiny and large variances.
POINTS = [(0.7, 0.04, 0.5), (0.3, 0.04, 0.5), (0.5, 0.25, 0.5), (0.9, 1e-6, 0.2), (0.1, 2.0, 0.6)]


@pytest.mark.parametrize(("mean", "var", "best"), POINTS)
def test_entropy_is_the_gaussian_differential_entropy(mean: float, var: float, best: float) -> None:
    got = entropy(np.array([mean]), np.array([var]), best)[0]
    assert got == pytest.approx(norm(mean, math.sqrt(var)).entropy(), abs=1e-12)
    assert got == pytest.approx(0.5 * math.log(2 * math.pi * math.e * var), abs=1e-12)


@pytest.mark.parametrize(("mean", "var", "best"), POINTS)
@pytest.mark.parametrize("zscore", ["textbook", "paper"])
def test_pi_and_ei_closed_forms(mean: float, var: float, best: float, zscore: str) -> None:
    sigma = math.sqrt(var)
    imp = mean - best
    z = imp / sigma if zscore == "textbook" else imp / var
    m, v = np.array([mean]), np.array([var])
    assert probability_of_improvement(m, v, best, zscore)[0] == pytest.approx(norm.cdf(z), abs=1e-12)
    ei = imp * norm.cdf(z) + sigma * norm.pdf(z)
    assert expected_improvement(m, v, best, zscore)[0] == pytest.approx(ei, abs=1e-12)


def test_the_two_zscores_differ_where_sigma_is_not_one() -> None:
    m, v = np.array([0.7]), np.array([0.04])
    textbook = probability_of_improvement(m, v, 0.5, "textbook")[0]
    paper = probability_of_improvement(m, v, 0.5, "paper")[0]
    assert textbook == pytest.approx(norm.cdf(1.0)) and paper == pytest.approx(norm.cdf(5.0))


def test_move_reward_is_the_sum_over_locations_and_the_choice_is_recorded() -> None:
    obj = Objective("ei", "paper")
    m, v = np.array([0.7, 0.3]), np.array([0.04, 0.09])
    assert obj.total(m, v, 0.5) == pytest.approx(float(np.sum(expected_improvement(m, v, 0.5, "paper"))))
    assert obj.zscore == "paper" and obj.uses_best and not Objective("entropy").uses_best
    with pytest.raises(UsageError, match="textbook, paper"):
        Objective("ei", "z")


@pytest.mark.parametrize(("mean", "var", "best"), [*POINTS, (0.4, 0.0, 0.5)])
@pytest.mark.parametrize("zscore", ["textbook", "paper"])
def test_compiled_objective_equals_the_numpy_one(mean: float, var: float, best: float, zscore: str) -> None:
    for name in OBJECTIVE_NAMES:
        obj = Objective(name, zscore)
        want = obj.total(np.array([mean]), np.array([var]), best)
        got = objective_value(obj.code, obj.zscore_code, mean, var, best)
        assert got == pytest.approx(want, abs=1e-12, rel=1e-12)


@pytest.mark.parametrize("zscore", ZSCORES)
@pytest.mark.parametrize("name", OBJECTIVE_NAMES)
def test_compiled_objective_equals_objectives_py_on_random_inputs(name: str, zscore: str) -> None:
    rng = np.random.default_rng([OBJECTIVE_NAMES.index(name), ZSCORES.index(zscore)])
    obj = Objective(name, zscore)
    mean, best = rng.uniform(-2.0, 3.0, 500), rng.uniform(-2.0, 3.0, 500)
    var = np.where(rng.random(500) < 0.05, 0.0, 10.0 ** rng.uniform(-14.0, 1.5, 500))
    want = obj.values(mean, var, 0.0) if name == "entropy" else None
    for i in range(500):
        expected = obj.total(mean[i : i + 1], var[i : i + 1], float(best[i]))
        got = objective_value(obj.code, obj.zscore_code, float(mean[i]), float(var[i]), float(best[i]))
        assert got == pytest.approx(expected, rel=1e-9, abs=1e-12), (mean[i], var[i], best[i])
        if want is not None:
            assert got == pytest.approx(float(want[i]), rel=1e-12)


def test_the_compiled_codes_are_the_registry_positions() -> None:
    assert [Objective(n).code for n in OBJECTIVE_NAMES] == [ENTROPY_CODE, EI_CODE, PI_CODE]
    assert OBJECTIVE_NAMES == tuple(OBJECTIVES.names()) == ("entropy", "ei", "pi")
    assert Objective("ei", "paper").zscore_code == PAPER_ZCODE and Objective("ei").zscore_code == 0
