"""The recorded gaits that robust candidate C starts its episodes from (the ``starts.rollouts``
of configs/ferl_varied_robust_starts.yaml and configs/ferl_fixed_robust_starts.yaml).

    python analysis/record_starts.py [--case ferl_varied|ferl_fixed] [--seconds 30]

Each case's three shipped seeds of its own setting, trained in the mended physics (the runner:
ferl_varied_v2_ds0_s{0,1,2}_8M; ferl_fixed: the paper setting's ferl_fixed_v2_s{0,1,2}_8M), is
recorded in its closed-loop diagram from the crouch (gait/record.record_longest: from noisy
starts if the nominal one falls) and saved to models/starts/<policy>.npz. The training
curriculum (ferl_drake.domain.Starts) drops each recording's first 2.5 s and the second before a
fall.
"""

from __future__ import annotations

import argparse
from pathlib import Path

ROOT = Path(__file__).parents[1]
OUT = ROOT / "models" / "starts"
# Each case's own setting (analysis/robust.py's SETTINGS), seeds 0–2.
POLICIES = {"ferl_varied": tuple(f"ferl_varied_v2_ds0_s{s}_8M" for s in range(3)),
            "ferl_fixed": tuple(f"ferl_fixed_v2_s{s}_8M" for s in range(3))}


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--case", choices=sorted(POLICIES), action="append",
                    help="the case whose seeds to record (repeatable; default: both)")
    ap.add_argument("--seconds", type=float, default=30.0, help="length of each recording")
    args = ap.parse_args()
    if not args.seconds > 0:
        ap.error(f"--seconds must be > 0, got {args.seconds}")
    from ferl_drake.diagram import build_diagram
    from ferl_drake.gait.record import record_longest

    OUT.mkdir(parents=True, exist_ok=True)
    for case in args.case or sorted(POLICIES, reverse=True):
        for name in POLICIES[case]:
            r, start = record_longest(build_diagram(feedback=name), args.seconds)
            path = OUT / f"{name}.npz"
            r.save(path)
            print(f"{path.relative_to(ROOT)}: {len(r.t)} samples from the {start} start, "
                  f"{'fell at %.2f s' % r.fell_at if r.fell else 'no fall'}, "
                  f"{path.stat().st_size / 1e6:.2f} MB", flush=True)


if __name__ == "__main__":
    main()
