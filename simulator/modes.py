"""Modal analysis of the linear time-invariant model (``C = 0``, ``k(t) = k-bar``; Section 3.1).

Each distinct natural frequency is typed after Lin & Parker (1999) by where its mode shapes put
the kinetic energy: *rotational* (central members only rotate), *translational* (central members
only translate; multiplicity 2 for equally spaced planets), *planet* (central members at rest;
multiplicity N-3) or *mixed* (none of these, e.g. with unequally spaced planets).

With the held member as a kinematic constraint (``[physics] held_member = "constraint"``) these are
the modes of the constrained model: ``3(N+3) - 1`` of them, the held member's support mode gone.

References
----------
J. Lin, R.G. Parker, "Analytical characterization of the unique properties of planetary gear free
vibration", J. Vib. Acoust. 121 (1999) 316-321.
"""

from __future__ import annotations

from typing import Literal

import numpy as np
import scipy.linalg
from pydantic import BaseModel, ConfigDict

from diagnostics.kinematics import GearSet
from simulator.model import CARRIER, RING, SUN, LinearModel, U, X, Y, build_linear_model, dof
from simulator.parameters import PhysicalParameters

ModeType = Literal["rotational", "translational", "planet", "mixed"]

#: Energy fraction below which a group of coordinates counts as at rest.
AT_REST_FRACTION = 1e-8
#: Relative distance below which two frequencies are one repeated frequency.
REPEATED_RTOL = 1e-7


class Mode(BaseModel):
    """One distinct natural frequency (contract: ``modes --json``)."""

    model_config = ConfigDict(frozen=True)

    frequency_hz: float
    type: ModeType
    multiplicity: int


def eigen_solution(model: LinearModel) -> tuple[np.ndarray, np.ndarray]:
    """Undamped natural frequencies (Hz, ascending) and mass-normalised mode shapes (columns)."""
    k = model.stiffness()
    w2, shapes = scipy.linalg.eigh(k, np.diag(model.mass))
    w2 = np.clip(w2, 0.0, None)
    # Rigid-body eigenvalues come out at round-off level (~1e-7 of the largest): call them zero.
    w2[w2 < 1e-12 * w2.max()] = 0.0
    return np.sqrt(w2) / (2.0 * np.pi), shapes


def classify_shapes(model: LinearModel, shapes: np.ndarray) -> ModeType:
    """Type of an eigenspace from its mode shapes (columns), by kinetic-energy fractions."""
    # Per coordinate of the full Q (a constrained rotation holds no energy).
    energy = model.full((model.mass[:, None] * shapes**2).sum(axis=1))
    total = energy.sum()
    translation = [dof(b, a) for b in (CARRIER, RING, SUN) for a in (X, Y)]
    rotation = [dof(b, U) for b in (CARRIER, RING, SUN)]
    e_t = energy[translation].sum() / total
    e_r = energy[rotation].sum() / total
    if e_t < AT_REST_FRACTION and e_r < AT_REST_FRACTION:
        return "planet"
    if e_t < AT_REST_FRACTION:
        return "rotational"
    if e_r < AT_REST_FRACTION:
        return "translational"
    return "mixed"


def natural_modes(gearset: GearSet, params: PhysicalParameters,
                  convention: str = "physical") -> list[Mode]:
    """Distinct natural frequencies, their multiplicity and mode type, ascending.

    Parameters
    ----------
    gearset : GearSet
    params : PhysicalParameters
    convention : {"physical", "paper"}
        Model-frame planet angles (a mirror image: the frequencies do not depend on it).

    Returns
    -------
    list of Mode
        Rigid-body modes included at 0 Hz; one entry per distinct frequency. Their multiplicities
        add up to ``3(N+3)``, or ``3(N+3) - 1`` with ``params.held_member = "constraint"``.
    """
    model = build_linear_model(gearset, params, convention)
    freqs, shapes = eigen_solution(model)
    modes: list[Mode] = []
    start = 0
    while start < freqs.size:
        stop = start + 1
        scale = max(freqs[start], 1e-6 * freqs.max())
        while stop < freqs.size and freqs[stop] - freqs[start] <= REPEATED_RTOL * scale:
            stop += 1
        modes.append(Mode(frequency_hz=float(freqs[start:stop].mean()),
                          type=classify_shapes(model, shapes[:, start:stop]),
                          multiplicity=stop - start))
        start = stop
    return modes


def highest_natural_frequency_hz(model: LinearModel) -> float:
    """The largest undamped natural frequency (Hz): it bounds the stable explicit time step."""
    return float(eigen_solution(model)[0].max())
