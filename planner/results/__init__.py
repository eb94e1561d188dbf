"""What a plan is worth and how it is told: outcome, result.json, summary.

What a plan is worth and how it is told: the executed motion (outcome), the ``result.json``
document and its schema, and the printed summary.

May import :mod:`planner.solve` and the layers below.
"""
