"""hypoflow: a granular medium with a free rigid core under complex loading, in FEniCSx.

Lavrikov (2002) with the hypoplastic law of Kolymbas, Herle and von Wolffersdorff (1995); the
physics and its conventions are in ``docs/model.md``.

The law and its homogeneous states: :mod:`~hypoflow.algebra`, :mod:`~hypoflow.laws` (Eqs. 3–5 and docs/model.md §10),
:mod:`~hypoflow.plane` (plane reduction, tangent), :mod:`~hypoflow.kepler`, :mod:`~hypoflow.steady`
(Eq. 14).  The load step: :mod:`~hypoflow.geometry`, :mod:`~hypoflow.media`,
:mod:`~hypoflow.problem`, :mod:`~hypoflow.solver`, :mod:`~hypoflow.case`.  Load steps in time:
:mod:`~hypoflow.state`, :mod:`~hypoflow.frames`, :mod:`~hypoflow.driver`, :mod:`~hypoflow.checkpoint`,
:mod:`~hypoflow.run`, :mod:`~hypoflow.series`.  The study: :mod:`~hypoflow.trajectories`,
:mod:`~hypoflow.study`, :mod:`~hypoflow.paper`, :mod:`~hypoflow.sweep`.  Output and pictures:
:mod:`~hypoflow.output`, :mod:`~hypoflow.figures`, :mod:`~hypoflow.render`.  A command users can
trust: :mod:`~hypoflow.resultdir` (what may be replaced), :mod:`~hypoflow.collective` (errors every
rank meets), :mod:`~hypoflow.interrupt` (Ctrl-C), :mod:`~hypoflow.strictjson`, :mod:`~hypoflow.cli`.
"""

__version__ = "0.1.0"
