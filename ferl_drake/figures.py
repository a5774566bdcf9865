"""Figure and doc output shared by the demo, the gait report and the analysis scripts."""

from __future__ import annotations

import fnmatch
import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

from ferl_drake import atomic


def save_figure(fig, path: str | Path, dpi: int = 100) -> None:
    """Atomic PNG write (ferl_drake.atomic), then closes the figure."""
    try:
        with atomic.atomic_path(path) as tmp:
            fig.savefig(tmp, dpi=dpi, format=Path(path).suffix.lstrip(".") or "png")
    finally:
        plt.close(fig)


def write_doc_blocks(path: str | Path, blocks: dict[str, str], title: str = "") -> None:
    """Replaces the text between ``<!-- KEY:begin -->`` and ``<!-- KEY:end -->`` in a doc with
    each block's body (appending the markers when missing; a new doc starts with `title`);
    the prose around them is the author's and stays. One atomic write, its read and write
    under an exclusive lock (a hidden ``.NAME.lock`` beside the doc), so two scripts writing
    blocks of one doc at once keep both (a judge and a study both write docs/falls.md)."""
    import fcntl

    path = Path(path)
    with open(path.parent / f".{path.name}.lock", "a") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)  # released when the file closes
        text = path.read_text() if path.is_file() else title
        for key, body in blocks.items():
            begin, end = f"<!-- {key}:begin -->", f"<!-- {key}:end -->"
            block = f"{begin}\n{body}\n{end}"
            if begin in text and end in text:
                text = text[: text.index(begin)] + block + text[text.index(end) + len(end):]
            else:
                text = text.rstrip("\n") + "\n\n" + block + "\n"
        atomic.write_text(path, text)


def cached_results(cache: str | Path, names: list[str], wanted: list[str] | None = None,
                   only: str | None = None, valid=None) -> tuple[dict, list[str]]:
    """An analysis script's per-policy cache: the cached results of `names` (the shipped
    policies; others drop out, as do entries `valid` rejects) and which of `wanted` (default:
    all of `names`) to (re)run: those matching the glob `only`, else those not cached."""
    cache = Path(cache)
    cached = json.loads(cache.read_text()) if cache.is_file() else {}
    results = {n: cached[n] for n in names if n in cached and (valid is None or
                                                               valid(cached[n]))}
    todo = [n for n in (names if wanted is None else wanted)
            if (fnmatch.fnmatch(n, only) if only else n not in results)]
    return results, todo


def only_arguments(doc: str, what: str = "policies"):
    """The command line of a per-policy analysis script with no options but ``--only GLOB``
    (its description: the first line of `doc`, the script's docstring)."""
    import argparse

    ap = argparse.ArgumentParser(description=doc.splitlines()[0])
    ap.add_argument("--only", default=None,
                    help=f"glob of {what} to (re)run; default: those not in the cache")
    return ap.parse_args()


def measure_block(cache: str | Path, names: list[str], measure, table, doc: str | Path,
                  key: str, only: str | None = None, valid=None) -> str:
    """A per-policy analysis script's whole run: measure those of `names` the cache lacks (or
    matching the glob `only`; `valid` as for cached_results), then write the block `key` of
    `doc`, `table` of the cached results of `names` in their order, and return it."""
    _, todo = cached_results(cache, names, only=only, valid=valid)
    results = measure_into_cache(cache, todo, measure)
    block = table({n: results[n] for n in names if n in results})
    write_doc_blocks(doc, {key: block})
    return block


def measure_into_cache(cache: str | Path, names, measure, cached=None) -> dict:
    """An analysis script's loop: each of `names` that `cached(result)` does not accept (by
    default none is) is measured with `measure(name)`, printed and saved at once (an atomic
    write, so a long run cut off keeps what it finished). Returns the whole cache."""
    cache = Path(cache)
    results = json.loads(cache.read_text()) if cache.is_file() else {}
    for name in names:
        if cached is not None and name in results and cached(results[name]):
            continue
        results[name] = measure(name)
        print(name, results[name], flush=True)
        atomic.write_text(cache, json.dumps(results, indent=1) + "\n")
    return results
