"""The finite-element load step around the free core (Eqs. 8–10): geometry and mesh, the media as
UFL forms, the real-space rotation ω, the interface, Newton (PETSc SNES) and its linear solvers,
and what a solved step says (steadiness, ellipticity, alignment).  :mod:`hypoflow.fe.case` takes a
case from its parameters to its numbers.
"""
