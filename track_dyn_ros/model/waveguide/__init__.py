"""Free waves of a waveguide and its forced response by the residue sum (paper §2.2, Eqs. 11-16).

The dynamic stiffness of a cross-section that is invariant along x, for fields ``exp(-i kappa x)``,

    K(kappa, omega) = K2 kappa^2 + K1 kappa + K0 - omega^2 M                       (Eq. 14)

is written with the DOFs that are odd in x (axial displacement, bending rotation) multiplied by i,
which makes all matrices complex symmetric. Then

* left and right eigenvectors coincide (U_L = U_R^T), and
* K2, K0 and M do not couple odd and even DOFs while K1 couples only odd with even, so with
  ``lambda = kappa^2`` and the odd part divided by kappa the quadratic eigenproblem becomes a
  *linear* one of the original size n (eigenvalues come in +-kappa pairs).

The response to a force ``F0 exp(i omega t)`` at x = 0 is the residue sum over the waves decaying
towards +x (Eqs. 15-16): ``U(x) = -i sum_n phi_n (phi_n . F0) / (phi_n^T D(kappa_n) phi_n)
exp(-i kappa_n x)`` with ``D = dK/dkappa = 2 kappa K2 + K1`` (:class:`FreeRailWaves`).

Two views of the same free waves: :func:`solve_free_waves` gives complex wavenumbers at real
frequencies (what the residue sum needs), :func:`dispersion_frequencies` real frequencies at real
wavenumbers (the dispersion curves).

Speed and accuracy (see docs/waveguide.md): the solver splits the problem into the invariant
subspaces of a symmetry of the matrices (:func:`symmetry_blocks`: the mirror y -> -y of a rail
section gives two halves) and solves frequencies on parallel threads with single-threaded BLAS.
Wavenumbers are not polished separately from their eigenvectors: each (kappa, phi) pair comes from
one backward-stable eigen-solve, which keeps the residues accurate (docs/waveguide.md, Accuracy).

The solver is generic: FE meshes of any section (``waveguide_fe``) and beam models (a 2x2 Timoshenko
beam) use it alike.
"""
from track_dyn_ros.model.waveguide.cache import CACHE_VERSION, default_cache_dir
from track_dyn_ros.model.waveguide.solver import dispersion_frequencies, solve_free_waves
from track_dyn_ros.model.waveguide.symmetry import SymmetryBlock, symmetry_blocks
from track_dyn_ros.model.waveguide.threads import default_workers
from track_dyn_ros.model.waveguide.waves import (DEFAULT_N_WAVES, FreeRailWaves, WaveguideMatrices, axial_kernel,
                                                 default_frequencies)

__all__ = ["CACHE_VERSION", "DEFAULT_N_WAVES", "FreeRailWaves", "SymmetryBlock", "WaveguideMatrices", "axial_kernel",
           "default_cache_dir", "default_frequencies", "default_workers", "dispersion_frequencies",
           "solve_free_waves", "symmetry_blocks"]
