"""YAML for configs and calibration: duplicate keys and runaway nesting are errors, not silent guesses.

PyYAML's safe loader keeps the last of two equal keys (`domain_id: 3` then `domain_id: 4` is 4,
with no word) and recurses once per nesting level (5,000 nested lists end in RecursionError).
`load(text)` refuses both in one sentence (ValueError) before anything is built; the depth is
counted on the token stream, which PyYAML scans without recursion.
"""

from __future__ import annotations

from typing import Any

import yaml

MAX_DEPTH = 64  # a config is a few levels deep; 64 leaves room for any real file

_OPEN = (yaml.BlockMappingStartToken, yaml.BlockSequenceStartToken, yaml.FlowMappingStartToken,
         yaml.FlowSequenceStartToken)
_CLOSE = (yaml.BlockEndToken, yaml.FlowMappingEndToken, yaml.FlowSequenceEndToken)


class _UniqueKeyLoader(yaml.SafeLoader):
    """The safe loader, refusing a mapping that names one key twice."""

    def construct_mapping(self, node: yaml.MappingNode, deep: bool = False) -> dict[Any, Any]:
        seen: dict[Any, int] = {}
        for key_node, _ in node.value:
            if key_node.tag == "tag:yaml.org,2002:merge":  # '<<: *base' is YAML's own way to extend a mapping
                continue
            key = self.construct_object(key_node, deep=deep)
            try:
                first = seen.get(key)
            except TypeError:  # an unhashable key: the base class says so
                break
            if first is not None:
                raise ValueError(f"the key '{key}' appears twice (lines {first + 1} and "
                                 f"{key_node.start_mark.line + 1}); keep one")
            seen[key] = key_node.start_mark.line
        return super().construct_mapping(node, deep=deep)


_UniqueKeyLoader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _UniqueKeyLoader.construct_mapping)


def check_depth(text: str, max_depth: int = MAX_DEPTH) -> None:
    """ValueError when the YAML nests deeper than `max_depth` (yaml.YAMLError when it does not scan)."""
    depth = 0
    for tok in yaml.scan(text, Loader=yaml.SafeLoader):
        if isinstance(tok, _OPEN):
            depth += 1
            if depth > max_depth:
                line = tok.start_mark.line + 1
                raise ValueError(f"it nests deeper than {max_depth} levels (at line {line})")
        elif isinstance(tok, _CLOSE):
            depth -= 1


def load(text: str) -> Any:
    """The YAML document in `text`; ValueError (duplicate key, too deep) or yaml.YAMLError (syntax)."""
    check_depth(text)
    return yaml.load(text, Loader=_UniqueKeyLoader)  # noqa: S506 - a SafeLoader subclass
