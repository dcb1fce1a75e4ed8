"""Frequency-domain reference mobilities from rolland's TSBDiscr2L (issue 11 item 5).

Run in the rolland venv (not the project's), from the repository root:

    /work/rolland-venv/bin/python tools/rolland/make_tsb_reference.py

Writes tests/reference/rolland_tsb_track_{A,B}.npz (see tests/reference/README.md for every input).

Model (rolland.methods.TSBDiscr2L, damp_type="hysteretic"): a Timoshenko beam (E(1+i eta_r),
G(1+i eta_r)) on 201 discrete supports, each a pad k_p(1 + i eta_p), a rigid half-sleeper mass and a
ballast spring. rolland's hysteretic mode applies one scalar loss factor to the ballast,
k_b(1 + i eta_b); the project's ballast is visco-elastic k_b + i omega c_b. The script passes the
frequency-dependent loss factor eta_b(f) = 2 pi f c_b / k_b as an array over the frequency grid
(rolland broadcasts it element-wise, k_bal = sb * (1 + 1j * etab)), which is exactly k_b + i omega c_b;
the script checks this against scalar-loss-factor calls at single frequencies.
"""
from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")   # one BLAS thread: 8x faster on a shared 2-core machine

import argparse  # noqa: E402
import json  # noqa: E402
import math  # noqa: E402
import platform  # noqa: E402
import sys  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
import tracks  # noqa: E402

N_SUPPORTS = 201
EXCITED_BAY = 100          # excitation between supports 100 and 101 (mid-span) or at support 100
LINES_PER_BAND = 256       # fine grid for the band averages (>= 256 required); the check uses every
                           # other line (a 128-line rule offset by a quarter step)
NARROW_PER_DECADE = 100    # stored narrow-band grid, log-spaced
NARROW_RANGE = (20.0, 8000.0)
CHUNK = 96                 # frequencies per TSB call (memory ~ CHUNK * N^2 * 16 B per matrix)


def build_track(preset: tracks.TrackPreset, frequency: np.ndarray):
    """rolland SimplePeriodicBallastedSingleRailTrack for one frequency chunk (ballast loss factor
    array eta_b(f) = omega c_b / k_b)."""
    from rolland import Ballast, DiscrPad, SimplePeriodicBallastedSingleRailTrack

    omega = 2 * np.pi * np.asarray(frequency, float)
    eta_b = omega * preset.ballast_damping / preset.ballast_stiffness
    eta_b_lat = omega * preset.ballast_damping_lateral / preset.ballast_stiffness_lateral
    pad = DiscrPad(sp_z=preset.pad_stiffness, sp_y=preset.pad_stiffness_lateral,
                   sp_x=preset.pad_stiffness_lateral, etap_z=preset.pad_loss_factor,
                   etap_y=preset.pad_loss_factor_lateral, etap_x=preset.pad_loss_factor_lateral,
                   etap_r=preset.pad_loss_factor, wdthp=0.15)
    ballast = Ballast(sb_z=preset.ballast_stiffness, sb_y=preset.ballast_stiffness_lateral,
                      sb_x=preset.ballast_stiffness_lateral, etab_z=eta_b, etab_y=eta_b_lat,
                      etab_x=eta_b_lat, etab_r=eta_b)
    return SimplePeriodicBallastedSingleRailTrack(
        rail=tracks.rail_component(preset.rail_loss_factor), pad=pad,
        sleeper=tracks.sleeper_component(), ballast=ballast, distance=preset.spacing,
        num_mount=N_SUPPORTS, z_f=tracks.RAIL_CENTROID_Z, y_f=0.0)


def mobility(preset: tracks.TrackPreset, frequency: np.ndarray, x_excit: float,
             x_resp: np.ndarray) -> np.ndarray:
    """Complex mobility (n_positions, nf), m s^-1 N^-1, unit force."""
    from rolland.methods import TSBDiscr2L

    out = np.empty((x_resp.size, frequency.size), complex)
    for i0 in range(0, frequency.size, CHUNK):
        f = frequency[i0:i0 + CHUNK]
        track = build_track(preset, f)
        res = TSBDiscr2L(track=track, f=f, x_excit=float(x_excit), x=list(map(float, x_resp)),
                         damp_type="hysteretic")
        out[:, i0:i0 + CHUNK] = np.asarray(res.mobility).reshape(x_resp.size, f.size)
    return out


def fine_grid(lower, upper, n_lines: int) -> np.ndarray:
    """n_lines midpoints of equal linear sub-intervals of each band: the mean of |Y|^2 over them is the
    midpoint-rule band average (1/(f_u - f_l)) * integral |Y|^2 df."""
    rows = []
    for lo, hi in zip(lower, upper):
        step = (hi - lo) / n_lines
        rows.append(lo + step * (np.arange(n_lines) + 0.5))
    return np.concatenate(rows)


def positions(preset: tracks.TrackPreset, excitation: str):
    spans = np.asarray(tracks.EN15461_SPANS, float)
    x_support = EXCITED_BAY * preset.spacing
    x_e = x_support + (0.5 * preset.spacing if excitation == "midspan" else 0.0)
    return x_e, x_e + spans * preset.spacing


def rolland_interval_weights(x: np.ndarray) -> np.ndarray:
    """rolland.postprocessing.TrackDecayRate._interval_weights (its own EN 15461 sum weights)."""
    from rolland.postprocessing import TrackDecayRate

    return TrackDecayRate._interval_weights(np.asarray(x, float))


def check_scalar_equivalence(preset: tracks.TrackPreset) -> float:
    """Max relative difference between the array-eta_b call and scalar-eta_b calls (3 frequencies)."""
    x_e, x = positions(preset, "midspan")
    f = np.array([63.0, 800.0, 4000.0])
    vec = mobility(preset, f, x_e, x)
    worst = 0.0
    for j, fj in enumerate(f):
        sca = mobility(preset, np.array([fj]), x_e, x)[:, 0]
        worst = max(worst, float(np.max(np.abs(sca - vec[:, j]) / np.abs(sca))))
    return worst


def make(preset: tracks.TrackPreset, out_dir: Path) -> dict:
    centres, lower, upper = tracks.third_octave_bands_base10(50.0, 5000.0)
    f_fine = fine_grid(lower, upper, LINES_PER_BAND)
    n_dec = math.log10(NARROW_RANGE[1] / NARROW_RANGE[0])
    f_narrow = np.logspace(math.log10(NARROW_RANGE[0]), math.log10(NARROW_RANGE[1]),
                           int(round(n_dec * NARROW_PER_DECADE)) + 1)
    nb = len(centres)
    result: dict[str, np.ndarray] = {}
    summary: dict = {}
    for exc in ("midspan", "sleeper"):
        x_e, x = positions(preset, exc)
        y_fine = mobility(preset, f_fine, x_e, x)
        lines = np.abs(y_fine.reshape(x.size, nb, LINES_PER_BAND)) ** 2
        band = lines.mean(axis=2)
        band_check = lines[:, :, ::2].mean(axis=2)
        conv_db = float(np.max(np.abs(10 * np.log10(band_check / band))))
        result[f"{exc}_x_excitation_m"] = np.array(x_e)
        result[f"{exc}_x_response_m"] = x
        result[f"{exc}_mobility"] = mobility(preset, f_narrow, x_e, x)
        result[f"{exc}_band_mean_square_mobility"] = band
        # decay rate summing all 29 positions, rolland's interval weights, on these base-10 bands
        w = rolland_interval_weights(x - x_e)
        result[f"{exc}_decay_rate_all_positions_rolland_weights"] = 4.343 / np.sum(
            band / band[0] * w[:, None], axis=0)
        summary[exc] = {"x_excitation_m": x_e, "band_convergence_128_vs_256_lines_db_max": conv_db}
    result["frequency_hz"] = f_narrow
    result["band_centre_hz"] = np.asarray(centres)
    result["band_lower_hz"] = np.asarray(lower)
    result["band_upper_hz"] = np.asarray(upper)
    result["positions_spans"] = np.asarray(tracks.EN15461_SPANS, float)
    result["rolland_interval_weights_m"] = rolland_interval_weights(
        np.asarray(tracks.EN15461_SPANS, float) * preset.spacing)
    result["inputs_json"] = np.array(json.dumps(inputs(preset)))
    path = out_dir / f"rolland_tsb_track_{preset.name}.npz"
    np.savez_compressed(path, **result)
    summary["file"] = str(path)
    summary["bytes"] = path.stat().st_size
    summary["array_vs_scalar_ballast_loss_factor_max_rel_diff"] = check_scalar_equivalence(preset)
    return summary


def inputs(preset: tracks.TrackPreset) -> dict:
    return {
        "method": "rolland.methods.TSBDiscr2L(damp_type='hysteretic')",
        "track_class": "rolland.SimplePeriodicBallastedSingleRailTrack",
        "rail": {"E_Pa": tracks.RAIL_E, "G_Pa": tracks.RAIL_G, "nu": tracks.RAIL_NU,
                 "rho_kg_m3": tracks.RAIL_RHO, "area_m2": tracks.RAIL_AREA,
                 "mass_per_length_kg_m": tracks.RAIL_MASS,
                 "second_moment_vertical_m4": tracks.RAIL_I_VERTICAL,
                 "shear_coefficient_vertical": tracks.RAIL_SHEAR_VERTICAL,
                 "loss_factor_vertical": preset.rail_loss_factor,
                 "damping": "hysteretic on E and G: E(1+i eta), G(1+i eta)"},
        "pad": {"stiffness_N_m": preset.pad_stiffness, "loss_factor": preset.pad_loss_factor,
                "model": "k(1 + i eta), point support"},
        "sleeper": {"mass_kg": tracks.HALF_SLEEPER_MASS, "model": "rigid mass (equi_sm=False)"},
        "ballast": {"stiffness_N_m": preset.ballast_stiffness,
                    "damping_N_s_m": preset.ballast_damping,
                    "per_length": {"stiffness_N_m2": preset.ballast_stiffness_per_length,
                                   "damping_N_s_m2": preset.ballast_damping_per_length},
                    "mapping": "k'' L/2, c'' L/2 with L = 2.5 m",
                    "model": "k + i omega c (rolland: k(1 + i eta_b(f)), eta_b = omega c / k)"},
        "spacing_m": preset.spacing, "n_supports": N_SUPPORTS,
        "support_positions_m": f"i * {preset.spacing} for i = 0..{N_SUPPORTS - 1}",
        "excitation_midspan_m": (EXCITED_BAY + 0.5) * preset.spacing,
        "excitation_sleeper_m": EXCITED_BAY * preset.spacing,
        "force_N": 1.0,
        "lines_per_band": LINES_PER_BAND,
    }


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("tests/reference"))
    parser.add_argument("--tracks", nargs="+", default=["A", "B"], choices=["A", "B"])
    args = parser.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    import rolland

    report = {"rolland": rolland.__version__, "python": platform.python_version(),
              "numpy": np.__version__}
    for name in args.tracks:
        report[name] = make(tracks.PRESETS[name], args.out)
        print(f"track {name} done", file=sys.stderr, flush=True)
    print(json.dumps(report, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
