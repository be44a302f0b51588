"""Grounder.warm_up loads what the first command would otherwise wait for."""

from __future__ import annotations


def test_warm_up_loads_the_parsers_english_words_so_no_command_waits_for_them():
    from mapg_robot.grounding.orchestrator import normalize
    from mapg_robot.grounding.pipeline import Grounder

    g = Grounder()
    normalize.english_words.cache_clear()
    g.warm_up()
    assert normalize.english_words.cache_info().currsize == 1
    if not normalize.english_words():
        return  # no WordNet index files on this machine: nothing to load
    before = normalize.english_words.cache_info()
    parsed = g.orchestrator.parse_detailed("go to the dining table")  # "dining" is not in the lexicon
    after = normalize.english_words.cache_info()
    assert after.hits > before.hits and after.misses == before.misses  # asked, and answered from the cache
    assert parsed.query.clauses[0].anchor.head == "dining table"


def test_warm_up_also_builds_the_spelling_and_noun_indexes():
    from mapg_robot.grounding.orchestrator import normalize
    from mapg_robot.grounding.pipeline import Grounder

    g = Grounder()
    for cached in (normalize._delete_index, normalize._noun_index):
        cached.cache_clear()
    g.warm_up()
    assert normalize._delete_index.cache_info().currsize == 1 and normalize._noun_index.cache_info().currsize == 1


def test_warm_up_also_loads_the_typo_correctors_word_lists():
    from mapg_robot.grounding.orchestrator import spelling
    from mapg_robot.grounding.pipeline import Grounder

    for cached in spelling.WORD_LISTS:
        cached.cache_clear()
    Grounder().warm_up()
    assert all(cached.cache_info().currsize == 1 for cached in spelling.WORD_LISTS)
