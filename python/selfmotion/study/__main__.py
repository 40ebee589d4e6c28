"""``python -m selfmotion.study`` — simulate, run or analyse the within-subject study."""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Sequence

from ..errors import SelfmotionError, StudyError
from .analysis import analyze
from .design import Design
from .live import run_participant
from .simulate import simulate_study


def _design(args: argparse.Namespace) -> Design:
    return Design(
        name=args.name,
        participants=args.participants,
        training_trials=args.training,
        experimental_trials=args.experimental,
        trial_time=args.trial_time,
        backend=args.backend,
    )


def _common(p: argparse.ArgumentParser) -> None:
    p.add_argument("--participants", type=int, default=26, help="number of participants (default 26)")
    p.add_argument("--training", type=int, default=4, help="training trials per condition (default 4)")
    p.add_argument("--experimental", type=int, default=3, help="experimental trials per condition (default 3)")
    p.add_argument("--trial-time", type=float, default=120.0, help="longest trial, s (default 120, the thesis' two minutes)")
    p.add_argument("--backend", choices=["rapier", "kinematic"], default="rapier")
    p.add_argument("--name", default="selfmotion-study", help="study name in the recordings' metadata")
    p.add_argument("--out", required=True, help="study directory")


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m selfmotion.study", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)

    sim = sub.add_parser("simulate", help="run the whole study with simulated participants, then analyse it")
    _common(sim)
    sim.add_argument("--seed", type=int, default=1)
    sim.add_argument("--jobs", type=int, default=1, help="participants simulated in parallel")
    sim.add_argument("--no-analysis", action="store_true", help="only simulate")

    ana = sub.add_parser("analyze", help="write the tables and figures of a study directory")
    ana.add_argument("study_dir")
    ana.add_argument("--out", default=None, help="where to write (default: the study directory)")
    ana.add_argument(
        "--unfinished",
        choices=["exclude", "worst_case", "include"],
        default="exclude",
        help="rule for trials that never reached the red sphere (default: exclude and count them; "
        "a worst-case sensitivity row is added either way)",
    )
    ana.add_argument("--convention", choices=["matlab", "scipy"], default="matlab", help="statistics as MATLAB (the thesis) or scipy")
    ana.add_argument("--allow-incomplete", action="store_true", help="analyse an inconsistent study directory anyway (writes problems.md)")

    pw = sub.add_parser("power", help="Monte Carlo power of the Wilcoxon signed-rank test")
    pw.add_argument("--effect", type=float, required=True, help="standardised mean difference d_z")
    pw.add_argument("--n", type=int, default=26, help="pairs (default 26)")
    pw.add_argument("--alpha", type=float, default=0.05)
    pw.add_argument("--alternative", choices=["greater", "less", "two-sided"], default="greater")
    pw.add_argument("--simulations", type=int, default=2000)
    pw.add_argument("--seed", type=int, default=0)

    cal = sub.add_parser("calibrate", help="simulate and analyse the study over several seeds and compare with the thesis")
    _common(cal)
    cal.add_argument("--seeds", type=int, default=10, help="studies simulated (default 10)")
    cal.add_argument("--first-seed", type=int, default=1)
    cal.add_argument("--jobs", type=int, default=1, help="participants simulated in parallel")
    cal.add_argument("--resume", action="store_true", help="reuse seeds already simulated in --out")

    run = sub.add_parser("run", help="run one participant with a live server (`selfmotion serve` per trial)")
    _common(run)
    run.add_argument("--participant", type=int, required=True)
    run.add_argument("--server", default=None, help="path of the selfmotion binary (default: on PATH)")
    run.add_argument("--answers", default=None, help="questionnaire CSV (participant, condition, q1..q9)")
    run.add_argument("--preferences", default=None, help="preference CSV (participant, preferred)")
    run.add_argument("--config", default=None, help="server TOML put before each condition's [teleop] settings")
    run.add_argument("--console", action="store_true", help="also serve the operator console for the participant")
    run.add_argument("--resume", action="store_true", help="continue a participant: skip recorded trials, redo an interrupted one")
    run.add_argument("--redo", action="append", default=[], metavar="TRIAL", help="record a trial again, e.g. c1_experimental_2 (the old file is kept)")
    run.add_argument("--age", type=int, help="participant's age (new participants)")
    run.add_argument("--gender", help="participant's gender, as they state it")
    run.add_argument("--handedness", choices=["left", "right", "ambidextrous"])
    run.add_argument("--vr-experience", choices=["none", "occasional", "regular"])
    run.add_argument("--consent-date", help="date the consent form was signed, YYYY-MM-DD")
    run.add_argument("--consent-form", help="version of the consent form signed")
    run.add_argument("--identity", help="name or e-mail: written only to --keys-dir, never to the study directory")
    run.add_argument("--keys-dir", help="directory of the pseudonym key file (outside the study directory)")

    args = parser.parse_args(argv)
    try:
        if args.command == "simulate":
            t0 = time.monotonic()
            out = simulate_study(
                _design(args), args.out, seed=args.seed, jobs=args.jobs, progress=lambda m: print(m, flush=True)
            )
            print(f"simulated {args.participants} participants in {time.monotonic() - t0:.0f} s → {out}")
            if not args.no_analysis:
                _report(analyze(out).files, out)
        elif args.command == "analyze":
            result = analyze(
                args.study_dir, args.out, unfinished=args.unfinished, convention=args.convention,
                allow_incomplete=args.allow_incomplete,
            )
            _report(result.files, args.out or args.study_dir)
        elif args.command == "calibrate":
            from .calibration import calibrate

            calibration = calibrate(
                args.out, seeds=args.seeds, design=_design(args), jobs=args.jobs,
                first_seed=args.first_seed, resume=args.resume,
            )
            print(calibration.files[-1].read_text())
            written = ", ".join(str(f) for f in calibration.files)
            print(f"{calibration.matched} of {len(calibration.table)} targets met; wrote {written}")
        elif args.command == "power":
            from ..stats import power

            value, se = power(
                args.effect, args.n, args.alpha, args.alternative, args.simulations, args.seed
            )
            print(
                f"power of the Wilcoxon signed-rank test ({args.alternative}, α = {args.alpha}) "
                f"for d_z = {args.effect} with {args.n} pairs: {value:.3f} ± {se:.3f} "
                f"({args.simulations} simulations)"
            )
        else:
            from .records import Profile

            base = open(args.config).read() if args.config else ""
            fields = (args.age, args.gender, args.handedness, args.vr_experience, args.consent_date, args.consent_form)
            profile = None
            if any(f is not None for f in fields):
                if any(f is None for f in fields):
                    raise StudyError(
                        "a participant record needs all of --age, --gender, --handedness, --vr-experience, "
                        "--consent-date and --consent-form"
                    )
                profile = Profile(*fields)
            report = run_participant(
                _design(args), args.out, args.participant, args.server, args.answers, args.preferences,
                base_config=base, console=args.console, resume=args.resume, redo=args.redo,
                profile=profile, keys_dir=args.keys_dir, identity=args.identity,
            )
            for rel, outcome in report.outcomes.items():
                print(f"{rel}: {outcome}{' (already recorded)' if rel in report.skipped else ''}")
    except SelfmotionError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    return 0


def _report(files: list, out: object) -> None:
    print(f"wrote {len(files)} files to {out}:")
    for f in files:
        print(f"  {f}")
    table3 = next((f for f in files if f.name == "table3.md"), None)
    if table3 is not None:
        print()
        print(table3.read_text())


if __name__ == "__main__":
    sys.exit(main())
