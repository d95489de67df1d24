#!/usr/bin/env python3
"""The graded-sediment validation report (MODEL.md §18): the bimodal bed
against §18d's reference figures, then sand–gravel mixtures across Wilcock &
Crowe's (2003) range, with and without hiding.

One command, from the repository root:

    cargo build --release
    python3 analysis/graded/reproduce.py

It runs the sweep of `analysis/graded/plan.toml` (preset `graded`, the
viewer channels off and 120 s of MPT by `config.toml`), analyses it per case
with `bedload analyse --by case` (the first 20 s of MPT skipped), and writes
`analysis/graded/output/` (tables, SVG figures) and `analysis/graded/REPORT.md`.
Python's standard library reads the analyser's outputs: every per-class value
and every Wilcock & Crowe value (φ, W*, τ_rm, the equal-mobility ratio) is the
analyser's. Nothing is tuned to the relation.

Options: --bedload PATH (default target/release/bedload), --work DIR for the
logs (default /tmp/bedload-graded; not kept in the repository), --out DIR,
--report FILE, --jobs N, --skip S (MPT spin-up dropped, s), --write-plan
(probe each mixture's τ_rm with a short run, write plan.toml and stop), and,
for a quick slice (the test suite runs one): --cases NAME,NAME --seeds 1
--set key=value (extra overrides for every case, e.g. shorter durations).
"""

from __future__ import annotations

import argparse
import csv
import importlib.util
import json
import math
import os
import re
import shutil
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent.parent

SEEDS = [1, 2, 3]
SKIP_S = 20.0
# The paper's constants (MODEL.md §9; the graded preset keeps them)
S, G = 2.60, 9.81

# The bimodal case of §18d: the preset `graded` at the reference's bed row. The preset's own
# sizing sets L_t from its N (round(n_float)), which moves with the SPT stage's ū_p; at
# L_t = 0.2 m the row is the reference's 50 + 13 spheres, L = 0.204 m.
BIMODAL = ("bimodal", ["sizing.length=0.2"])

# The mixtures: one gravel framework (4, 8, 16 mm at 0.35/0.40/0.25 of the gravel) with sand
# (0.5 and 1 mm at 0.4/0.6 of the sand) added, as Wilcock & Crowe's flume mixtures were one
# gravel with increasing sand; and a three-class bed. (name, [(d_i m, F_i)], label)
GRAVEL = [(0.004, 0.35), (0.008, 0.40), (0.016, 0.25)]


def sand_gravel(fs: float) -> list[tuple[float, float]]:
    return [(0.0005, 0.4 * fs), (0.001, 0.6 * fs)] + [(d, (1 - fs) * f) for d, f in GRAVEL]


MIXTURES = [
    ("s10", sand_gravel(0.10), "0.5–16 mm, 5 classes, sand 10 %"),
    ("s20", sand_gravel(0.20), "0.5–16 mm, 5 classes, sand 20 %"),
    ("s35", sand_gravel(0.35), "0.5–16 mm, 5 classes, sand 35 %"),
    ("t25", [(0.001, 0.25), (0.004, 0.45), (0.016, 0.30)], "1/4/16 mm, 3 classes, sand 25 %"),
]
# τ/τ_rm targets (Wilcock & Crowe's τ_rm of the realised row); u* = sqrt(target·τ_rm/ρ)
TARGETS = [1.0, 2.0, 3.0, 4.0]
HIDINGS = ["egiazaroff", "none"]
# every mixture's bed row: L_t and the initial N (the bed sets N after; 20 s are skipped)
MIX_LENGTH = 0.4
MIX_N0 = 2
PROBE_U = 0.05

# §18d's reference figures (the independent implementation, seeds 1–2, 100 s after 20 s):
# (key, label, low, high, kind): kind "seeds" is the range of its two seeds, "value" one printed
# value (low–high its rounding: "about 53,000" is taken to the hundred, "about 2,900" to the ten).
REFERENCE = [
    ("n_total", "⟨N⟩", 54, 56, "seeds"),
    ("n_coarse", "⟨N_i⟩ of the coarse (8 mm)", 0.36, 0.56, "seeds"),
    ("n_fine", "⟨N_i⟩ of the fines (2 mm)", None, None, "seeds"),
    ("cand_fine", "candidates per s, fines (λ_i)", 40.55, 40.65, "value"),
    ("cand_coarse", "candidates per s, coarse (λ_i)", 1.015, 1.025, "value"),
    ("blocked_fine", "blocked fraction, fines", 0.15, 0.16, "seeds"),
    ("blocked_coarse", "blocked fraction, coarse", 0.67, 0.74, "seeds"),
    ("residence_fine", "residence of the fines, s (mean)", 1.52, 1.54, "seeds"),
    ("step_fine", "step of the fines, d_i (mean)", 665, 672, "seeds"),
    ("hop_length_fine", "hop length of the fines, d_i", 44.35, 44.45, "value"),
    ("hop_height_fine", "hop height of the fines, d_i", 2.95, 3.05, "value"),
    ("w_fine", "W_i* of the fines", 9.9, 10.2, "seeds"),
    ("w_coarse", "W_i* of the coarse", 0.9, 1.5, "seeds"),
    ("wr_fine", "W_i*/W*(W&C), fines", 4.8, 4.9, "seeds"),
    ("wr_coarse", "W_i*/W*(W&C), coarse", 0.8, 1.3, "seeds"),
    ("phi_fine", "φ of the fines", 6.65, 6.75, "value"),
    ("phi_coarse", "φ of the coarse", 4.35, 4.45, "value"),
    ("emr", "equal-mobility ratio", 0.50, 0.55, "seeds"),
    ("hidden_arc", "hidden-arc rebounds per run", 133, 158, "seeds"),
    ("hidden_arc_share", "hidden-arc rebounds / bed contacts of the run", 0.0025, 0.0035, "value"),
    ("bed_contacts", "bed contacts in the 100 s analysed", 52950, 53050, "value"),
    ("overlap_pairs", "overlapping pair-steps per run", 437, 582, "seeds"),
    ("inside_envelope", "contacts from inside the envelope per run", 2895, 2905, "value"),
]


def load_atlas():
    """The atlas's SVG helpers (one figure style for both reports)."""
    spec = importlib.util.spec_from_file_location("atlas_reproduce", HERE.parent / "atlas" / "reproduce.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


ATLAS = load_atlas()
fmt = ATLAS.fmt
mean_sd = ATLAS.mean_sd
read_csv = ATLAS.read_csv


def mean_diameter(classes: list[tuple[float, float]]) -> float:
    """The nominal d_m = Σ F_i·d_i (MODEL.md §18a), the sizing's d."""
    return sum(d * f for d, f in classes)


def classes_override(classes: list[tuple[float, float]]) -> str:
    return "sediment.classes=[" + ",".join(f"{{diameter={d:g},bed_fraction={f:.6g}}}" for d, f in classes) + "]"


def mixture_base(classes: list[tuple[float, float]], u_star: float) -> list[str]:
    """A mixture's overrides at shear velocity u*: the class table, the flow, the sizing's
    τ* = u*²/((s − 1)·g·d_m) (as the preset keeps it), and L_t and the initial N set."""
    tau_star = u_star ** 2 / ((S - 1) * G * mean_diameter(classes))
    return [classes_override(classes), f"flow.shear_velocity={u_star:g}", f"sizing.tau_star={tau_star:.6g}",
            f"sizing.length={MIX_LENGTH:g}", f"sizing.n_particles={MIX_N0}"]


def case_name(mix: str, target: float, hiding: str) -> str:
    return f"{mix}-t{target:g}-{hiding}"


def parse_case(name: str) -> tuple[str, float, str] | None:
    if name == BIMODAL[0]:
        return None
    mix, t, hiding = name.split("-", 2)
    return mix, float(t[1:]), hiding


def design_u_stars(ustars: dict) -> None:
    for mix, _, _ in MIXTURES:
        for t in TARGETS:
            if (mix, t) not in ustars:
                sys.exit(f"plan.toml: no u* for mixture {mix} at τ/τ_rm = {t:g}: run with --write-plan")


def plan_text(ustars: dict, tau_rm: dict, cases: set[str] | None = None, seeds: list[int] | None = None,
              extra: list[str] = ()) -> str:
    """The report's sweep plan (or a slice of it) at the probed shear velocities."""
    lines = [
        "# The graded-sediment report, written by analysis/graded/reproduce.py --write-plan.",
        "# Preset `graded`; config.toml sets 120 s of MPT and turns the viewer channels off.",
        "# Each mixture's u* gives its τ/τ_rm target against Wilcock & Crowe's τ_rm of the realised",
        "# bed row (probed with a short run: the row depends on the class table and L_t only).",
        "# Run: python3 analysis/graded/reproduce.py",
        'preset = "graded"',
        'config = "config.toml"',
        f"seeds = {seeds or SEEDS}",
    ]

    def add(name: str, over: list[str], comment: str = "") -> None:
        if cases is not None and name not in cases:
            return
        lines.extend(["", "[[cases]]"] + ([f"# {comment}"] if comment else []) + [f'name = "{name}"'])
        lines.append("overrides = [" + ", ".join(json.dumps(o, ensure_ascii=False) for o in over + list(extra)) + "]")

    add(BIMODAL[0], BIMODAL[1], "MODEL.md §18d's bimodal bed at the reference's row")
    for mix, classes, _ in MIXTURES:
        for t in TARGETS:
            u = ustars[(mix, t)]
            for h in HIDINGS:
                add(case_name(mix, t, h), mixture_base(classes, u) + [f"sediment.hiding={h}"],
                    f"τ_rm = {tau_rm[mix]:.6g} Pa (probed), target τ/τ_rm = {t:g}")
    return "\n".join(lines) + "\n"


def plan_values(plan_path: Path) -> tuple[dict, dict]:
    """The u* of every mixture and target, and each mixture's probed τ_rm, from plan.toml (the
    lines this script writes; the whole text is then compared with the plan it would write)."""
    ustars, tau_rm = {}, {}
    comment, name = None, None
    for line in plan_path.read_text().splitlines():
        if line.startswith("# τ_rm = "):
            comment = float(line.split("=", 1)[1].split()[0])
        elif line.startswith("name = "):
            name = line.split("=", 1)[1].strip().strip('"')
        elif line.startswith("overrides = ") and name:
            p = parse_case(name)
            u = re.search(r'"flow\.shear_velocity=([-0-9.e]+)"', line)
            if p and u:
                ustars[(p[0], p[1])] = float(u.group(1))
                if comment is not None:
                    tau_rm[p[0]] = comment
            comment, name = None, None
    return ustars, tau_rm


def run(cmd: list, quiet: bool = False) -> None:
    if not quiet:
        print("$", " ".join(str(c) for c in cmd), flush=True)
    subprocess.run([str(c) for c in cmd], check=True,
                   stdout=subprocess.DEVNULL if quiet else None)


def probe(bedload: str, work: Path) -> tuple[dict, dict]:
    """Each mixture's τ_rm from the analyser (a 0.1-s run at u* = PROBE_U): the bed row's counts
    follow from the class table and L_t, not from u* or the seed, so τ_rm is the run's."""
    ustars, tau_rm = {}, {}
    pdir = work / "probe"
    pdir.mkdir(parents=True, exist_ok=True)
    for mix, classes, _ in MIXTURES:
        log = pdir / f"{mix}.mcap"
        sets = mixture_base(classes, PROBE_U) + ["spt.duration=1", "mpt.duration=0.1", "log.scene=false"]
        run([bedload, "record", "--preset", "graded", "--seed", "1", "-o", log, "--force"]
            + [x for s in sets for x in ("--set", s)], quiet=True)
        run([bedload, "analyse", log, "-o", pdir / mix, "--skip", "0", "--stage", "mpt", "--plots", "none"], quiet=True)
        g = json.loads((pdir / mix / "summary.json").read_text())["logs"][0]["stages"]["mpt"]["graded"]
        tau_rm[mix] = g["tau_rm"]
        for t in TARGETS:
            ustars[(mix, t)] = float(f"{PROBE_U * math.sqrt(t / g['tau_over_tau_rm']):.4g}")
        print(f"{mix}: τ_rm = {g['tau_rm']:.4g} Pa, F_s' = {g['sand_fraction']:.3f}, d_g' = {1e3 * g['d_g_realised']:.3f} mm")
    return ustars, tau_rm


# ---------------------------------------------------------------------------

def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--bedload", default=str(ROOT / "target" / "release" / "bedload"))
    ap.add_argument("--work", default="/tmp/bedload-graded")
    ap.add_argument("--out", default=str(HERE / "output"))
    ap.add_argument("--report", default=str(HERE / "REPORT.md"))
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--write-plan", action="store_true")
    ap.add_argument("--cases", default=None, help="comma-separated case names (a slice)")
    ap.add_argument("--seeds", default=None, help="comma-separated seeds (a slice)")
    ap.add_argument("--set", action="append", default=[], help="extra override for every case")
    ap.add_argument("--skip", type=float, default=SKIP_S, help="MPT spin-up dropped, s")
    args = ap.parse_args()

    work = Path(args.work)
    work.mkdir(parents=True, exist_ok=True)
    plan_path = HERE / "plan.toml"
    if args.write_plan:
        ustars, tau_rm = probe(args.bedload, work)
        plan_path.write_text(plan_text(ustars, tau_rm))
        print(f"wrote {plan_path}")
        return 0
    ustars, tau_rm = plan_values(plan_path)
    design_u_stars(ustars)
    if plan_path.read_text() != plan_text(ustars, tau_rm):
        sys.exit(f"{plan_path} is not the plan this script writes: run it with --write-plan")

    t0 = time.time()
    load0 = os.getloadavg()
    if args.cases or args.seeds or args.set:
        keep = set(args.cases.split(",")) if args.cases else None
        seeds = [int(x) for x in args.seeds.split(",")] if args.seeds else None
        text = plan_text(ustars, tau_rm, keep, seeds, args.set)
        if keep is not None and text.count("[[cases]]") != len(keep):
            sys.exit(f"--cases {args.cases}: not every name is a case of the report")
        plan_path = work / "plan.toml"
        plan_path.write_text(text)
        shutil.copy(HERE / "config.toml", work / "config.toml")
    sweep = work / "sweep"
    cmd = [args.bedload, "sweep", plan_path, "--out", sweep, "--jobs", str(args.jobs), "--quiet"]
    print("$", " ".join(str(c) for c in cmd), flush=True)
    code = subprocess.run([str(c) for c in cmd]).returncode
    t_sweep = time.time() - t0
    if not (sweep / "manifest.csv").exists():
        sys.exit(f"bedload sweep exited with {code} and wrote no manifest")
    every = read_csv(sweep / "manifest.csv")
    rows = [r for r in every if r["status"] == "ok"]
    failed = [r for r in every if r["status"] != "ok"]
    if failed:
        print(f"{len(failed)} of {len(every)} runs failed (listed in the report); the rest are analysed", flush=True)
    if not rows:
        sys.exit("no run of the sweep completed")
    analysis = work / "analysis"
    if analysis.exists():
        shutil.rmtree(analysis)
    with open(work / "analyse.log", "w") as log:
        cmd = [args.bedload, "analyse", sweep / "manifest.csv", "--by", "case", "-o", analysis,
               "--skip", repr(args.skip), "--stage", "mpt", "--plots", "none"]
        print("$", " ".join(str(c) for c in cmd), f"> {work / 'analyse.log'}", flush=True)
        code = subprocess.run([str(c) for c in cmd], stdout=log).returncode
    # 3: results written, flagged partial (the report says which logs)
    if code not in (0, 3):
        sys.exit(f"bedload analyse exited with {code} (see {work / 'analyse.log'})")
    t_total = time.time() - t0
    load1 = os.getloadavg()

    out = Path(args.out)
    if out.exists():
        shutil.rmtree(out)
    out.mkdir(parents=True)
    logs = collect(rows, analysis)
    write_tables(logs, out)
    write_failed(failed, out)
    report = build_report(logs, failed, out, Path(args.report).parent, t_sweep, t_total, load0, load1, args)
    Path(args.report).write_text(report)
    print(f"wrote {args.report} and {out}/ in {t_total:.0f} s (sweep {t_sweep:.0f} s); "
          f"load average {load0[0]:.1f} at the start, {load1[0]:.1f} at the end ({os.cpu_count()} cores)")
    return 0


# ---------------------------------------------------------------------------
# Per log

CLASS_KEYS = ["diameter_m", "size_ratio", "fraction", "n_mean", "q", "share", "share_over_fraction", "w_star",
              "wc_phi", "wc_w_star", "wc_share_over_fraction", "w_star_over_wc",
              # the exchange statistics per class (absent from an analyser without them)
              "entrainments", "blocked", "capped", "entrained_per_s", "blocked_fraction", "deposited_per_s", "lives", "residence_mean_s",
              "residence_median_s", "step_length_mean_d", "step_length_median_d", "hop_count",
              "hop_length_mean_d", "hop_height_mean_d", "hop_duration_mean_s"]
MIX_KEYS = ["d_m_realised", "d_g_realised", "sand_fraction", "total_q", "u_star", "tau_rm", "tau_over_tau_rm",
            "equal_mobility_ratio", "wc_equal_mobility_ratio"]
COUNTERS = ["rebound_hidden_arc", "contacts_inside_envelope", "overlap_pairs"]


def num(x) -> float:
    return float(x) if isinstance(x, (int, float)) and not isinstance(x, bool) else math.nan


def collect(rows: list[dict], analysis: Path) -> list[dict]:
    """One record per log: case, seed, the mixture's values, the counters and per class."""
    out = []
    for case in sorted({r["case"] for r in rows}):
        summ = json.loads((analysis / case / "summary.json").read_text())
        by_label = {Path(r["log"]).name: r for r in rows if r["case"] == case}
        for lg in summ["logs"]:
            st = lg["stages"]["mpt"]
            g = st.get("graded")
            if not g:
                sys.exit(f"{case}: {lg['label']} has no graded summary (no MPT steps after --skip?)")
            row = by_label.get(lg["label"], {})
            ex = st.get("exchange") or {}
            rec = {"case": case, "seed": int(row.get("seed", lg.get("seed") or 0)),
                   "n_total": num(ex.get("n_mean")), "blocked_all": num(ex.get("blocked_fraction")),
                   "bed_contacts": num(st.get("impacts")),
                   "bed_contacts_run": num(float(row["mpt_bed_contacts"]) if row.get("mpt_bed_contacts") else None),
                   "wall_s": num(float(row["wall_s"]) if row.get("wall_s") else None)}
            for k in MIX_KEYS:
                rec[k] = num(g.get(k))
            counters = g.get("counters") or {}
            for k in COUNTERS:
                rec[k] = num(counters.get(k))
            rec["classes"] = [{k: num(c.get(k)) for k in CLASS_KEYS} for c in g["classes"]]
            out.append(rec)
    return out


def case_means(logs: list[dict]) -> dict[str, dict]:
    """Per case: mean and seed-to-seed sd of every value (per class too)."""
    by: dict[str, list[dict]] = {}
    for r in logs:
        by.setdefault(r["case"], []).append(r)
    out = {}
    for case, rs in by.items():
        m = {"case": case, "seeds": len(rs)}
        for k in ["n_total", "blocked_all", "bed_contacts", "bed_contacts_run"] + MIX_KEYS + COUNTERS:
            m[k], m[k + "_sd"] = mean_sd([r[k] for r in rs])
        ncls = len(rs[0]["classes"])
        m["classes"] = []
        for i in range(ncls):
            c = {}
            for k in CLASS_KEYS:
                c[k], c[k + "_sd"] = mean_sd([r["classes"][i][k] for r in rs])
            # whether the class moved at all in any seed
            c["moved"] = any(r["classes"][i]["q"] > 0 for r in rs)
            m["classes"].append(c)
        out[case] = m
    return out


def write_tables(logs: list[dict], out: Path) -> None:
    with open(out / "logs.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["case", "seed", "class", "quantity", "value"])
        for r in logs:
            for k in ["n_total", "blocked_all", "bed_contacts", "bed_contacts_run"] + MIX_KEYS + COUNTERS:
                w.writerow([r["case"], r["seed"], "", k, repr(r[k])])
            for i, c in enumerate(r["classes"]):
                for k in CLASS_KEYS:
                    w.writerow([r["case"], r["seed"], i, k, repr(c[k])])
    means = case_means(logs)
    with open(out / "classes.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["case", "mixture", "tau_target", "hiding", "seeds", "class", "tau_over_tau_rm", "sand_fraction",
                    "d_m_realised"] + [x for k in CLASS_KEYS for x in (k, k + "_sd")])
        for case, m in sorted(means.items()):
            p = parse_case(case) or ("bimodal", math.nan, "egiazaroff")
            for i, c in enumerate(m["classes"]):
                w.writerow([case, p[0], p[1], p[2], m["seeds"], i, repr(m["tau_over_tau_rm"]), repr(m["sand_fraction"]),
                            repr(m["d_m_realised"])] + [repr(c[x]) for k in CLASS_KEYS for x in (k, k + "_sd")])
    with open(out / "mixtures.csv", "w", newline="") as f:
        w = csv.writer(f)
        keys = ["n_total", "blocked_all"] + MIX_KEYS + COUNTERS
        w.writerow(["case", "mixture", "tau_target", "hiding", "seeds"] + [x for k in keys for x in (k, k + "_sd")]
                   + ["verdict"])
        for case, m in sorted(means.items()):
            p = parse_case(case) or ("bimodal", math.nan, "egiazaroff")
            w.writerow([case, p[0], p[1], p[2], m["seeds"]] + [repr(m[x]) for k in keys for x in (k, k + "_sd")]
                       + [selectivity(m)[0]])


# ---------------------------------------------------------------------------
# Verdicts

EQUAL_BAND = 0.8   # equal-mobility ratio at or above: near equal mobility
STRONG = 0.5       # below: strongly size-selective


def selectivity(m: dict) -> tuple[str, str]:
    """(label, sentence) of a case's mobility from its equal-mobility ratio."""
    if not (m["total_q"] > 0):
        return "no transport", "(no class moves)"
    e, sd = m["equal_mobility_ratio"], m["equal_mobility_ratio_sd"]
    se = sd / math.sqrt(m["seeds"]) if sd == sd else 0.0
    detail = f"(equal-mobility ratio {fmt(e)} ± {fmt(se, 2)}, standard error of {seeds_text(m['seeds'])})"
    if e - 2 * se >= EQUAL_BAND:
        return "near equal mobility", detail
    if e + 2 * se < STRONG:
        return "strongly size-selective", detail
    if e + 2 * se < EQUAL_BAND:
        return "size-selective", detail
    return "undecided by the seeds", detail + f", within two standard errors of a band's edge"


def seeds_text(n: int) -> str:
    return f"{n} seed" if n == 1 else f"{n} seeds"


def wc_label(e: float) -> str:
    if not (e == e):
        return "–"
    if e >= EQUAL_BAND:
        return "near equal mobility"
    return "strongly size-selective" if e < STRONG else "size-selective"


def agreement(values: list[float], lo, hi, kind: str) -> tuple[str, float, float]:
    """Whether the seeds' mean agrees with a reference within the seed spread: inside [lo, hi],
    or |mean − mid| ≤ 2 standard errors of the difference. For a range of the reference's two
    seeds (kind "seeds") the seed-to-seed sd is pooled over both sets and the difference of two
    means is taken; for one printed value ("value"), the standard error of our mean alone.
    Returns (verdict, mean, sd)."""
    m, sd = mean_sd(values)
    if lo is None or not (m == m):
        return ("no reference" if lo is None else "not measured", m, sd)
    mid = (lo + hi) / 2
    n = len([v for v in values if v == v])
    if n < 2:
        inside = lo <= m <= hi
        return ("inside the reference range" if inside else "outside the reference range (one seed)", m, sd)
    ref_var = (hi - lo) ** 2 / 2 if kind == "seeds" else None
    pooled = math.sqrt(((n - 1) * sd ** 2 + (ref_var if ref_var is not None else 0.0)) / (n - 1 + (1 if ref_var is not None else 0)))
    se = pooled * math.sqrt(1 / n + (1 / 2 if ref_var is not None else 0.0))
    diff = m - mid
    if abs(diff) <= 2 * se or lo <= m <= hi:
        return ("agrees", m, sd)
    return (f"differs: {'above' if diff > 0 else 'below'} by {abs(diff) / max(se, 1e-300):.1f} standard errors "
            f"({100 * diff / mid:+.0f} %)", m, sd)


def bimodal_values(logs: list[dict]) -> dict[str, list[float]]:
    """The reference quantities of every bimodal seed."""
    out: dict[str, list[float]] = {k: [] for k, *_ in REFERENCE}
    for r in logs:
        if r["case"] != BIMODAL[0]:
            continue
        f, c = r["classes"][0], r["classes"][-1]

        def cand(x):
            """Candidates per s: entrained, blocked and capped (λ_i's realisation)."""
            e, k = x["entrained_per_s"], x["entrainments"]
            return e * (k + x["blocked"] + x["capped"]) / k if k > 0 else math.nan
        v = {"n_total": r["n_total"], "n_coarse": c["n_mean"], "n_fine": f["n_mean"],
             "cand_fine": cand(f), "cand_coarse": cand(c),
             "blocked_fine": f["blocked_fraction"], "blocked_coarse": c["blocked_fraction"],
             "residence_fine": f["residence_mean_s"], "step_fine": f["step_length_mean_d"],
             "hop_length_fine": f["hop_length_mean_d"], "hop_height_fine": f["hop_height_mean_d"],
             "w_fine": f["w_star"], "w_coarse": c["w_star"], "wr_fine": f["w_star_over_wc"],
             "wr_coarse": c["w_star_over_wc"], "phi_fine": f["wc_phi"], "phi_coarse": c["wc_phi"],
             "emr": r["equal_mobility_ratio"], "hidden_arc": r["rebound_hidden_arc"],
             "hidden_arc_share": (r["rebound_hidden_arc"] / r["bed_contacts_run"] if r["bed_contacts_run"] > 0
                                  else math.nan),
             "bed_contacts": r["bed_contacts"], "overlap_pairs": r["overlap_pairs"],
             "inside_envelope": r["contacts_inside_envelope"]}
        for k in out:
            out[k].append(v[k])
    return out


# ---------------------------------------------------------------------------
# Report

def rng(lo, hi, kind: str = "seeds") -> str:
    if lo is None:
        return "–"
    if kind == "value":
        return fmt((lo + hi) / 2, 4)
    return f"{fmt(lo)}–{fmt(hi)}"


def bimodal_section(logs: list[dict], means: dict, args) -> tuple[list[str], list[list]]:
    vals = bimodal_values(logs)
    seeds = sorted(r["seed"] for r in logs if r["case"] == BIMODAL[0])
    lines = ["## The bimodal bed against §18d's reference figures", ""]
    if not seeds:
        return lines + ["(The bimodal case was not run in this regeneration.)", ""], []
    m = means[BIMODAL[0]]
    lines += [
        f"Preset `graded` (2 mm / 8 mm at F_i = 0.5/0.5, u* = {fmt(m['u_star'], 4)} m/s, hiding `egiazaroff`) at the",
        "reference's bed row (`sizing.length = 0.2`: 50 + 13 spheres, L = 0.204 m; the preset's own sizing",
        "picks L_t from N = round(n_float), which moves with the SPT stage's ū_p), seeds "
        + ", ".join(map(str, seeds)) + f", {args.skip:g} s skipped. τ/τ_rm = {fmt(m['tau_over_tau_rm'])}, "
        f"d_m' = {fmt(1e3 * m['d_m_realised'], 4)} mm.",
        "The reference is the independent implementation's two seeds (MODEL.md §18d); *agrees* means the",
        "mean of these seeds lies inside the reference's range or within two standard errors of its middle",
        "(the seed-to-seed spread pooled over both sets where the reference gives a range, ours alone where",
        "it gives one value).",
        "",
        "| quantity | reference (§18d) | " + " | ".join(f"seed {s}" for s in seeds) + " | mean ± sd | verdict |",
        "|---|---|" + "---|" * len(seeds) + "---|---|",
    ]
    table = []
    for k, label, lo, hi, kind in REFERENCE:
        verdict, mu, sd = agreement(vals[k], lo, hi, kind)
        cells = [label, rng(lo, hi, kind)] + [fmt(v) for v in vals[k]] + [f"{fmt(mu)} ± {fmt(sd, 2)}", verdict]
        lines.append("| " + " | ".join(cells) + " |")
        table.append([k, label, lo, hi, kind] + vals[k] + [mu, sd, verdict])
    agree = [t for t in table if t[-1] == "agrees" or t[-1].startswith("inside")]
    differ = [t for t in table if t[-1].startswith("differs") or t[-1].startswith("outside")]
    missing = [t for t in table if t[-1] == "not measured"]
    lines += ["", f"**{len(agree)} of {len(agree) + len(differ)} compared quantities agree within the seed spread**"
              + (": all of them." if not differ else "; not: " + "; ".join(
                  f"{t[1]} ({fmt(t[-3])} against {rng(t[2], t[3], t[4])})" for t in differ) + ".")]
    if missing:
        lines += ["", "Not in this analyser's output (so not compared): " + ", ".join(t[1] for t in missing) + "."]
    lines.append("")
    return lines, table


def hiding_factor(size_ratio: float, hiding: str) -> float:
    """ξ_i of MODEL.md §18c (Egiazaroff, Ashida & Michiue below d_i/d_m' = 0.4), 1 without hiding."""
    if hiding == "none":
        return 1.0
    if size_ratio >= 0.4:
        return (math.log10(19) / math.log10(19 * size_ratio)) ** 2
    return 0.85 / size_ratio


def threshold_ratio(c: dict, m: dict, hiding: str) -> float:
    """The stress at which the pick-up law starts to entrain class i (θ_i = k_p·θ_c·ξ_i, MODEL.md
    §18c, at the defaults k_p = 0.7, θ_c = 0.05), over Wilcock & Crowe's τ_rm (the analyser's)."""
    tau = ATLAS.PICKUP_THRESHOLD * hiding_factor(c["size_ratio"], hiding) * 1000.0 * (S - 1) * G * c["diameter_m"]
    return tau / m["tau_rm"]


def class_table(m: dict, case: str) -> list[str]:
    hiding = (parse_case(case) or ("", 0, "egiazaroff"))[2]
    lines = ["| class | d_i (mm) | d_i/d_m' | F_i' | F_s' | τ/τ_rm | pick-up from τ/τ_rm | ⟨N_i⟩ | W_i* | W*(W&C) | φ | "
             "W_i*/W*(W&C) | p_i/F_i' | p_i/F_i' (W&C) | blocked | step (d_i) |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for i, c in enumerate(m["classes"]):
        lines.append(f"| {i} | {fmt(1e3 * c['diameter_m'])} | {fmt(c['size_ratio'])} | {fmt(c['fraction'])} | "
                     f"{fmt(m['sand_fraction'])} | {fmt(m['tau_over_tau_rm'])} | {fmt(threshold_ratio(c, m, hiding))} | "
                     f"{fmt(c['n_mean'])} | {fmt(c['w_star'])} ± {fmt(c['w_star_sd'], 2)} | {fmt(c['wc_w_star'])} | "
                     f"{fmt(c['wc_phi'])} | {fmt(c['w_star_over_wc'])} | {fmt(c['share_over_fraction'])} | "
                     f"{fmt(c['wc_share_over_fraction'])} | {fmt(c['blocked_fraction'])} | "
                     f"{fmt(c['step_length_mean_d'])} |")
    return lines


def ratio_text(m: dict) -> str:
    """The fractional rates over Wilcock & Crowe's, over the classes that moved."""
    rs = [(c["w_star_over_wc"], c) for c in m["classes"] if c["moved"] and c["w_star_over_wc"] > 0]
    still = [c for c in m["classes"] if not c["moved"]]
    parts = []
    if rs:
        lo = min(rs, key=lambda r: r[0])
        hi = max(rs, key=lambda r: r[0])
        within = sum(1 for r, _ in rs if 0.5 <= r <= 2)
        parts.append(f"W_i*/W*(W&C) {fmt(lo[0])} ({fmt(1e3 * lo[1]['diameter_m'])} mm, φ = {fmt(lo[1]['wc_phi'])}) to "
                     f"{fmt(hi[0])} ({fmt(1e3 * hi[1]['diameter_m'])} mm, φ = {fmt(hi[1]['wc_phi'])}), "
                     f"{within} of {len(rs)} moving classes within a factor 2")
    if still:
        parts.append("not moving: " + ", ".join(f"{fmt(1e3 * c['diameter_m'])} mm (φ = {fmt(c['wc_phi'])}, "
                                                 f"W&C W* = {fmt(c['wc_w_star'])})" for c in still))
    return "; ".join(parts)


def mixture_section(name: str, label: str, means: dict, out: Path, rel) -> list[str]:
    cases = [(t, h, means.get(case_name(name, t, h))) for t in TARGETS for h in HIDINGS]
    cases = [(t, h, m) for t, h, m in cases if m]
    if not cases:
        return []
    m0 = cases[0][2]
    lines = [f"### Mixture {name}: {label}", "",
             f"Realised row: F_s' = {fmt(m0['sand_fraction'])}, d_m' = {fmt(1e3 * m0['d_m_realised'], 4)} mm, "
             f"d_g' = {fmt(1e3 * m0['d_g_realised'], 4)} mm, τ_rm = {fmt(m0['tau_rm'], 4)} Pa; F_i' = "
             + " / ".join(fmt(c["fraction"]) for c in m0["classes"]) + " for d_i = "
             + " / ".join(fmt(1e3 * c["diameter_m"]) for c in m0["classes"]) + " mm.", ""]
    for t, h, m in cases:
        lines += [f"**τ/τ_rm = {fmt(m['tau_over_tau_rm'])}, hiding `{h}`** (u* = {fmt(m['u_star'], 4)} m/s, "
                  f"{seeds_text(m['seeds'])}, ⟨N⟩ = {fmt(m['n_total'])}): equal-mobility ratio "
                  f"{fmt(m['equal_mobility_ratio'])} ± {fmt(m['equal_mobility_ratio_sd'], 2)} "
                  f"(W&C {fmt(m['wc_equal_mobility_ratio'])}).", ""]
        lines += class_table(m, case_name(name, t, h)) + [""]
    # the verdict, from the data
    lines += ["**Verdict.** " + mixture_summary(name, means), ""]
    for t in TARGETS:
        e, n = means.get(case_name(name, t, "egiazaroff")), means.get(case_name(name, t, "none"))
        for h, m in (("egiazaroff", e), ("none", n)):
            if not m:
                continue
            lab, sent = selectivity(m)
            line = (f"- verdict {name} τ/τ_rm = {fmt(m['tau_over_tau_rm'])} `{h}`: {lab} {sent}; W&C at the same "
                    f"stress: {wc_label(m['wc_equal_mobility_ratio'])} ({fmt(m['wc_equal_mobility_ratio'])})")
            rt = ratio_text(m)
            lines.append(line + (f"; {rt}." if rt else "."))
        if e and n:
            lines.append("- hiding at τ/τ_rm = " + fmt(e["tau_over_tau_rm"]) + ": " + hiding_effect(e, n) + ".")
    lines.append("")
    fig = out / f"{name}-mobility.svg"
    series, colors = [], ["#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd"]
    for k, t in enumerate(TARGETS):
        for h, dash in (("egiazaroff", ""), ("none", "4,3")):
            m = means.get(case_name(name, t, h))
            if not m:
                continue
            pts = [(c["size_ratio"], c["share_over_fraction"], c["share_over_fraction_sd"]) for c in m["classes"]]
            series.append({"label": f"τ/τ_rm {t:g} {h}", "color": colors[k] if h == "egiazaroff" else shade(colors[k]),
                           "points": pts})
    wc_lines = []
    for k, t in enumerate(TARGETS):
        m = means.get(case_name(name, t, "egiazaroff")) or means.get(case_name(name, t, "none"))
        if m:
            wc_lines.append({"label": f"W&C at τ/τ_rm {t:g}", "color": colors[k], "dash": "2,2",
                             "points": [(c["size_ratio"], c["wc_share_over_fraction"]) for c in m["classes"]]})
    wc_lines.append({"label": "equal mobility", "color": "#000", "dash": "",
                     "points": [(0.05, 1.0), (4.0, 1.0)]})
    ATLAS.svg_loglog(fig, f"{name}: p_i/F_i' against d_i/d_m' (zero transport not drawn)", "d_i/d_m'", "p_i/F_i'",
                     series, wc_lines)
    if fig.exists():
        lines += [f"![p_i/F_i']({rel(fig)})", ""]
    return lines


def mixture_summary(name: str, means: dict) -> str:
    """One paragraph per mixture: where the model moves, how selective it is against Wilcock &
    Crowe at the same stresses, and what hiding changes; every word from the case means."""
    out = []
    for h in HIDINGS:
        ms = [means.get(case_name(name, t, h)) for t in TARGETS]
        ms = [m for m in ms if m]
        if not ms:
            continue
        still = [m for m in ms if not (m["total_q"] > 0)]
        moving = [m for m in ms if m["total_q"] > 0]
        labels = {}
        for m in moving:
            labels.setdefault(selectivity(m)[0], []).append(fmt(m["tau_over_tau_rm"]))
        bits = []
        if still:
            bits.append("no transport at τ/τ_rm = " + "/".join(fmt(m["tau_over_tau_rm"]) for m in still))
        bits += [f"{lab} at τ/τ_rm = {'/'.join(ts)}" for lab, ts in labels.items()]
        part = f"With `{h}`: " + "; ".join(bits)
        if moving:
            em = [m["equal_mobility_ratio"] for m in moving]
            wc = [m["wc_equal_mobility_ratio"] for m in moving]
            more = sum(1 for m in moving if m["equal_mobility_ratio"] < m["wc_equal_mobility_ratio"])
            part += (f" (equal-mobility ratio {fmt(min(em))}–{fmt(max(em))} against Wilcock & Crowe's "
                     f"{fmt(min(wc))}–{fmt(max(wc))} at the same stresses: more size-selective than the relation "
                     f"in {more} of {len(moving)})")
        out.append(part + ".")
    both = [(means.get(case_name(name, t, "egiazaroff")), means.get(case_name(name, t, "none"))) for t in TARGETS]
    both = [(e, n) for e, n in both if e and n and e["total_q"] > 0 and n["total_q"] > 0]
    stopped = [n for t in TARGETS for e, n in [(means.get(case_name(name, t, "egiazaroff")),
                                                means.get(case_name(name, t, "none")))]
               if e and n and not (e["total_q"] > 0) and n["total_q"] > 0]
    if both or stopped:
        part = "Hiding (`egiazaroff` against `none`): "
        bits = []
        if stopped:
            bits.append("stops all transport at τ/τ_rm = " + "/".join(fmt(n["tau_over_tau_rm"]) for n in stopped))
        if both:
            qr = [e["total_q"] / n["total_q"] for e, n in both]
            toward = sum(1 for e, n in both
                         if abs(1 - e["equal_mobility_ratio"]) < abs(1 - n["equal_mobility_ratio"]))
            fine = [e["classes"][0]["w_star"] / n["classes"][0]["w_star"] for e, n in both
                    if n["classes"][0]["w_star"] > 0]
            bits.append(f"total transport ×{fmt(min(qr))}–{fmt(max(qr))} where both move, the equal-mobility ratio "
                        f"moved towards 1 in {toward} of {len(both)}"
                        + (f", the finest class's W_i* ×{fmt(min(fine))}–{fmt(max(fine))}" if fine else ""))
        out.append(part + "; ".join(bits) + ".")
    return " ".join(out)


def shade(c: str) -> str:
    """A lighter tone of a colour (the runs without hiding)."""
    r, g, b = (int(c[i:i + 2], 16) for i in (1, 3, 5))
    return "#%02x%02x%02x" % tuple(int(v + (255 - v) * 0.5) for v in (r, g, b))


def hiding_effect(e: dict, n: dict) -> str:
    """What `egiazaroff` changes against `none` at one stress, from the data."""
    if not (e["total_q"] > 0) and not (n["total_q"] > 0):
        return "nothing moves either way"
    parts = []
    if n["total_q"] > 0:
        parts.append(f"total transport ×{fmt(e['total_q'] / n['total_q'])} of the run without hiding")
    else:
        parts.append("transport only with hiding")
    ee, en = e["equal_mobility_ratio"], n["equal_mobility_ratio"]
    if ee == ee and en == en:
        parts.append(f"equal-mobility ratio {fmt(en)} → {fmt(ee)} "
                     f"({'towards' if abs(1 - ee) < abs(1 - en) else 'away from'} equal mobility)")
    per = []
    for ce, cn in zip(e["classes"], n["classes"]):
        d = fmt(1e3 * ce["diameter_m"])
        if cn["w_star"] > 0 and ce["w_star"] > 0:
            per.append(f"{d} mm ×{fmt(ce['w_star'] / cn['w_star'], 2)}")
        elif ce["w_star"] > 0:
            per.append(f"{d} mm moves only with hiding")
        elif cn["w_star"] > 0:
            per.append(f"{d} mm moves only without")
    if per:
        parts.append("W_i* with/without: " + ", ".join(per))
    return "; ".join(parts)


def overview_table(means: dict, failed_cases: set[str]) -> list[str]:
    lines = ["| mixture | F_s' | τ/τ_rm | hiding | ⟨N⟩ | equal-mobility ratio (mean ± sd) | W&C's | verdict | "
             "W_i*/W*(W&C) of the moving classes (geometric mean, range) |",
             "|---|---|---|---|---|---|---|---|---|"]
    for name, _, _ in MIXTURES:
        for t in TARGETS:
            for h in HIDINGS:
                m = means.get(case_name(name, t, h))
                if not m:
                    if case_name(name, t, h) in failed_cases:
                        lines.append(f"| {name} | – | {t:g} (target) | {h} | – | – | – | every seed failed | – |")
                    continue
                rs = [c["w_star_over_wc"] for c in m["classes"] if c["moved"] and c["w_star_over_wc"] > 0]
                gm = math.exp(sum(math.log(r) for r in rs) / len(rs)) if rs else math.nan
                rtxt = f"{fmt(gm)} ({fmt(min(rs))}–{fmt(max(rs))})" if rs else "–"
                lines.append(f"| {name} | {fmt(m['sand_fraction'])} | {fmt(m['tau_over_tau_rm'])} | {h} | "
                             f"{fmt(m['n_total'])} | {fmt(m['equal_mobility_ratio'])} ± "
                             f"{fmt(m['equal_mobility_ratio_sd'], 2)} | {fmt(m['wc_equal_mobility_ratio'])} | "
                             f"{selectivity(m)[0]} | {rtxt} |")
    return lines


def ratio_figure(means: dict, out: Path, rel) -> list[str]:
    colors = {"s10": "#1f77b4", "s20": "#ff7f0e", "s35": "#2ca02c", "t25": "#9467bd"}
    series = []
    for name, _, _ in MIXTURES:
        for h in HIDINGS:
            pts = []
            for t in TARGETS:
                m = means.get(case_name(name, t, h))
                if m:
                    pts += [(c["wc_phi"], c["w_star_over_wc"], c["w_star_over_wc"] * c["w_star_sd"] / c["w_star"]
                             if c["w_star"] > 0 else math.nan) for c in m["classes"] if c["moved"]]
            if pts:
                series.append({"label": f"{name} {h}", "color": colors.get(name, "#000") if h == "egiazaroff"
                               else shade(colors.get(name, "#000")), "points": pts})
    if not series:
        return []
    fig = out / "w-star-ratio.svg"
    ATLAS.svg_loglog(fig, "W_i*/W*(W&C) against φ = τ/τ_ri (moving classes)", "φ", "W_i*/W*(W&C)", series,
                     [{"label": "Wilcock & Crowe", "color": "#000", "points": [(0.3, 1.0), (20, 1.0)]},
                      {"label": "×2, ÷2", "color": "#888", "dash": "4,3", "points": [(0.3, 2.0), (20, 2.0)]},
                      {"label": "", "color": "#888", "dash": "4,3", "points": [(0.3, 0.5), (20, 0.5)]}])
    return [f"![W_i*/W*(W&C)]({rel(fig)})", ""] if fig.exists() else []


def build_report(logs: list[dict], failed: list[dict], out: Path, report_dir: Path, t_sweep: float,
                 t_total: float, load0, load1, args) -> str:
    means = case_means(logs)

    def rel(p):
        p = Path(p).resolve()
        try:
            return p.relative_to(report_dir.resolve())
        except ValueError:
            return p
    n_mix = sum(1 for c in means if parse_case(c))
    lines = [
        "# Graded sediment: the bimodal bed and sand–gravel mixtures against Wilcock & Crowe",
        "",
        "Generated by `python3 analysis/graded/reproduce.py`; every number below is computed by the script",
        "from `bedload analyse` outputs (per-class values and every Wilcock & Crowe value are the analyser's",
        "`summary.json` `graded` object). Do not edit by hand.",
        "",
        f"{len(means)} cases ({n_mix} mixture cases and the bimodal bed), {len(logs)} logs. This regeneration took "
        f"{t_total:.0f} s wall (sweep {t_sweep:.0f} s; a log already complete for its config is reused, not recorded "
        "again), "
        f"at a load average of {load0[0]:.1f} at the start and {load1[0]:.1f} at the end on {os.cpu_count()} cores "
        f"(`--jobs {args.jobs}`); docs/validation.md gives the time of the whole command from scratch.",
        "",
        f"The MPT stage is analysed after {args.skip:g} s (MODEL.md §18c: the coarse classes relax slowly).",
        "The bed's composition is fixed (no armouring, no bed evolution); the grains are spheres in one plane.",
        "",
    ]
    bl, table = bimodal_section(logs, means, args)
    lines += glance(table, means, failed) + bl
    lines += [
        "## Mixtures across Wilcock & Crowe's range",
        "",
        "Wilcock & Crowe (2003, J. Hydraul. Eng. 129(2)) fitted W_i* = f(τ/τ_ri) to flume runs over five",
        "sand–gravel mixtures (sand 6–34 %), one gravel with increasing sand. The mixtures here follow",
        "that design: one gravel framework (4, 8, 16 mm at 0.35/0.40/0.25 of the gravel) with sand (0.5 and",
        "1 mm at 0.4/0.6 of the sand) at 10, 20 and 35 %, and a three-class bed of 1, 4 and 16 mm. Each is",
        f"run at τ/τ_rm ≈ {', '.join(f'{t:g}' for t in TARGETS)} (u* from Wilcock & Crowe's τ_rm of the realised row, "
        "probed once by `--write-plan`), with `sediment.hiding = \"egiazaroff\"` and `\"none\"`, the paper's",
        f"flow otherwise (h = 0.0605 m), L_t = {MIX_LENGTH:g} m and an initial N of {MIX_N0} (the bed sets N; "
        "the sizing's τ* is kept at u*²/((s − 1)·g·d_m)). The pick-up law (MODEL.md §15, §18c) is the",
        "model's own, with θ_c = 0.05 and k_p = 0.7: nothing is fitted to the relation.",
        "",
        f"Verdict bands: the equal-mobility ratio (the transported mixture's mean size over d_m') ≥ {EQUAL_BAND:g} is",
        f"*near equal mobility*, below {EQUAL_BAND:g} *size-selective*, below {STRONG:g} *strongly size-selective*, each",
        "when the mean ± two standard errors (seed spread) lies in the band. W_i*/W*(W&C) is given for the",
        "classes that moved; the tables give φ, τ/τ_rm and F_s' beside every value.",
        "",
        "### The mixtures at a glance",
        "",
    ] + overview_table(means, {r["case"] for r in failed}) + [""]
    lines += ratio_figure(means, out, rel)
    for name, _, label in MIXTURES:
        lines += mixture_section(name, label, means, out, rel)
    lines += failed_section(failed)
    lines += limits_section()
    return "\n".join(lines) + "\n"


def failure_kind(note: str) -> str:
    if "could not place" in note:
        return "start"
    if "invariant broken" in note:
        return "invariant"
    return "other"


def invariant_where(note: str) -> str:
    """`t = … s, centre at y = … mm` of an invariant's error text (the text itself if it has neither)."""
    t = re.search(r"t = ([-0-9.e]+) s", note)
    y = re.search(r"centre at y = ([-0-9.e]+) m", note)
    if not (t and y):
        return note
    return f"t = {float(t.group(1)):.1f} s, centre at y = {1e3 * float(y.group(1)):.3f} mm"


def write_failed(failed: list[dict], out: Path) -> None:
    with open(out / "failed.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["case", "seed", "kind", "note"])
        for r in failed:
            w.writerow([r["case"], r["seed"], failure_kind(r.get("note", "")), r.get("note", "")])


def failed_section(failed: list[dict]) -> list[str]:
    lines = ["## Runs that failed", ""]
    if not failed:
        return lines + ["None: every run of the plan completed.", ""]
    kinds = {}
    for r in failed:
        kinds.setdefault(failure_kind(r.get("note", "")), []).append(r)
    lines += [f"{len(failed)} runs stopped with an error; the cases above are the means of the seeds that completed",
              "(each table gives their number). They are the model's, not the script's:", ""]
    if "start" in kinds:
        lines += [f"- **The start** ({len(kinds['start'])} runs): the MPT stage's initial grains take their classes by "
                  "λ_i/Σλ, or by n_i/n_b when every λ_i is 0 (MODEL.md §18c), and each is placed with (y, u, v) from "
                  "the SPT pool of one d_m grain, above its own class's envelope. Where the SPT grain never rises above "
                  "the envelope of the largest class (a low stress, every λ_i = 0), a grain of that class cannot be "
                  "placed, and the run stops (\"could not place … the control volume is too crowded\"): "
                  + ", ".join(f"{r['case']} seed {r['seed']}" for r in kinds["start"]) + "."]
    if "invariant" in kinds:
        lines += [f"- **A grain below the crest level** ({len(kinds['invariant'])} runs): a grain's centre fell "
                  "below the bed's crest level (half the finest diameter) and the step's invariant stopped the "
                  "run. MODEL.md §18b names one way into the bed row (with `bed.rebound = \"stochastic\"` a small "
                  "grain can leave into a large sphere's arc and meet the bed again from inside the envelope); "
                  "which way these grains went is not established here: "
                  + ", ".join(f"{r['case']} seed {r['seed']} ({invariant_where(r.get('note', ''))})"
                              for r in kinds["invariant"]) + "."]
    if "other" in kinds:
        lines += [f"- **Other** ({len(kinds['other'])} runs): "
                  + "; ".join(f"{r['case']} seed {r['seed']}: {r.get('note', '')}" for r in kinds["other"]) + "."]
    return lines + ["", "`output/failed.csv` lists them with the error text.", ""]


def glance(table: list[list], means: dict, failed: list[dict]) -> list[str]:
    """The headline: the bimodal comparison, the mixtures' verdicts, the failed runs."""
    lines = ["## At a glance", ""]
    if table:
        agree = [t for t in table if t[-1] == "agrees" or t[-1].startswith("inside")]
        differ = [t for t in table if t[-1].startswith("differs") or t[-1].startswith("outside")]
        lines.append(f"- **Bimodal bed against §18d**: {len(agree)} of {len(agree) + len(differ)} quantities agree "
                     "within the seed spread" + ("." if not differ else "; not: " + ", ".join(t[1] for t in differ)
                                                 + "."))
    mix = [m for c, m in means.items() if parse_case(c)]
    if mix:
        labels: dict[str, list[str]] = {}
        for m in mix:
            labels.setdefault(selectivity(m)[0], []).append(m["case"])
        moving = [m for m in mix if m["total_q"] > 0]
        more = sum(1 for m in moving if m["equal_mobility_ratio"] < m["wc_equal_mobility_ratio"])
        order = ["no transport", "strongly size-selective", "size-selective", "undecided by the seeds",
                 "near equal mobility"]
        lines.append(f"- **Mixtures** ({len(mix)} cases): " + "; ".join(
            f"{lab} in {len(labels.get(lab, []))}" for lab in order) + f". Where anything moves, the model is more "
            f"size-selective than Wilcock & Crowe at the same stress in {more} of {len(moving)} cases.")
        none_q = [m for m in mix if not (m["total_q"] > 0)]
        if none_q:
            lines.append("- **No transport** in " + ", ".join(m["case"] for m in sorted(none_q, key=lambda m: m["case"]))
                         + ": the pick-up law's threshold lies above the stress for every class (the tables' "
                         "*pick-up from τ/τ_rm*).")
        pairs = [(means.get(case_name(n, t, "egiazaroff")), means.get(case_name(n, t, "none")))
                 for n, _, _ in MIXTURES for t in TARGETS]
        pairs = [(e, n) for e, n in pairs if e and n and e["total_q"] > 0 and n["total_q"] > 0]
        if pairs:
            toward = sum(1 for e, n in pairs if abs(1 - e["equal_mobility_ratio"]) < abs(1 - n["equal_mobility_ratio"]))
            qr = [e["total_q"] / n["total_q"] for e, n in pairs]
            lines.append(f"- **Hiding** (`egiazaroff` against `none`, {len(pairs)} stresses where both move): total "
                         f"transport ×{fmt(min(qr))}–{fmt(max(qr))}; the equal-mobility ratio closer to 1 in {toward} "
                         f"of {len(pairs)}.")
    if failed:
        lines.append(f"- **{len(failed)} runs failed** (see *Runs that failed*): "
                     + ", ".join(f"{r['case']} seed {r['seed']}" for r in failed) + ".")
    return lines + [""]


def limits_section() -> list[str]:
    return [
        "## What the comparison limits",
        "",
        "- Wilcock & Crowe's relation is a fit to 3-D flume beds whose surface could armour; here the bed",
        "  row's composition is fixed and one row of spheres in one plane carries every class, each class",
        "  counted over a slot as wide as itself (MODEL.md §18a).",
        "- The model's threshold of motion is its pick-up law's, θ_i = k_p·θ_c·ξ_i (k_p = 0.7, θ_c = 0.05,",
        "  MODEL.md §18c), not Wilcock & Crowe's τ_ri (φ = 1). The column *pick-up from τ/τ_rm* gives, per",
        "  class, the stress at which the pick-up law starts: on Ashida & Michiue's branch (d_i < 0.4 d_m')",
        "  it is the same stress, k_p·θ_c·0.85·ρ(s − 1)·g·d_m', for every class, so with hiding no sand",
        "  moves below it however fine; the relation's τ_rm is 0.021–0.036·ρ(s − 1)·g·d_g'. How the two",
        "  thresholds differ is as much the result as the rates above them. A grain can still move below",
        "  its own threshold: rebounds and collisions keep grains of the initial N or those knocked along.",
        "- Grains leave the bed only by rebound and by the pick-up velocity (0, u*); there is no lift and",
        "  no turbulence in these runs. The 16-mm grains sit in a flow 0.0605 m deep (h/d ≈ 3.8).",
        "",
    ]


if __name__ == "__main__":
    sys.exit(main())
