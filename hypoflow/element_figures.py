"""The plots of element tests (:mod:`hypoflow.element`; matplotlib without a display).

Four figures, each drawing one or more tests of the same kind side by side (a loose and a dense
start, say): q against the controlled strain, the volumetric strain, e against log p with the
limit void ratios of vW96 (Bauer 1996), and the stress path q–p with vW96's critical line.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from hypoflow.algebra import NUMPY
from hypoflow.element import ElementResult
from hypoflow.laws import Law

__all__ = ["FIGURES", "controlled_strain", "plot_element"]

#: the files :func:`plot_element` writes
FIGURES = ("q_strain.png", "volumetric.png", "compression.png", "stress_path.png")

_STRAIN_LABEL = {"oedometer": "−ε11 (axial compression)", "triaxial": "−ε11 (axial compression)",
                 "isotropic": "−ε_v (volumetric compression)", "isochoric-shear": "γ = 2 ε12"}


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


def _label(result: ElementResult) -> str:
    return f"e0 = {result.e0:g}, σ0 = {result.sigma0_kpa:g} kPa"


def _finish(fig, ax, path: Path, title: str, legend: str = "best") -> None:
    ax.set_title(title, fontsize=9)
    ax.grid(True, lw=0.4, color="0.85")
    ax.legend(fontsize=7, loc=legend, framealpha=0.7)
    fig.tight_layout()
    fig.savefig(path, dpi=100)


def plot_element(results: Sequence[ElementResult], law: Law, directory: Path, prefix: str = "") -> list[Path]:
    """The four figures (:data:`FIGURES`, each name after ``prefix``) of tests of one kind and one
    law; their paths."""
    plt = _pyplot()
    directory = Path(directory)
    test = results[0].test
    title = f"{test}, {law.law} ({law.material})"
    paths = [directory / f"{prefix}{name}" for name in FIGURES]
    colours = [f"C{i}" for i in range(10)]

    fig, ax = plt.subplots(figsize=(5.6, 4.0))
    for r, c in zip(results, colours):
        ax.plot(controlled_strain(r), r.column("q_kpa"), color=c, lw=1.4, label=_label(r))
    ax.set_xlabel(_STRAIN_LABEL[test])
    ax.set_ylabel("q = √(3/2) ‖σ*‖, kPa")
    _finish(fig, ax, paths[0], title)
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(5.6, 4.0))
    for r, c in zip(results, colours):
        ax.plot(controlled_strain(r), r.column("eps_v"), color=c, lw=1.4, label=_label(r))
    ax.axhline(0.0, color="k", lw=0.6)
    ax.set_xlabel(_STRAIN_LABEL[test])
    ax.set_ylabel("ε_v = tr ε (> 0: dilation)")
    _finish(fig, ax, paths[1], title)
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(5.6, 4.0))
    p_all = np.concatenate([r.column("p_kpa") for r in results])
    for r, c in zip(results, colours):
        ax.plot(r.column("p_kpa"), r.column("e"), color=c, lw=1.4, label=_label(r))
        ax.plot(r.column("p_kpa")[-1:], r.column("e")[-1:], "o", color=c, ms=4)
    if hasattr(law, "limit_void_ratios"):
        p = np.geomspace(0.5 * p_all.min(), 2 * p_all.max(), 200)
        e_d, e_c, e_i = law.limit_void_ratios(-3 * p * 1e-3, NUMPY)
        for values, style, name in ((e_i, ":", "e_i"), (e_c, "--", "e_c"), (e_d, "-.", "e_d")):
            ax.plot(p, values, style, color="k", lw=0.9, label=f"{name}(p) (Bauer 1996)")
    ax.set_xscale("log")
    ax.set_xlabel("p = −tr σ/3, kPa")
    ax.set_ylabel("void ratio e")
    # the paths run between e_d and e_i, from the left: the corner below e_d is free
    _finish(fig, ax, paths[2], title, legend="lower left")
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(5.6, 4.0))
    for r, c in zip(results, colours):
        ax.plot(r.column("p_kpa"), r.column("q_kpa"), color=c, lw=1.4, label=_label(r))
        ax.plot(r.column("p_kpa")[-1:], r.column("q_kpa")[-1:], "o", color=c, ms=4)
    if hasattr(law, "critical_stress_ratio"):
        p = np.array([0.0, 1.1 * p_all.max()])
        ax.plot(p, law.critical_stress_ratio * p, "--", color="k", lw=0.9,
                label=f"q = M p, M = {law.critical_stress_ratio:.3f} (φ_c = {law.phi_c_deg:g}°)")
    ax.set_xlim(left=0)
    ax.set_ylim(bottom=0)
    ax.set_xlabel("p = −tr σ/3, kPa")
    ax.set_ylabel("q, kPa")
    _finish(fig, ax, paths[3], title)
    plt.close(fig)
    return paths
