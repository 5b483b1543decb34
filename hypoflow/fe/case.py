"""One case of the study (docs/model.md §6), from its parameters to its numbers: geometry → mesh →
initial state → medium → load step → diagnostics.  What ``hypoflow solve`` runs."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, fields, replace
from functools import cached_property, lru_cache
from typing import Any, Literal, get_args

import dolfinx
import numpy as np
from mpi4py import MPI

from hypoflow.fe.alignment import AlignmentMap, alignment_map, alignment_means
from hypoflow.fe.diagnostics import EllipticityMap, ellipticity_map, steadiness
from hypoflow.fe.geometry import (
    CORE_SHAPES,
    MAX_CORE_ASPECT,
    Core,
    EllipseWithCore,
    build_mesh,
    check_placement,
    core_tag,
    narrowest_gap,
)
from hypoflow.fe.interface import CoreInterface, CoreWall, check_interface
from hypoflow.fe.linear_solver import DEFAULT_LINEAR_SOLVER, LINEAR_SOLVERS, check_linear_solver
from hypoflow.fe.media import COUPLINGS, Coupling, Hypoplastic, Polar, Viscous
from hypoflow.fe.placement import read_cores
from hypoflow.fe.problem import (
    CORE_MOTIONS,
    WALL_ROTATIONS,
    CoreProblem,
    Loading,
    StepResult,
    WallRotation,
    cores_translate,
)
from hypoflow.fe.solver import DEFAULT_NEWTON_SCHEME, check_newton_scheme
from hypoflow.fe.user_mesh import UserDomain, UserMesh
from hypoflow.homogeneous.plane import HomogeneousState
from hypoflow.homogeneous.steady import (
    SteadyState,
    check_sigma33_kpa,
    check_steady_a_over_b,
    paper_initial_state,
    solve_steady_state,
)
from hypoflow.laws import DEFAULT_MATERIAL, LAWS, Law, load_law
from hypoflow.support.errors import InputError, check_choice, check_range

__all__ = [
    "STUDY_CASES",
    "DEFAULT_H",
    "DEFAULT_D50_OVER_B",
    "DEFAULT_L_OVER_B",
    "GRANULAR",
    "CaseParameters",
    "SolvedCase",
    "StepSummary",
    "case_keys",
    "initial_state",
    "make_problem",
    "solve_case",
    "summarise",
]

#: The cases of the study (docs/model.md §6): name → (a/b, r/b), b = 1.
STUDY_CASES: dict[str, tuple[float, float]] = {"A": (1.1, 0.21), "B": (1.3, 0.21), "C": (1.1, 0.4)}

#: the largest mesh a case builds unless told otherwise (cells; about 7 unknowns a cell)
DEFAULT_MAX_CELLS = 1_000_000

#: the smallest d and δ/d: the law is rate independent, so k does not depend on d (measured: the
#: same k to 16 digits for d from 1e-2 down to 1e-150 with δ/d = 1e-6, and for δ/d from 1e-9
#: down to 1e-150, 2e-12 from δ/d = 1e-6's); Newton fails at once where δ = (δ/d) d falls
#: below about 1e-160, as δ² in √(tr D² + δ²) leaves the doubles (d = 1e-200, or δ/d = 1e-200).
#: 1e-60 each keeps δ² ≥ 1e-240, measured for both laws and the liquid at d = δ/d = 1e-60
MIN_D = 1e-60
MIN_DELTA_OVER_D = 1e-60

Initial = Literal["steady", "paper", "isotropic"]
MediumName = Literal["hypoplastic", "viscous", "polar"]
#: the media made of sand, whose law is one of :mod:`hypoflow.laws`
GRANULAR: tuple[str, ...] = ("hypoplastic", "polar")

#: the mean grain diameter d50/b of the polar medium when none is given (docs/model.md §12)
DEFAULT_D50_OVER_B = 0.005
#: the polar medium's length for meshing, in d50: a wall shear zone is of the order of ten grains
#: (docs/model.md §12), resolved by elements of 5 d50 (RESOLVING_H_OVER_L of it)
POLAR_LENGTH_OVER_D50 = 10.0


#: the band of a graded mesh (docs/model.md §3 "Meshes"), when only its size or only its width is
#: given: the width in internal lengths ℓ, and at most this many b
DEFAULT_BAND_WIDTH_OVER_L = 20.0
MAX_DEFAULT_BAND_WIDTH = 0.4

#: the bulk element size when none is given
DEFAULT_H = 0.1
#: the aspect of ``--core-shape ellipse`` without ``--core-aspect``
DEFAULT_CORE_ASPECT = 2.0

#: the element size that resolves the regularised medium, in internal lengths ℓ, where it is
#: sheared (at the core and in the band; docs/model.md §3 "Meshes", results.md "Graded meshes")
RESOLVING_H_OVER_L = 0.5


#: the internal length ℓ/b of the hypoplastic medium when none is given: the regularised medium,
#: whose k does not depend on the mesh (the local law, ℓ = 0, is not strongly elliptic at the
#: steady state; docs/model.md §7)
DEFAULT_L_OVER_B = 0.05


def _option(
    default: Any,
    help: str,
    default_text: str | None = None,
    choices: tuple[str, ...] | None = None,
    option: str | None = None,
) -> Any:
    """A field that is also an option of ``hypoflow solve``, ``run`` and ``sweep``: its help in
    the parameters' own names (the command shows them as its options), what a default of None
    means, the values it takes, and the option's spelling when it is not the name's."""
    metadata = {"help": help, "default_text": default_text, "choices": choices, "option": option}
    return field(default=default, metadata={k: v for k, v in metadata.items() if v is not None})


@dataclass(frozen=True)
class CaseParameters:
    """The parameters of one case; the single source of their defaults, for Python and for the
    command line alike.  The fields with a help text are the options of ``hypoflow solve``,
    ``run`` and ``sweep`` (``law`` and ``material`` are shared with the other commands, which
    describe them); ``newton_scheme`` and ``petsc_options`` are set from Python or by
    ``-hypoflow_*``.  A field left at None is resolved in ``__post_init__``: ``l_over_b`` to
    :data:`DEFAULT_L_OVER_B` for the hypoplastic medium (0 for the others), ``d50_over_b`` to
    :data:`DEFAULT_D50_OVER_B` for the polar one, ``law`` to the material's (khw95 without
    one)."""

    a_over_b: float = _option(
        1.1,
        "ellipse axis ratio a/b: >= 1.001 for the sand from its steady state, >= 1 otherwise",
    )
    r_over_b: float | None = _option(
        0.21, "core radius / b (an elliptic core's long semi-axis), in (0, 1); 'none': no core"
    )
    core_shape: str = _option(
        "circle",
        "the core's section: the study's disc, or an ellipse of aspect core_aspect with r/b its "
        "long semi-axis (docs/model.md §13)",
        choices=CORE_SHAPES,
    )
    core_aspect: float | None = _option(
        None,
        f"the elliptic core's aspect R, long / short semi-axis, in [1, {MAX_CORE_ASPECT:g}]",
        f"{DEFAULT_CORE_ASPECT:g} with core_shape ellipse; 1 with circle",
    )
    core_angle_deg: float = _option(
        0.0,
        "the angle of the core's long axis from x1 at the start, degrees, in [-360, 360]",
        option="--core-angle",
    )
    cores: str | None = _option(
        None,
        "a TOML file placing several cores, one [[core]] table each (docs/model.md §13), in "
        "place of r_over_b and the core's shape",
        "none: the single centred core",
    )
    mesh: str | None = _option(
        None,
        "the user's own domain: a gmsh .msh or .geo file with the physical groups 'outer' and "
        "'core', 'core1', ... (meshes/README.md; docs/model.md §13), in place of the ellipse, "
        "its cores and the mesh options",
        "none: the built-in ellipse",
    )
    core_motion: str = _option(
        "auto",
        "rotate: the cores turn about their centres; rigid: they also translate under zero "
        "force; auto: rotate for the single centred core (its force vanishes by symmetry), "
        "rigid otherwise (docs/model.md §13)",
        choices=CORE_MOTIONS,
    )
    medium: MediumName = _option(
        "hypoplastic",
        "the medium: the regularised hypoplastic sand, the viscous liquid, or the polar "
        "(Cosserat) sand with the grain size d50 as its length (docs/model.md §12)",
        choices=get_args(MediumName),
    )
    h: float = _option(DEFAULT_H, "bulk element size / b, in (0, (1 - r/b)/2]")
    h_core: float | None = _option(
        None,
        "element size on the core / b, in (0, 2 pi (r/b) / 12], and no smaller than max_cells "
        "allows (1.3e-5 at the defaults: the error says how small)",
        "h/4; l/2 when no mesh option is given and l/2 < h/4",
    )
    h_band: float | None = _option(
        None,
        "element size / b in a band around the core, in (0, h] and no smaller than max_cells "
        "allows (docs/model.md §3 Meshes)",
        "no band; l/2 when band_width is given, or when no mesh option is given and l/2 < h/4",
    )
    band_width: float | None = _option(
        None,
        "width / b of that band from the core, in (0, 1 - r/b)",
        "no band; 20 l (at most 0.4) when h_band is given, or when no mesh option is given "
        "and l/2 < h/4",
    )
    d: float = _option(0.01, f"loading parameter: boundary increment / b, in [{MIN_D:g}, 1]")
    initial: Initial = _option(
        "steady",
        "initial state: the law's computed steady state, the paper's Eq. (14) literally (KHW "
        "law), or isotropic, sigma = sigma33 I with e = void_ratio0",
        choices=get_args(Initial),
    )
    sigma33_kpa: float = _option(-20.0, "out-of-plane stress, kPa, in [-100000, -0.01]")
    # δ must stay small against the increments (docs/model.md §1): k moves by 2e-4 at 1e-2
    delta_over_d: float = _option(
        1e-6, f"regularisation of ||D||, relative to d/b, in [{MIN_DELTA_OVER_D:g}, 0.1]"
    )
    l_over_b: float | None = _option(
        None,
        "internal length l/b of the regularised hypoplastic medium, in [0, 1); 0: the paper's "
        "local law (k then depends on the mesh)",
        f"{DEFAULT_L_OVER_B:g} for the hypoplastic medium",
    )
    d50_over_b: float | None = _option(
        None,
        "mean grain diameter d50/b of the polar medium, in [1e-4, 0.05]",
        f"{DEFAULT_D50_OVER_B:g} for the polar medium",
    )
    wall_rotation: WallRotation = _option(
        "rough",
        "the polar medium's grains at the core and the outer wall: rough, they turn with the "
        "wall; free, the wall exerts no couple on them (docs/model.md §12)",
        choices=WALL_ROTATIONS,
    )
    coupling: Coupling = _option(
        "deformable",
        "how the polar medium's law sees the grains' rotation: deformable, the law untouched and "
        "linear couple terms; micropolar, the polar norm in its nonlinear term (docs/model.md §12)",
        choices=COUPLINGS,
    )
    loading: Loading = _option(
        "constant-speed",
        "Eq. (8), or the ideal Kepler condition, Eq. (1)",
        choices=get_args(Loading),
    )
    newton_rtol: float = _option(1e-10, "stop when max|F| <= rtol max|F0|, in [0, 1)")
    newton_atol: float = _option(
        0.0, "or when max|F| <= atol, in [0, 1e-6] (the paper: 1e-9 with newton_rtol 0)"
    )
    # hypoflow.fe.solver: "reuse" (warm start, kept LU) or "fresh"
    newton_scheme: str = DEFAULT_NEWTON_SCHEME
    solver: str = _option(
        DEFAULT_LINEAR_SOLVER,
        "the linear solver of the Newton systems: MUMPS LU, or GMRES with a field-split "
        "algebraic multigrid preconditioner (the hypoplastic medium with the bonded core; "
        "docs/model.md §4)",
        choices=LINEAR_SOLVERS,
    )
    petsc_options: dict = field(default_factory=dict)
    # a guard against meshes the machine cannot hold
    max_cells: int = _option(
        DEFAULT_MAX_CELLS,
        "refuse a mesh estimated above this many cells (about 7 unknowns a cell), >= 1",
    )
    core: CoreInterface = _option(
        "bonded",
        "the interface at the core: bonded (Eq. 9) or frictional contact (docs/model.md §9; the "
        "hypoplastic medium with a core; in 'run' the paper frame)",
        choices=get_args(CoreInterface),
    )
    wall_friction_deg: float | None = _option(
        None,
        "wall friction angle delta of the frictional core, degrees, in (0, 90)",
        "none; required with core frictional",
    )
    # hypoflow.laws: "khw95" (the paper's) or "vw96"; None: the material's, else khw95
    law: str | None = None
    # a packaged parameter set or a .toml file; None: the law's default
    material: str | None = None
    void_ratio0: float | None = _option(
        None,
        "void ratio of the isotropic start (initial isotropic), inside the law's domain (vw96: "
        "between e_d and e_i at the pressure)",
        "none; required with initial isotropic",
    )

    def __post_init__(self) -> None:
        if self.medium not in get_args(MediumName):
            raise InputError(
                f"medium must be one of {', '.join(get_args(MediumName))} (got {self.medium!r})",
                "medium",
            )
        if self.l_over_b is None:
            length = DEFAULT_L_OVER_B if self.medium == "hypoplastic" else 0.0
            object.__setattr__(self, "l_over_b", length)
        self._check_polar()
        check_range("a_over_b", self.a_over_b, ge=1.0)
        if self.granular and self.initial == "steady":
            check_steady_a_over_b(self.a_over_b)
        # a step moves the boundary by d b; beyond one b a step is no increment (and 1e308
        # overflows); below MIN_D, see there
        check_range("d", self.d, ge=MIN_D, le=1.0)
        check_sigma33_kpa(self.sigma33_kpa)
        # δ must stay small against the increments (docs/model.md §1): k moves by 2e-4 at 1e-2
        check_range("delta_over_d", self.delta_over_d, ge=MIN_DELTA_OVER_D, le=0.1)
        check_range("l_over_b", self.l_over_b, ge=0.0, lt=1.0)
        if self.l_over_b > 0 and self.medium != "hypoplastic":
            raise InputError(
                f"l_over_b applies to the hypoplastic medium only (got {self.l_over_b:g} "
                f"with medium {self.medium!r})",
                "l_over_b",
            )
        check_range("newton_rtol", self.newton_rtol, ge=0.0, lt=1.0)
        # an absolute criterion above the first residual (~d) would accept the zero increment
        check_range("newton_atol", self.newton_atol, ge=0.0, le=1e-6)
        if self.newton_rtol == 0 and self.newton_atol == 0:
            raise InputError(
                "newton_rtol and newton_atol must not both be 0 (no stopping criterion)",
                "newton_rtol",
            )
        check_newton_scheme(self.newton_scheme)
        check_linear_solver(self.solver, self.medium, self.core)
        if self.initial not in ("steady", "paper", "isotropic"):
            raise InputError(
                f"initial must be 'steady', 'paper' or 'isotropic' (got {self.initial!r})",
                "initial",
            )
        self._check_law()
        self._check_cores()
        geometry = self.geometry()  # checks r/b, h, h_core now, before any mesh is built
        check_interface(self.core, self.wall_friction_deg, self.medium, self.r_over_b is not None)
        check_range("max_cells", self.max_cells, ge=1)
        geometry.check_cells(self.max_cells)

    def _check_cores(self) -> None:
        """The core's shape, or the file of several cores (docs/model.md §13)."""
        check_choice("core_shape", self.core_shape, CORE_SHAPES)
        check_choice("core_motion", self.core_motion, CORE_MOTIONS)
        if self.mesh is not None:
            self._check_user_mesh()
            return
        if self.cores is not None:
            for name, value, default in (
                ("core_shape", self.core_shape, "circle"),
                ("core_aspect", self.core_aspect, None),
                ("core_angle_deg", self.core_angle_deg, 0.0),
                ("r_over_b", self.r_over_b, 0.21),
            ):
                if value != default:
                    raise InputError(
                        f"{name} is the single centred core's; with cores the file gives each "
                        f"core's (got {name} {value!r})",
                        name,
                    )
            if self.core == "frictional" and len(placed := _read_cores(self.cores)) > 1:
                raise InputError(
                    f"cores: the frictional wall (core 'frictional') takes one core that only "
                    f"turns; '{self.cores}' places {len(placed)}",
                    "cores",
                )
            check_placement(_read_cores(self.cores), self.a_over_b, source=self.cores)
            return
        if self.core_aspect is None:
            aspect = DEFAULT_CORE_ASPECT if self.core_shape == "ellipse" else 1.0
            object.__setattr__(self, "core_aspect", aspect)
        if self.core_shape == "circle" and self.core_aspect != 1.0:
            raise InputError(
                f"core_aspect applies to core_shape ellipse (got core_aspect {self.core_aspect:g} "
                "with a circle)",
                "core_aspect",
            )
        check_range("core_aspect", self.core_aspect, ge=1.0, le=MAX_CORE_ASPECT)
        check_range("core_angle_deg", self.core_angle_deg, ge=-360.0, le=360.0)
        if self.r_over_b is None and (self.core_shape != "circle" or self.core_angle_deg != 0):
            raise InputError(
                f"core_shape {self.core_shape!r} and core_angle_deg need a core (got r_over_b "
                "none)",
                "core_shape",
            )

    def _check_user_mesh(self) -> None:
        """With a mesh file, the built-in domain's options have nothing to act on."""
        for name, value, default in (
            ("cores", self.cores, None),
            ("core_shape", self.core_shape, "circle"),
            ("core_aspect", self.core_aspect, None),
            ("core_angle_deg", self.core_angle_deg, 0.0),
            ("r_over_b", self.r_over_b, 0.21),
            ("h", self.h, DEFAULT_H),
            ("h_core", self.h_core, None),
            ("h_band", self.h_band, None),
            ("band_width", self.band_width, None),
        ):
            if value != default:
                raise InputError(
                    f"{name} shapes the built-in domain; with mesh the file gives the domain and "
                    f"its mesh (got {name} {value!r})",
                    name,
                )
        if self.loading == "kepler":
            raise InputError(
                "loading 'kepler' is the ellipse's field (Eq. 1); with mesh the loading is the "
                "tangential increment d along the outer curve (constant-speed)",
                "loading",
            )

    @property
    def moving_cores(self) -> bool:
        """Whether the cores' motion moves the geometry (docs/model.md §13): a core that is not
        a disc turns, cores that translate move; a user's cores may have any shape."""
        g = self.geometry()
        if cores_translate(self.core_motion, g):
            return True
        return (
            self.mesh is not None
            and bool(g.cores)
            or any(not c.circular for c in self.placed_cores())
        )

    @property
    def default_frame(self) -> str:
        """The frame of a run when none is given: ``core``, the mesh following the cores, when
        they move the geometry (the paper frame keeps the domain fixed), else ``paper``."""
        return "core" if self.moving_cores else "paper"

    @property
    def granular(self) -> bool:
        """Whether the medium is sand (a law of :mod:`hypoflow.laws`), regularised or polar."""
        return self.medium in GRANULAR

    def _check_polar(self) -> None:
        if self.medium != "polar":
            for name, value, default in (
                ("d50_over_b", self.d50_over_b, None),
                ("wall_rotation", self.wall_rotation, "rough"),
                ("coupling", self.coupling, "deformable"),
            ):
                if value != default:
                    raise InputError(
                        f"{name} applies to the polar medium only (got {name} {value!r} with "
                        f"medium {self.medium!r}; add --medium polar)",
                        name,
                    )
            return
        if self.d50_over_b is None:
            object.__setattr__(self, "d50_over_b", DEFAULT_D50_OVER_B)
        check_range("d50_over_b", self.d50_over_b, ge=1e-4, le=0.05)
        check_choice("wall_rotation", self.wall_rotation, WALL_ROTATIONS)
        check_choice("coupling", self.coupling, COUPLINGS)

    def _check_law(self) -> None:
        if self.law is None:  # the material says which law it is for; without one, the paper's
            resolved = (
                "khw95"
                if self.material is None or not self.granular
                else load_law(None, self.material).law
            )
            object.__setattr__(self, "law", resolved)
        if self.law not in LAWS:
            raise InputError(f"law must be one of {', '.join(LAWS)} (got {self.law!r})", "law")
        if not self.granular:
            for name, value in (
                ("law", None if self.law == "khw95" else self.law),
                ("material", self.material),
                ("void_ratio0", self.void_ratio0),
            ):
                if value is not None:
                    raise InputError(
                        f"{name} applies to the sand only (got {name} {value!r} with "
                        f"medium {self.medium!r})",
                        name,
                    )
            return
        law = self.constitutive_law  # reads and checks the material
        if self.initial == "paper" and law.law != "khw95":
            raise InputError(
                f"initial 'paper' is Eq. (14), a state of the KHW law (got law {law.law!r}; use "
                "'steady' or 'isotropic')",
                "initial",
            )
        if self.initial == "isotropic":
            if self.void_ratio0 is None:
                raise InputError(
                    "void_ratio0 is required with initial 'isotropic' (the void ratio of the "
                    "start)",
                    "void_ratio0",
                )
            law.check_state(3 * self.sigma33_kpa * 1e-3, self.void_ratio0, "void_ratio0")
        elif self.void_ratio0 is not None:
            raise InputError(
                f"void_ratio0 applies to initial 'isotropic' only (got initial {self.initial!r})",
                "void_ratio0",
            )
        if self.initial == "steady":
            # every computation starts from it: a material without one is refused now, before
            # any file is written (docs/model.md §5); solved once, and kept for the case
            _steady_state(self.a_over_b, self.sigma33_kpa * 1e-3, law)

    @cached_property
    def constitutive_law(self) -> Law:
        """The law of the hypoplastic medium with its constants (:func:`hypoflow.laws.load_law`)."""
        return load_law(self.law, self.material)

    @property
    def material_name(self) -> str:
        return self.material or DEFAULT_MATERIAL[self.law]

    def geometry(self) -> EllipseWithCore | UserDomain:
        """The case's domain: the built-in ellipse with its cores, or the user's mesh file's."""
        if self.mesh is not None:
            return UserMesh(self.mesh).domain()
        h_band, band_width = self.band()
        h_core = self.h_core
        if self.mesh_from_length:
            h_core = h_band
        if self.cores is not None:
            placement: dict[str, Any] = {"placed_cores": self.placed_cores()}
            r_over_b = None
        else:
            placement = {"core_aspect": self.core_aspect, "core_angle_deg": self.core_angle_deg}
            r_over_b = self.r_over_b
        return EllipseWithCore(
            self.a_over_b,
            r_over_b,
            h=self.h,
            h_core=h_core,
            h_band=h_band,
            band_width=band_width,
            **placement,
        )

    def build_mesh(self, comm: MPI.Comm = MPI.COMM_WORLD):
        """Mesh, cell tags and facet tags of the case's domain (collective)."""
        if self.mesh is not None:
            return UserMesh(self.mesh).build(comm)
        return build_mesh(self.geometry(), comm)

    @property
    def internal_length(self) -> float:
        """The medium's length for meshing, / b: ℓ of the regularised medium,
        :data:`POLAR_LENGTH_OVER_D50` d50 of the polar one, 0 for the local law and the
        liquid."""
        if self.medium == "polar":
            return POLAR_LENGTH_OVER_D50 * self.d50_over_b
        return self.l_over_b

    @property
    def resolving_size(self) -> float:
        """The element size that resolves the medium where it is sheared,
        :data:`RESOLVING_H_OVER_L` times :attr:`internal_length` (0 without one)."""
        return RESOLVING_H_OVER_L * self.internal_length

    @property
    def mesh_from_length(self) -> bool:
        """Whether the mesh is graded from ℓ (docs/model.md §3 "Meshes"): no mesh option given
        (``h`` at :data:`DEFAULT_H`, ``h_core``, ``h_band`` and ``band_width`` None), a core, and
        a default ``h_core = h/4`` coarser than ℓ/2.  The band then has ``h_band = h_core = ℓ/2``
        and a width of :data:`DEFAULT_BAND_WIDTH_OVER_L` ℓ (at most
        :data:`MAX_DEFAULT_BAND_WIDTH`, and half the gap); the default ℓ/b = 0.05 keeps the
        default mesh, whose h_core = 0.025 is ℓ/2."""
        return (
            self.granular
            and self.mesh is None
            and self.internal_length > 0
            and self.r_over_b is not None
            and self.h == DEFAULT_H
            and self.h_core is None
            and self.h_band is None
            and self.band_width is None
            and _relaxed(self.resolving_size) < self.h / 4
        )

    def mesh_warning(self) -> str | None:
        """One line when the mesh is coarser than ℓ/2 where the regularised medium is sheared
        (on the core, and in the band if there is one), naming the options that resolve it; None
        when it is resolved, for the local law and the liquid, and without a core."""
        if not self.granular or self.internal_length == 0 or self.r_over_b is None:
            return None
        if self.mesh is not None:
            return None  # the user's mesh is the user's: its sizes are not known here
        g = self.geometry()
        fine = self.resolving_size
        coarse = []
        at_core = float(g.size_at(np.zeros(1))[0])
        if at_core > _relaxed(fine):
            coarse.append(f"on the core {at_core:.3g}")
        if g.h_band is not None and g.h_band > _relaxed(fine):
            coarse.append(f"in the band {g.h_band:.3g}")
        if not coarse:
            return None
        # the band starts at the core, so its size is the core's too
        remedy = f"--h-band {fine:.3g} --band-width {self._length_band_width():.3g}"
        if self.h == DEFAULT_H:
            remedy += " (or no mesh option)"
        if self.medium == "polar":
            what, bound, where = "the grain size", f"5 d50 = {fine:.3g}", "§12"
        else:
            what, bound, where = "the internal length", f"l/2 = {fine:.3g}", "§3 Meshes"
        return (
            f"the mesh does not resolve {what}: element size {' and '.join(coarse)} > {bound}, so "
            f"k depends on the mesh; {remedy} resolves it (docs/model.md {where})"
        )

    def _length_band_width(self) -> float:
        """The band's width taken from ℓ: 20 ℓ, at most 0.4 b and half the gap."""
        gap = self.geometry_gap()
        return min(
            DEFAULT_BAND_WIDTH_OVER_L * self.internal_length, MAX_DEFAULT_BAND_WIDTH, 0.5 * gap
        )

    def geometry_gap(self) -> float:
        """The narrowest medium between the boundaries, / b: 1 − r/b for the study's core."""
        return narrowest_gap(self.a_over_b, self.placed_cores())

    def placed_cores(self) -> tuple[Core, ...]:
        """The cores of the case: those of the file ``cores``, or the single centred one."""
        if self.cores is not None:
            return _read_cores(self.cores)
        if self.r_over_b is None or self.mesh is not None:
            return ()
        return (Core(self.r_over_b, self.core_aspect, self.core_angle_deg),)

    def band(self) -> tuple[float | None, float]:
        """``(h_band, band_width)`` of the mesh, either given or taken from ℓ (docs/model.md §3
        "Meshes"): h_band = ℓ/2 and a width of :data:`DEFAULT_BAND_WIDTH_OVER_L` ℓ (at most
        :data:`MAX_DEFAULT_BAND_WIDTH`); ``(None, 0)``: no band."""
        if self.mesh_from_length:
            return self.resolving_size, self._length_band_width()
        if self.h_band is None and self.band_width is None:
            return None, 0.0
        if self.h_band is None and self.internal_length == 0:
            raise InputError(
                "band_width without h_band needs an internal length (l_over_b > 0), from which "
                "h_band = l/2 is taken; give h_band",
                "h_band",
            )
        h_band = self.h_band if self.h_band is not None else self.resolving_size
        if self.band_width is not None:
            return h_band, self.band_width
        if self.internal_length == 0:
            raise InputError(
                "h_band without band_width needs an internal length (l_over_b > 0), from which the "
                "width is taken; give band_width",
                "band_width",
            )
        return h_band, min(DEFAULT_BAND_WIDTH_OVER_L * self.internal_length, MAX_DEFAULT_BAND_WIDTH)


@lru_cache(maxsize=16)
def _read_cores(path: str):
    return read_cores(path)


def _relaxed(size: float) -> float:
    """``size`` with room for round-off: 0.1/4 and 0.05/2 are both the default 0.025."""
    return size * (1 + 1e-9)


@dataclass(frozen=True)
class StepSummary:
    """The numbers of one solved load step, the keys of ``hypoflow solve --json`` in order
    (:meth:`as_json`): the case and what it was computed on (:func:`case_keys`), the core's
    rotation and k (docs/model.md §6), Newton's cost, the steadiness and ellipticity of the
    increment (§4), the moment on the core, the wall (§9, :meth:`CoreProblem.interface_report`),
    the alignment of the stress with D (§11) and the wall time of the solve."""

    a_over_b: float
    r_over_b: float | None
    # the core's shape and placement (docs/model.md §13): the single centred core's, or a file's
    core_shape: str | None
    core_aspect: float | None
    core_angle_deg: float | None
    cores: str | None
    mesh: str | None
    medium: str
    l_over_b: float | None
    # the polar medium's (docs/model.md §12); None for the others
    d50_over_b: float | None
    wall_rotation: str | None
    coupling: str | None
    initial: str | None
    law: str | None
    material: str | None
    void_ratio0: float | None
    sigma33_kpa: float | None
    loading: str
    h: float
    h_core: float | None
    h_band: float | None
    band_width: float | None
    d: float
    perimeter: float
    dofs: int
    cells: int
    ranks: int
    # without a core there is no ω, k or lag (None, not the 0 and 360° they would compute to)
    reduction_coefficient: float | None
    lag_deg_per_cycle: float | None
    omega: float | None
    # ω b/d: the first core's rotation per unit travel of the boundary, rad (docs/model.md §13)
    rotation_rate: float | None
    # every core: its tag, centre, rotation ω, k, translation and the loads on it
    each_core: list[dict] | None
    newton_iterations: int
    newton_residuals: list[float]
    # the linear solver that gave the answer (the iterative one may fall back to the direct)
    solver: str
    linear_iterations: int
    converged: bool
    steadiness_max: float | None
    steadiness_median: float | None
    ellipticity_lost_fraction: float | None
    core_moment: float | None
    core: str | None
    wall_friction_deg: float | None
    open_fraction: float | None
    slip_fraction: float | None
    wall_inadmissible_start_fraction: float | None
    wall_slip_rms_over_d: float | None
    wall_slip_max_over_d: float | None
    wall_traction_change_rms_kpa: float | None
    alignment_deg: dict[str, float | None]
    alignment_defined_fraction: dict[str, float]
    # the whole solve, slowest rank (:func:`solve_case`); None for a step that was not timed alone
    wall_s: float | None = None

    def as_json(self) -> dict[str, Any]:
        """The summary as ``hypoflow solve --json`` prints it: every field in order, ``wall_s``
        only when the step was timed."""
        values = {f.name: getattr(self, f.name) for f in fields(self)}
        if self.wall_s is None:
            del values["wall_s"]
        return values


@dataclass
class SolvedCase:
    parameters: CaseParameters
    problem: CoreProblem
    initial_state: HomogeneousState | None
    ellipticity: EllipticityMap | None
    summary: StepSummary
    alignment: AlignmentMap  # per cell (docs/model.md §11), written by hypoflow.output.case_files


@lru_cache(maxsize=64)
def _steady_state(a_over_b: float, sigma33_mpa: float, law: Law) -> SteadyState:
    """The steady state of ``law`` (docs/model.md §5), solved once for each (a/b, σ33, law):
    checked when a case is made, used when it is computed."""
    return solve_steady_state(a_over_b, sigma33_mpa, law=law)


def initial_state(p: CaseParameters) -> HomogeneousState | None:
    """The homogeneous state the medium starts from (docs/model.md §5): the law's steady state,
    the paper's Eq. (14), or an isotropic state σ = σ33 I with e = ``void_ratio0``; the liquid has
    none."""
    if not p.granular:
        return None
    sigma33 = p.sigma33_kpa * 1e-3
    if p.initial == "steady":
        return _steady_state(p.a_over_b, sigma33, p.constitutive_law).state
    if p.initial == "isotropic":
        return HomogeneousState(sigma33, sigma33, 0.0, sigma33, p.void_ratio0)
    return paper_initial_state(sigma33)


def make_problem(
    p: CaseParameters,
    mesh: dolfinx.mesh.Mesh,
    facets: dolfinx.mesh.MeshTags,
    state: HomogeneousState | None,
    sigma: Any = None,
    void_ratio: Any = None,
    wall_state: tuple[Any, Any] | None = None,
) -> CoreProblem:
    """The load-step problem of case ``p`` on ``mesh``.  The hypoplastic medium is taken about
    ``sigma``/``void_ratio`` (UFL, e.g. the driver's state fields) or, when they are not given,
    about the homogeneous ``state`` as mesh constants."""
    geometry = p.geometry()
    options: dict[str, Any] = {}
    if p.granular:
        options = dict(
            delta=p.delta_over_d * p.d / geometry.b,
            length=p.l_over_b * geometry.b,
            law=p.constitutive_law,
        )
        sand: type[Hypoplastic] = Hypoplastic
        if p.medium == "polar":
            sand = Polar
            options.update(d50=p.d50_over_b * geometry.b, coupling=p.coupling)
        if sigma is None:
            medium = sand.from_state(mesh, state, **options)
        else:
            medium = sand(sigma, void_ratio, **options)
    else:
        medium = Viscous()
    return CoreProblem(
        mesh,
        facets,
        geometry,
        medium,
        d=p.d,
        loading=p.loading,
        petsc_options=p.petsc_options,
        rtol=p.newton_rtol,
        atol=p.newton_atol,
        newton_scheme=p.newton_scheme,
        linear_solver=p.solver,
        wall=_core_wall(p, state, sigma, wall_state, options),
        wall_rotation=p.wall_rotation,
        core_motion=p.core_motion,
    )


def _core_wall(
    p: CaseParameters,
    state: HomogeneousState | None,
    sigma: Any,
    wall_state: tuple[Any, Any] | None,
    medium_options: dict[str, Any],
) -> CoreWall:
    """The interface at the core of case ``p``.  About a state field the frictional wall cannot
    read the state (it lives at cell quadrature points, not on the core's facets): its increment
    there is the law about ``wall_state`` (σ, e evaluable on facets), and the wall's traction
    starts from the homogeneous ``state`` (docs/model.md §9)."""
    if sigma is None or p.core != "frictional":
        return CoreWall(p.core, p.wall_friction_deg)
    if wall_state is None:
        raise TypeError("a frictional core about a state field needs wall_state")
    return CoreWall(
        p.core,
        p.wall_friction_deg,
        stress=state.tensor(),
        void_ratio=state.void_ratio,
        medium=(Polar if p.medium == "polar" else Hypoplastic)(*wall_state, **medium_options),
    )


def case_keys(p: CaseParameters, problem: CoreProblem) -> dict:
    """The keys of a summary that say which case was computed on what (collective: the cells)."""
    hypoplastic = p.granular
    single = problem.has_core and p.cores is None and p.mesh is None
    return {
        "a_over_b": p.a_over_b,
        "r_over_b": problem.geometry.r_over_b,
        "core_shape": p.core_shape if single else None,
        "core_aspect": p.core_aspect if single else None,
        "core_angle_deg": p.core_angle_deg if single else None,
        "cores": p.cores,
        "mesh": p.mesh,
        "medium": p.medium,
        "l_over_b": p.l_over_b if hypoplastic else None,
        "d50_over_b": p.d50_over_b,
        "wall_rotation": p.wall_rotation if p.medium == "polar" else None,
        "coupling": p.coupling if p.medium == "polar" else None,
        "initial": p.initial if hypoplastic else None,
        "law": p.law if hypoplastic else None,
        "material": p.material_name if hypoplastic else None,
        "void_ratio0": p.void_ratio0 if hypoplastic else None,
        "sigma33_kpa": p.sigma33_kpa if hypoplastic else None,
        "loading": p.loading,
        "h": p.h,
        "h_core": getattr(problem.geometry, "core_size", None),
        "h_band": getattr(problem.geometry, "h_band", None),
        "band_width": problem.geometry.band_width
        if getattr(problem.geometry, "h_band", None) is not None
        else None,
        "d": p.d,
        "perimeter": problem.geometry.perimeter,
        "dofs": problem.dofs,
        "cells": problem.mesh.topology.index_map(2).size_global,
        "ranks": problem.mesh.comm.size,
    }


def summarise(
    p: CaseParameters,
    problem: CoreProblem,
    result: StepResult,
    ellipticity_points: np.ndarray | None = None,
) -> tuple[StepSummary, EllipticityMap | None, AlignmentMap]:
    """The numbers of the step just solved (collective), and the per-cell maps they are the
    means of.  ``core_moment`` needs the stress on the core's facets: it is None when the state
    is a quadrature field (``ellipticity_points`` given), which lives at cell points only."""
    alignment = alignment_map(problem)  # the angles of the alignment hypothesis (docs/model.md §11)
    steady, ellipticity = None, None
    if p.granular:
        sigma33 = p.sigma33_kpa * 1e-3
        steady = steadiness(problem, sigma33)
        ellipticity = ellipticity_map(problem, sigma33, points=ellipticity_points)
    on_facets = ellipticity_points is None or not p.granular
    core = problem.has_core
    summary = StepSummary(
        **case_keys(p, problem),
        reduction_coefficient=result.reduction_coefficient if core else None,
        lag_deg_per_cycle=result.lag_deg_per_cycle if core else None,
        omega=result.omega if core else None,
        rotation_rate=result.omega * problem.geometry.b / p.d if core else None,
        each_core=each_core(problem) if core and on_facets else None,
        newton_iterations=result.newton.iterations,
        newton_residuals=result.newton.residuals,
        solver=result.newton.linear_solver,
        linear_iterations=result.newton.linear_iterations,
        converged=result.newton.converged,
        steadiness_max=None if steady is None else steady.max,
        steadiness_median=None if steady is None else steady.median,
        ellipticity_lost_fraction=None if ellipticity is None else ellipticity.lost_fraction,
        core_moment=problem.core_moment() if on_facets else None,
        **problem.interface_report(),
        **alignment_means(alignment),
    )
    return summary, ellipticity, alignment


def each_core(problem: CoreProblem) -> list[dict]:
    """Every core after the step (collective): its facet tag, centre, rotation ω and k, its
    translation, and the force and moment on it (:meth:`CoreProblem.core_loads`)."""
    loads = problem.core_loads()
    rows = []
    for i, ((omega, shift), (f1, f2, moment)) in enumerate(
        zip(problem.rigid_increments(), loads, strict=True)
    ):
        rows.append(
            {
                "tag": core_tag(i),
                "centre": [float(x) for x in problem.centres[i]],
                "omega": omega,
                "reduction_coefficient": omega * problem.cycle_steps / (2 * math.pi),
                "translation": [float(x) for x in shift],
                "force": [f1, f2],
                "moment": moment,
            }
        )
    return rows


def solve_case(p: CaseParameters, comm: MPI.Comm = MPI.COMM_WORLD) -> SolvedCase:
    """Solve one load step of case ``p``; raises :class:`~hypoflow.support.errors.HypoflowError`."""
    start = time.perf_counter()
    mesh, _, facets = p.build_mesh(comm)
    state = initial_state(p)
    problem = make_problem(p, mesh, facets, state)
    result = problem.solve()
    summary, ellipticity, alignment = summarise(p, problem, result)
    wall_s = comm.allreduce(time.perf_counter() - start, op=MPI.MAX)
    return SolvedCase(p, problem, state, ellipticity, replace(summary, wall_s=wall_s), alignment)
