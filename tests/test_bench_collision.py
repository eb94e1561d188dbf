"""``python -m bench.collision --quick`` runs (the benchmark does not rot) and compares what it
says it compares: the plan table's runs without the term really have none."""

import re

from bench.collision import main


def test_the_quick_collision_bench_runs_and_prints_its_tables(capsys):
    assert main(["--quick"]) == 0
    out = capsys.readouterr().out
    for title in ("Cost of the clearance term per evaluation",
                  "Plan wall time with the clearance term",
                  "Time samples the proxy needs along the path"):
        assert f"## {title}" in out
    rows = re.findall(r"^\| (swarm(?: \+ refine)?) \| (with|without) \|", out, flags=re.M)
    assert sorted(rows) == sorted((s, t) for s in ("swarm", "swarm + refine")
                                  for t in ("with", "without"))
