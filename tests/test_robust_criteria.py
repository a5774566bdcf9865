"""The robust setting's criteria (analysis/robust.py, written before its runs) at their edges."""

import pytest
from conftest import analysis_script


@pytest.fixture(scope="module")
def robust():
    return analysis_script("robust")


def m(falls, gaits=None, steady=4.0, long=None, variants=None):
    out = {"blocks": [{"episodes": 100, "falls": k} for k in falls],
           "gaits": gaits or {"run": 0.9, "skip": 0.1}, "steady_vx": steady}
    if long is not None:
        out["long"] = {"episodes": 100, "falls": long}
    if variants is not None:
        out["variants"] = variants
    return out


def test_screening_keeps_fewer_falls_only_beyond_the_intervals(robust):
    peer = m([10, 10, 10])  # 10 %, Wilson 7.1–13.9 %
    assert robust.kept(m([1, 1, 2]), peer) == (True, "kept")  # 1.3 %, upper bound 3.4 %
    ok, why = robust.kept(m([6, 6, 6]), peer)  # 6 %, upper 9.1 %: overlaps the peer's low end
    assert not ok and "intervals" in why
    assert not robust.kept(m([1, 1, 2], gaits={"skip": 0.6, "run": 0.4}), peer)[0]
    assert robust.kept(m([1, 1, 2], steady=3.61), peer)[0]  # −9.75 %: within 10 %
    ok, why = robust.kept(m([1, 1, 2], steady=3.5), peer)  # −12.5 %
    assert not ok and "speed" in why


def test_the_goal_needs_every_part(robust):
    good = dict(long=3, variants={"sap": 0.06, "similar": 0.1})
    assert robust.meets_goal(m([2, 1, 3], **good)) == (True, "met")  # 2.0 %, upper 4.3 %
    assert "2 %" in robust.meets_goal(m([3, 2, 3], **good))[1]  # 2.7 %
    assert "disagree" in robust.meets_goal(m([0, 0, 6], **good))[1]  # 2 %, blocks differ
    assert "60-s" in robust.meets_goal(m([2, 1, 3], long=6, variants={"sap": 0.0}))[1]
    assert "sim-to-sim" in robust.meets_goal(m([2, 1, 3], long=5, variants={"sap": 0.12}))[1]
    assert "no 60-s" in robust.meets_goal(m([2, 1, 3]))[1]


def test_a_recipe_needs_three_seeds_that_each_meet_it(robust):
    good = m([1, 1, 1], long=0, variants={"sap": 0.0})
    bad = m([5, 5, 5], long=0, variants={"sap": 0.0})
    assert robust.recipe_verdict({0: good, 1: good}).startswith("open")
    assert robust.recipe_verdict({0: good, 1: good, 2: good}) == "meets the goal"
    assert "2 of 3" in robust.recipe_verdict({0: good, 1: good, 2: bad})
    assert robust.recipe_verdict({0: good, 1: bad}).startswith("does not meet")  # settled
    waiting = m([1, 1, 1])  # meets the rate, its 60-s episodes not run yet
    assert robust.recipe_verdict({0: good, 1: waiting}) == "open (2 of 3 seeds)"
    assert robust.recipe_verdict({0: good, 1: good, 2: waiting}).startswith("open (1 of 3")
    mended = {"trained_mended": True}
    peers = {robust.setting_name("ferl_varied", s): m([10, 9, 11]) | mended for s in (0, 1)}
    table = robust.table(peers | {robust.policy_name("D", 0): good})
    assert "not measured" in table and "ramp" in table and "open (1 of 2 seeds" in table
    assert "| 100 of 100 | 0 % (sap) |" in table  # the goal's parts beside the screening
    assert "D: open (1 of 3 seeds)" in table
    table = robust.table(peers | {robust.policy_name("D", s): good for s in (0, 1)})
    assert "| kept |" in table and "(pooled above)" in table
    assert "D: open (2 of 3 seeds)" in table
    table = robust.table(peers | {robust.policy_name("D", s): bad for s in (0, 1)} |
                         {robust.policy_name("D", 1): m([9, 9, 9], long=0)})
    assert "D: not kept in screening" in table


def test_screening_pools_two_seeds_of_the_candidate_and_of_its_peers(robust):
    mended = {"trained_mended": True}
    results = {robust.setting_name("ferl_varied", 0): m([1, 0, 1]) | mended,
               robust.setting_name("ferl_varied", 1): m([15, 14, 15]) | mended,
               robust.policy_name("D", 0): m([4, 5, 4])}
    kept, why = robust.screening(results, "ferl_varied", "D")
    assert kept is None and why.startswith("open (1 of 2 seeds; the setting's peers: 2 of 2)")
    # What the seed still to come may fall, by the rule's first test: 13 + 10 of 600 has
    # upper bound 5.69 %, below the peers' lower bound 5.80 %; 13 + 11 (5.88 %) does not.
    most, n = robust.falls_to_keep([results[robust.policy_name("D", 0)]],
                                   robust.pool([results[robust.setting_name("ferl_varied", s)]
                                                for s in (0, 1)]))
    assert (most, n) == (10, 300) and "≤ 10 of 300 episodes" in why
    peers = robust.pool([results[robust.setting_name("ferl_varied", s)] for s in (0, 1)])
    assert robust.falls_lower(robust.pool([results[robust.policy_name("D", 0)],
                                           m([most, 0, 0])]), peers)
    assert not robust.falls_lower(robust.pool([results[robust.policy_name("D", 0)],
                                               m([most + 1, 0, 0])]), peers)
    # The speed the seed to come may have: pooled over 600 episodes within 10 % of the
    # peers' 4.0 m/s, so 1,200 + 300 v between 2,160 and 2,640 m/s-episodes: v in 3.2–4.8.
    lo, hi = robust.speed_to_keep([results[robust.policy_name("D", 0)]], peers)
    assert (lo, hi) == pytest.approx((3.2, 4.8)) and "3.20–4.80 m/s" in why
    d0 = results[robust.policy_name("D", 0)]
    assert robust.kept(robust.pool([d0, m([0, 0, 0], steady=4.79)]), peers)[0]
    assert not robust.kept(robust.pool([d0, m([0, 0, 0], steady=4.81)]), peers)[0]
    assert not robust.kept(robust.pool([d0, m([0, 0, 0], steady=3.19)]), peers)[0]
    fast = m([4, 5, 4], steady=9.0)  # even a standing seed cannot pool it within 10 %
    assert robust.speed_to_keep([fast], peers)[1] < robust.speed_to_keep([fast], peers)[0]
    assert "no steady speed of that seed passes" in robust.screening(
        results | {robust.policy_name("D", 0): fast}, "ferl_varied", "D")[1]
    # Seed 0 alone against the peers' seed 0 (4.3 % against 0.7 %) would drop it; pooled,
    # 16 of 600 (upper bound 4.3 %) against 46 of 600 (lower bound 5.8 %) keeps it.
    assert not robust.kept(results[robust.policy_name("D", 0)],
                           results[robust.setting_name("ferl_varied", 0)])[0]
    results[robust.policy_name("D", 1)] = m([1, 1, 1])
    assert robust.screening(results, "ferl_varied", "D") == (True, "kept")
    # Settled on one seed where even a fall-free second seed cannot pool its falls below
    # the peers' (46 of 600, lower bound 5.8 %) beyond the intervals: 90 of 600 is 15 %...
    del results[robust.policy_name("D", 1)]
    results[robust.policy_name("D", 0)] = m([30, 30, 30])
    kept, why = robust.screening(results, "ferl_varied", "D")
    assert kept is False and "whatever its other seed gives" in why and "15.0 %" in why
    assert robust.falls_to_keep([results[robust.policy_name("D", 0)]], peers) == (-1, 300)
    # ...while 8 of 300 (a fall-free seed 1: 8 of 600, upper bound 2.6 %) still waits.
    results[robust.policy_name("D", 0)] = m([3, 3, 2])
    assert robust.screening(results, "ferl_varied", "D")[0] is None
    # the pool weighs each seed by its episodes
    both = robust.pool([m([1], gaits={"run": 1.0}, steady=4.0),
                        m([0, 0, 0], gaits={"skip": 1.0}, steady=2.0)])
    assert len(both["blocks"]) == 4 and both["gaits"] == {"run": 0.25, "skip": 0.75}
    assert both["steady_vx"] == 2.5


def test_measure_runs_only_the_parts_it_lacks(robust, monkeypatch):
    """A cached screening is kept and only the goal's missing parts run (the peer screened
    before its 60-s episodes existed)."""
    calls = []
    fb = robust._blocks_module()
    monkeypatch.setattr(robust, "_blocks_module", lambda: fb)
    monkeypatch.setattr(fb, "run", lambda name, **kw: calls.append("blocks"))
    monkeypatch.setattr(fb, "run_long", lambda name, **kw: calls.append("long") or
                        {"falls": 1})
    import ferl_drake.evaluation.evaluate as ev
    import ferl_drake.resources as res

    monkeypatch.setattr(res, "shipped_policy", lambda name: name)
    monkeypatch.setattr(ev, "evaluate_variant", lambda pf, v, n, **kw: calls.append(v) or
                        type("E", (), {"fall_rate": 0.1})())
    have = m([1, 1, 1])
    out = robust.measure("x", have)
    assert "blocks" not in calls and calls[0] == "long" and len(calls) > 2
    assert out["blocks"] == have["blocks"] and out["long"] == {"falls": 1}
    assert set(out["variants"]) == set(calls[1:]) and "nominal" not in calls


def test_the_cost_column_reads_the_runs_records(robust, tmp_path, monkeypatch):
    """Steps and minutes from the curves' last row, the 2.4 M milestone's main gait from the
    evaluation cache; a policy without records costs "—"."""
    (tmp_path / "models" / "policies").mkdir(parents=True)
    (tmp_path / "docs" / "figures").mkdir(parents=True)
    (tmp_path / "models" / "policies" / "x_s0_curves.csv").write_text(
        "timesteps,wall_time_s,steps_per_s\n20480,5.0,4000\n8007680,4530.0,1768\n")
    (tmp_path / "docs" / "figures" / "evaluation.json").write_text(
        '{"x_s0_2.4M|nominal": {"gait_share": {"walk": 0.3, "skip": 0.7}}}')
    monkeypatch.setattr(robust, "ROOT", tmp_path)
    assert robust.cost("x_s0_8M") == "8.0 M steps, 76 min; 2.4 M: skip"
    assert robust.cost("y_s0_8M") == "—"
    # a policy file not shipped yet: its carry in git, the same in a clone without runs/
    (tmp_path / "models" / "resume" / "z_s1").mkdir(parents=True)
    (tmp_path / "models" / "resume" / "z_s1" / "curves.csv").write_text(
        "timesteps,wall_time_s,steps_per_s\n8007680,3600.0,2224\n")
    assert robust.cost("runs/z_s1/policy.pt") == "8.0 M steps, 60 min"
    assert robust.cost("runs/w_s1/policy.pt") == "—"


def test_a_candidate_keeps_its_peers_gait(robust):
    """ferl_fixed's peer skips: a candidate that falls less but runs instead is not kept."""
    peer = m([10, 10, 10], gaits={"skip": 1.0})
    assert robust.kept(m([1, 1, 2], gaits={"skip": 0.7, "run": 0.3}), peer)[0]
    ok, why = robust.kept(m([1, 1, 2], gaits={"run": 0.8, "skip": 0.2}), peer)
    assert not ok and "skip (the peer's) is not its main gait" == why


def test_a_settings_seed_runs_the_long_parts_only_when_its_rate_meets_the_goal(robust):
    assert not robust.complete({})
    assert robust.complete(m([5, 5, 5]), full=False)  # misses the rate: its verdict is given
    assert not robust.complete(m([5, 5, 5]))  # a candidate needs every column
    assert not robust.complete(m([1, 0, 1]), full=False)  # meets it: the 60-s part is owed
    assert robust.complete(m([1, 0, 1], long=0, variants={"sap": 0.0}), full=False)


def test_measure_reuses_the_fall_blocks_episodes(robust, tmp_path, monkeypatch):
    """analysis/fall_blocks.py's cached blocks of the same policy are not run again; blocks
    without gait shares (an older cache) are."""
    import json

    fb = robust._blocks_module()
    monkeypatch.setattr(robust, "_blocks_module", lambda: fb)
    calls = []
    monkeypatch.setattr(fb, "run", lambda name, **kw: calls.append(name) or m([9, 9, 9]))
    blocks = [{"seed": s, "episodes": 100, "falls": 3, "gaits": {"skip": 1.0},
               "steady_vx": 2.0} for s in fb.BLOCKS]
    (tmp_path / "fb.json").write_text(json.dumps({"x_8M": {"blocks": blocks},
                                                  "y_8M": {"blocks": [{"episodes": 100,
                                                                       "falls": 3}]}}))
    monkeypatch.setattr(robust, "FALL_BLOCKS", tmp_path / "fb.json")
    out = robust.measure("x_8M", full=False)
    assert calls == [] and out["gaits"] == {"skip": 1.0} and out["steady_vx"] == 2.0
    assert "long" not in out  # 3 % from rest: the goal's other parts are not run
    robust.measure("y_8M", full=False)
    assert calls == ["y_8M"]


def test_a_cases_own_setting_is_judged_on_its_mended_seeds(robust):
    good = m([1, 0, 1], long=2, variants={"sap": 0.04})
    drifting = m([0, 0, 0]) | {"trained_mended": False}
    results = {robust.setting_name("ferl_varied", 0): good | {"trained_mended": True},
               robust.setting_name("ferl_varied", 1): m([5, 4, 6]) | {"trained_mended": True},
               robust.setting_name("ferl_fixed", 0): drifting,
               robust.policy_name("B", 0, "ferl_fixed"): m([1, 1, 1], gaits={"skip": 1.0})}
    table = robust.table(results)
    assert f"| ferl_varied ds0, the shipped run setting | {robust.setting_name('ferl_varied', 0)}" \
        f" | 0.7 % (0.2–2.4), yes | run 90 % | 4.00 | 98 of 100 | 4 % (sap) | met |" in table
    assert "above 2 %" in table  # seed 1's verdict
    assert robust.setting_name("ferl_fixed", 0) not in table  # trained before the mend
    assert "ferl_fixed_v2_robust_fixed_long_s0_8M" in table
    assert "the setting's peers: 0 of 2" in table  # ferl_fixed's seed 0 trained drifting
    assert "ferl_varied ds0, the shipped run setting: does not meet the goal (seed 1 misses " \
        "it; 1 of 2 measured meet it)" in table  # settled by one seed
    results["runs/ferl_varied_v2_ds0_s2/policy.pt"] = good | {"trained_mended": True}
    table = robust.table(results)  # a seed measured before it ships counts, so labelled
    assert "| ferl_varied_v2_ds0_s2 (not shipped yet) | 0.7 % (0.2–2.4)" in table
    assert "(seed 1 misses it; 2 of 3 measured meet it)" in table



def test_a_replaced_seed_shows_its_file_from_before_the_mend_beside_it(robust, monkeypatch):
    import types

    name = robust.setting_name("ferl_varied", 1)
    old = {"commit": "0123456789", "caches": {"fall_blocks.json": {name: m([10, 15, 20])}}}
    evaluation_table = types.SimpleNamespace(replaced_results=lambda: {name: {"ab12": old}})
    real = robust.checkout_script
    monkeypatch.setattr(robust, "checkout_script", lambda path: evaluation_table
                        if path.endswith("evaluation_table.py") else real(path))
    table = robust.table({name: m([5, 4, 6]) | {"trained_mended": True}})
    assert f"| ferl_varied ds0, the shipped run setting, trained before the mend | {name} (the " \
        "file replaced at 0123456) | 15.0 % (11.4–19.5), yes |" in table
    assert "no evidence for the recipe" in table


def test_the_two_caches_agree_on_every_sim_to_sim_evaluation_they_share(robust):
    """robust.json and evaluation.json ran the same deterministic evaluations in separate
    processes and sessions: where both hold a policy's variant, the fall rates are equal (what
    lets robust.measure take evaluation_table's instead of running them twice)."""
    import json

    results = json.loads(robust.CACHE.read_text()) if robust.CACHE.is_file() else {}
    shared = 0
    for name, m in results.items():
        done = robust._evaluated_variants(name)
        for v, rate in (m.get("variants") or {}).items():
            if v in done:
                assert done[v] == rate, (name, v)
                shared += 1
    if not shared:
        pytest.skip("no variant in both caches yet")


def test_a_judge_cut_off_goes_on_where_it_stopped(robust, tmp_path, monkeypatch):
    """Each finished block, chunk of 60-s episodes and variant is saved under ``partial``; a
    judge stopped mid-part runs only what is missing, and a policy with only partial blocks
    is not measured yet."""
    import ferl_drake.evaluation.evaluate as ev
    import ferl_drake.resources as res

    fb = robust._blocks_module()
    monkeypatch.setattr(robust, "_blocks_module", lambda: fb)
    monkeypatch.setattr(robust, "FALL_BLOCKS", tmp_path / "none.json")
    monkeypatch.setattr(robust, "_evaluated_variants", lambda name: {})
    monkeypatch.setattr(res, "shipped_policy", lambda name: name)
    runs, stop = [], {"at": 2}

    def evaluate(pf, episodes, seed, seconds=10.0, **kw):
        if len(runs) == stop["at"]:
            raise KeyboardInterrupt  # the session ends
        runs.append((seed, seconds))
        return type("E", (), {"episodes": episodes, "fall_rate": 0.0, "sim_errors": 0,
                              "gait_share": {"run": 1.0}, "steady_vx": 4.0,
                              "fall_times": []})()

    def variant(pf, v, n, **kw):
        if len(runs) == stop["at"]:
            raise KeyboardInterrupt
        runs.append(v)
        return type("E", (), {"fall_rate": 0.02})()

    monkeypatch.setattr(ev, "evaluate", evaluate)
    monkeypatch.setattr(ev, "evaluate_variant", variant)
    saved = []
    with pytest.raises(KeyboardInterrupt):
        robust.measure("x_8M", save=saved.append)
    assert [b["seed"] for b in saved[-1]["partial"]["blocks"]] == list(fb.BLOCKS[:2])
    assert robust._seeds({"x_8M": saved[-1]}, ["x_8M"]) == {}  # not measured yet
    stop["at"] = 6  # the third block and 3 of the 4 chunks of 60-s episodes
    with pytest.raises(KeyboardInterrupt):
        robust.measure("x_8M", saved[-1], save=saved.append)
    assert runs[2] == (fb.BLOCKS[2], 10.0) and "blocks" in saved[-1]
    assert "blocks" not in saved[-1]["partial"]  # whole: its pieces are not kept beside it
    assert [c["seed"] for c in saved[-1]["partial"]["long"]] == [40_000, 40_025, 40_050]
    stop["at"] = 9  # the last chunk and two variants
    with pytest.raises(KeyboardInterrupt):
        robust.measure("x_8M", saved[-1], save=saved.append)
    assert runs[6] == (40_075, 60.0) and len(saved[-1]["partial"]["variants"]) == 2
    assert "long" not in saved[-1]["partial"] and saved[-1]["long"]["episodes"] == 100
    stop["at"] = None
    out = robust.measure("x_8M", saved[-1], save=saved.append)
    assert "partial" not in out and out["long"]["episodes"] == 100
    assert out["long"]["seed"] == 40_000 and out["long"]["main_gait"] == "run"
    assert len(runs) == 3 + 4 + len(out["variants"])  # every piece ran once
    assert len(set(map(str, runs))) == len(runs)


def test_the_figure_has_a_row_per_measured_seed_coloured_by_its_screening(robust, tmp_path):
    """docs/figures/robust.png's rows: each case's mended setting seeds ("peer"), then each
    measured candidate seed with its screening (kept, not kept, None while open); a seed
    trained before the mend, or not measured, draws no row."""
    mended = {"trained_mended": True}
    results = {robust.setting_name("ferl_varied", 0): m([1, 0, 1]) | mended,
               robust.setting_name("ferl_varied", 1): m([15, 14, 15]) | mended,
               robust.setting_name("ferl_fixed", 0): m([0, 0, 0]) | {"trained_mended": False},
               robust.policy_name("D", 0): m([4, 5, 4]), robust.policy_name("D", 1): m([1, 1, 1]),
               robust.policy_name("F", 0): m([50, 55, 60]),
               robust.policy_name("G", 0): m([0, 0, 0], gaits={"skip": 1.0}, long=0,
                                             variants={"sap": 0.6}),
               robust.policy_name("I", 0): {"partial": {}}}
    rows = robust.figure_rows(results)
    assert [(case, label, status) for case, label, _, status in rows] == [
        ("ferl_varied", "ds0 s0", "peer"), ("ferl_varied", "ds0 s1", "peer"),
        ("ferl_varied", "D: ramp s0", True), ("ferl_varied", "D: ramp s1", True),
        ("ferl_varied", "F: mirror s0", False), ("ferl_varied", "G: step s0", None)]
    path = tmp_path / "robust.png"
    assert robust.figure(results, path) == [label for _, label, *_ in rows]
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_a_combination_is_not_trained_once_a_part_is_not_kept(robust):
    """D+I's row: open while its parts' screenings are, "not trained" naming the part the
    screening dropped (the plan trains a combination only of kept changes)."""
    mended = {"trained_mended": True}
    results = {robust.setting_name("ferl_varied", 0): m([1, 0, 1]) | mended,
               robust.setting_name("ferl_varied", 1): m([15, 14, 15]) | mended,
               robust.policy_name("D", 0): m([4, 5, 4]), robust.policy_name("D", 1): m([1, 1, 1])}
    row = next(r for r in robust.table(results).splitlines() if r.startswith("| D+I:"))
    assert row.endswith("| open |")
    results[robust.policy_name("I", 0)] = m([32, 32, 36])  # even a fall-free seed 1: 16.7 %
    row = next(r for r in robust.table(results).splitlines() if r.startswith("| D+I:"))
    assert row.endswith("| not trained: I not kept |")


def test_a_one_case_combination_shows_in_its_case_alone(robust):
    """ferl_fixed's C+K: no runner row; on ferl_fixed open until K's screening is settled,
    then "not trained: K not kept" where it drops K, and open where it keeps it."""
    mended = {"trained_mended": True}
    results = {robust.setting_name("ferl_varied", 0): m([1, 0, 1]) | mended,
               robust.setting_name("ferl_varied", 1): m([15, 14, 15]) | mended,
               robust.setting_name("ferl_fixed", 0): m([58, 60, 56]) | mended,
               robust.setting_name("ferl_fixed", 1): m([44, 43, 44]) | mended,
               robust.policy_name("C", 0, "ferl_fixed"): m([8, 9, 8]),
               robust.policy_name("C", 1, "ferl_fixed"): m([24, 24, 24]),
               robust.policy_name("K", 0, "ferl_fixed"): m([25, 25, 25])}

    def rows(results):
        return [r for r in robust.table(results).splitlines() if "C+K:" in r]

    assert rows(results) == [r for r in rows(results) if r.startswith("| ferl_fixed C+K:")]
    assert len(rows(results)) == 1 and rows(results)[0].endswith("| open |")
    results[robust.policy_name("K", 1, "ferl_fixed")] = m([75, 75, 75])  # pools to the peers'
    assert robust.screening(results, "ferl_fixed", "K")[0] is False
    assert rows(results)[0].endswith("| not trained: K not kept |")
    results[robust.policy_name("K", 1, "ferl_fixed")] = m([20, 20, 20])
    assert robust.screening(results, "ferl_fixed", "K")[0] is True
    assert rows(results)[0].endswith("| open |")
