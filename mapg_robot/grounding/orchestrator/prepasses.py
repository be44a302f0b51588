"""The token pre-passes before parsing, in order (README "Backends"): tokenize and spell (normalize.py),
compound nouns (compounds.py), spoken labels (labels.py), a place then a bare order ("Dock 3. Go.": fragments.py), disfluencies (degrade.py), fillers (fillers.py), self-corrections (corrections.py), motion idioms (word_order.py), escort requests
(escort.py), errand steps
(errand.py), verbs that are no places ("what was left on", "where is it kept": verb_senses.py), distance idioms ("20 cm short of", "as far from X as you can": distance_idioms.py), where someone is (viewer_place.py), "the X where the Y is" (relative_where.py), a seated person's sides (person_sides.py), article-dropped directions (directions.py), stacked prepositions, postpositions, negated
constraints and a bare "near" (word_order.py), subordinate clauses (degrade.py)."""

from __future__ import annotations

from mapg_robot.grounding.orchestrator.compounds import compounds
from mapg_robot.grounding.orchestrator.corrections import self_corrections
from mapg_robot.grounding.orchestrator.degrade import clean_disfluencies, goal_subordinates, strip_subordinates
from mapg_robot.grounding.orchestrator.directions import article_dropped_directions
from mapg_robot.grounding.orchestrator.distance_idioms import distance_idioms
from mapg_robot.grounding.orchestrator.errand import errand_steps, lone_return
from mapg_robot.grounding.orchestrator.escort import escort_there
from mapg_robot.grounding.orchestrator.fillers import speech_fillers
from mapg_robot.grounding.orchestrator.fragments import fragments
from mapg_robot.grounding.orchestrator.labels import spoken_labels
from mapg_robot.grounding.orchestrator.misheard import misheard
from mapg_robot.grounding.orchestrator.normalize import tokenize
from mapg_robot.grounding.orchestrator.person_sides import person_sides
from mapg_robot.grounding.orchestrator.relative_where import where_relatives
from mapg_robot.grounding.orchestrator.verb_senses import verb_senses
from mapg_robot.grounding.orchestrator.viewer_place import where_someone_is
from mapg_robot.grounding.orchestrator.word_order import bare_near, negative_constraints, postpositions, \
    stacked_prepositions, verb_idioms


def pre_tokens(text: str, correct: bool = True, goal_clauses: bool = False) -> tuple[list[str], list[str], bool]:
    """(the tokens to parse, the words set aside (errand steps, subordinate clauses), whether the command was
    a sequence of steps)."""
    toks, steps, sequenced = errand_steps(escort_there(verb_idioms(self_corrections(speech_fillers(clean_disfluencies(fragments(spoken_labels(compounds(misheard(tokenize(text, correct), text))))))))))
    toks = bare_near(negative_constraints(postpositions(stacked_prepositions(article_dropped_directions(
        person_sides(lone_return(where_relatives(where_someone_is(distance_idioms(verb_senses(toks)))))))))))
    toks, ignored = strip_subordinates(goal_subordinates(toks) if goal_clauses else toks)
    return toks, ignored + steps, sequenced
