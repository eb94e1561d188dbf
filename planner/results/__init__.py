"""What a plan is worth and how it is told: outcome, result.json, summary.

What a plan is worth and how it is told: the executed motion (outcome), the ``result.json``
document and its schema, the printed summary, and the one pipeline that solves a problem and
builds its document (:mod:`.pipeline`).

May import :mod:`planner.solve` and the layers below.
"""
