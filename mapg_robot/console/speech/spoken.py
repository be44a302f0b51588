"""The phrases an operator says, per grammar slot: spoken subsets of the Orchestrator's lexicon.

The lexicon (`grounding/orchestrator/lexicon.py`) also reads typed shorthand, typos and every
generated paraphrase ("over to the left hand side of", "on top" without "of"); in a speech grammar
each extra paraphrase is one more competitor for weak acoustic evidence. These lists keep every
canonical predicate of design notes §3 with the synonyms people say (next to / beside / by -> near,
on top of -> on, under / beneath -> below, "2 m from X" -> at_distance, "the sofa's left", "from
here", "as I see it", "from its point of view"), number words up to ninety-nine, decimals, "and a
half", "a couple of", and the units m, cm, mm, ft, in, yd as said. `lexicon_phrases(slot)` keeps the
phrases the lexicon reads the intended way, so the grammar never produces a sentence the
Orchestrator refuses (the test checks that nothing is lost).
"""

from __future__ import annotations

_SIDES = ("left", "right")
PREDICATES = (
    [f"{pre}{w}{mid} of" for w in _SIDES for pre in ("", "to the ", "on the ")
     for mid in ("", " side", " hand side")]
    + ["in front of", "ahead of", "at the front of", "to the front of",
       "behind", "in back of", "at the back of", "to the back of", "at the rear of",
       "above", "over", "higher than", "below", "under", "underneath", "beneath", "lower than",
       "on", "on top of", "onto",
       "near", "near to", "next to", "beside", "by", "close to", "alongside", "around", "adjacent to", "not far from",
       "in", "inside", "inside of", "in the middle of", "in the center of",
       "closest to", "nearest to", "as close as possible to", "farthest from", "furthest from",
       "as far as possible from", "towards", "toward", "in the direction of", "away from", "far from",
       "far away from", "on the other side of", "beyond", "past", "on the far side of", "on this side of",
       "on the near side of", "short of"]
    + [f"{pre}{c} of" for c in ("north", "south", "east", "west", "northeast", "northwest", "southeast", "southwest")
       for pre in ("", "to the ")]
    + [f"on the {c} side of" for c in ("north", "south", "east", "west")])
BETWEEN = ["between", "in between", "halfway between", "midway between"]
#: After a distance: "two meters from the oven" (at_distance).
AT_DISTANCE = ["from", "away from"]
WITHIN = ["within"]
#: Directions without an anchor: "move two meters forward", "go left".
BARE = ["left", "right", "to the left", "to the right", "forward", "forwards", "ahead", "straight ahead", "back",
        "backward", "backwards", "to the front", "to the back", "north", "south", "east", "west", "to the north",
        "to the south", "to the east", "to the west"]
#: "to the sofa's left", "on my right".
POSSESSIVE_PREPS = ["to", "on", "at", "by"]
POSSESSIVE_DIRS = ["left", "right", "front", "back", "rear", "left side", "right side", "front side", "back side",
                   "left hand side", "right hand side"]
VIEWER_OWNERS = ["my", "your"]
HEDGES = ["about", "around", "roughly", "approximately", "nearly", "almost", "exactly", "precisely", "at least",
          "at most", "just over", "just under", "a little more than", "a little less than", "just about", "maybe"]
HEDGES_AFTER = ["or so"]
#: "a couple of meters" ~ 2, "a few feet" ~ 3 (plural units).
VAGUE = ["a couple of", "a few", "a pair of"]
#: Unit words (singular after "one", "a", "half a"; plural otherwise).
UNITS_SINGULAR = ["meter", "centimeter", "millimeter", "foot", "inch", "yard"]
UNITS_PLURAL = ["meters", "centimeters", "millimeters", "feet", "inches", "yards"]
FRAME_CUES = ["from here", "seen from here", "from my point of view", "from my view", "from my perspective",
              "from your point of view", "from your perspective", "as i see it", "as you see it", "from where i stand",
              "relative to me", "from its point of view", "from its perspective", "from its own point of view",
              "in its own frame"]
VERBS = ["go", "move", "navigate", "drive", "head", "come", "stand", "park", "stop", "wait", "stay", "approach",
         "find", "take", "get", "walk", "return"]
VERB_OBJECTS = ["me", "us", "back"]
GOTO_PREPS = ["to", "towards", "toward", "into"]
PREAMBLES = ["please", "robot", "robot please", "okay robot", "hey robot", "can you", "could you", "can you please",
             "could you please"]
#: Relational modifiers of an anchor: "the lamp next to the bed" ("in the bedroom" is its own slot).
MODIFIERS = ["next to", "near", "by", "beside", "close to", "on", "in front of", "behind", "under", "to the left of",
             "to the right of"]
#: Positional attributes and ordinals: "the second chair", "the leftmost lamp" (not "left": "the left
#: chair" collides with "on the left"; not "nearest": "the nearest two seater sofa" reads "nearest two";
#: not "far": "the far sink from my point of view" reads "far from").
POSITIONAL = ["leftmost", "rightmost", "frontmost", "rearmost", "first", "second", "third", "fourth", "fifth",
              "last"]


def lexicon_phrases(slot: str) -> list[str]:
    """The phrases of `slot` that the Orchestrator's lexicon reads as intended."""
    from mapg_robot.grounding.orchestrator import lexicon as lx

    def tup(p: str) -> tuple[str, ...]:
        return tuple(p.split())

    checks = {
        "predicate": (PREDICATES, lambda p: lx.PRED_PHRASES.get(tup(p)) not in (None, "ambiguous", "between*")),
        "between": (BETWEEN, lambda p: lx.PRED_PHRASES.get(tup(p)) == "between*"),
        "at_distance": (AT_DISTANCE, lambda p: tup(p) in lx.AT_DISTANCE_PHRASES),
        "within": (WITHIN, lambda p: tup(p) in lx.WITHIN_WORDS),
        "bare": (BARE, lambda p: tup(p) in lx.BARE_DIRECTIONS),
        "possessive_prep": (POSSESSIVE_PREPS, lambda p: p in lx.POSSESSIVE_PREPS),
        "possessive_dir": (POSSESSIVE_DIRS, lambda p: tup(p) in lx.POSSESSIVE_DIRS),
        "viewer_owner": (VIEWER_OWNERS, lambda p: p in lx.VIEWER_POSSESSIVES),
        "hedge": (HEDGES, lambda p: tup(p) in lx.HEDGES_BEFORE | lx.EXACT_BEFORE),
        "hedge_after": (HEDGES_AFTER, lambda p: tup(p) in lx.HEDGES_AFTER),
        "vague": (VAGUE, lambda p: tup(p) in lx.VAGUE_QUANTITIES),
        "unit_singular": (UNITS_SINGULAR, lambda p: p in lx.UNITS),
        "unit_plural": (UNITS_PLURAL, lambda p: p in lx.UNITS),
        "frame_cue": (FRAME_CUES, lambda p: tup(p) in lx.RELATIVE_CUES | lx.INTRINSIC_FIXED
                      or (p.startswith("from its ") and tup(p)[2:] in lx.INTRINSIC_VIEW_NOUNS)),
        "verb": (VERBS, lambda p: p in lx.NAV_VERBS),
        "verb_object": (VERB_OBJECTS, lambda p: p in lx.VERB_OBJECTS),
        "goto_prep": (GOTO_PREPS, lambda p: p in lx.GOTO_PREPS),
        "preamble": (PREAMBLES, lambda p: tup(p) in lx.PREAMBLES),
        "modifier": (MODIFIERS, lambda p: lx.PRED_PHRASES.get(tup(p), "").split(":")[-1] in lx.MODIFIER_PREDICATES),
        "positional": (POSITIONAL, lambda p: p in lx.POSITIONAL_ATTRS or p in lx.ORDINALS),
    }
    phrases, ok = checks[slot]
    return [p for p in phrases if ok(p)]


SLOTS = ("predicate", "between", "at_distance", "within", "bare", "possessive_prep", "possessive_dir", "viewer_owner",
         "hedge", "hedge_after", "vague", "unit_singular", "unit_plural", "frame_cue", "verb", "verb_object",
         "goto_prep", "preamble", "modifier", "positional")
