"""The plots of element tests (:mod:`hypoflow.homogeneous.element`; matplotlib without a display).

Four figures, each drawing one or more tests of the same kind side by side (a loose and a dense
start, say): q against the controlled strain, the volumetric strain, e against log p with the
limit void ratios of vW96 (Bauer 1996), and the stress path q–p with vW96's critical line.  A
cyclic test adds a fifth, :func:`plot_cyclic`: its stress–strain loops and p cycle by cycle.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from hypoflow.homogeneous.element import ElementResult
from hypoflow.laws import Law
from hypoflow.laws.algebra import NUMPY
from hypoflow.output.figures import LEGEND_FONTSIZE

__all__ = [
    "CYCLIC_FIGURE",
    "FIGURES",
    "controlled_strain",
    "controlled_stress",
    "plot_cyclic",
    "plot_element",
]

#: the files :func:`plot_element` writes
FIGURES = ("q_strain.png", "volumetric.png", "compression.png", "stress_path.png")

#: the file it adds for cyclic tests
CYCLIC_FIGURE = "cyclic.png"
#: one colour per test (matplotlib's cycle); tests past the tenth are not drawn
COLOURS = [f"C{i}" for i in range(10)]

_STRESS_LABEL = {
    "oedometer": "σ22 − σ11, kPa",
    "triaxial": "σ22 − σ11, kPa",
    "isotropic": "p, kPa",
    "isochoric-shear": "σ12, kPa",
}

_STRAIN_LABEL = {
    "oedometer": "−ε11 (axial compression)",
    "triaxial": "−ε11 (axial compression)",
    "isotropic": "−ε_v (volumetric compression)",
    "isochoric-shear": "γ = 2 ε12",
}


def kpa_ticks(axis) -> None:
    """A log axis labelled in plain values (20, 50, 100 kPa), at 1, 2 and 5 times the decades,
    not 2×10¹."""
    from matplotlib import ticker

    axis.set_major_locator(ticker.LogLocator(subs=(1.0, 2.0, 5.0)))
    axis.set_major_formatter(ticker.FuncFormatter(lambda v, _: f"{v:g}"))
    axis.set_minor_formatter(ticker.NullFormatter())


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def controlled_strain(result: ElementResult) -> np.ndarray:
    """The strain the test controls, positive: −ε11, −ε_v or γ."""
    if result.test == "isochoric-shear":
        return 2 * result.column("eps12")
    if result.test == "isotropic":
        return -result.column("eps_v")
    return -result.column("eps11")


def controlled_stress(result: ElementResult) -> np.ndarray:
    """The stress that the controlled strain drives, signed so that loading (the first leg) raises
    it: σ12 in shear, σ22 − σ11 in compression along e1, p in isotropic compression (kPa)."""
    if result.test == "isochoric-shear":
        return result.column("sig12_kpa")
    if result.test == "isotropic":
        return result.column("p_kpa")
    return result.column("sig22_kpa") - result.column("sig11_kpa")


def _label(result: ElementResult) -> str:
    label = f"e0 = {result.e0:g}, σ0 = {result.sigma0_kpa:g} kPa"
    return label + (" with intergranular strain" if result.intergranular else "")


def _finish(fig, ax, path: Path, title: str, legend: str = "best") -> None:
    ax.set_title(title, fontsize=9)
    ax.grid(True, lw=0.4, color="0.85")
    ax.legend(fontsize=LEGEND_FONTSIZE, loc=legend, framealpha=0.7)
    fig.tight_layout()
    fig.savefig(path, dpi=100)


def plot_cyclic(results: Sequence[ElementResult], law: Law, path: Path) -> Path:
    """Cyclic tests of one kind and one law side by side: the stress–strain loops
    (:func:`controlled_stress` against :func:`controlled_strain`) and p at every row against the
    number of cycles run."""
    plt = _pyplot()
    r0 = results[0]
    fig, (left, right) = plt.subplots(1, 2, figsize=(9.6, 4.0))
    for r, c in zip(results, COLOURS, strict=False):
        left.plot(controlled_strain(r), controlled_stress(r), color=c, lw=0.9, label=_label(r))
        cycles = np.linspace(0.0, r.cycles, len(r.rows))
        right.plot(cycles, r.column("p_kpa"), color=c, lw=1.2, label=_label(r))
    left.set_xlabel(_STRAIN_LABEL[r0.test])
    left.set_ylabel(_STRESS_LABEL[r0.test])
    left.ticklabel_format(axis="x", style="sci", scilimits=(0, 0))  # amplitudes are small strains
    right.set_xlabel("cycles")
    right.set_ylabel("p = −tr σ/3, kPa")
    title = f"{r0.test}, {r0.cycles} cycles of amplitude {r0.strain:g}, {law.law} ({law.material})"
    for ax in (left, right):
        ax.grid(True, lw=0.4, color="0.85")
        ax.legend(fontsize=LEGEND_FONTSIZE, loc="best", framealpha=0.7)
    fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def plot_element(
    results: Sequence[ElementResult], law: Law, directory: Path, prefix: str = ""
) -> list[Path]:
    """The four figures (:data:`FIGURES`, each name after ``prefix``) of tests of one kind and one
    law, and :data:`CYCLIC_FIGURE` if they are cyclic; their paths."""
    plt = _pyplot()
    directory = Path(directory)
    test = results[0].test
    title = f"{test}, {law.law} ({law.material})"
    paths = [directory / f"{prefix}{name}" for name in FIGURES]
    fig, ax = plt.subplots(figsize=(5.6, 4.0))
    for r, c in zip(results, COLOURS, strict=False):
        ax.plot(controlled_strain(r), r.column("q_kpa"), color=c, lw=1.4, label=_label(r))
    ax.set_xlabel(_STRAIN_LABEL[test])
    ax.set_ylabel("q = √(3/2) ‖σ*‖, kPa")
    _finish(fig, ax, paths[0], title)
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(5.6, 4.0))
    for r, c in zip(results, COLOURS, strict=False):
        ax.plot(controlled_strain(r), r.column("eps_v"), color=c, lw=1.4, label=_label(r))
    ax.axhline(0.0, color="k", lw=0.6)
    ax.set_xlabel(_STRAIN_LABEL[test])
    ax.set_ylabel("ε_v = tr ε (> 0: dilation)")
    _finish(fig, ax, paths[1], title)
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(5.6, 4.0))
    p_all = np.concatenate([r.column("p_kpa") for r in results])
    for r, c in zip(results, COLOURS, strict=False):
        ax.plot(r.column("p_kpa"), r.column("e"), color=c, lw=1.4, label=_label(r))
        ax.plot(r.column("p_kpa")[-1:], r.column("e")[-1:], "o", color=c, ms=4)
    if hasattr(law, "limit_void_ratios"):
        p = np.geomspace(0.5 * p_all.min(), 2 * p_all.max(), 200)
        e_d, e_c, e_i = law.limit_void_ratios(-3 * p * 1e-3, NUMPY)
        for values, style, name in ((e_i, ":", "e_i"), (e_c, "--", "e_c"), (e_d, "-.", "e_d")):
            ax.plot(p, values, style, color="k", lw=0.9, label=f"{name}(p) (Bauer 1996)")
    ax.set_xscale("log")
    kpa_ticks(ax.xaxis)
    ax.set_xlabel("p = −tr σ/3, kPa")
    ax.set_ylabel("void ratio e")
    # the paths run between e_d and e_i, from the left: the corner below e_d is free
    _finish(fig, ax, paths[2], title, legend="lower left")
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(5.6, 4.0))
    for r, c in zip(results, COLOURS, strict=False):
        ax.plot(r.column("p_kpa"), r.column("q_kpa"), color=c, lw=1.4, label=_label(r))
        ax.plot(r.column("p_kpa")[-1:], r.column("q_kpa")[-1:], "o", color=c, ms=4)
    if hasattr(law, "critical_stress_ratio"):
        p = np.array([0.0, 1.1 * p_all.max()])
        ax.plot(
            p,
            law.critical_stress_ratio * p,
            "--",
            color="k",
            lw=0.9,
            label=f"q = M p, M = {law.critical_stress_ratio:.3f} (φ_c = {law.phi_c_deg:g}°)",
        )
    ax.set_xlim(left=0)
    ax.set_ylim(bottom=0)
    ax.set_xlabel("p = −tr σ/3, kPa")
    ax.set_ylabel("q, kPa")
    _finish(fig, ax, paths[3], title)
    plt.close(fig)
    if results[0].cycles:
        paths.append(plot_cyclic(results, law, directory / f"{prefix}{CYCLIC_FIGURE}"))
    return paths
