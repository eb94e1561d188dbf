"""What a plan is worth and how it is told: outcome, result.json, summary.

The executed motion (:mod:`.outcome`), the ``result.json`` document (:mod:`.document`), its
fields (:mod:`.schema`) and their JSON Schema (:mod:`.json_schema`), the printed summary
(:mod:`.summary`), and the one pipeline that solves a problem and builds its document
(:mod:`.pipeline`).

May import :mod:`planner.solve` and the layers below.
"""
