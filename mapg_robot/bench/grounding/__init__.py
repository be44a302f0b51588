"""`mapg bench grounding`: an MAPG-Bench-style grounding benchmark on simulated apartments.

- scene.py / truth.py: ground truth from the simulator's sidecar JSON (design.md sections 3, 6);
- phrases.py, gen_base.py, gen_anchor.py, generate.py: queries per category, many phrasings;
- metrics.py: the paper's Table I metrics (design.md section 5), parse accuracy, latency;
- system.py / baseline.py: MAPG (the Grounder) and a nearest-satisfying-object baseline;
- run.py / report.py: the runner, report JSON, failure causes and PNG summary.
"""

from mapg_robot.bench.grounding.run import run_benchmark

__all__ = ["run_benchmark"]
