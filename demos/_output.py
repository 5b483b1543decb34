"""Where the demos write their pictures: the folder ``HYPOFLOW_DEMO_OUTPUT`` names, or else
``demos/output/`` (which git ignores), made when the first picture is written."""

import os
from pathlib import Path


def output_path(name: str) -> Path:
    """The path of the picture ``name`` in the demos' output folder (made if missing)."""
    folder = Path(os.environ.get("HYPOFLOW_DEMO_OUTPUT") or Path(__file__).with_name("output"))
    folder.mkdir(parents=True, exist_ok=True)
    return folder / name
