"""The constitutive laws of hypoflow, one module each, with a common signature (docs/model.md §1,
§10).

* :mod:`hypoflow.laws.khw95`: Kolymbas, Herle & von Wolffersdorff (1995), the law of the paper;
* :mod:`hypoflow.laws.vw96`: von Wolffersdorff (1996) with Bauer's (1996) compression law;
* :mod:`hypoflow.laws.base`: what they share (the frame of the rates, the norm of D);
* :mod:`hypoflow.laws.intergranular`: the intergranular strain of Niemunis & Herle (1997) on either
  law, for element tests;
* :mod:`hypoflow.laws.materials`: the parameter sets, as data, :func:`load_law` and
  :func:`load_intergranular`.
"""

from hypoflow.laws.base import (
    Law,
    deviator,
    incremental_stress,
    strain_rate_norm,
    strain_rate_norm_squared,
    void_ratio_rate,
)
from hypoflow.laws.intergranular import Intergranular
from hypoflow.laws.khw95 import KHW95
from hypoflow.laws.materials import (
    DEFAULT_MATERIAL,
    LAWS,
    default_law,
    load_intergranular,
    load_law,
    material_names,
)
from hypoflow.laws.vw96 import VW96

__all__ = [
    "DEFAULT_MATERIAL",
    "KHW95",
    "LAWS",
    "Intergranular",
    "Law",
    "VW96",
    "default_law",
    "deviator",
    "incremental_stress",
    "load_intergranular",
    "load_law",
    "material_names",
    "strain_rate_norm",
    "strain_rate_norm_squared",
    "void_ratio_rate",
]
