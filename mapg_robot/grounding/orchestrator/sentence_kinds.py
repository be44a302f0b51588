"""What kind of segment a few words are: a request starts at k (`command_at`: an imperative, "could you", "I need
you to", a where/what question) or it only tells (`statement`: a subject, a pronoun or a determiner and its noun
phrase (`subject_end`), then a finite verb (`finite_at`): "the plumber is coming", "my grandson left his bag")."""

from __future__ import annotations

from mapg_robot.grounding.orchestrator import lexicon as lx
from mapg_robot.grounding.orchestrator import phrases as phr
from mapg_robot.grounding.orchestrator.tokens import Tokens

_FINITE = {"is", "are", "was", "were", "am", "has", "have", "had", "hurts", "hurt", "feels", "feel", "looks", "seems",
           "gets", "got", "needs", "wants", "will", "would", "can", "could", "might", "must", "keeps", "starts",
           "begins", "arrives", "comes", "came", "left", "dropped", "lost", "broke", "spilled", "fell", "rings",
           "smells", "think", "thinks", "know", "need", "want", "like", "love", "hate", "feel", "arrive", "leave",
           "leaves", "finishes", "closes", "opens"}
_LEAD = {"then", "please", "just", "now", "also", "so", "and", "but", "kindly", "first", "next"}
_DISCOURSE = {"ok", "okay", "right", "alright", "so", "well", "listen", "look", "hey", "hi", "hello", "um", "uh",
              "erm", "hmm", "now", "yes", "yeah", "sure", "great", "good", "cool", "fine", "thanks", "please",
              "robot", "buddy", "mate", "sorry", "excuse", "me", "and", "then", "oh", "anyway", "alright"}
_MODALS = {"could", "can", "would", "will", "might"}
_ASKERS = {"where", "what", "which"}
_VISIT = {"check", "look", "inspect", "fetch", "grab", "clean", "tidy", "dust", "water", "watch"}
_SUBJECT_DETS = {"the", "my", "our", "his", "her", "their", "this", "a", "an", "your", "some", "mum", "dad"}
_PERSON_SUBJECTS = {"i", "we", "they", "he", "she", "it", "there", "people", "someone", "somebody", "everyone",
                    "nobody", "mom", "mum", "dad"}


_CLAUSE_WORDS = {"when", "if", "as", "while", "where", "who", "that", "which", "you", "i", "we", "whenever", "once"}


def _imperative(w: str | None) -> bool:
    v = lx.GERUNDS.get(w or "", w)
    return v in lx.NAV_VERBS or v in lx.THEME_VERBS or v in _VISIT or v in ("keep", "hang")


def command_at(t: Tokens, k: int) -> bool:
    """Whether a request starts at k (after "then", "please", "just", ...)."""
    while t.at(k) in _LEAD:
        k += 1
    w = t.at(k)
    if w is None:
        return False
    if _imperative(w) and t.at(k + 1) not in ("'s", "is", "are", "was"):
        return True
    if w in _MODALS and t.at(k + 1) == "you":                  # "could you", "can you please"
        return True
    if w == "do" and _imperative(t.at(k + 1)):                  # "please do stay away from ..."
        return True
    ph = t.match_any(k, phr.MORE_PREAMBLES)
    if ph and len(ph) >= 2 and k + len(ph) < len(t) and (phr.request_frame(t, k) or command_at(t, k + len(ph))):
        return True                                            # "I'd appreciate it if you could stand ..."
    if w in ("i", "we") and "you" in t.toks[k + 1:k + 6] and (t.at(k + 1) in phr.WANT_YOU or t.at(k + 1) in ("would", "d") and
                             t.at(k + 2) in phr.WANT_YOU) and "you" in t.toks[k + 1:k + 5]:
        return True                                            # "I need you to", "I'd like you to"
    if w in ("you", "robot") and t.at(k + 1) in ("should", "must", "need", "can", "could", "go", "have"):
        return True
    return w in _ASKERS


def _person(w: str) -> bool:
    from mapg_robot.grounding.orchestrator.wn_nouns import is_person

    return w not in lx.NOUNS and is_person(w)


def _finite(w: str) -> bool:
    if w in _FINITE or w in ("said", "says", "told", "thinks", "left", "put", "lost", "dropped", "forgot", "forgets"):
        return True
    if len(w) > 4 and w.endswith("ed"):
        return True
    return w in ("m", "re", "ve", "ll")


_NOUN_BEFORE = {"the", "a", "an", "my", "your", "his", "her", "our", "their", "this", "that", "these", "those", "of"}


def finite_at(seg: list[str], j: int) -> bool:
    """A finite verb at j: `_finite`, or an -s form of a verb ("boils", "arrives") not after a determiner."""
    from mapg_robot.grounding.orchestrator.spelling import third_person_verb

    return _finite(seg[j]) or j > 0 and seg[j - 1] not in _NOUN_BEFORE and seg[j] not in lx.NOUNS and \
        third_person_verb(seg[j]) or plural_subject_verb(seg, j)


def plural_subject_verb(seg: list[str], j: int) -> bool:
    """A verb's plain form after a plural noun that follows a determiner: "the bins go out tonight", "my
    parents arrive at six" (a statement, not an imperative)."""
    from mapg_robot.grounding.orchestrator.np_words import singular
    from mapg_robot.grounding.orchestrator.spelling import base_verb

    if j < 2 or seg[j] in lx.NOUNS or not base_verb(seg[j]) or seg[j - 2] not in _NOUN_BEFORE - {"of"}:
        return False
    n = seg[j - 1]
    return n.endswith("s") and singular(n) != n and (singular(n) in lx.NOUNS or not base_verb(singular(n)))


def subject_end(seg: list[str], k: int) -> int | None:
    """Where the subject that starts with a determiner at k ends: up to four words ("the kids", "my
    grandson"), or ten across prepositional modifiers ("the new patient in bed four", "the plant on the
    windowsill in the kitchen") when a finite verb follows them; None when a clause word comes first
    ("the right side when you are ...")."""
    st = Tokens(seg)

    def scan(cross: bool) -> int | None:
        j, pp = k + 1, False
        while j < len(seg) and j - k <= (10 if pp else 4) and (
                seg[j].isalpha() or seg[j] == "'s" and j > k + 1 and not st.match_any(j + 1, lx.POSSESSIVE_DIRS)) \
                and not finite_at(seg, j):
            ph = st.match_any(j, lx.PRED_PHRASES)
            if ph:
                if not cross or j == k + 1:
                    break
                pp, j = True, j + len(ph)       # ("to the left of": "left" is no verb there)
                continue
            if seg[j] in _CLAUSE_WORDS:
                return None
            j += 1
        return j if not cross or pp and j < len(seg) and finite_at(seg, j) else None

    return scan(True) or scan(False)


def statement(seg: list[str]) -> bool:
    """A clause that tells, not asks: a subject (pronoun, or a determiner and up to 4 words) then a finite
    verb ("the plumber is coming", "my grandson left his bag", "the nurse said ...")."""
    k = 0
    while k < len(seg) and seg[k] in _DISCOURSE and seg[k] not in ("i",):
        k += 1
    from mapg_robot.grounding.orchestrator.cues import _you_looking

    st = Tokens(seg)
    if st.match_any(k, phr.RELATIVE_EXTRA) or _you_looking(st, k) is not None:
        return False                            # ", as I'm looking at it": the viewer's frame, not an aside
    if phr.request_frame(st, k):
        return False                            # "it is possible to go ...", "it would help if you could ..."
    if k < len(seg) and seg[k] in ("that", "since", "as", "now"):
        k += 1
    if len(seg) - k < 2:
        return False
    w = seg[k]
    if w == "you" and seg[k + 1] in ("will", "ll", "would", "might", "may") and seg[k + 2:k + 3] in (
            ["get"], ["be"], ["feel"]) and not any(Tokens(seg).match_any(n, lx.PRED_PHRASES) for n in range(k + 3, len(seg))):
        return True                             # "You'll get too hot.": a warning, no request
    if w in _PERSON_SUBJECTS or w == "you" and seg[k + 1] in ("know", "see", "remember"):
        j = k + 1
    elif w.isalpha() and _finite(seg[k + 1]) and _person(w):
        j = k + 1                               # "grandpa is reading in the study"
    elif w in _SUBJECT_DETS or w.isalpha() and "'s" in seg[k + 1:k + 3] and \
            all(x.isalpha() for x in seg[k:seg.index("'s", k)]):     # "Mrs Patel's family are coming"
        e = subject_end(seg, seg.index("'s", k) if w not in _SUBJECT_DETS else k)
        if e is None:                           # "the right side when you are ...": no subject noun phrase
            return False
        j = e
        if j == k + 1:                          # "my left", "the left": no subject noun before the verb
            return False
    else:
        return False
    v = seg[j] if j < len(seg) else ""
    if v in ("keep", "keeps") and j + 1 < len(seg) and seg[j + 1].endswith("ing") and len(seg[j + 1]) > 4:
        return True                             # "I keep losing my glasses", "the dog keeps bringing mud in"
    if w in ("it", "they", "that", "this") and v in ("is", "are", "'s", "s", "re", "was") and (
            Tokens(seg).match_any(j + 1, lx.PRED_PHRASES) or "one" in seg[j + 1:j + 5]):
        return False                            # ", it's the blue one by the fridge": more about the anchor
    return (_finite(v) or j < len(seg) and finite_at(seg, j)) and (lx.GERUNDS.get(v, v) not in lx.NAV_VERBS or
                                                                   plural_subject_verb(seg, j))
