"""Benchmarks of the application: those that run more than one part (``kbs bench service``).

A library's own benchmark stays beside it and imports nothing of ``kbs``: ``reasoner/bench.py``,
``sim/bench.py``, ``controller/bench.py``. ``kbs bench NAME`` runs any of them
(``kbs/commands/bench.py``).
"""
