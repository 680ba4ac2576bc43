"""robosuite scenes of the tasks that build their own (the others use robosuite's ``Door`` and ``Wipe``).

Each module defines a robosuite ``ManipulationEnv`` subclass, which robosuite registers by class name when
the module is imported; the task file imports its scene and names it as ``robosuite_task``.

* :mod:`.peg_in_hole`: :class:`~.peg_in_hole.ImpedancePegInHoleScene` and the fixture's XML builder.
* :mod:`.reach`: :class:`~.reach.ImpedanceReachScene`, an empty table.
"""
