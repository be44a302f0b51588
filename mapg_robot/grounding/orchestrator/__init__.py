"""The MAPG Orchestrator: command text -> Spatial Description Clauses (design notes §3-§4).

    from mapg_robot.grounding.orchestrator import Orchestrator, ParseError
    q = Orchestrator().parse("go two meters to the right of the fridge")   # ParsedQuery
    q.clauses[0].predicate, q.clauses[0].anchor.head, q.clauses[0].distance_m  # 'right_of', 'fridge', 2.0

The embedded backend (default) is a deterministic, offline parser (parser.py); the optional
LLM backend (llm.py) asks an OpenAI-compatible endpoint and falls back to it on any failure.
Conventions beyond clauses.py: the robot/viewer is a Referent with head "viewer" ("to my left",
"the stool on the right" -> right_of viewer); "go to X" is near(X), in(X) for a room; towards /
away_from keep the origin in `anchor` and the target in `anchor2` ("2 m from the tv towards the
kitchen"); "between the chairs" repeats the anchor in `anchor2`.
"""

from mapg_robot.grounding.orchestrator.agent import Orchestrator, OrchestratorResult, parse_embedded
from mapg_robot.grounding.orchestrator.errors import ParseError
from mapg_robot.grounding.orchestrator.noun_phrase import VIEWER_HEAD

__all__ = ["Orchestrator", "OrchestratorResult", "ParseError", "VIEWER_HEAD", "parse_embedded"]
