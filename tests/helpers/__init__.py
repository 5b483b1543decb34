"""What the tests share besides fixtures (those are in tests/conftest.py): running the command
(:mod:`helpers.cli_run`), comparing run states (:mod:`helpers.run_state`), evaluating UFL at a
point (:mod:`helpers.ufl_eval`), and the ``mpi_*.py`` scripts that tests start under
``mpirun -n 2``.  Imported as ``helpers.NAME``: pytest puts ``tests/`` on ``sys.path``."""

from pathlib import Path


def script_path(name: str) -> Path:
    """The path of the helper script ``name`` (run by a test in a process of its own)."""
    return Path(__file__).with_name(name)
