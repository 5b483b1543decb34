"""Several rigid cores placed by a small TOML file (docs/model.md §13).

One table per core, lengths in units of b::

    [[core]]
    centre = [0.45, 0.0]   # x1/b, x2/b
    r_over_b = 0.12        # the long semi-axis
    aspect = 2.0           # R = long / short, >= 1 (default 1: a disc)
    angle_deg = 30.0       # the long axis from x1 (default 0)

The cores' placement inside the ellipse (inside it, apart from each other) is checked by
:func:`hypoflow.fe.geometry.check_placement`.
"""

from __future__ import annotations

import tomllib
from pathlib import Path

from hypoflow.fe.geometry import Core
from hypoflow.support.errors import InputError

__all__ = ["MAX_CORES", "read_cores"]

#: more cores than this is not what the file is for (a user mesh is)
MAX_CORES = 64
_KEYS = {"centre", "r_over_b", "aspect", "angle_deg"}


def read_cores(path: str | Path) -> tuple[Core, ...]:
    """The cores of the file ``path``; :class:`InputError` naming ``cores`` and what is wrong."""
    path = Path(path)
    try:
        document = tomllib.loads(path.read_text())
    except OSError as error:
        raise InputError(f"cores: cannot read '{path}' ({error.strerror})", "cores") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as error:
        raise InputError(f"cores: '{path}' is not TOML ({error})", "cores") from None
    tables = document.get("core")
    if set(document) != {"core"} or not isinstance(tables, list) or not tables:
        raise InputError(
            f"cores: '{path}' must hold one or more [[core]] tables and nothing else", "cores"
        )
    if len(tables) > MAX_CORES:
        raise InputError(
            f"cores: '{path}' places {len(tables)} cores; at most {MAX_CORES}", "cores"
        )
    return tuple(_core(path, i, table) for i, table in enumerate(tables))


def _core(path: Path, i: int, table: dict) -> Core:
    where = f"cores: '{path}', core {i + 1}"
    unknown = set(table) - _KEYS
    if unknown or "centre" not in table or "r_over_b" not in table:
        raise InputError(
            f"{where}: needs 'centre' and 'r_over_b', and takes 'aspect' and 'angle_deg' "
            f"(got {', '.join(repr(key) for key in sorted(table)) or 'nothing'})",
            "cores",
        )
    centre = table["centre"]
    numbers = [table["r_over_b"], table.get("aspect", 1.0), table.get("angle_deg", 0.0)]
    if (
        not isinstance(centre, list)
        or len(centre) != 2
        or not all(_number(x) for x in [*centre, *numbers])
    ):
        raise InputError(
            f"{where}: 'centre' must be two numbers [x1/b, x2/b] and 'r_over_b', 'aspect', "
            "'angle_deg' numbers",
            "cores",
        )
    try:
        return Core(
            float(numbers[0]),
            float(numbers[1]),
            float(numbers[2]),
            (float(centre[0]), float(centre[1])),
        )
    except InputError as error:
        # the table's keys, not the options of the single core
        key = {"core_aspect": "aspect", "core_angle_deg": "angle_deg"}.get(
            error.parameter or "", error.parameter
        )
        text = str(error).replace(error.parameter or "", f"'{key}'", 1)
        raise InputError(f"{where}: {text}", "cores") from None


def _number(x: object) -> bool:
    return isinstance(x, int | float) and not isinstance(x, bool)
