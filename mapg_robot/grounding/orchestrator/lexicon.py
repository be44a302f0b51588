"""Word lists of the embedded Orchestrator: predicates and their synonyms, frame cues, units,
number words, hedges, verbs, fillers, and the nouns/attributes that spelling correction protects.

Every phrase is a tuple of normalised tokens (lower case, "'s" split off, hyphens as spaces).
Design notes §3 fix the canonical predicate names; the synonyms map onto them here.
"""

from __future__ import annotations

from itertools import product

from mapg_robot.grounding.orchestrator import phrases as _phr

Phrase = tuple[str, ...]


def _p(*texts: str) -> list[Phrase]:
    return [tuple(t.split()) for t in texts]


# ---------------------------------------------------------------- predicates before an anchor
#: phrase -> canonical predicate ("between*" = between; "middle*" = between with two anchors, else in;
#: "relative:<pred>" = that predicate in the viewer's frame; "ambiguous" = a ParseError with suggestions).
PRED_PHRASES: dict[Phrase, str] = {}


def _add(pred: str, phrases: list[Phrase]) -> None:
    for ph in phrases:
        PRED_PHRASES.setdefault(ph, pred)


for _w, _pred in (("left", "left_of"), ("right", "right_of")):
    for _pre, _mid, _suf in product(("", "to the", "on the", "at the", "to", "on", "the", "over to the", "at", "in",
                                     "in the"), ("", "side", "hand side", "handside", "hand"), ("of", "from", "to")):
        if _suf != "to" or _pre or _mid:           # "right to the door" is "straight to" it
            _add(_pred, _p(f"{_pre} {_w} {_mid} {_suf}"))
    _add(_pred, _p(f"{_w}ward of", f"{_w}wards of", f"{_w} most of"))
_add("near", _p("within arm 's reach of", "within arms reach of", "within an arm 's length of", "within reach of",
                "in reach of", "up against", "against", "right up against", "close from", "near from", "next from", "nearby from", "near of", "next of", "close of", "beside of", "nearby of", "nearby to", "next by"))
_add("near", _p(*(f"{a} corner{s} {b}" for a in ("kitty", "catty", "kitti", "cater") for s in ("", "ed", "s")
                  for b in ("from", "to", "of", "across from"))))      # "kitty-corner from the desk": diagonally near
_add("in_front_of", _p("forward of", "forwards of", "fwd of"))
for _l, _w in (("n", "north_of"), ("s", "south_of"), ("e", "east_of"), ("w", "west_of")):
    _add(_w, [(_l, "of")])
_add("behind", _p("behind to", "behind from", "on the back of", "on back of", "at back of", "on the backside of", "at the backside of"))
_add("in_front_of", _p("on front of", "at front of", "in front to", "front to", "in front from", "front from", "in the front from",
                       "in front of", "in the front of", "at the front of", "to the front of", "on the front of",
                       "on the front side of", "at the front side of", "in front side of", "front of", "ahead of",
                       "the front of", "out in front of", "in front"))
_add("behind", _p("behind", "behind of", "in back of", "at the back of", "to the back of", "on the back side of",
                  "at the back side of", "the back of", "back of", "at the rear of", "to the rear of", "rear of",
                  "the rear of", "around the back of", "round the back of", "in the back of", "back side of"))
_COMPASS = {"north": "north_of", "south": "south_of", "east": "east_of", "west": "west_of"}
for _w, _pred in _COMPASS.items():
    for _pre, _mid in product(("", "to the", "on the", "at the", "the", "to", "due", "to the due", "directly due",
                               "straight due"), ("", "side")):
        _add(_pred, _p(f"{_pre} {_w} {_mid} of"))
    _add(_pred, _p(f"{_w}ern side of", f"on the {_w}ern side of", f"{_w}ward of", f"{_w}wards of", f"{_w} from",
                   f"{_w} side from", f"to the {_w} from", f"{_w}ward from"))
for _a, _b in product(("north", "south"), ("east", "west")):
    for _pre, _mid in product(("", "to the", "on the", "at the", "the", "to"), ("", "side")):
        _add(f"{_COMPASS[_a]}+{_COMPASS[_b]}", _p(f"{_pre} {_a}{_b} {_mid} of", f"{_pre} {_a} {_b} {_mid} of"))
_add("above", _p("above", "over", "up above", "higher than", "over the top of", "overhead of"))
_add("below", _p("below", "under", "underneath", "beneath", "lower than", "down below", "under neath", "underneath of"))
_add("on", _p("on", "on top of", "onto", "on to", "upon", "atop", "on the top of", "on the surface of",
              "on top"))
_add("near", _p("near", "near to", "nearby", "near by", "next to", "beside", "besides", "by", "close to",
                "close by", "alongside", "along side",
                "alongside of", "adjacent to", "in the vicinity of", "in the proximity of", "in proximity to",
                "not far from", "not too far from", "not so far from", "not very far from", "around", "round", "at", "close beside", "within reach of", "next", "outside", "outside of",
                "just outside", "right outside", "level with", "alongside of", "in line with", "inline with",
                "aligned with", "flush with", "even with",
                "close up to", "up to", "in the neighborhood of", "in the neighbourhood of"))
_add("between*", _p("between of", "in between of", "between", "in between", "midway between", "halfway between", "in the middle between",
                    "betwixt", "in the middle of between"))
_add("middle*", _p("halfway along", "halfway down", "halfway up", "midway along", "midway down", "partway along",
                   "halfway across", "in middle of", "at middle of", "in center of", "in centre of", "to middle of", "in the middle of", "in the center of", "in the centre of", "at the center of", "at the centre of",
                   "in the centre between", "in the center between", "to the center of", "to the centre of",
                   "to the middle of", "the center of", "the centre of", "the middle of", "at the middle of",
                   "center of", "centre of", "middle of"))
_add("in", _p("in", "inside", "inside of", "within", "into", "in the inside of"))
_add("closest_to", _p("most near to", "most close to", "more near to", "more close to", "the most near to",
                      "most near", "more near", "most close", "the most near", "nearest of", "closest of",
                      "closer of", "nearer of", "nearer", "a bit nearer", "a little nearer", "slightly nearer",
                      "bit closer to", "little closer to", "little bit closer to",
                      "closer to", "nearer to", "a bit closer to", "a little closer to", "closest to", "nearest to", "nearest", "closest", "as close as possible to",
                      "as near as possible to", "as close as you can to", "the closest to", "the nearest to"))
_add("farthest_from", _p("farthest from", "furthest from", "farthest away from", "furthest away from",
                         "as far as possible from", "as far away as possible from", "most distant from",
                         "the farthest from", "the furthest from", "as far as you can from",
                         "most far from", "the most far from", "most far away from", "the most far away from",
                         "more far from", "more far away from", "most far of", "more far of"))
_add("towards", _p("in direction to", "in the direction to", "to the direction of", "to direction of", "direction of",
                   "into the direction of", "towards", "toward", "in the direction of", "in direction of", "in the direction towards",
                   "in the direction toward"))
_add("away_from", _p("clear of", "well clear of", "out of the way of", "away from", "far from", "far away from", "farther from", "further from", "farther away from",
                     "further away from", "in the opposite direction of", "in the opposite direction from"))
_add("part:side", [(*_pre, _adj, "side", "of") for _pre in _p("on the", "at the", "to the", "the", "") for _adj in (
    "far", "near")])
_add("relative:behind", _p("on the other side of", "the other side of", "on other side of", "to other side of",
                           "at other side of", "other side of",
                           "beyond", "past"))
_add("part:side", [(*_pre, "opposite", "side", "of") for _pre in _p("on the", "at the", "to the", "in the", "the", "on",
                                                                    "at", "to", "in", "")])
_add("relative:in_front_of", _p("on this side of", "this side of", "on the near side of", "the near side of",
                                "short of", "in front of and facing"))
# "before the door" is what non-native speakers say for "in front of" ("vor", "devant", "delante de")
_add("in_front_of", _p("before of", "before", "just before", "face to face with", "face-to-face with"))
_add("in_front_of", _p("opposite", "opposite to", "opposite of", "across from", "directly opposite", "right opposite",
                       "across the room from", "facing the front of", "straight opposite"))

PRED_PHRASES_WORDS = {ph[0] for ph in PRED_PHRASES}
#: After a distance: "2 m from X" -> at_distance (also "2 m away from X", "2 m off X").
AT_DISTANCE_PHRASES: set[Phrase] = set(_p("distance of", "of distance of", "distance away of", "further from", "farther from", "more far from", "further away from",
                                          "farther away from", "more away from", "distance from", "distance to", "distance away from", "of distance from",
                                          "distance off", "from", "away from", "off", "off of", "out from", "far from", "away of", "of",
                                          "away off", "back from", "out of"))
#: "within 2 m of X" -> near with that distance.
WITHIN_WORDS: set[Phrase] = set(_p("within", "inside", "less than", "no more than", "under", "not more than", "maximum",
                                   "max", "at most", "at maximum", "a maximum of", "no further than", "no farther than",
                                   "not further than", "not farther than", "at the most", "max of", "maximum of"))

#: "the midpoint between A and B", "the middle of A and B": nouns naming the point between two anchors.
MIDPOINT_NOUNS = {"midpoint", "mid point", "middle", "middle point", "centre", "center", "center point",
                  "centre point", "halfway point", "half way point", "midway point", "mid way point", "halfway",
                  "midway"}
#: Intensifiers before a relational modifier: "the lamp right by the tv", "the lamp over in the kitchen".
MODIFIER_INTENSIFIERS = {"right", "just", "directly", "immediately", "exactly", "over", "somewhere", "very"}

#: Relational modifiers an anchor may carry ("the chair close to the door").
MODIFIER_PREDICATES = {"near", "in", "on", "above", "below", "left_of", "right_of", "in_front_of", "behind",
                       "closest_to", "farthest_from", "north_of", "south_of", "east_of", "west_of"}
DIRECTIONAL = {"left_of", "right_of", "in_front_of", "behind"}
COMPASS_PREDICATES = {"north_of", "south_of", "east_of", "west_of"}

# -------------------------------------------------------- directions without an "of" anchor
#: "move 1 m to the left", "2 m forward", "on the right" -> the predicate, anchored on the previous
#: anchor of the command or else on the viewer (the robot).
BARE_DIRECTIONS: dict[Phrase, str] = {}
for _w, _pred in (("left", "left_of"), ("right", "right_of")):
    for _pre, _mid in product(("", "to the", "on the", "to", "over to the", "towards the", "toward the", "at the",
                               "at", "in the"),
                              ("", "side", "hand side")):
        BARE_DIRECTIONS[tuple(f"{_pre} {_w} {_mid}".split())] = _pred
    BARE_DIRECTIONS[(f"{_w}ward",)] = _pred
    BARE_DIRECTIONS[(f"{_w}wards",)] = _pred
for _ph in _p("forward", "forwards", "ahead", "straight ahead", "straight", "in front", "to the front", "frontward", "front",
              "front side", "before"):
    BARE_DIRECTIONS[_ph] = "in_front_of"
for _ph in _p("to back", "to backward", "backward", "backwards", "back", "behind", "to the back", "to the rear",
              "rearward", "back up",
              "reverse", "backup", "back off"):
    BARE_DIRECTIONS[_ph] = "behind"
for _w, _pred in _COMPASS.items():
    for _ph in _p(f"{_w}", f"to the {_w}", f"{_w}ward", f"{_w}wards", f"{_w} side", f"due {_w}", f"to the due {_w}"):
        BARE_DIRECTIONS[_ph] = _pred

#: Possessive direction nouns: "the sofa's left (side)", "its front", "my right".
POSSESSIVE_DIRS: dict[Phrase, str] = {}
for _w, _pred in (("left", "left_of"), ("right", "right_of"), ("front", "in_front_of"), ("back", "behind"),
                  ("rear", "behind"), ("backside", "behind"), ("north", "north_of"), ("south", "south_of"),
                  ("east", "east_of"), ("west", "west_of")):
    for _own, _mid in product(("", "own"), ("", "side", "hand side", "handside")):
        POSSESSIVE_DIRS[tuple(f"{_own} {_w} {_mid}".split())] = _pred
POSSESSIVE_PREPS = {"to", "on", "at", "in", "by", "towards", "toward", "over"}
POSSESSIVE_PRONOUNS = {"its", "their"}
VIEWER_POSSESSIVES = {"my", "your", "our"}
VIEWER_WORDS: set[Phrase] = set(_p("me", "you", "yourself", "us", "the robot", "robot", "myself", "the viewer"))

# ------------------------------------------------------------------------- frames of reference
_VIEW_NOUNS = ("view", "point of view", "viewpoint", "perspective", "pov", "vantage point", "angle", "standpoint",
               "side", "position", "location", "frame", "orientation", "perspective view", "view point")
RELATIVE_CUES: set[Phrase] = set()
for _who, _noun in product(("my", "your", "our", "the robot 's", "the viewer 's", "the camera 's", "robot 's"),
                           _VIEW_NOUNS):
    RELATIVE_CUES |= set(_p(f"from {_who} {_noun}", f"in {_who} {_noun}", f"seen from {_who} {_noun}"))
RELATIVE_CUES |= set(_p(
    "from here", "as seen from here", "seen from here", "looking from here", "from where i stand", "from where i am",
    "from where i am standing", "from where you stand", "from where you are", "from where you are standing",
    "from where we stand", "from where we are", "from this side", "from this angle", "from this direction",
    "from this position", "from this spot", "from this view", "from here on", "as i see it", "as you see it",
    "as we see it", "as i look at it", "as you look at it", "as i face it", "as you face it", "as seen by me",
    "as seen by you", "as seen from my position", "as seen from your position", "when looking at it",
    "relative to me", "relative to you", "relative to my position", "relative to your position",
    "relative to my view", "relative to the viewer", "from the viewer 's side", "as viewed from here",
    "from my side", "from your side", "in relative terms", "from where i am standing",
    "as i see them", "as you see them", "looking at them"))
RELATIVE_CUES |= set(_p(*(f"the way {w} {v} it" for w in ("i", "you", "we") for v in (
    "see", "look at", "am looking at", "are looking at", "face", "am facing", "are facing", "view"))))
#: Intrinsic cues that name the anchor: "from the sofa's point of view", "from its perspective".
INTRINSIC_VIEW_NOUNS: set[Phrase] = set(_p(*_VIEW_NOUNS, "own point of view", "own perspective", "own frame",
                                           "own orientation", "own view"))
INTRINSIC_FIXED: set[Phrase] = set(_p("intrinsically", "in its own frame", "in the object 's frame",
                                      "in the object frame", "in object coordinates", "relative to its orientation",
                                      "relative to its front", "relative to its facing", "as it faces",
                                      "from its own point of view", "in its frame"))

# ------------------------------------------------------------------------------- numbers, units (quantities.py)
from mapg_robot.grounding.orchestrator.quantities import (  # noqa: E402,F401 - re-exported
    EXACT_BEFORE, FRACTION_WORDS, HEDGES_AFTER, HEDGES_BEFORE, MULTIPLIERS, NUMBER_WORDS, UNIT_SYMBOL, UNITS,
    VAGUE_QUANTITIES)

SEAT_WORDS = {"seater", "seat", "seats", "seaters", "person", "people", "door", "doors", "drawer", "drawers", "tier",
              "shelf", "burner", "piece", "legged", "leg", "legs", "step", "panel"}

# ------------------------------------------------------------------------------- verbs, queries
NAV_VERBS = {"go", "move", "navigate", "drive", "head", "walk", "travel", "proceed", "come", "get", "roll", "run",
             "stand", "stop", "park", "wait", "stay", "position", "approach", "reach", "visit", "return", "find",
             "locate", "point", "be", "remain", "hover", "station", "relocate", "reposition", "step", "pull",
             "navigate", "advance", "hold", "sit", "drive", "arrive", "end", "finish", "halt", "rest", "show",
             "lead", "guide", "take", "bring", "escort", "steer", "go", "enter", "dock", "pause", "linger", "direct"}
THEME_VERBS = {"place", "put", "set", "drop", "leave", "carry", "deliver", "bring", "take", "move", "position",
               "lay", "deposit", "store", "hang", "plant", "stash", "throw", "toss", "push", "slide", "hand"}
GERUNDS = {"going": "go", "moving": "move", "navigating": "navigate", "heading": "head", "driving": "drive",
           "walking": "walk", "placing": "place", "putting": "put", "setting": "set", "standing": "stand",
           "taking": "take", "bringing": "bring", "parking": "park", "getting": "get", "coming": "come",
           "staying": "stay", "waiting": "wait", "travelling": "travel", "traveling": "travel",
           "positioning": "position", "approaching": "approach", "dropping": "drop", "leaving": "leave",
           "carrying": "carry", "being": "be", "finding": "find", "stopping": "stop", "returning": "return",
           "goes": "go", "moves": "move", "went": "go", "moved": "move", "placed": "place"}
VERB_OBJECTS = {"me", "us", "yourself", "itself", "ourselves", "myself", "over", "on", "up", "back", "down",
                "out", "off", "along", "across", "ahead", "there", "over there"}
GOTO_PREPS = {"to", "for", "toward", "towards", "into", "onto", "up to", "over to", "on to", "until", "till"}
FILLER_NOUNS = {"spot", "point", "place", "location", "position", "area", "space", "region", "zone", "pose", "gap",
                "goal", "target", "destination", "somewhere", "spot somewhere", "location somewhere", "patch",
                "waypoint", "part"}
TARGET_NOUNS = {"object", "objects", "thing", "things", "item", "items", "furniture", "piece of furniture",
                "one", "ones", "stuff", "entity", "something", "anything", "what", "which"}
COPULAS = {"is", "are", "was", "lies", "lie", "sits", "sit", "stands", "stand", "be", "can", "could", "would",
           "will", "does", "do", "located", "situated", "positioned", "placed", "found", "standing", "sitting",
           "lying", "there", "exactly", "right", "kept", "stored", "seen", "visible"}
RELATIVE_PRONOUNS = {"that", "which", "who", "thats", "located", "situated", "placed", "standing", "sitting", "lying",
                     "positioned", "sits", "stands", "lies", "is", "are", "being", "found", "kept", "stored",
                     "seen", "visible", "hanging", "resting", "mounted", "parked", "kept",
                     "sitting", "leaning", "propped", "lying", "installed", "fixed", "attached", "hung", "hangs",
                     "usually", "normally", "always", "often", "typically", "currently", "now", "still", "lives",
                     "belongs", "stays", "waits", "parked"}

# --------------------------------------------------------------------------------------- filler
PREAMBLES: list[Phrase] = sorted(set(_p(
    "hey robot", "hi robot", "hello robot", "ok robot", "okay robot", "yo robot", "hey there", "hey", "hi", "hello",
    "ok", "okay", "yo", "robot", "excuse me", "could you", "could you please", "can you", "can you please", "can u",
    "could u", "would you", "would you please", "will you", "will you please", "please", "kindly", "pls", "plz",
    "i want you to", "i would like you to", "i need you to", "you should", "you need to", "you must", "you have to",
    "you can", "i want to", "i would like to", "i need to", "i wanna", "let us", "we need to", "we should",
    "go ahead and", "now", "first", "next", "then", "try to", "please try to", "would you mind", "do you mind",
    "be so kind as to", "be a dear and", "could you kindly", "can you kindly", "i want", "i would like", "just",
    "so", "well", "um", "uh", "er", "erm", "hmm", "alright", "all right", "right", "now then", "and",
    "could you tell me", "can you tell me", "tell me", "do you know", "please tell me", "i wonder", "i wonder if",
    "i am wondering", "quick question", "question", "we want to", "i d like you to", "i d like to", "you could",
    "robot please", "hey buddy", "buddy", "dear robot", "mate", "would it be possible to", "is it possible to",
    "i will need you to", "i ll need you to", "make sure to", "make sure you", "make sure you are", "make sure that you are",
    "make sure that you", "be sure to", "go on and", "please go ahead and",
    "can we", "could we", "shall we", "lets", "i want to know", "i would like to know", "i d like to know",
    "i need to know", "do you know", "can you see", "could you see", "turn and", "turn around and", "turn round and"))
    | set(_phr.MORE_PREAMBLES), key=len, reverse=True)
FILLERS: set[Phrase] = set(_p(
    "please", "thanks", "thank you", "thank u", "thx", "if you can", "if possible", "if you could", "for me",
    "right now", "now", "quickly", "slowly", "carefully", "asap", "real quick", "immediately", "straight away",
    "right away", "at once", "for a moment", "for a second", "soon", "kindly", "pls", "plz", "ok", "okay",
    "robot", "buddy", "mate", "again", "exactly there", "and wait", "and stop", "and stop there", "and wait there",
    "and stay there", "and park", "and park there", "will you", "would you", "could you", "can you", "alright",
    "thanks a lot", "thank you very much", "cheers", "if you don t mind", "if you do not mind", "is", "are",
    "is located", "are located", "is placed", "is standing", "is sitting", "stands", "sits", "lies", "you know",
    "i guess", "i think", "basically", "like", "for a moment", "for a minute", "for a bit", "for now", "yeah", "yep",
    "yup", "mhm", "so yeah", "tonight", "today", "this evening", "this afternoon", "this morning", "for a while",
    "for the night", "later", "later on", "for the moment"))
FILLERS_1 = {ph[0] for ph in FILLERS if len(ph) == 1}
CONJUNCTIONS: list[Phrase] = sorted(set(_p(
    "and", "and also", "but", "but also", "while", "whilst", "while being", "while staying", "while keeping",
    "while remaining", "and be", "and stay", "and remain", "and keep", "also", "as well as", "plus", "and then",
    "then", "and at the same time", "yet", "and is", "and are", "that is", "which is", "and that is",
    "and which is", "and still", "but still", "but be", "but stay", "and make sure it is", "and make sure you are",
    "and also be", "and it should be", "and should be", "and ideally", "ideally", "and preferably", "preferably",
    "so that it is", "so you are", "so that you are", "so it is", "such that it is", "keeping", "staying",
    "remaining", "being", "and being", "and staying", "and also stay", "but first", "and first", "but before that", "after that", "afterwards", "after",
    "and after", "and after that", "and afterwards")),
    key=len, reverse=True)

# ------------------------------------------------------------------------------- noun phrases
DETERMINERS = {"the", "a", "an", "this", "that", "these", "those", "some", "any", "our", "yonder", "said", "each",
               "every", "one of the", "either", "both", "tha", "da", "teh", "one of those", "one of these",
               "whichever", "whatever", "which ever"}
PRONOUNS = {"it", "them", "that one", "this one", "the same one", "the latter", "the former", "same",
            "that thing", "this thing", "there", "him", "her"}
COLOURS = {"white", "black", "grey", "gray", "beige", "brown", "red", "blue", "navy", "green", "yellow", "orange",
           "silver", "cream", "pink", "purple", "teal", "violet", "magenta", "cyan", "turquoise", "gold", "golden",
           "tan", "maroon", "olive", "lime", "lavender", "ivory", "charcoal", "khaki", "mauve", "burgundy",
           "crimson", "aqua", "indigo", "bronze", "copper", "off white", "wooden", "chrome", "mint", "peach",
           "coral", "lilac", "scarlet", "emerald", "mustard", "taupe", "rust", "salmon", "ochre", "amber"}
SHADES = {"dark", "light", "bright", "pale", "deep", "navy", "pastel", "dull", "vivid", "sky", "baby", "royal",
          "forest", "off", "neon", "hot", "matte", "glossy", "dusty", "midnight", "warm", "cool"}
ATTRIBUTES = COLOURS | {
    "next", "previous", "small", "big", "large", "tiny", "huge", "little", "tall", "short", "long", "wide", "narrow", "low", "high",
    "giant", "mini", "medium", "larger", "bigger", "smaller", "largest", "biggest", "smallest", "taller", "shorter",
    "tallest", "shortest", "massive", "compact", "slim", "thin", "thick", "heavy", "fat", "wood", "metal",
    "metallic", "glass", "plastic", "leather", "fabric", "marble", "steel", "stainless", "ceramic", "velvet",
    "wicker", "rattan", "bamboo", "stone", "concrete", "cotton", "wool", "woolen", "woollen", "iron", "aluminium",
    "aluminum", "porcelain", "round", "square", "rectangular", "oval", "circular", "triangular", "curved",
    "old", "new", "empty", "full", "open", "closed", "broken", "comfy", "comfortable", "soft", "hard",
    "striped", "patterned", "floral", "checkered", "plain", "modern", "antique", "vintage", "fancy", "cozy",
    "cosy", "shiny", "dirty", "clean", "upholstered", "padded", "cushioned", "folding", "foldable", "wooden",
    "other", "same", "first", "second",
    "third", "fourth", "fifth", "sixth", "seventh", "eighth", "ninth", "tenth", "last", "middle", "central",
    "main", "only", "spare", "extra", "portable", "digital", "framed", "mounted", "tilted", "messy", "tidy", "worn", "used", "unused", "free", "occupied",
    "nice", "pretty", "ugly", "cheap", "expensive", "favorite", "favourite", "usual", "regular", "normal",
    "bright", "dark", "light", "pale", "deep", "colorful", "colourful", "transparent", "opaque", "frosted",
    "lit", "dim", "glowing", "simple", "rolling", "reclining", "convertible", "extendable", "adjustable",
    "fluffy", "furry", "tallish", "smallish", "biggish", "darker", "lighter", "brighter", "nearer", "farther",
    "closer", "rightmost", "leftmost", "frontmost", "rearmost", "topmost", "bottom", "top", "upper", "lower",
    "inner", "outer", "distant", "grand", "double", "single", "wet", "dry", "spare", "dead", "broken",
    "upright"}
ORDINALS = {"first": 1, "second": 2, "third": 3, "fourth": 4, "fifth": 5, "sixth": 6, "seventh": 7, "eighth": 8,
            "ninth": 9, "tenth": 10, "last": -1, "1st": 1, "2nd": 2, "3rd": 3, "4th": 4, "5th": 5, "eleventh": 11,
            "twelfth": 12, "thirteenth": 13, "fourteenth": 14, "fifteenth": 15, "sixteenth": 16, "seventeenth": 17,
            "eighteenth": 18, "nineteenth": 19, "twentieth": 20, "final": -1, "penultimate": -2,
            "antepenultimate": -3}
#: A requested final heading ("facing the tv"): not part of the clause schema.
HEADING_WORDS = {"facing", "face", "looking", "pointing", "oriented", "turned", "turn"}
#: Prenominal positional words: "the left chair" -> the chair left of the viewer.
POSITIONAL_ATTRS = {"left": "left_of", "leftmost": "left_of", "right": "right_of", "rightmost": "right_of",
                    "far": "farthest_from",
                    "nearest": "closest_to", "closest": "closest_to", "farthest": "farthest_from",
                    "furthest": "farthest_from", "frontmost": "in_front_of", "rearmost": "behind"}

#: Room names: "go to the kitchen" -> in(kitchen) rather than near.
ROOM_WORDS = {"kitchen", "bathroom", "bedroom", "room", "hallway", "hall", "office", "corridor", "lounge", "study",
              "garage", "balcony", "entrance", "foyer", "pantry", "attic", "basement", "lobby", "studio", "den",
              "nursery", "playroom", "kitchenette", "restroom", "washroom", "entryway", "laundry", "porch",
              "patio", "terrace", "workroom", "storeroom", "cellar", "loft", "landing", "staircase", "stairwell",
              "library", "gym", "closet room", "apartment", "flat", "house", "home", "livingroom", "bedchamber"}

#: Nouns protected from spelling correction (objects of homes and offices, rooms, parts).
NOUNS = ROOM_WORDS | set("""
sofa couch settee loveseat armchair chair stool bench ottoman pouf table desk bed nightstand wardrobe dresser closet
cabinet cupboard shelf shelves bookshelf bookcase rack fridge refrigerator freezer oven stove cooker range microwave
sink basin counter countertop worktop island dishwasher washer dryer toilet loo wc bathtub bath tub shower mirror
tv television telly monitor screen display lamp light chandelier fan plant pot vase bin trash garbage can basket
bicycle bike door doorway window curtain curtains blind blinds rug carpet mat piano clock picture painting poster
frame speaker computer laptop printer keyboard phone telephone box crate bag backpack suitcase luggage kettle toaster
cup mug glass bottle plate bowl book books pillow cushion blanket towel radiator heater wall corner floor ceiling
stairs stair steps fireplace hearth coat hat shoe shoes umbrella vacuum broom mop bucket bottle jar tray cart trolley
robot person man woman child kid dog cat chest drawers drawer sideboard credenza console stand unit seat recliner
footstool footrest headboard crib cradle highchair hamper stroller treadmill bucket whiteboard board easel locker
safe tank aquarium cage bowl sculpture statue trophy candle fruit apple banana remote controller router modem
outlet switch socket thermostat extinguisher alarm sensor camera tripod guitar drum drums lift elevator escalator
night light sight fight bar pantry rail railing handle knob tap faucet boiler pipe vent duct cord cable wire plug
counter island hob cooktop range hood extractor blender mixer juicer coffee espresso machine maker tea pan pans
laundry clothes shirt jacket sweater dress tie belt sock socks glove gloves boots slipper slippers sandals bed
mattress sheet sheets duvet quilt comforter pillowcase vanity stall cabin cubicle partition screen divider
printer shredder scanner projector whiteboard filing file folder binder paper papers notebook pen pencil marker
trashcan dustbin wastebasket barstool bookshelves nightstands sofas chairs tables desks beds lamps plants tvs
doors windows cabinets shelves stools cups mugs boxes bins sinks ovens fridges rugs mats pictures clocks
ball toy toys game games puzzle doll teddy bear lego item thing object spot point place area side end edge top
bottom front back middle center centre part piece entrance exit gate path way hallway lamp stand cart hanger
wall walls hook hooks shelfs stove sofa-bed futon bunk cot hammock swing slide trampoline grill bbq barbecue
""".split())

ROOM_WORDS |= _phr.MORE_ROOMS
NOUNS |= _phr.MORE_ROOMS | _phr.MORE_NOUNS | {w for p in _phr.PART_NOUNS for w in p.split()}
_ACCENTED = {"cafe": "café", "creche": "crèche", "decor": "décor", "entree": "entrée", "cliche": "cliché"}
ROOM_WORDS |= {a for w, a in _ACCENTED.items() if w in ROOM_WORDS}      # "the café" is the cafe: spelt as written
NOUNS |= {a for w, a in _ACCENTED.items() if w in NOUNS}

#: Compound nouns containing "of" ("chest of drawers").
OF_COMPOUNDS = {("chest", "of", "drawers"), ("piece", "of", "furniture"), ("pair", "of", "shoes"),
                ("bottle", "of", "water"), ("cup", "of", "coffee"), ("glass", "of", "water"),
                ("chest", "of", "drawer"), ("bunch", "of", "flowers"), ("pot", "of", "flowers"),
                ("suit", "of", "armour"), ("suit", "of", "armor"), ("work", "of", "art")}
#: Words never singularised.
NO_SINGULAR = {"glass", "bus", "lens", "chassis", "series", "species", "news", "canvas", "atlas", "gas", "grass",
               "chess", "dress", "mattress", "press", "cactus", "radius", "bonus", "campus", "status", "corpus",
               "hummus", "iris", "tennis", "christmas", "ss", "dais", "analysis", "always", "glasses", "pants",
               "scissors", "trousers", "jeans", "shorts", "stairs", "drawers", "clothes", "goggles", "headphones",
               "earphones", "binoculars", "tongs", "pliers", "tweezers", "blinds", "curtains", "drapes", "this",
               "is", "his", "us", "yes", "bass", "boss", "moss", "loss", "floss", "class", "brass", "compass",
               "harness", "plus", "walrus", "octopus", "virus", "chaos", "thermos", "tvs"}
IRREGULAR_PLURALS = {"people": "person", "men": "man", "women": "woman", "children": "child", "feet": "foot",
                     "teeth": "tooth", "mice": "mouse", "shelves": "shelf", "knives": "knife", "leaves": "leaf",
                     "loaves": "loaf", "wolves": "wolf", "halves": "half", "lives": "life", "wives": "wife",
                     "bookshelves": "bookshelf", "tvs": "tv", "pcs": "pc", "wcs": "wc", "dice": "die",
                     "couches": "couch", "benches": "bench", "boxes": "box", "radios": "radio", "stereos": "stereo",
                     "pianos": "piano", "sofas": "sofa", "shoes": "shoe", "toes": "toe", "hoes": "hoe",
                     "series": "series", "cacti": "cactus", "geese": "goose", "oxen": "ox", "stairs": "stairs"}

#: Apostrophe-free and run-together spellings people type (phrases.py).
MERGED: dict[str, str] = _phr.MERGED
