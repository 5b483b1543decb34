"""hypoflow: a granular medium with a free rigid core under complex loading, in FEniCSx.

Lavrikov (2002) with the hypoplastic law of Kolymbas, Herle and von Wolffersdorff (1995); the
physics and its conventions are in ``docs/model.md``.  The layers, each a subpackage, each
importing only those listed before it:

* :mod:`hypoflow.support`: errors, collective error handling, Ctrl-C, strict JSON, result
  directories, the checkout and version the package comes from;
* :mod:`hypoflow.laws`: the constitutive laws (Eqs. 3–5, docs/model.md §10) over an algebra shared
  by UFL and NumPy, their parameter sets, complex-step derivatives;
* :mod:`hypoflow.homogeneous`: one material point (plane reduction, tangent, the Kepler loading,
  the steady state of Eq. 14, element tests);
* :mod:`hypoflow.fe`: the finite-element load step around the free core (Eqs. 8–10) and what a
  solved step says;
* :mod:`hypoflow.evolution`: load steps in time (Eq. 13), checkpoints, material points;
* :mod:`hypoflow.output`: result files, renders and figures;
* :mod:`hypoflow.studies`: runs, the paper's study, sweeps;
* :mod:`hypoflow.cli`: the ``hypoflow`` command.
"""

from hypoflow.support.source import version as _version

#: pyproject.toml's, through the installed metadata or the checkout (:mod:`hypoflow.support.source`)
__version__ = _version()
