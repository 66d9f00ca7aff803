"""Check that every client received >= 99 % of the published frames with Python's joint values.

    python clients/testing/compare.py --published N --reference py.csv NAME=client.csv ...

Rows are ``frame, hand, side, values...`` (see record.py). A client passes when it has at least
``--min-fraction`` of the N published frames and every (frame, hand) row it shares with the
reference holds bit-identical float32 values. Prints one line per check and "N passed, N failed".
"""

from __future__ import annotations

import argparse
import sys

import numpy as np


def load(path: str) -> dict[tuple[int, int], np.ndarray]:
    """{(frame, hand): float32 values (side first)} from one CSV."""
    rows = {}
    with open(path) as f:
        for line in f:
            if line.strip():
                cells = line.strip().split(",")
                rows[(int(cells[0]), int(cells[1]))] = np.array(cells[2:], dtype=np.float32)
    return rows


def main(argv: list[str] | None = None) -> int:
    """Compare the clients' CSVs with the reference (see the module docstring)."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--published", type=int, required=True, help="frames the bridge published")
    p.add_argument("--reference", required=True, help="the Python client's CSV")
    p.add_argument("--min-fraction", type=float, default=0.99)
    p.add_argument("clients", nargs="+", metavar="NAME=CSV")
    args = p.parse_args(argv)
    passed = failed = 0

    def check(ok: bool, line: str) -> None:
        nonlocal passed, failed
        passed, failed = passed + ok, failed + (not ok)
        print(("ok   " if ok else "FAIL ") + line)

    reference = load(args.reference)
    need = args.min_fraction * args.published
    check(args.published > 0, f"bridge published {args.published} frames")
    for name, path in [("Python", args.reference)] + [c.split("=", 1) for c in args.clients]:
        rows = reference if path == args.reference else load(path)
        frames = len({f for f, _ in rows})
        check(
            frames >= need,
            f"{name}: {frames}/{args.published} frames "
            f"({100.0 * frames / max(args.published, 1):.2f} %, "
            f"need {100 * args.min_fraction:g} %)",
        )
        if rows is reference:
            continue
        common = sorted(set(rows) & set(reference))
        differ = [k for k in common if not np.array_equal(rows[k], reference[k])]
        check(
            bool(common) and not differ,
            f"{name}: {len(common)} hand rows shared with Python, {len(differ)} with other values"
            + (f" (first: frame {differ[0][0]} hand {differ[0][1]})" if differ else ""),
        )
    print(f"clients compare: {passed} passed, {failed} failed")
    return 0 if failed == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
