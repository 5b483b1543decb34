"""One material point: the plane reduction of a law and its tangent, the Kepler loading (Eq. 1),
the homogeneous steady state (Eq. 14) and element tests.  Depends on :mod:`hypoflow.laws` only.
"""
