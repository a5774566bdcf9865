"""Every regenerated block in README.md and docs/ matches what its script makes of its JSON."""

import re
from pathlib import Path

import pytest
from conftest import analysis_script

ROOT = Path(__file__).parents[1]


def _script(name):
    return analysis_script(name)


def _blocks(path: Path) -> dict[str, str]:
    text = path.read_text()
    return {m.group(1): m.group(2).strip("\n")
            for m in re.finditer(r"<!-- ([\w-]+):begin -->\n(.*?)<!-- \1:end -->", text, re.S)}


@pytest.mark.parametrize("doc, keys", [
    ("docs/evaluation.md", ("evaluation-table", "verdicts", "over-seeds", "sim-to-sim", "mend",
                            "ablation")),
    ("docs/results.md", ("verdicts", "over-seeds", "sim-to-sim", "ablation")),
    ("README.md", ("readme-verdicts",)),
])
def test_evaluation_blocks_are_up_to_date_with_their_json(doc, keys):
    want = _script("evaluation_table").cached_blocks()
    have = _blocks(ROOT / doc)
    for key in keys:
        assert have.get(key, "").strip() == want[key].strip(), \
            f"{doc}: block {key} is stale; run python analysis/evaluation_table.py"


def test_gait_dynamics_block_is_up_to_date_with_its_json():
    m = _script("gait_dynamics")
    if not m.CACHE.is_file():
        pytest.skip("no gait_dynamics.json yet")
    import json

    results = json.loads(m.CACHE.read_text())
    gaits = m.gaits_to_analyse()
    want = m.table(results, gaits)
    assert _blocks(ROOT / "docs" / "gait.md").get("gait-dynamics", "").strip() == want.strip()


def test_contact_threshold_block_is_up_to_date_with_its_json():
    import json

    m = _script("contact_threshold")
    want = m.table(json.loads(m.CACHE.read_text()))
    assert _blocks(ROOT / "docs" / "evaluation.md").get("contact-threshold", "").strip() == \
        want.strip()


def test_fall_blocks_block_is_up_to_date_with_its_json():
    import json

    m = _script("fall_blocks")
    if not m.CACHE.is_file():
        pytest.skip("no fall_blocks.json yet")
    want = m.table(json.loads(m.CACHE.read_text()))
    assert _blocks(ROOT / "docs" / "evaluation.md").get("fall-blocks", "").strip() == \
        want.strip()


def test_byo_robot_block_is_up_to_date_with_its_json():
    import json

    m = _script("byo_robot")
    if not m.CACHE.is_file():
        pytest.skip("no byo_robot.json yet")
    want = m.table(json.loads(m.CACHE.read_text()))
    assert _blocks(ROOT / "docs" / "robots.md").get("byo-robot", "").strip() == want.strip()


def test_training_runs_block_is_up_to_date_with_the_run_records():
    m = _script("training_runs")
    assert _blocks(ROOT / "docs" / "results.md").get("training-runs", "").strip() == \
        m.table(m.runs()).strip()


def test_quadruped_block_is_up_to_date_with_its_json():
    import json

    m = _script("quadruped")
    if not m.CACHE.is_file():
        pytest.skip("no quadruped.json yet")
    want = m.table(json.loads(m.CACHE.read_text()))
    assert _blocks(ROOT / "docs" / "evaluation.md").get("quadruped", "").strip() == want.strip()


def _cached(name):
    import json

    m = _script(name)
    if not m.CACHE.is_file():
        pytest.skip(f"no {m.CACHE.name} yet")
    return m, json.loads(m.CACHE.read_text())


def test_falls_block_is_up_to_date_with_its_json():
    m, results = _cached("falls")
    assert _blocks(ROOT / "docs" / "falls.md").get("falls", "").strip() == \
        m.table(dict(sorted(results.items()))).strip(), \
        "docs/falls.md is stale; run python analysis/falls.py"


def test_humanlike_blocks_are_up_to_date_with_their_json():
    m, results = _cached("humanlike")
    have = _blocks(ROOT / "docs" / "humanlike.md")
    for key, want in m.blocks(results).items():
        assert have.get(key, "").strip() == want.strip(), \
            f"docs/humanlike.md: block {key} is stale; run python analysis/humanlike.py"


def test_stride_stability_block_is_up_to_date_with_its_json():
    m, results = _cached("stride_stability")
    assert _blocks(ROOT / "docs" / "gait.md").get("stride-stability", "").strip() == \
        m.block(results).strip(), "docs/gait.md is stale; run python analysis/stride_stability.py"



def test_robust_block_is_up_to_date_with_its_json():
    import json

    m = _script("robust")
    results = json.loads(m.CACHE.read_text()) if m.CACHE.is_file() else {}
    assert _blocks(ROOT / "docs" / "evaluation.md").get("robust", "").strip() == \
        m.table(results).strip(), "docs/evaluation.md is stale; run python analysis/robust.py"
