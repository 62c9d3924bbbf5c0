"""Griffe extension for the API reference (mkdocs.yml): Sphinx roles in redkin's docstrings as code.

redkin's docstrings name other objects the Sphinx way, ``:func:`forward_kinematics```,
``:class:`~redkin.model.Manipulator```. Markdown would show the role itself; this extension rewrites
each role to inline code, ``forward_kinematics`` and ``Manipulator`` (``~`` keeps the last name only,
as in Sphinx), before mkdocstrings renders the docstring; and a unit in brackets right after a bracket
(``t[k] [s]``) is kept from reading as a Markdown reference link. The source files are left as they are.
"""

from __future__ import annotations

import re

import griffe

ROLE = re.compile(r":(?:py:)?(?:func|meth|class|data|attr|mod|obj|exc|const|term|ref):`([~!]?)([^`]+)`")
#: ``t[k] [s]``, ``[lo, hi] [m]``: a unit in brackets after a bracket reads as a Markdown reference link
#: (and an unresolved cross-reference); the second bracket is escaped, outside code spans.
UNIT_AFTER_BRACKET = re.compile(r"\]( ?)\[")
CODE_SPAN = re.compile(r"(`+)(?:.+?)\1", re.S)


def sphinx_roles_to_code(text: str) -> str:
    """``:role:`~a.b.c``` -> ```c```, ``:role:`a.b.c``` -> ```a.b.c``` (any Python-domain role)."""

    def code(m: re.Match) -> str:
        target = m.group(2).strip()
        if m.group(1) == "~":
            target = target.split(".")[-1]
        return f"`{target}`"

    return ROLE.sub(code, text)


def escape_unit_brackets(text: str) -> str:
    """``t[k] [s]`` -> ``t[k] \\[s]`` outside code spans, so Markdown shows it as written."""
    out, last = [], 0
    for m in CODE_SPAN.finditer(text):
        out.append(UNIT_AFTER_BRACKET.sub(r"]\1\\[", text[last:m.start()]))
        out.append(m.group(0))
        last = m.end()
    out.append(UNIT_AFTER_BRACKET.sub(r"]\1\\[", text[last:]))
    return "".join(out)


class SphinxRoles(griffe.Extension):
    """Rewrites the Sphinx roles of every docstring griffe loads (modules, classes, functions, attributes)."""

    def on_instance(self, *, obj, **kwargs) -> None:
        if obj.docstring is not None:
            obj.docstring.value = escape_unit_brackets(sphinx_roles_to_code(obj.docstring.value))
