"""Parameter sets as data: ``hypoflow/laws/materials/NAME.toml``, or a file of the same form.

A material file names its law and its source and lists the law's constants::

    law = "vw96"
    name = "karlsruhe"
    description = "Karlsruhe medium sand"
    source = "Herle & Gudehus (1999)"
    [constants]
    phi_c_deg = 30.0
    ...

Every constant of the law must be given, no other key is accepted, and each is checked against
its range (docs/model.md §10) before the law is built.  An optional ``[intergranular]`` table
gives the five constants of the intergranular strain (Niemunis & Herle 1997;
:mod:`hypoflow.laws.intergranular`), checked as strictly by :func:`load_intergranular` when an
element test asks for it; :func:`load_law` does not read it.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from hypoflow.laws.base import Law
from hypoflow.laws.intergranular import CONSTANTS as INTERGRANULAR_CONSTANTS
from hypoflow.laws.intergranular import Intergranular
from hypoflow.laws.khw95 import KHW95
from hypoflow.laws.vw96 import VW96
from hypoflow.support.errors import InputError

__all__ = [
    "DEFAULT_MATERIAL",
    "LAWS",
    "MATERIALS_DIR",
    "default_law",
    "load_intergranular",
    "load_law",
    "material_names",
]

LAWS: dict[str, type] = {"khw95": KHW95, "vw96": VW96}

#: the material each law uses when none is named
DEFAULT_MATERIAL = {"khw95": "lavrikov2002", "vw96": "karlsruhe"}

MATERIALS_DIR = Path(__file__).with_name("materials")


def material_names() -> dict[str, str]:
    """The packaged materials: name → law."""
    return {name: _read(MATERIALS_DIR / f"{name}.toml")["law"] for name in _packaged()}


def _packaged() -> list[str]:
    """The names of the packaged materials (their files, unread)."""
    return sorted(path.stem for path in MATERIALS_DIR.glob("*.toml"))


def _read(path: Path) -> dict[str, Any]:
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(
            f"material file {str(path)!r} cannot be read ({exc.__class__.__name__})", "material"
        ) from exc
    except tomllib.TOMLDecodeError as exc:
        raise InputError(
            f"material file {str(path)!r} is not valid TOML ({exc})", "material"
        ) from exc
    if data.get("law") not in LAWS:
        raise InputError(
            f"material file {str(path)!r}: law must be one of {', '.join(LAWS)} "
            f"(got {data.get('law')!r})",
            "material",
        )
    if not isinstance(data.get("constants"), dict):
        raise InputError(f"material file {str(path)!r} has no [constants] table", "material")
    for key in ("name", "description", "source"):
        if key in data and not isinstance(data[key], str):
            raise InputError(
                f"material file {str(path)!r}: {key} must be a string (got {data[key]!r})",
                "material",
            )
    unknown = sorted(set(data) - _TOP_LEVEL_KEYS)
    if unknown:  # a misspelt table would otherwise be ignored without a word
        raise InputError(
            f"material file {str(path)!r}: unknown key {unknown[0]!r} (accepted: "
            f"{', '.join(sorted(_TOP_LEVEL_KEYS))})",
            "material",
        )
    return data


#: what a material file may hold besides its constants
_TOP_LEVEL_KEYS = {"law", "name", "description", "source", "constants", "intergranular"}


#: (low, high, closed at low) of each constant, the high end open; the orderings and the
#: conditions that couple constants are checked separately (:func:`_check_constants`).
#: vW96: the calibrations of Herle & Gudehus (1999) and von Wolffersdorff (1996) lie within
#: φ_c 25–45°, h_s 1 MPa–30 GPa, n 0.18–0.5, e_i0 < 2, α 0.1–0.3, β 1–1.5; the ranges are wider
#: but keep each density and barotropy factor of docs/model.md §10 finite at the stresses hypoflow
#: takes.  KHW-1995: the sets of Kolymbas, Herle & von Wolffersdorff (1995) and Lavrikov (2002)
#: have |C_i| of 10–2000 and exponents α, β of 0.1–0.6 (Eq. 5); the stresses p_r, p_0, s_0 are
#: compressive or small reference stresses of the order of 1 MPa.
_RANGES: dict[str, dict[str, tuple[float, float, bool]]] = {
    "vw96": {
        "phi_c_deg": (10.0, 60.0, False),
        "n": (0.0, 1.0, False),
        "h_s_mpa": (1.0, 1e6, False),
        "e_d0": (0.0, 5.0, False),
        "e_c0": (0.0, 5.0, False),
        "e_i0": (0.0, 5.0, False),
        "alpha": (0.0, 1.0, False),
        "beta": (0.0, 5.0, False),
    },
    "khw95": {
        "C1": (-1e5, 0.0, False),
        **{f"C{i}": (-1e5, 1e5, False) for i in range(2, 7)},
        "pr_mpa": (-1e3, 0.0, False),
        "p0_mpa": (-1e3, 0.0, False),
        "s0_mpa": (-1e3, 1e3, False),
        "alpha": (0.0, 2.0, True),
        "beta": (0.0, 2.0, True),
        "er": (0.0, 5.0, False),
        "e0": (0.0, 5.0, False),
    },
}


def _checked_table(
    table: dict[str, Any],
    names: Sequence[str],
    ranges: dict[str, tuple[float, float, bool]],
    where: str,
    of: str = "",
) -> dict[str, float]:
    """The numbers of a table of constants: each of ``names`` required, no other key, finite, and
    within its range (low, high, closed at low) of ``ranges``; :class:`InputError` naming the first
    that is not."""
    unknown = sorted(set(table) - set(names))
    if unknown:
        raise InputError(
            f"{where}: unknown constant {unknown[0]!r}{of} (accepted: {', '.join(names)})",
            "material",
        )
    missing = [name for name in names if name not in table]
    if missing:
        raise InputError(f"{where}: constant {missing[0]!r}{of} is missing", "material")
    values = {}
    for name in names:
        value = table[name]
        if (
            isinstance(value, bool)
            or not isinstance(value, (int, float))
            or not math.isfinite(value)
        ):
            raise InputError(
                f"{where}: constant {name} must be a finite number (got {value!r})", "material"
            )
        low, high, closed = ranges.get(name, (-math.inf, math.inf, False))
        if not (low <= value if closed else low < value) or not value < high:
            raise InputError(
                f"{where}: constant {name} must be in {'[' if closed else '('}{low:g}, {high:g}) "
                f"(got {value!r})",
                "material",
            )
        values[name] = float(value)
    return values


def _check_constants(law: str, constants: dict[str, Any], where: str) -> dict[str, float]:
    required = [
        f.name for f in dataclasses.fields(LAWS[law]) if f.name not in ("material", "source")
    ]
    values = _checked_table(constants, required, _RANGES[law], where, f" of law {law}")
    if law == "vw96" and not values["e_d0"] < values["e_c0"] < values["e_i0"]:
        raise InputError(
            f"{where}: the limit void ratios must be ordered e_d0 < e_c0 < e_i0 (got "
            f"{values['e_d0']:g}, {values['e_c0']:g}, {values['e_i0']:g})",
            "material",
        )
    if law == "khw95":
        _check_khw95(values, where)
    return values


def _check_khw95(c: dict[str, float], where: str) -> None:
    """The conditions that couple the KHW-1995 constants (docs/model.md §1, Eqs. 3, 5).

    * e_r ≠ e_0: k of Eq. (5) divides by ln((1 + e_r)/(1 + e_0));
    * isotropic compression stiffens and isotropic extension unloads: at ``T = t I`` (t < 0,
      S left out) and ``D = ε I`` Eq. (3) gives ``T° = t [(3C1 + C2) ε + (C3 + C5) |ε|/√3] I``,
      of the sign of −ε for either sign of ε only if ``3 C1 + C2 < −|C3 + C5|/√3``;
    * C3…C6 not all zero: without the terms in ‖D‖ the law is linear in D and has no limit
      state, hence no steady state (docs/model.md §5)."""
    if c["er"] == c["e0"]:
        raise InputError(
            f"{where}: the reference void ratios must differ, er != e0 (Eq. 5 divides by "
            f"ln((1 + er)/(1 + e0)); got {c['er']:g} twice)",
            "material",
        )
    linear, nonlinear = 3 * c["C1"] + c["C2"], abs(c["C3"] + c["C5"]) / math.sqrt(3)
    if not linear < -nonlinear:
        raise InputError(
            f"{where}: the constants must make isotropic compression stiffen, 3 C1 + C2 < "
            f"-|C3 + C5|/sqrt(3) (Eq. 3; got {linear:g} against {-nonlinear:g})",
            "material",
        )
    if not any(c[f"C{i}"] for i in range(3, 7)):
        raise InputError(
            f"{where}: C3, C4, C5, C6 must not all be 0: without the terms in |D| (Eq. 3) the law "
            "has no limit state and no steady state",
            "material",
        )


def _material_path(law: str | None, material: str | None) -> tuple[str, Path]:
    """The material's name as given (the law's default if None) and its file."""
    if law is not None and law not in LAWS:
        raise InputError(f"law must be one of {', '.join(LAWS)} (got {law!r})", "law")
    if material is None:
        material = DEFAULT_MATERIAL[law or "khw95"]
    names = _packaged()
    if material in names:
        return material, MATERIALS_DIR / f"{material}.toml"
    if material.endswith(".toml"):
        path = Path(material)
        if path.is_dir():
            raise InputError(
                f"material file {material!r} is a directory, not a .toml file", "material"
            )
        if not path.is_file():
            raise InputError(f"material file {material!r} does not exist", "material")
        return material, path
    raise InputError(
        f"material must be one of {', '.join(names)} or a .toml file (got {material!r})", "material"
    )


def load_law(law: str | None = None, material: str | None = None) -> Law:
    """The law ``law`` with the constants of ``material``: a packaged name (:func:`material_names`)
    or the path of a ``.toml`` file.  Either may be omitted: the law is then the material's, the
    material the law's default (:data:`DEFAULT_MATERIAL`); with neither, the paper's KHW law."""
    material, path = _material_path(law, material)
    data = _read(path)
    if law is not None and data["law"] != law:
        raise InputError(f"material {material!r} is for law {data['law']}, not {law}", "material")
    values = _check_constants(data["law"], data["constants"], f"material {material!r}")
    # a user's file is named by its path: a modified copy of a packaged set must not pass for it
    name = material if material in _packaged() else str(path)
    return LAWS[data["law"]](**values, material=name, source=str(data.get("source", "")))


#: (low, high, closed at low) of the intergranular constants; m_R ≥ m_T is checked separately.
#: m_T ≥ 1: after a 90° turn the stiffness is m_T L, at least the law's own linear part; χ > 1:
#: ρ^χ = (‖h‖/R)^χ is then differentiable at h = 0, where every element test starts.  The high
#: ends leave room around the published values (Niemunis & Herle 1997 and the calibrations since:
#: R of order 1e-4, m_R and m_T of 2–8, β_r and χ of 0.1–0.5 and 1–10) and keep ρ^χ a smooth
#: function of ‖h‖/R.
_INTERGRANULAR_RANGES: dict[str, tuple[float, float, bool]] = {
    "R": (0.0, 1e-2, False),
    "m_R": (1.0, 50.0, True),
    "m_T": (1.0, 50.0, True),
    "beta_r": (0.0, 1.0, False),
    "chi": (1.0, 20.0, False),
}


def load_intergranular(material: str | None, law: Law) -> Intergranular:
    """The intergranular strain (Niemunis & Herle 1997) of ``material`` (as for :func:`load_law`;
    None: the default material of ``law``) on ``law``, from the file's ``[intergranular]`` table:
    the five constants R, m_R, m_T, beta_r, chi, each required, no other accepted, within
    0 < R < 0.01, 50 > m_R ≥ m_T ≥ 1, 0 < beta_r < 1, 1 < chi < 20."""
    material, path = _material_path(law.law, material)
    data = _read(path)
    if data["law"] != law.law:
        raise InputError(
            f"material {material!r} is for law {data['law']}, not {law.law}", "material"
        )
    table = data.get("intergranular")
    if table is None:
        raise InputError(
            f"intergranular needs a material with an '[intergranular]' table "
            f"(material {material!r} has none)",
            "intergranular",
        )
    where = f"material {material!r}, [intergranular]"
    if not isinstance(table, dict):
        raise InputError(
            f"{where} must be a table of {', '.join(INTERGRANULAR_CONSTANTS)}", "material"
        )
    values = _checked_table(table, INTERGRANULAR_CONSTANTS, _INTERGRANULAR_RANGES, where)
    if not values["m_R"] >= values["m_T"]:
        raise InputError(
            f"{where}: the stiffness multipliers must be ordered m_R >= m_T (got m_R = "
            f"{values['m_R']:g}, m_T = {values['m_T']:g}): a reversal stiffens at least as much as "
            "a 90° turn",
            "material",
        )
    return Intergranular(law, **values)


def default_law() -> Law:
    """The law of the paper: KHW-1995 with Lavrikov's constants."""
    return load_law()
