"""The gait table's chaos-versus-falls block: average ranks, the exact permutation test, and
a block made from measured falls only."""

import math

import pytest
from conftest import analysis_script


@pytest.fixture(scope="module")
def gd():
    return analysis_script("gait_dynamics")


def test_ties_share_their_average_rank(gd):
    assert list(gd._ranks([0.3, 0.1, 0.3, 0.7])) == [2.5, 1.0, 2.5, 4.0]


def test_exact_permutation_p_of_a_perfect_ranking_is_two_orderings_in_n_factorial(gd):
    for n in (3, 5, 7):
        r, p = gd.spearman_exact(range(n), [2.0 ** k for k in range(n)])  # monotone, not linear
        assert r == pytest.approx(1.0)
        assert p == pytest.approx(2 / math.factorial(n))  # the ordering and its reverse
        r, _ = gd.spearman_exact(range(n), [-k for k in range(n)])
        assert r == pytest.approx(-1.0)


def test_spearman_matches_the_textbook_formula_without_ties(gd):
    x, y = [1, 2, 3, 4, 5, 6], [2, 1, 4, 3, 6, 5]
    d2 = sum((a - b) ** 2 for a, b in zip(x, y))
    r, p = gd.spearman_exact(x, y)
    assert r == pytest.approx(1 - 6 * d2 / (6 * (36 - 1)))
    assert 0 < p < 1


def test_spearman_refuses_too_few_or_too_many_pairs(gd):
    with pytest.raises(ValueError, match="3 to 8 pairs"):
        gd.spearman_exact([1, 2], [2, 1])
    with pytest.raises(ValueError, match="3 to 8 pairs"):
        gd.spearman_exact(range(9), range(9))


def test_the_block_lists_only_gaits_with_measured_falls(gd):
    def row(lam):
        return {"lyapunov": {"per_second": lam, "interval": [lam - 0.2, lam + 0.2]}}

    results = {"a_8M": row(2.0), "b_8M": row(4.0), "c_8M": row(3.0), "d_2.4M": row(9.0),
               "e_8M": {"lyapunov": {"error": "too few strides"}}}
    def blocks(*falls):  # three blocks of 100 episodes
        return {"blocks": [{"falls": k, "episodes": 100} for k in falls]}

    falls = {"a_8M": blocks(1, 0, 0), "b_8M": blocks(20, 22, 18), "c_8M": blocks(7, 6, 7),
             "e_8M": blocks(2, 2, 1)}
    block = gd.chaos_and_falls(results, falls=falls)
    assert "d_2.4M" not in block and "e_8M" not in block  # no falls measured / no exponent
    assert "| b_8M | +4.00 (+3.80 to +4.20) | 20.0 % (" in block
    assert "+1.00 over 3 gaits (exact permutation p = 0.333" in block
    assert "Too few gaits" in gd.chaos_and_falls({"a_8M": row(2.0)}, falls=falls)


def test_each_residual_floor_is_marked_by_why_its_search_ended(gd):
    """The legend under both orbit tables (Ranger Max's and the quadruped's): s stalled,
    b budget, n no crossing, unmarked found, 'fell' where the search's map fell."""
    d = {"orbits": [{"k": 1, "found": True}, {"k": 2, "found": False, "outcome": "Stalled"},
                    {"k": 3, "found": False, "outcome": "BudgetExhausted"},
                    {"k": 4, "found": False, "outcome": "NoCrossing"}],
         "residual_floor": {"1": 3e-10, "2": 4.67e-7, "3": 0.055, "4": float("inf")}}
    assert gd.residual_floors(d) == "1: 3e-10, 2: 4.7e-07s, 3: 0.055b, 4: fell"
    assert gd.orbit_cell(None) == "none"
    o = {"minimal_period": 2, "period_s": 0.8, "residual": 2e-11, "max_multiplier": 0.9123}
    assert gd.orbit_cell(o).startswith("period 2 (0.80 s), residual 2.0e-11")
    assert "(80 ticks, 0.80 s)" in gd.orbit_cell({**o, "period_ticks": 80})
