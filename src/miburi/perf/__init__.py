"""`miburi bench`: what this machine can do and what miburi achieves on it, in one run.

The bench measures; it never asserts a time. Each part is a *section* (see
:mod:`miburi.perf.sections`): a module defining ``SECTION``, run in registry order, whose JSON
result lands under its key and whose Markdown table carries the settings it ran with. Sections
whose code is not installed (recognition, live) are simply absent — never placeholders.
"""
