"""The short table of results a sweep or study prints on the terminal when it ends."""

from __future__ import annotations

import csv
from pathlib import Path


def _num(text: str, digits: int) -> str:
    try:
        return f"{float(text):.{digits}f}"
    except (TypeError, ValueError):
        return "—"


def _with_interval(r: dict, mean: str, lo: str, hi: str, digits: int) -> str:
    if not r.get(lo):
        return _num(r.get(mean), digits)
    return f"{_num(r[mean], digits)} [{_num(r[lo], digits)}, {_num(r[hi], digits)}]"


def results_table(results_csv, limit: int = 12) -> str:
    """A sweep's results.csv as an aligned text table: the swept values, then per setting the
    means with their 95 % intervals (explore: Γ/l, l, covered rate; confusion: recognition rate).
    At most `limit` settings; the rest are counted."""
    path = Path(results_csv)
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    if not rows:
        return ""
    head = list(rows[0])
    explore = "gamma_per_l_mean" in head
    stop = head.index("trials")
    names = [h for h in head[1:stop] if h != "scenario" or len({r["scenario"] for r in rows}) > 1]
    if explore:
        cols = [("Γ/l cm [95 %]", lambda r: _with_interval(r, "gamma_per_l_mean", "gamma_per_l_lo", "gamma_per_l_hi", 3)),
                ("l [95 %]", lambda r: _with_interval(r, "l_mean", "l_lo", "l_hi", 1)),
                ("covered [95 %]", lambda r: _with_interval(r, "covered_rate", "covered_lo", "covered_hi", 2))]
    else:
        cols = [("samples", lambda r: r.get("samples", "")),
                ("recognition [95 %]", lambda r: _with_interval(r, "rate", "rate_lo", "rate_hi", 3))]
        names = [n for n in names if n != "samples"]
    table = [names + [c for c, _ in cols]]
    for r in rows[:limit]:
        table.append([r[n] for n in names] + [fn(r) for _, fn in cols])
    w = [max(len(t[i]) for t in table) for i in range(len(table[0]))]
    lines = ["  ".join(c.rjust(w[i]) for i, c in enumerate(t)).rstrip() for t in table]
    trials = rows[0]["trials"]
    lines.insert(0, f"{path}: {len(rows)} setting{'s' * (len(rows) != 1)}, {trials} trials each"
                 + (" (per material)" if not explore else ""))
    if len(rows) > limit:
        lines.append(f"… {len(rows) - limit} more settings in {path.name}")
    return "\n".join(lines) + "\n"
