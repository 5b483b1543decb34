"""The constitutive laws of hypoflow, one module each, with a common signature (docs/model.md §1, §10).

* :mod:`hypoflow.laws.khw95`: Kolymbas, Herle & von Wolffersdorff (1995), the law of the paper;
* :mod:`hypoflow.laws.vw96`: von Wolffersdorff (1996) with Bauer's (1996) compression law;
* :mod:`hypoflow.laws.base`: what they share (the frame of the rates, the norm of D);
* :mod:`hypoflow.laws.materials`: the parameter sets, as data, and :func:`load_law`.
"""

from hypoflow.laws.base import (Law, deviator, incremental_stress, strain_rate_norm, strain_rate_norm_squared,
                                void_ratio_rate)
from hypoflow.laws.khw95 import KHW95
from hypoflow.laws.materials import DEFAULT_MATERIAL, LAWS, default_law, load_law, material_names
from hypoflow.laws.vw96 import VW96

__all__ = ["DEFAULT_MATERIAL", "KHW95", "LAWS", "Law", "VW96", "default_law", "deviator", "incremental_stress",
           "load_law", "material_names", "strain_rate_norm", "strain_rate_norm_squared", "void_ratio_rate"]
