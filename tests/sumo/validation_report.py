#!/usr/bin/env python3
"""Runs the SUMO agreement cases (the ones CTest runs, tests/sumo/CMakeLists.txt) and writes
docs/validation.md and docs/figures/sumo_validation.png from that one run.

Usage: /usr/bin/python3 tests/sumo/validation_report.py --traad-sim <build>/tools/traad-sim
       (or `make validation`). Needs sumo, netconvert and matplotlib.
"""
import argparse
import pathlib
import shutil
import sys
import tempfile

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

HERE = pathlib.Path(__file__).resolve().parent
ROOT = HERE.parent.parent
sys.path.insert(0, str(HERE))
import sumo_ring  # noqa: E402

# As in tests/sumo/CMakeLists.txt: name, description, run_case keyword arguments.
CASES = [
    ("idm_k1", "IDM, 22 vehicles, 260 m, 4 edges, from rest, K = 1", dict(stepping=0.25)),
    ("idm_k4", "IDM, 22 vehicles, 260 m, 4 edges, from rest, K = 4", dict(stepping=0.025)),
    ("idm_k1_moving", "IDM, 22 vehicles, 260 m, 4 edges, from about 8 m/s, K = 1", dict(stepping=0.25, speed=8.0)),
    ("idm_k4_dense_moving", "IDM, 30 vehicles, 300 m, 12 edges, from about 6 m/s, K = 4",
     dict(stepping=0.025, vehicles=30, length=300.0, edges=12, speed=6.0)),
    ("krauss", "Krauss σ = 0, 22 vehicles, 260 m, 4 edges, from rest", dict(model="krauss")),
    ("krauss_moving", "Krauss σ = 0, 22 vehicles, 260 m, 4 edges, from about 8 m/s", dict(model="krauss", speed=8.0)),
    ("krauss_dense_moving", "Krauss σ = 0, 33 vehicles, 260 m, 12 edges, from about 6 m/s",
     dict(model="krauss", vehicles=33, length=260.0, edges=12, speed=6.0)),
    ("krauss_jammed", "Krauss σ = 0, 36 vehicles (more than fit at s0), 260 m, 12 edges, from about 6 m/s",
     dict(model="krauss", vehicles=36, length=260.0, edges=12, speed=6.0)),
]
# The distribution case (σ > 0): name, description, run_distribution keyword arguments, tolerance.
DISTRIBUTION = ("krauss_sigma05_distribution", "Krauss σ = 0.5, 22 vehicles, 260 m, 4 edges, from rest",
                dict(sigma=0.5, replicas=10, warmup=100.0), 0.01)


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--traad-sim", required=True)
    ap.add_argument("--out", default=str(ROOT / "docs" / "validation.md"))
    args = ap.parse_args()
    if shutil.which("sumo") is None or shutil.which("netconvert") is None:
        print("validation_report: sumo and netconvert are needed (scripts/install-deps.sh --sumo)")
        return 1
    results = []
    with tempfile.TemporaryDirectory() as tmp:
        for name, what, kw in CASES:
            result, series = sumo_ring.run_case(args.traad_sim, pathlib.Path(tmp) / name, steps=3000, **kw)
            results.append((name, what, result, series))
            print(f"{name}: max |dx| {result['max_abs_dx']:.3g} m, max |dv| {result['max_abs_dv']:.3g} m/s")
        dist_name, dist_what, dist_kw, dist_tol = DISTRIBUTION
        dist, dist_series = sumo_ring.run_distribution(args.traad_sim, pathlib.Path(tmp) / dist_name, steps=3000,
                                                       **dist_kw)
        # Sensitivity: the same case with σ = 0.45, to show what a 10 % error in σ does to the moments.
        near = dict(dist_kw, sigma=0.45)
        other, _ = sumo_ring.run_distribution(args.traad_sim, pathlib.Path(tmp) / "sigma045", steps=3000, **near)
        print(f"{dist_name}: mean speed {dist['traad_mean_speed']:.4f} vs {dist['sumo_mean_speed']:.4f} m/s, "
              f"spread {dist['traad_speed_std']:.4f} vs {dist['sumo_speed_std']:.4f} m/s")

    figure = ROOT / "docs" / "figures" / "sumo_validation.png"
    figure.parent.mkdir(parents=True, exist_ok=True)
    fig, (top, middle, bottom) = plt.subplots(3, 1, figsize=(9, 10), sharex=True)
    for name, _, _, series in results:
        t = [s[0] for s in series[1:]]
        top.semilogy(t, [max(s[1], 1e-12) for s in series[1:]], lw=0.8, label=f"{name}: max |Δx|")
        top.semilogy(t, [max(s[2], 1e-12) for s in series[1:]], lw=0.8, ls="--", label=f"{name}: max |Δv|")
    top.axhline(5e-9, color="k", lw=0.6, ls=":", label="FCD rounding (5e-9)")
    top.axhline(1e-5, color="r", lw=0.8, label="target 1e-5")
    top.set_ylabel("traad − SUMO, max over vehicles (m, m/s)")
    top.set_ylim(1e-11, 1e-3)
    top.legend(fontsize=5, ncol=3, loc="upper right")
    for name, _, _, series in results:
        if "moving" not in name:
            continue
        t = [s[0] for s in series]
        middle.fill_between(t, [s[4] for s in series], [s[5] for s in series], alpha=0.2, label=f"{name}: min–max")
        middle.plot(t, [s[3] for s in series], lw=0.8, label=f"{name}: mean")
    middle.set_ylabel("SUMO speed (m/s)")
    middle.legend(fontsize=6, ncol=2)
    t = [s[0] for s in dist_series]
    for label, k, colour in (("traad", 1, "C0"), ("SUMO", 3, "C3")):
        mean = [s[k] for s in dist_series]
        std = [s[k + 1] for s in dist_series]
        bottom.plot(t, mean, lw=0.8, color=colour, label=f"{label}: mean speed")
        bottom.plot(t, [m + 10 * d for m, d in zip(mean, std)], lw=0.6, ls="--", color=colour,
                    label=f"{label}: mean + 10 × spread")
    bottom.axvline(dist["warmup"], color="k", lw=0.6, ls=":", label="end of warm-up")
    bottom.set_xlabel("t (s)")
    bottom.set_ylabel(f"σ = {dist['sigma']:g}: speeds (m/s), {dist['replicas']} seeds")
    bottom.legend(fontsize=6, ncol=2)
    fig.tight_layout()
    fig.savefig(figure, dpi=120)

    version = results[0][2]["sumo_version"]
    k = sumo_ring.KRAUSS
    lines = [
        "# Validation against SUMO",
        "",
        f"Generated by `tests/sumo/validation_report.py` (`make validation`) from one run of the {len(results) + 1}",
        "cases CTest runs under the label `sumo` (`tests/sumo/CMakeLists.txt`); do not edit by hand.",
        "",
        "    /usr/bin/python3 tests/sumo/validation_report.py --traad-sim build/release/tools/traad-sim",
        "",
        f"SUMO: {version} (Debian `sumo`). traad: `traad-sim` with `integrator = sumo`, i.e.",
        "`SumoIdm` + `SumoEuler` (include/traad/models/sumo_idm.hpp, include/traad/integrators/sumo_euler.hpp),",
        "and with `model = krauss`, i.e. `Krauss` + `MapStep` (include/traad/models/krauss.hpp,",
        "include/traad/integrators/map_step.hpp).",
        "",
        "`make test` installs SUMO and runs these cases (CI fails if they are skipped: `.ci/run` sets",
        "`TRAAD_REQUIRE_SUMO=1`). Where SUMO cannot be installed, `tests/sumo_golden/` still holds",
        "the deterministic cases: it replays SUMO's committed FCD traces (`tests/sumo/golden/`, every",
        "100th state, written by `sumo_ring.py --golden FILE`) through `SumoIdm` + `SumoEuler` and",
        "`Krauss` + `MapStep` from the library directly, within the same 1e-5 m and m/s.",
        "",
        "## What is compared",
        "",
        "`tests/sumo/sumo_ring.py` writes a single-lane ring for SUMO — E straight-drawn edges of equal",
        "declared length, nodes on a circle, `netconvert --no-internal-links` (so vehicles pass from edge",
        "to edge without a junction lane), one vehicle type, every vehicle departing at t = 0 at its given",
        "position and speed — and runs `sumo --step-length 0.1 --precision 8 --fcd-output`. The vehicle",
        "type is either `carFollowModel=\"IDM\"` with FLOW's parameters (v0 = 30 m/s as the lane speed,",
        "T = 1 s, a = 1, b = 1.5 m/s², δ = 4, s0 = 2 m, l = 5 m, emergencyDecel 9 m/s², maxSpeed",
        f"55.55 m/s) or `carFollowModel=\"Krauss\"` with SUMO's passenger car (accel {k['a']}, decel {k['b']},",
        f"emergencyDecel {k['be']} m/s², tau {k['tau']} s, minGap {k['s0']} m, length {k['l']} m, maxSpeed and lane",
        f"speed {k['vmax']} m/s), both with speedFactor 1 and speedDev 0. The same ring (its length the sum",
        "of the lane lengths netconvert wrote; it rounds them to 1e-2 m) and the same initial state go",
        "to traad-sim. Positions are compared as unwrapped arc lengths, rebuilt from FCD's lane and lane",
        "position; speeds directly; at every one of the 3001 states (t = 0 … 300 s) and for every vehicle.",
        "",
        "K is SUMO's number of IDM sub-steps, max(1, int(dt/stepping + 0.5)): stepping 0.25 s (SUMO's",
        "default) gives K = 1 at dt = 0.1 s, stepping 0.025 s gives K = 4.",
        "",
        "## Trace agreement (IDM, and Krauss with σ = 0; 3000 steps of 0.1 s)",
        "",
        "| case | max abs Δx (m) | RMS Δx (m) | max abs Δv (m/s) | RMS Δv (m/s) | Δx, Δv at t = 300 s | stopped vehicle-states | speeds at 300 s (m/s) |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for name, what, r, _ in results:
        lines.append(
            f"| `{name}`: {what} | {r['max_abs_dx']:.2e} | {r['rms_dx']:.2e} | {r['max_abs_dv']:.2e} | "
            f"{r['rms_dv']:.2e} | {r['final_max_abs_dx']:.1e}, {r['final_max_abs_dv']:.1e} | "
            f"{r['stopped_vehicle_states']} | {r['final_speed_min']:.2f} – {r['final_speed_max']:.2f} |")
    worst_x = max(r["max_abs_dx"] for _, _, r, _ in results)
    worst_v = max(r["max_abs_dv"] for _, _, r, _ in results)
    far = max(r["max_position"] for _, _, r, _ in results)
    warned = {name: len(r["sumo_warnings"]) for name, _, r, _ in results if r["sumo_warnings"]}
    lines += [
        "",
        f"The largest differences in any case are {worst_x:.3e} m and {worst_v:.3e} m/s, against the target",
        "of 1e-5. FCD prints 8 decimals, so SUMO's own output is rounded by up to 5e-9: positions agree",
        f"within that plus {max(worst_x - 5e-9, 0.0):.1e} m and speeds within it plus {max(worst_v - 5e-9, 0.0):.1e} m/s,",
        f"floating-point round-off (traad's unwrapped positions reach {far:.0f} m, SUMO's are lane positions).",
        "The two simulators do the same arithmetic, operation for operation, through 3000 steps (the",
        "`stopped vehicle-states` column counts vehicle-steps at a standstill). The dense Krauss cases",
        "start with gaps below minGap and closing speeds: SUMO reports emergency braking there",
        f"({', '.join(f'{n}: {c} warnings' for n, c in warned.items()) or 'no warnings'}), and traad follows it.",
        "In `krauss_jammed` 36 vehicles need 36 × (l + s0) = 270 m of a 260 m ring, so all end closer than",
        "s0 to their leaders, creeping to a standstill (the gridlock SUMO's Krauss produces there).",
        "",
        f"## Krauss with σ = {dist['sigma']:g}: agreement in distribution",
        "",
        "SUMO and traad draw their dawdling numbers from different generators (SUMO's Mersenne twister,",
        "traad's counter-based `uniform_draw`), so their traces part after the first draw; what must agree",
        f"is the distribution of speeds. `{DISTRIBUTION[0]}` ({DISTRIBUTION[1]}) runs",
        f"each simulator with {dist['replicas']} seeds; each run is reduced to the time average, over",
        f"{dist['warmup']:g} s <= t <= 300 s, of the mean and of the standard deviation (\"spread\") of the",
        "vehicles' speeds. The table gives the average over the seeds ± its standard error.",
        "",
        "| quantity | traad | SUMO | relative difference | tolerance |",
        "|---|---|---|---|---|",
    ]
    for what, label in (("mean_speed", "mean speed (m/s)"), ("speed_std", "spread of speeds (m/s)")):
        lines.append(
            f"| {label} | {dist[f'traad_{what}']:.5f} ± {dist[f'traad_{what}_se']:.5f} | "
            f"{dist[f'sumo_{what}']:.5f} ± {dist[f'sumo_{what}_se']:.5f} | {dist[f'rel_diff_{what}']:.3%} | "
            f"{DISTRIBUTION[3]:.0%} |")
    lines += [
        "",
        f"The tolerance of {DISTRIBUTION[3]:.0%} (CTest's) is several times the seeds' standard errors (relative",
        f"{dist['traad_mean_speed_se'] / dist['traad_mean_speed']:.1e} and {dist['traad_speed_std_se'] / dist['traad_speed_std']:.1e}"
        " for traad). What it can detect: the same case with",
        f"σ = {other['sigma']:g} gives, in SUMO, a mean speed of {other['sumo_mean_speed']:.5f} m/s"
        f" ({(other['sumo_mean_speed'] - dist['sumo_mean_speed']) / dist['sumo_mean_speed']:+.2%}) and a spread of",
        f"{other['sumo_speed_std']:.5f} m/s ({(other['sumo_speed_std'] - dist['sumo_speed_std']) / dist['sumo_speed_std']:+.1%}),"
        f" and traad {other['traad_mean_speed']:.5f} and {other['traad_speed_std']:.5f} m/s: the spread is the sharp test,",
        "the mean speed (which dawdling lowers only a little on this ring) the loose one. The bottom panel of",
        "the figure shows the seed-averaged mean speed and spread over time for both simulators.",
        "",
        "![traad − SUMO over time, SUMO's speeds, and the σ > 0 speed distributions](figures/sumo_validation.png)",
        "",
        "## What makes them agree",
        "",
        "- The IDM loop exactly as `MSCFModel_IDM::_v`: s* = s0 + max(0, u T + u (u − v_l)/(2√(ab))),",
        "  the gap floored at 0.001 m, (u/v0)^δ, u = max(0, u + acc dt/K), the gap reduced by",
        "  max(0, (u − v_l) dt/K) between sub-steps; the free speed is the same loop with a 10⁶ m gap,",
        "  v_l = v0 and no s0, and the vehicle takes the smaller of follow and free speed.",
        "- The power: SUMO calls `pow(u/v0, δ)`. For δ = 4 (these cases) traad computes x⁴ by default",
        "  as a double-double square, correctly rounded and inline (so its vehicle loop vectorises),",
        "  where glibc's pow(x, 4.0) misrounds about 0.08 % of its results by one ulp: traad's power",
        "  and SUMO's differ by 1 ulp in about one call in 1200. Such a difference is far below an ulp",
        "  of u + acc dt/K, so it rarely reaches a speed (on a 22-vehicle ring from rest, K = 1 and 4,",
        "  3000 steps of traad gave the same bits with either power). `SumoIdmParameters::libm_power = true`",
        "  restores `std::pow` exactly as SUMO calls it.",
        "- SUMO's `finalizeSpeed`: v' = max(vMin, min(v + ((v0 − v)/dt) dt, min(v + a dt, maxSpeed), vPos))",
        "  with vMin = min(max(v − D dt, 0), max(vPos, max(v − b_e dt, 0))), D = max(b, min(b_e, 1.5)) for",
        "  the IDM and D = b for Krauss; Krauss's dawdling on that upper bound, floored at vMin.",
        "- Krauss's follow speed as `MSCFModel::maximumSafeFollowSpeed` computes it: the exact discrete-time",
        "  stop speed for the gap plus the leader's brake gap when the gap beyond minGap is >= 0, braking at",
        "  b_e when it is negative, and — when that asks for more than b — the emergency refinement:",
        "  the deceleration of `calculateEmergencyDeceleration` times 1.2, kept between b and the asked one.",
        "  Without the refinement the moving and dense Krauss cases part from SUMO at the first step",
        "  (traad braked at b_e where SUMO braked at b: 0.45 m/s apart after 0.1 s).",
        "- SUMO's vehicle sets a next speed below NUMERICAL_EPS_SPEED = 1e-4 dt (1e-5 m/s) to 0",
        "  (`MSVehicle::executeMove`); without it the dense Krauss case, whose vehicles creep up to",
        "  standing leaders, differs by 1.4e-5 m/s and 2.9e-5 m.",
        "- A synchronous update (all speeds from the previous state) and x' = x + v' dt.",
        "- The ring length SUMO really simulates: netconvert's rounded lane lengths, not the declared ones",
        "  (300 m in 9 edges of a declared 33.333… m is a 299.97 m ring in SUMO).",
        "",
        "## Not covered",
        "",
        "- SUMO's free-speed branch for a vehicle faster than its limit (it brakes over a distance that",
        "  depends on its lane layout): `SumoIdm::check_speeds` refuses such states for the IDM; the",
        "  Krauss cases start below the limit.",
        "- SUMO's look-ahead across edges (MSVehicle::planMoveInternal) is limited: a leader several edges",
        "  ahead may go unseen where traad's ring always sees it. The cases here keep every edge occupied",
        "  (about 5.5, 3 and 2.5 vehicles per edge).",
        "- `SumoIdm` does not apply SUMO's standstill snap (speeds below 1e-4 dt); the IDM cases here never",
        "  produce such speeds (SUMO's IDM clamps u at 0 exactly), so they agree without it.",
        "- Per-vehicle speed factors (speedDev > 0) and a leader of another vehicle type (apparentDecel ≠ decel).",
        "",
    ]
    pathlib.Path(args.out).write_text("\n".join(lines))
    print(f"wrote {args.out} and {figure}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
