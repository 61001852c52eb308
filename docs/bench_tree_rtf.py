"""Real-time factor of a 300 s S3 run (seed 5, MCAP and plots written) for the checkout at
TREE, for before/after comparisons in one sitting:

    git worktree add /tmp/old <old commit>
    for i in 1 2 3 4 5 6; do
      for t in /tmp/old .; do .venv/bin/python docs/bench_tree_rtf.py $t >> rtf.jsonl; done
    done

then compare the medians of the two trees' "wall" (the machine's load changes between
rounds; alternate and take medians). Works on trees before and after the issue-13 layout.
"""

import json
import pathlib
import resource
import sys
import tempfile
import time

sys.path.insert(0, str(pathlib.Path(sys.argv[1]).resolve()))
try:
    from testbed.scenario.schema import load
    from testbed.sim.runner import run_scenario
except ImportError:                     # the flat layout before issue 13
    from testbed.runner import run_scenario
    from testbed.scenario import load

sc, text = load("S3", ["timing.duration=300", "seed=5"])
c0 = resource.getrusage(resource.RUSAGE_SELF).ru_utime
w0 = time.perf_counter()
res = run_scenario(sc, text, pathlib.Path(tempfile.mkdtemp()) / "out")
wall = time.perf_counter() - w0
cpu = resource.getrusage(resource.RUSAGE_SELF).ru_utime - c0
print(json.dumps({"tree": sys.argv[1], "wall": wall, "cpu": cpu, "rtf": 300 / wall, "status": res.status}))
