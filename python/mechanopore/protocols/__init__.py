"""Protocols: sequences of runs that answer one question (a capsule's transit through a
constriction, a capsule in simple shear, …).

A protocol builds configurations, runs each through the one driver (``mechanopore.engine``:
directly with its own observers, as ``transit``, or through ``Simulation``, as ``shear``), and
measures the outputs with ``mechanopore.analysis``. It adds no engine loop of its own.
"""
