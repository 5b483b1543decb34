"""hypoflow: a granular medium with a free rigid core under complex loading, in FEniCSx.

Lavrikov (2002) with the hypoplastic law of Kolymbas, Herle and von Wolffersdorff (1995); the
physics and its conventions are in ``docs/model.md``.

Modules: :mod:`~hypoflow.algebra` (tensor operations shared by UFL and NumPy),
:mod:`~hypoflow.model` (the law, Eqs. 3–5), :mod:`~hypoflow.plane` (plane reduction and
tangent), :mod:`~hypoflow.kepler` (the ideal loading), :mod:`~hypoflow.steady` (the homogeneous
steady state, Eq. 14), :mod:`~hypoflow.cli` (the ``hypoflow`` command).
"""

__version__ = "0.1.0"
