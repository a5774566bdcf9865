"""Every regenerated block in README.md and docs/ matches what its script makes of its JSON
(the registry of analysis/doc_blocks.py, which rewrites them from the caches)."""

import pytest
from conftest import analysis_script


@pytest.fixture(scope="module")
def doc_blocks():
    return analysis_script("doc_blocks")


def test_every_block_is_up_to_date_with_its_cache(doc_blocks):
    stale = doc_blocks.stale()
    assert not stale, ("stale blocks (python analysis/doc_blocks.py rewrites them from the "
                       "caches): " + ", ".join(f"{d}#{k}" for d, k in stale))


def test_every_block_has_a_script_that_rewrites_it(doc_blocks, tmp_path, monkeypatch):
    assert doc_blocks.unregistered() == []
    (tmp_path / "docs").mkdir()
    (tmp_path / "README.md").write_text("<!-- a:begin -->\nx\n<!-- a:end -->\n")
    (tmp_path / "docs" / "d.md").write_text("<!-- a:begin -->\nx\n<!-- a:end -->\n"
                                            "<!-- b:begin -->\ny\n<!-- b:end -->\n")
    monkeypatch.setattr(doc_blocks, "ROOT", tmp_path)
    assert doc_blocks.unregistered({"README.md": {"a": "x"}, "docs/d.md": {"b": "y"}}) == \
        [("docs/d.md", "a")]  # the README's block in another doc: nothing rewrites that copy


def test_the_registry_covers_the_blocks_it_used_to(doc_blocks):
    """The blocks the analysis scripts write are all in it (a script's block left out would
    go stale unnoticed)."""
    want = doc_blocks.expected()
    for doc, keys in {
        "docs/evaluation.md": ("evaluation-table", "verdicts", "over-seeds", "sim-to-sim",
                               "mend", "ablation", "contact-threshold", "fall-blocks",
                               "quadruped", "robust"),
        "docs/results.md": ("verdicts", "over-seeds", "sim-to-sim", "ablation",
                            "training-runs", "results"),
        "README.md": ("readme-verdicts",), "docs/gait.md": ("gait-dynamics",
                                                            "stride-stability"),
        "docs/falls.md": ("falls",), "docs/robots.md": ("byo-robot",),
    }.items():
        assert set(keys) <= set(want[doc]), doc
    assert want["docs/humanlike.md"]


def test_a_stale_block_is_named_and_rewritten(doc_blocks, tmp_path, monkeypatch):
    (tmp_path / "d.md").write_text("# T\n\n<!-- a:begin -->\nold\n<!-- a:end -->\n\nprose\n")
    monkeypatch.setattr(doc_blocks, "ROOT", tmp_path)
    want = {"d.md": {"a": "new"}}
    assert doc_blocks.stale(want) == [("d.md", "a")]
    from ferl_drake.figures import write_doc_blocks

    write_doc_blocks(tmp_path / "d.md", want["d.md"])
    assert doc_blocks.stale(want) == []
    assert (tmp_path / "d.md").read_text().endswith("\n\nprose\n")  # the prose stays
