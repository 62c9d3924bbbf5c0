"""Griffe extension for the API reference (mkdocs.yml): Sphinx roles in redkin's docstrings as code.

redkin's docstrings name other objects the Sphinx way, ``:func:`forward_kinematics```,
``:class:`~redkin.model.Manipulator```. Markdown would show the role itself; this extension rewrites
each role to inline code, ``forward_kinematics`` and ``Manipulator`` (``~`` keeps the last name only,
as in Sphinx), before mkdocstrings renders the docstring. The source files are left as they are.
"""

from __future__ import annotations

import re

import griffe

ROLE = re.compile(r":(?:py:)?(?:func|meth|class|data|attr|mod|obj|exc|const|term|ref):`([~!]?)([^`]+)`")


def sphinx_roles_to_code(text: str) -> str:
    """``:role:`~a.b.c``` -> ```c```, ``:role:`a.b.c``` -> ```a.b.c``` (any Python-domain role)."""

    def code(m: re.Match) -> str:
        target = m.group(2).strip()
        if m.group(1) == "~":
            target = target.split(".")[-1]
        return f"`{target}`"

    return ROLE.sub(code, text)


class SphinxRoles(griffe.Extension):
    """Rewrites the Sphinx roles of every docstring griffe loads (modules, classes, functions, attributes)."""

    def on_instance(self, *, obj, **kwargs) -> None:
        if obj.docstring is not None:
            obj.docstring.value = sphinx_roles_to_code(obj.docstring.value)
