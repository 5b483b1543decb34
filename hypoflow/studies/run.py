"""A run: the load-step driver with its checkpoints, restart and result files.

Everything is written into ``OUT.partial`` and renamed to ``OUT`` when the run ends well.  The step
log and the summary are written with every checkpoint (``stopped: running``), each file atomically,
so that a run killed at any moment (SIGKILL) leaves them beside the checkpoints.

A run that stops leaves ``OUT.partial`` with its checkpoints, its step log and the summary of the
steps done (``stopped``: ``error`` or ``interrupted``, with where and how a state stopped); the
error carries that summary (``summary`` attribute) for ``--json``.  Two kinds of stop
(README "What each writes"):

* an interruption (SIGINT, SIGTERM: :mod:`hypoflow.support.interrupt`) in any phase, or a failure
  a restart can get past (e.g. writing a file): the message names the last good checkpoint and
  the command that continues the run, ``--restart OUT.partial`` with the same ``--steps``; when
  every step was done (an interruption while the final files were written) that command writes
  the files the partial lacks;
* a stop of the physics (:data:`PHYSICS_STOPS`: the state leaves the law's admissible range,
  Newton does not converge, the mesh folds): the step is a function of the checkpoint's state, so
  a restart stops at the same step again; the message says what stopped the run and offers no
  command (docs/results.md, "Through the loading cycles").
"""

from __future__ import annotations

import copy
import dataclasses
import json
import math
import os
import shlex
import shutil
import time
from dataclasses import dataclass
from pathlib import Path

from mpi4py import MPI

from hypoflow.evolution.checkpoint import CheckpointStore, find_checkpoints
from hypoflow.evolution.driver import LoadStepDriver, RunControls
from hypoflow.evolution.frames import MeshFoldedError
from hypoflow.fe.case import CaseParameters, case_keys, summarise
from hypoflow.laws import DEFAULT_MATERIAL
from hypoflow.output.case_files import render_pictures, write_json
from hypoflow.output.figures import plot_run_core_angle, run_core_angles_deg
from hypoflow.output.render import render_run_state, render_stopped_state
from hypoflow.output.series import TimeSeries, plot_step_log, write_step_log
from hypoflow.studies.tracking import RunTracking
from hypoflow.support import interrupt
from hypoflow.support.collective import on_rank0
from hypoflow.support.diskspace import RESERVE_BYTES, check_free_space
from hypoflow.support.errors import (
    ConvergenceError,
    HypoflowError,
    InadmissibleStateError,
    InputError,
    Interrupted,
)
from hypoflow.support.interrupt import StopBetweenSteps
from hypoflow.support.resultdir import ResultDirectory

__all__ = [
    "KEPT_CONTROLS",
    "PHYSICS_STOPS",
    "RunResult",
    "control_record",
    "restart_controls",
    "restart_parameters",
    "run",
]

#: the stops of the physics: the step is a function of the state it starts from, so a restart from
#: a checkpoint computes the same step and stops again; no command to continue is offered
PHYSICS_STOPS = (InadmissibleStateError, ConvergenceError, MeshFoldedError)


@dataclass
class RunResult:
    """The run's summary and step log, and its driver (the final state), whose PETSc objects
    the caller frees with ``driver.destroy()`` on every rank."""

    summary: dict
    records: list[dict]
    out: Path
    driver: LoadStepDriver


def restart_parameters(
    restart: Path, given: dict, frame: str | None, comm: MPI.Comm = MPI.COMM_WORLD
) -> tuple[CaseParameters, str]:
    """The case and frame stored in a checkpoint; ``given`` (explicit options) must agree, except
    the resource guard ``max_cells`` and the linear ``solver``, which the restart may change."""
    store = CheckpointStore.open(
        find_checkpoints(restart), comm, verify=False
    )  # run() checks the files
    case = dict(store.parameters["case"])
    if case.get("law") is None:  # written before there was a choice of law: the paper's
        case["law"] = "khw95"
    for name, value in given.items():
        if name in ("max_cells", "solver"):  # how, not what, is computed
            case[name] = value
        elif name == "material" and _material(case, case.get(name)) == _material(case, value):
            continue  # the law's default named or left out: the same material
        elif case.get(name) != value:
            raise InputError(
                f"{name} = {value!r} differs from the checkpoint's {case.get(name)!r}: a restart "
                f"continues the stored case, so leave {name} out",
                name,
            )
    if frame is not None and frame != store.parameters["frame"]:
        raise InputError(
            f"frame = {frame!r} differs from the checkpoint's {store.parameters['frame']!r}: leave "
            "frame out",
            "frame",
        )
    known = {f.name for f in dataclasses.fields(CaseParameters)}
    unknown = sorted(set(case) - known)
    if unknown:
        raise InputError(
            f"restart: {store.directory / 'manifest.json'} is damaged (parameters.case has unknown "
            f"keys: {', '.join(unknown)})",
            "restart",
        )
    try:
        p = CaseParameters(**case)
    except InputError as exc:
        if exc.parameter == "material":  # the user's file, not the checkpoint
            raise InputError(
                f"restart: the run's material cannot be read now: {exc}", "material"
            ) from None
        if (
            exc.parameter == "solver" and "solver" in given
        ):  # the user's choice for this case, not the checkpoint
            raise
        raise InputError(
            f"restart: {store.directory / 'manifest.json'} is damaged (its case: {exc})", "restart"
        ) from None
    except TypeError as exc:
        raise InputError(
            f"restart: {store.directory / 'manifest.json'} is damaged (its case: {exc})", "restart"
        ) from None
    _check_same_constants(p, store.parameters.get("law"))
    return p, store.parameters["frame"]


#: the controls of a run (:class:`RunControls`) that a restart keeps unless it gives them anew:
#: how, not what, the run computes and records
KEPT_CONTROLS = ("checkpoint_every", "series_every", "steady_tol")


def control_record(controls: RunControls) -> dict:
    """Those of ``controls`` a checkpoint keeps for a restart (:data:`KEPT_CONTROLS`)."""
    return {name: getattr(controls, name) for name in KEPT_CONTROLS}


def restart_controls(
    restart: Path, given: dict, comm: MPI.Comm = MPI.COMM_WORLD
) -> dict[str, object]:
    """The run's controls of :data:`KEPT_CONTROLS` as its checkpoints keep them, but those given
    anew in ``given`` (None: not given).  Checkpoints written before the controls were kept have
    none: the defaults, or what is given."""
    store = CheckpointStore.open(find_checkpoints(restart), comm, verify=False)
    stored = store.parameters.get("controls")
    stored = stored if isinstance(stored, dict) else {}
    controls = {name: stored[name] for name in KEPT_CONTROLS if name in stored}
    controls.update({name: value for name, value in given.items() if value is not None})
    return controls


def _material(case: dict, material: str | None) -> str:
    return material or DEFAULT_MATERIAL.get(case.get("law", "khw95"), "")


def law_record(p: CaseParameters) -> dict | None:
    """The constants the run computes with, kept with its checkpoints: a material file may change
    after the run started (:func:`restart_parameters` compares)."""
    return p.constitutive_law.constants() if p.granular else None


def _check_same_constants(p: CaseParameters, stored: dict | None) -> None:
    """A restart computes with the constants the run started with, or refuses (checkpoints
    written before the constants were kept have none to compare)."""
    if stored is None or not p.granular:
        return
    now = p.constitutive_law.constants()
    changed = [
        name
        for name in stored
        if name not in ("material", "source") and now.get(name) != stored[name]
    ]
    if changed:
        name = changed[0]
        raise InputError(
            f"material {p.material_name!r} has changed since the run started ({name}: "
            f"{stored[name]!r} then, {now.get(name)!r} now): a restart continues the stored case; "
            "restore the material file, or start a new run",
            "material",
        )


def _progress(total: int, initial: int, enabled: bool):
    from tqdm import tqdm

    return tqdm(total=total, initial=initial, unit="step", disable=not enabled, dynamic_ncols=True)


def run(
    p: CaseParameters,
    controls: RunControls,
    out: Path,
    restart: Path | None = None,
    comm: MPI.Comm = MPI.COMM_WORLD,
    progress: bool = True,
    overwrite: bool = False,
    restart_step: int | None = None,
    track_points: int | None = None,
) -> RunResult:
    """Run case ``p`` up to ``controls.steps`` steps (collective).  With ``restart`` (a run's output
    or checkpoint directory), continue from its newest checkpoint, or that of ``restart_step``;
    ``p`` and the frame must then be the stored ones (:func:`restart_parameters`), and
    ``controls`` are as given (the command takes the run's own for those it is not given anew:
    :func:`restart_controls`). ``out`` is
    checked before any work (:class:`~hypoflow.support.resultdir.ResultDirectory`; ``overwrite`` to
    replace a result).  ``track_points``: follow that many points of the major semi-axis through the
    evolving field and the frozen first step (:mod:`hypoflow.studies.tracking`)."""
    start = time.perf_counter()
    if track_points is not None:
        RunTracking.check(track_points, controls.frame)
    if track_points is not None and restart is not None:
        raise InputError(
            "track_points cannot continue a restarted run (the points' positions are not in the "
            "checkpoints): track a run from its start",
            "track_points",
        )
    out = Path(out)
    partial = out.with_name(out.name + ".partial")
    if restart_step is not None and restart is None:
        raise InputError(
            "restart_step needs restart (--restart-step needs --restart)", "restart_step"
        )
    source = find_checkpoints(restart) if restart is not None else None
    keep = source is not None and source.resolve() == (partial / "checkpoints").resolve()
    target = ResultDirectory(out, comm, command="run", overwrite=overwrite, keep_partial=keep)
    target.check()
    if source is not None:
        source_store = CheckpointStore.open(
            source, comm, step=restart_step
        )  # checked before any read
        _check_restart_steps(controls, source_store.last_step, source, comm)
    _check_first_writes(p, partial, comm, source)
    with target as partial:
        interrupt.phase("setup")
        if source is None:
            mesh, _, facets = p.build_mesh(comm)
            store = CheckpointStore.create(
                partial / "checkpoints",
                comm,
                mesh,
                facets,
                {
                    "case": dataclasses.asdict(p),
                    "frame": controls.frame,
                    "law": law_record(p),
                    "controls": control_record(controls),
                },
            )
        elif keep:
            store = source_store
        else:
            # a result that replaces the run restarted from keeps that run's earlier checkpoints
            replaces = source.resolve() == (out / "checkpoints").resolve()
            store = source_store.copy_to(
                partial / "checkpoints", source_store.last_step, earlier=replaces
            )
        # the case (solver and PETSc options as given anew) and the controls this run goes on
        # with, for the next restart (restart_parameters, restart_controls)
        store.manifest["parameters"]["case"] = dataclasses.asdict(p)
        store.manifest["parameters"]["controls"] = control_record(controls)
        mesh, facets = store.read_mesh()  # the run always computes on the checkpoint's mesh
        driver = LoadStepDriver(p, mesh, facets, controls.frame)
        records: list[dict] = []
        resume = _resume_command(partial, out, controls)
        finishing = False
        earlier = source.parent if source is not None and source.name == "checkpoints" else None
        summary_of = _RunSummary(driver, controls, records, restart, None, earlier)
        try:
            tracking = RunTracking(driver, track_points) if track_points is not None else None
            summary_of.tracking = tracking
            if source is None:
                _checkpoint(store, 0, driver, records, partial, summary_of)
            else:
                records += driver.restart_from(store, store.last_step)
            stopped = _advance(
                driver,
                controls,
                store,
                records,
                partial,
                progress and comm.rank == 0,
                resume,
                earlier,
                summary_of,
                tracking,
            )
            finishing = True  # every step done: the final files
            interrupt.phase("final")
            summary = summary_of(stopped, full=True)
            if tracking is not None:
                tracking.write(partial, summary)
            render_pictures(render_run_state, driver, partial)
            # a signal a library swallowed, on any rank
            interrupt.check("while writing the final files", comm)
            summary["wall_s"] = comm.allreduce(time.perf_counter() - start, op=MPI.MAX)
            on_rank0(comm, _write_results, p, controls, records, summary, partial)
        except (HypoflowError, KeyboardInterrupt) as exc:
            # every rank is here: the error is collective (a signal outside the steps on one rank
            # only aborts the command, cli.main)
            driver.destroy()
            if isinstance(exc, HypoflowError) and not _unreported_interruption(exc):
                raise
            # outside the steps (whose interruption _advance reports): the set-up after the first
            # checkpoint, or the final files; continued, or finished, from the last checkpoint
            raise _interrupted_outside_steps(
                store, records, partial, resume, summary_of, finishing
            ) from None
        # any other exception may be on one rank only: no collective cleanup (the command aborts)
    return RunResult(summary, records, out, driver)


#: what the start of a run writes per cell, twice over: the mesh (120 B), a checkpoint (770 B) and
#: two frames of the time series (270 B each), measured on case A's mesh at h = 0.2 (337 cells)
_BYTES_PER_CELL = 2 * (120 + 770 + 2 * 270)


def _check_first_writes(
    p: CaseParameters, partial: Path, comm: MPI.Comm, source: Path | None
) -> None:
    """Space for what a new run writes first, before it knows its own sizes (afterwards each
    checkpoint and frame checks for itself: :mod:`hypoflow.support.diskspace`)."""
    if source is not None:
        return
    check_free_space(
        comm,
        partial,
        p.geometry().estimated_cells() * _BYTES_PER_CELL + RESERVE_BYTES,
        "the mesh, the first checkpoint and the first frames",
    )


def _check_restart_steps(
    controls: RunControls, last_step: int, source: Path, comm: MPI.Comm
) -> None:
    """A restart computes up to ``controls.steps``, more than the checkpoint's step; as many as
    the checkpoint's only to finish a run that did its steps but not its final files (an
    interruption while it wrote them): that restart computes no step and writes them."""
    fewest = last_step if on_rank0(comm, _unfinished, source.parent) else last_step + 1
    if controls.steps < fewest and controls.cycles is not None:
        raise InputError(
            f"cycles = {controls.cycles:g} makes {controls.steps} steps, not more than the "
            f"{last_step} of the checkpoint in {source}: cycles count from the start of the run",
            "cycles",
        )
    if controls.steps < fewest:
        relation = ">=" if fewest == last_step else ">"
        raise InputError(
            f"steps must be {relation} {last_step}, the step of the checkpoint in {source} (got "
            f"{controls.steps})",
            "steps",
        )


def _unfinished(directory: Path) -> bool:
    """Whether the run in ``directory`` stopped before writing its final files: its summary
    says ``interrupted`` or ``running`` (killed), or there is none (rank 0)."""
    try:
        stopped = json.loads((Path(directory) / "summary.json").read_text()).get("stopped")
    except (ValueError, OSError, AttributeError):
        return True
    return stopped in ("interrupted", "running")


def _unreported_interruption(error: HypoflowError) -> bool:
    """An interruption raised outside the steps (:func:`interrupt.check`), not yet told what the
    run keeps (an interruption of the steps carries the run's ``summary``)."""
    return isinstance(error, Interrupted) and getattr(error, "summary", None) is None


def _interrupted_outside_steps(
    store: CheckpointStore,
    records: list[dict],
    partial: Path,
    resume: str,
    summary_of,
    finishing: bool,
) -> Interrupted:
    """The interruption of a run between its steps' end and its result (``finishing``: the final
    files), or between its first checkpoint and its first step: the summary written beside the
    checkpoints, and the message with the command that continues (or finishes) the run.  Before
    the first checkpoint nothing is kept (:class:`~hypoflow.support.resultdir.ResultDirectory`)."""
    if not store.manifest["checkpoints"]:
        return interrupt.interrupted("while setting up the run; nothing was kept")
    summary = summary_of("interrupted", full=finishing)  # all steps done: the last one's keys
    done = records[-1]["step"] if records else 0
    where = "while writing the final files" if finishing else f"after step {done}"
    summary.update(error=f"interrupted ({interrupt.signal_name()}) {where}", stop=None)
    on_rank0(store.comm, _write_partial_results, records, summary, partial)
    exc = interrupt.interrupted(
        f"{where}; last good checkpoint: step {store.last_step} in {store.directory}; "
        f"{'finish' if finishing else 'continue'} with: {resume}"
    )
    exc.summary = summary
    return exc


def _checkpoint(
    store: CheckpointStore,
    step: int,
    driver: LoadStepDriver,
    records: list[dict],
    partial: Path,
    summary_of: _RunSummary,
    final: bool = False,
) -> None:
    """Checkpoint ``step``, with the step log and the summary (``stopped: running``) written
    before it beside the checkpoints, so that they exist whenever a checkpoint does
    (collective).  At the ``final`` step the summary has the step's own keys, which a restart
    that finishes the run takes up (:class:`_RunSummary`)."""
    summary = summary_of("running", full=final)
    on_rank0(driver.comm, _write_progress, records, summary, partial)
    driver.checkpoint(store, step, records)


def _write_progress(records: list[dict], summary: dict, partial: Path) -> None:
    """The step log and the summary as they stand, each file replaced atomically (rank 0)."""
    _replace_atomically(partial, lambda d: write_step_log(records, d))
    _replace_atomically(partial, lambda d: write_json(d / "summary.json", summary))


def _replace_atomically(directory: Path, write) -> None:
    """``write(scratch)`` into a scratch directory, then each file it wrote moved into
    ``directory`` by ``os.replace``: a process killed at any moment leaves each file whole, the
    old one or the new (rank 0)."""
    scratch = Path(directory) / ".writing"
    shutil.rmtree(scratch, ignore_errors=True)  # a killed write's
    scratch.mkdir()
    try:
        write(scratch)
        for path in sorted(scratch.iterdir()):
            os.replace(path, Path(directory) / path.name)
    finally:
        shutil.rmtree(scratch, ignore_errors=True)


def _resume_command(partial: Path, out: Path, controls: RunControls) -> str:
    """The command that continues this run, quoted for a shell, from any directory."""
    words = [
        "hypoflow",
        "run",
        "--restart",
        str(Path(partial).resolve()),
        "--out",
        str(Path(out).resolve()),
        *(
            ["--steps", str(controls.steps)]
            if controls.cycles is None
            else ["--cycles", repr(controls.cycles)]
        ),
    ]
    if controls.checkpoint_every != RunControls.checkpoint_every:
        words += ["--checkpoint-every", str(controls.checkpoint_every)]
    if controls.steady_tol is not None:
        words += ["--steady-tol", f"{controls.steady_tol:g}"]
    if controls.series_every != RunControls.series_every or controls.cycles is not None:
        words += ["--series-every", str(controls.series_every)]
    return shlex.join(words)


def _advance(
    driver: LoadStepDriver,
    controls: RunControls,
    store: CheckpointStore,
    records: list[dict],
    partial: Path,
    progress: bool,
    resume: str,
    earlier: Path | None,
    summary_of,
    tracking: RunTracking | None = None,
) -> str:
    """Steps until ``controls.steps`` or steady; appends to ``records``; why it stopped (steps,
    cycles, steady).  On an error or Ctrl-C the message ends with ``resume``, the command that
    continues the run, and the error carries ``summary_of("error" | "interrupted")``, which is also
    written.  After a restart the series continue those in ``earlier`` (:class:`TimeSeries`)."""
    series = TimeSeries(driver, partial, earlier)
    if earlier is None or driver.step_index % controls.series_every == 0:
        # after a restart the earlier series has the checkpoint's step only if it was a frame
        # there: a frame the uninterrupted run has not would be a step with Δu = 0
        series.write(driver.step_index)
    bar = _progress(controls.steps, driver.step_index, progress)
    stopped = "steps" if controls.cycles is None else "cycles"
    if records and _steady(controls, records[-1]):
        stopped = "steady"  # a restart of a run that was steady at its last checkpoint
    try:
        with StopBetweenSteps() as stop:
            while driver.step_index < controls.steps and stopped != "steady":
                interrupt.phase(f"step-{driver.step_index + 1}")
                record = driver.step().as_dict()
                records.append(record)
                if tracking is not None:
                    tracking.after_step(record)
                n = record["step"]
                steady = _steady(controls, record)
                interrupted = stop.requested(driver.comm)
                if n % controls.series_every == 0 or n == controls.steps or steady or interrupted:
                    series.write(n)
                if (
                    n % controls.checkpoint_every == 0
                    or n == controls.steps
                    or steady
                    or interrupted
                ):
                    final = n == controls.steps or steady
                    _checkpoint(store, n, driver, records, partial, summary_of, final)
                bar.set_postfix(
                    omega=f"{record['omega']:.4e}",
                    newton=record["newton_iterations"],
                    steadiness="-"
                    if record["steadiness_max"] is None
                    else f"{record['steadiness_max']:.3g}",
                )
                bar.update(1)
                if interrupted:
                    raise interrupt.interrupted(f"after step {n}")
                if steady:
                    stopped = "steady"
                    break
    except (HypoflowError, KeyboardInterrupt) as exc:
        # every rank is here (the errors are collective): close the series, and keep the step log
        # of what was done beside the checkpoints it can restart from
        bar.close()
        series.close()
        what = (
            interrupt.interrupted(f"during step {driver.step_index + 1}")
            if isinstance(exc, KeyboardInterrupt)
            else exc
        )
        # stopped after a step on request, the problem holds that step: its own keys
        summary = summary_of(
            "interrupted" if isinstance(what, Interrupted) else "error",
            full=isinstance(exc, Interrupted),
        )
        summary.update(
            error=str(what),
            stop=_stop_of(what, driver.step_index + 1),
            resumable=not isinstance(what, PHYSICS_STOPS),
        )
        if tracking is not None:
            tracking.write(partial, summary)
        render_pictures(render_stopped_state, driver, partial, summary)
        on_rank0(driver.comm, _write_partial_results, records, summary, partial)
        raised = copy.copy(what)  # its kind, exit status and where a state stopped
        raised.args = (_stop_message(what, store, partial, resume),)
        raised.summary = summary
        raise raised from None
    except BaseException:
        # a failure on this rank alone: closing the series is collective; the command aborts
        bar.close()
        raise
    bar.close()
    series.close()
    return stopped


def _steady(controls: RunControls, record: dict) -> bool:
    """Whether the step of ``record`` was steady (``--steady-tol``)."""
    return (
        controls.steady_tol is not None
        and record["steadiness_max"] is not None
        and record["steadiness_max"] < controls.steady_tol
    )


def _stop_message(error: HypoflowError, store: CheckpointStore, partial: Path, resume: str) -> str:
    """What stopped the run, and the command that continues it if a restart can help (an
    interruption, a transient failure), or why none can (a stop of the physics)."""
    if isinstance(error, PHYSICS_STOPS):
        return (
            f"{error}; last good checkpoint: step {store.last_step} in {store.directory}; the "
            "run stopped where its physics does: a restart from a checkpoint recomputes the same "
            f"step from the same state and stops there again, so none is offered; the steps done "
            f"are in {partial}"
        )
    return (
        f"{error}; last good checkpoint: step {store.last_step} in {store.directory}; "
        f"continue with: {resume}"
    )


def _stop_of(error: BaseException, step: int) -> dict:
    """Where and how a state stopped (an inadmissible state's point, quantity and path)."""
    stop = {"step": step, "kind": type(error).__name__, "point": None, "quantity": None, "path": []}
    if isinstance(error, InadmissibleStateError):
        stop.update(
            point=list(error.point) if error.point else None,
            quantity=error.quantity,
            path=error.path,
        )
    return stop


class _RunSummary:
    """The summary of the run as it stands (collective): the steps appended to ``records``.
    ``summary(stopped, full=True)`` has the keys of ``hypoflow solve --json`` for the last step
    (computed once per step), ``full=False`` those the step log holds: after an error the problem
    holds the failed attempt, and the summary written with each checkpoint costs no more than the
    step log.  A restart that computes no step (it finishes a run whose steps were all done) takes
    the last step's keys from the run's ``summary.json`` in ``earlier``, written with its last
    checkpoint, if that is of the same step."""

    def __init__(
        self,
        driver: LoadStepDriver,
        controls: RunControls,
        records: list[dict],
        restart: Path | None,
        tracking: RunTracking | None,
        earlier: Path | None,
    ) -> None:
        self.driver, self.controls, self.records = driver, controls, records
        self.restart, self.tracking, self.earlier = restart, tracking, earlier
        self._full: tuple[int, dict] | None = None  # (step, its summary)

    def __call__(self, stopped: str, full: bool = False) -> dict:
        step = self.driver.step_index
        if not full or not self.records:
            return _summary(self, self._step_log_keys(), stopped)
        if self._full is None or self._full[0] != step:
            keys = self._solved_keys() if self.driver.last is not None else self._earlier_keys()
            self._full = (step, keys or self._step_log_keys())
        return _summary(self, dict(self._full[1]), stopped)

    def _step_log_keys(self) -> dict:
        driver, records = self.driver, self.records
        p = driver.parameters
        summary = {
            **case_keys(p, driver.problem),
            "core": p.core if driver.problem.has_core else None,
            "wall_friction_deg": p.wall_friction_deg,
        }
        if records and driver.problem.has_core:
            summary.update(
                {
                    key: records[-1][key]
                    for key in (
                        "reduction_coefficient",
                        "lag_deg_per_cycle",
                        "omega",
                        "slip_fraction",
                        "open_fraction",
                    )
                }
            )
        return summary

    def _solved_keys(self) -> dict:
        driver = self.driver
        points = driver.state.points if driver.state is not None else None
        step, _, _ = summarise(
            driver.parameters, driver.problem, driver.last, ellipticity_points=points
        )
        if driver.last_interface is not None:  # the wall as the last step left it, not recomputed
            step = dataclasses.replace(step, **driver.last_interface)
        return step.as_json()

    def _earlier_keys(self) -> dict | None:
        """The last step's keys in the earlier ``summary.json``, if of this step (every rank)."""
        path = None if self.earlier is None else self.earlier / "summary.json"
        text = None
        if self.driver.comm.rank == 0 and path is not None and path.is_file():
            text = path.read_text(errors="replace")
        text = self.driver.comm.bcast(text, root=0)
        try:
            kept = json.loads(text) if text else None
        except ValueError:
            return None
        if (
            not isinstance(kept, dict)
            or kept.get("steps") != self.driver.step_index
            or "newton_iterations" not in kept
        ):
            return None  # not the full summary of this step
        for key in ("error", "stop", "wall_s"):
            kept.pop(key, None)
        return kept


def _summary(of: _RunSummary, summary: dict, stopped: str) -> dict:
    """``summary`` (the step's keys) with the run's own."""
    driver, controls, records, tracking = of.driver, of.controls, of.records, of.tracking
    p = driver.parameters
    last = records[-1] if records else {}
    # the steadiness of the last step is that of its increment about the state *before* it was
    # promoted (the step log's value); recomputed now it would mix the new state and the old Δu
    summary["steadiness_max"], summary["steadiness_median"] = (
        last.get("steadiness_max"),
        last.get("steadiness_median"),
    )
    steps_per_cycle = driver.problem.cycle_steps
    drifts = [r["sigma33_drift"] for r in records if r.get("sigma33_drift") is not None]
    summary.update(
        steps=driver.step_index,
        frame=controls.frame,
        stopped=stopped,
        steady_tol=controls.steady_tol,
        cycles=controls.cycles,
        steps_per_cycle=steps_per_cycle,
        travel_over_b=driver.step_index * p.d / driver.problem.geometry.b,
        cycles_completed=math.floor(driver.step_index / steps_per_cycle + 1e-9),
        sigma33_drift=max(drifts) if drifts else None,
        core_angle_relative_deg=_relative_core_angles(records, steps_per_cycle)
        if driver.problem.has_core
        else None,
        track_points=len(tracking.start) if tracking is not None else None,
        steadiness_history=[r["steadiness_max"] for r in records],
        reduction_coefficient_history=(
            [r["reduction_coefficient"] for r in records] if driver.problem.has_core else None
        ),
        void_ratio_min=last.get("void_ratio_min"),
        void_ratio_max=last.get("void_ratio_max"),
        **{
            key: last.get(key)
            for key in ("critical_ratio_min", "critical_ratio_mean", "critical_ratio_max")
        },
        trace_abs_min_kpa=last.get("trace_abs_min_kpa"),
        restarted_from=str(of.restart) if of.restart else None,
    )
    return summary


def _relative_core_angles(records: list[dict], steps_per_cycle: float) -> dict | None:
    """The core's angle relative to the boundary's after the last step, degrees (> 0: it leads),
    turned by each step's own ω (evolving) and by the first step's ω frozen (the paper's
    picture)."""
    if not records:
        return None
    if records[0]["step"] != 1:  # a step log that does not start at step 1
        return {"evolving": None, "frozen_first_step": None}
    _, evolving, frozen = run_core_angles_deg(records, steps_per_cycle)
    return {"evolving": float(evolving[-1]), "frozen_first_step": float(frozen[-1])}


def _write_partial_results(records: list[dict], summary: dict, partial: Path) -> None:
    """What a run that stopped leaves beside its checkpoints: the step log, its figures and the
    summary (rank 0)."""
    _replace_atomically(partial, lambda d: write_step_log(records, d, summary.get("stop")))
    _plot_run(records, summary, partial)
    _replace_atomically(partial, lambda d: write_json(d / "summary.json", summary))


def _plot_run(records: list[dict], summary: dict, partial: Path) -> None:
    """steadiness.png and core_angle.png of the step log (rank 0)."""
    if not records:
        return
    medium, separator = summary["medium"], ", "
    if summary.get("l_over_b"):
        medium += f", l/b = {summary['l_over_b']:g}"
    if summary.get("d50_over_b") is not None:
        # the polar medium's options make one line too long for the figure: a line of their own
        medium = (
            f"{medium} ({summary['law']}), d50/b = {summary['d50_over_b']:g}, "
            f"{summary['coupling']} coupling, {summary['wall_rotation']} walls"
        )
        separator = "\n"
    title = f"{medium}{separator}{_domain_label(summary)}, {summary['frame']} frame"
    plot_step_log(
        records, partial / "steadiness.png", title, has_core=summary["r_over_b"] is not None
    )
    if summary["r_over_b"] is not None:
        plot_run_core_angle(
            records,
            summary["steps_per_cycle"],
            partial / "core_angle.png",
            title,
            start_angles_deg=_start_angles_deg(records, summary),
        )


def _domain_label(summary: dict) -> str:
    """The domain and its cores as the figures' titles say it."""
    if summary.get("mesh"):
        return f"mesh {Path(summary['mesh']).name}"
    if summary.get("cores"):
        return f"a/b = {summary['a_over_b']:g}, cores of {Path(summary['cores']).name}"
    text = f"a/b = {summary['a_over_b']:g}, r/b = {summary['r_over_b']}"
    if summary.get("core_shape") == "ellipse":
        text += f", elliptic core R = {summary['core_aspect']:g} at {summary['core_angle_deg']:g}°"
    return text


def _start_angles_deg(records: list[dict], summary: dict) -> list[float]:
    """The cores' angles at the start: the file's, a user's cores' 0, the single core's."""
    if summary.get("cores"):
        from hypoflow.fe.placement import read_cores

        try:
            return [core.angle_deg for core in read_cores(summary["cores"])]
        except HypoflowError:  # the file is gone (a late restart): the figure shows core 1
            return []
    placed = records[0].get("cores") if records else None
    if summary.get("mesh") and placed:
        return [0.0] * len(placed)
    return [summary.get("core_angle_deg") or 0.0]


def _write_results(
    p: CaseParameters, controls: RunControls, records: list[dict], summary: dict, partial: Path
) -> None:
    """The step log, its figures and the summary (rank 0)."""
    _replace_atomically(partial, lambda d: write_step_log(records, d))
    _plot_run(records, summary, partial)
    _replace_atomically(partial, lambda d: write_json(d / "summary.json", summary))
