"""The validation of the named schemes side by side: errors with the run time beside each.

    python scripts/validation/schemes.py [--results scripts/validation/results]

Reads the JSON summaries that ``hydrostatic.py``, ``droplet.py`` and ``dam_break.py`` wrote into
the results folder (each names its scheme), checks each against its criterion and writes
``schemes.json`` there: one row per (case, scheme, quantity) with the value, the criterion, whether
it is met, the run's wall time and the command that reproduces it.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

from mpscupy.validation.droplet import equimolar_radius

TOL = 0.05  # every criterion: within 5% of the reference

#: earlier runs, from before the named schemes, of the ``capillary`` scheme's options with eq. 8's
#: density source (the drop scene's then defaults, sym gradient and ghost surface with the density
#: source, plus the stress CSF at the capillary step 0.25): file -> (date, CPU)
#: (docs/results/validation.md)
EARLIER_CAPILLARY = {
    "droplet_3d_R10_numpy_circle_surface_tension_model-csf_csf_form-stress_capillary_safety-0.25.json": (
        "2026-12-14",
        "Intel Xeon @ 2.60GHz",
    ),
    "droplet_3d_R13_numpy_circle_surface_tension_model-csf_csf_form-stress.json": ("2026-12-17", "CPU"),
}


def interior_period(peaks_at_t: list[float]) -> float:
    """The period (in T) from the maxima after the start's crest (t > T/4), as ``maxima_period``
    takes them now; runs written before that rule listed the start's crest too."""
    inner = [t for t in peaks_at_t if t > 0.25]
    return (inner[-1] - inner[0]) / (len(inner) - 1) if len(inner) >= 2 else math.nan


def _cmd(script: str, args: str, params: dict) -> str:
    sets = "".join(f" --set {k}={v}" for k, v in params.items())
    return f"python scripts/validation/{script} {args}{sets}".rstrip()


def _row(
    case: str,
    scheme: str,
    quantity: str,
    value: float,
    criterion: str,
    ok: bool | None,
    wall: float,
    cmd: str,
) -> dict:
    return dict(
        case=case,
        scheme=scheme,
        quantity=quantity,
        value=None if value is None or not math.isfinite(value) else value,
        criterion=criterion,
        met=None if ok is None else bool(ok),
        wall_seconds=wall,
        command=cmd,
    )


def hydrostatic_rows(d: dict) -> list[dict]:
    case = f"hydrostatic {d['dim']}D, {d['layers']} layers, {d['width_l0']} l0 wide, {d['t_end']:g} s"
    cmd = _cmd(
        "hydrostatic.py",
        f"--dim {d['dim']} --layers {d['layers']} --width {d['width_l0']} --t-end {d['t_end']:g}",
        d["params"],
    )
    w, s = d["wall_seconds"], d["scheme"]
    err = d["max_rel_error_below_top3"] if d["all_particles_inside_tank"] else math.inf
    return [
        _row(
            case,
            s,
            "max |p - rho g (H - y)| / rho g (H - y), below the top 3 layers",
            err,
            "< 5%",
            err < TOL,
            w,
            cmd,
        ),
        _row(
            case,
            s,
            "rms speed / sqrt(g l0), second half",
            d["rms_speed_over_sqrt_gl0"],
            "bounded",
            None,
            w,
            cmd,
        ),
        _row(
            case,
            s,
            "kinetic energy, last quarter / third quarter",
            d["kinetic_energy_growth"],
            "no growth",
            None,
            w,
            cmd,
        ),
    ]


def equimolar_over_r(summary: dict, dim: int, res: float) -> float:
    """R_e/R of a run (``equimolar_radius``): recorded by runs since the theory took R_e, else
    from the run's particle count, which every summary holds."""
    if "equimolar_radius_over_R" in summary:
        return summary["equimolar_radius_over_R"]
    return equimolar_radius(summary["n"], 1.0 / res, dim)


def droplet_rows(d: dict) -> list[dict]:
    dim, res, s = d["dim"], d["resolution"], d["scheme"]
    case = f"drop {dim}D, R/l0 = {res:g}"
    args = f"--dim {dim} --resolution {res:g}"
    if d.get("periods", 3.0) != 3.0:
        args += f" --periods {d['periods']:g}"
    out = []
    if "laplace" in d:
        lap = d["laplace"]
        cmd = _cmd("droplet.py", args + " --only circle", d["params"])
        # against sigma/R_e (2 sigma/R_e in 3D): runs before R_e recorded the ratio to the nominal R
        v = (
            lap["ppe_ratio"]
            if "equimolar_radius_over_R" in lap
            else lap["ppe_ratio"] * equimolar_over_r(lap, dim, res)
        )
        out.append(
            _row(
                case,
                s,
                "resting PPE pressure / Laplace at R_e",
                v,
                "1 +- 5%",
                abs(v - 1) < TOL,
                lap["wall_seconds"],
                cmd,
            )
        )
        if "ppe_ratio_block_sem" in lap:
            # the window's standard error from block means (runs since it was recorded)
            out[-1]["standard_error"] = lap["ppe_ratio_block_sem"]
    if "oscillation" in d:
        o = d["oscillation"]
        cmd = _cmd("droplet.py", args + " --only ellipse", d["params"])
        fitted = "fit_ratio" in o
        # the theory's period at R_e: T scales as R^(3/2)
        scale = 1.0 if fitted else equimolar_over_r(o, dim, res) ** -1.5
        if fitted:
            v = o["fit_ratio"]
            ok = v == v and abs(v - 1) < TOL
            out.append(
                _row(
                    case, s, "n = 2 period / theory at R_e (D, fit)", v, "1 +- 5%", ok, o["wall_seconds"], cmd
                )
            )
            v = o["extent_fit_ratio"]
            out.append(
                _row(
                    case,
                    s,
                    "n = 2 period / theory at R_e (x-extent, fit)",
                    v,
                    "reported",
                    None,
                    o["wall_seconds"],
                    cmd,
                )
            )
        for key, label in (
            ("peaks_at_T", "n = 2 period / theory at R_e (x-extent, maxima)"),
            ("moment_peaks_at_T", "n = 2 period / theory at R_e (D, maxima)"),
        ):
            v = interior_period(o[key]) * scale
            ok = v == v and abs(v - 1) < TOL
            crit, ok = ("reported", None) if fitted else ("1 +- 5%", ok)
            out.append(_row(case, s, label, v, crit, ok, o["wall_seconds"], cmd))
    if "square" in d:
        q = d["square"]
        cmd = _cmd("droplet.py", args + " --only square", d["params"])
        ok = q["ejected"] == 0 and q["outline_ratio_mean"] < 1.1
        out.append(
            _row(
                case,
                s,
                "square: outline max/min radius (ejected)",
                q["outline_ratio_mean"],
                "< 1.1, none ejected",
                ok,
                q["wall_seconds"],
                cmd,
            )
        )
        out[-1]["ejected"] = q["ejected"]
    return out


def dam_break_rows(d: dict) -> list[dict]:
    case = f"dam break {d['dim']}D, a/l0 = {d['resolution']}"
    cmd = _cmd("dam_break.py", f"--dim {d['dim']} --resolution {d['resolution']}", d["params"])
    w, s = d["wall_seconds"], d["scheme"]
    h = d["height_rms_rel_vs_martin_moyce"]
    return [
        _row(case, s, "wall height RMS vs Martin & Moyce", h, "< 5%", h < TOL, w, cmd),
        _row(
            case,
            s,
            "front RMS vs PySPH EDAC (inviscid)",
            d["front_rms_rel_vs_pysph"],
            "<= 2.3%",
            d["front_rms_rel_vs_pysph"] <= 0.0235,
            w,
            cmd,
        ),
        _row(
            case,
            s,
            "front RMS vs Martin & Moyce",
            d["front_rms_rel_vs_martin_moyce"],
            "reported",
            None,
            w,
            cmd,
        ),
        _row(
            case,
            s,
            "front lag vs Martin & Moyce (T)",
            d["front_lag_vs_martin_moyce"],
            "reported",
            None,
            w,
            cmd,
        ),
        _row(
            case,
            s,
            "front RMS vs Martin & Moyce, lagged",
            d["front_rms_rel_vs_martin_moyce_lagged"],
            "reported",
            None,
            w,
            cmd,
        ),
        _row(
            case,
            s,
            "front RMS vs Koshizuka & Oka",
            d["front_rms_rel_vs_koshizuka_oka"],
            "reported",
            None,
            w,
            cmd,
        ),
    ]


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--results", default="scripts/validation/results")
    args = ap.parse_args()
    folder = Path(args.results)
    rows: list[dict] = []
    for path in sorted(folder.glob("*.json")):
        if path.name == "schemes.json":
            continue
        d = json.loads(path.read_text())
        if d.get("jitter", 0.0) > 0.0:
            continue  # a member of a round-off ensemble (validation_schemes.md), not a scheme's row
        earlier = EARLIER_CAPILLARY.get(path.name)
        if earlier is not None:
            # the scheme's source then: eq. 8's density source
            d = {**d, "scheme": "capillary", "params": {"ppe_source": "density", "source_gamma": "0.01"}}
        elif "scheme" not in d:
            continue  # a run from before the named schemes, of options that no scheme has
        if any(k != "scheme" for k in d.get("params", {})):
            # a variant: the scheme with options overridden, named so that it reads as one
            sets = ", ".join(f"{k}={v}" for k, v in d["params"].items() if k != "scheme")
            d = {**d, "scheme": f"{d['scheme']} ({sets})"}
        if path.name.startswith("hydrostatic"):
            new = hydrostatic_rows(d)
        elif path.name.startswith("droplet"):
            new = droplet_rows(d)
        elif path.name.startswith("dam_break"):
            new = dam_break_rows(d)
        else:
            continue
        # the backend from the file's name (every script writes it there); a cupy row's command
        # reproduces it on cupy
        backend = "cupy" if "_cupy_" in path.name else "numpy"
        for r in new:
            r["source"] = path.name
            r["backend"] = backend
            if backend != "numpy":
                r["command"] += f" --backend {backend}"
            if earlier is not None:
                r["earlier_run"] = dict(zip(("date", "cpu"), earlier))
        rows += new
    (folder / "schemes.json").write_text(json.dumps(rows, indent=1))
    for r in rows:
        v = "-" if r["value"] is None else f"{r['value']:.4g}"
        print(
            f"{r['case']:28s} {r['scheme']:10s} {r['backend']:5s} {r['quantity'][:50]:50s} {v:>9s} "
            f"{r['criterion']:>18s} "
            f"{'-' if r['met'] is None else 'met' if r['met'] else 'NOT met':8s} {r['wall_seconds']:8.0f} s"
        )


if __name__ == "__main__":
    main()
