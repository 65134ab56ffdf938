"""``flexvehicle fit``: GANAM models of an aerodynamic database (paper section 2.9, SPEC section 5).

Example::

    flexvehicle fit examples/vehicle_a_synthetic_aero.csv --inputs alpha_deg,beta_deg,mach \\
        --responses CA,CY,CN,Cl,Cm,Cn --out results/fit

For each response it writes ``<name>_model.json`` (GANAM model file), ``<name>_table.md`` and
``<name>_table.csv`` (the paper's table), ``<name>_pse.png`` (MSE, OFP, PSE versus the number of
terms), and ``aero_model.json`` (a model set for :class:`flexvehicle.aero.AeroModel`) when the
inputs are alpha, beta, mach and the responses cover CY, CN, Cl, Cm, Cn and CA (or both
CA_motor_on and CA_motor_off). With ``--holdout 0.2`` (or ``--holdout-folds 5``) it also
reports the held-out RMS error of the selected model next to that of the full candidate model
(``holdout.csv``). Files land only when every fit succeeded.

Which settings for what: the defaults reproduce the paper (Morelli's sigma0^2 = var(y), k = 1);
``--sigma residual`` (k = 2, Mallows' C_p) gives the best prediction from data with independent
noise; ``--selection cv`` (shuffled K-fold cross-validation) suits noisy flight data and model
error that is not independent noise.
"""

from __future__ import annotations

import argparse
import json
import re
import sys

from ..errors import InputError

COMMAND = "fit"
HELP = "fit GANAM polynomial models (orthogonal functions, PSE) to an aerodynamic database CSV"
ORDER = 10


def _names(text: str, option: str) -> list[str]:
    names = [part.strip() for part in str(text).split(",") if part.strip()]
    if not names:
        raise InputError(f"{option}: give at least one name (comma-separated)")
    if len(set(names)) != len(names):
        raise InputError(f"{option}: duplicate names in {text!r}")
    return names


def _max_degree(text: str | None) -> dict[str, int]:
    result: dict[str, int] = {}
    if not text:
        return result
    for part in text.split(","):
        name, sep, value = part.partition("=")
        try:
            if not sep:
                raise ValueError
            result[name.strip()] = int(value)
        except ValueError:
            raise InputError(f"--max-degree: {part.strip()!r} is not NAME=INTEGER") from None
    return result


def register(parser: argparse.ArgumentParser) -> None:
    """Add the arguments of ``flexvehicle fit``."""
    parser.epilog = (
        "Which settings for what: reproduce the paper: the defaults (Morelli's sigma0^2 = var(y), k = 1); "
        "best prediction from data with independent noise: --sigma residual (k = 2, Mallows' Cp); noisy flight "
        "data or model error: --selection cv. --holdout 0.2 shows whether the selection helped."
    )
    parser.add_argument("data", metavar="DATA.csv", help="aerodynamic database, header 'name' or 'name [unit]'")
    parser.add_argument("--inputs", required=True, help="explanatory variables, e.g. alpha_deg,beta_deg,mach "
                        "(columns ending in _deg are converted to radians and named without the suffix)")
    parser.add_argument("--responses", required=True, help="coefficients to model, e.g. CA,CY,CN,Cl,Cm,Cn")
    parser.add_argument("--max-order", type=int, default=3, help="maximum total degree of the candidates (default 3)")
    parser.add_argument("--max-degree", default=None, metavar="NAME=N,...",
                        help="per-variable maximum exponent, e.g. mach=2 (model names, without _deg)")
    parser.add_argument("--k", type=float, default=None,
                        help="OFP weight k in PSE = MSE + k sigma0^2 n/m (default 1; 2 with --sigma residual)")
    parser.add_argument("--sigma", choices=("variance", "mean-square", "residual"), default="variance",
                        help="sigma0^2: variance of y (default, Morelli: reproduces the paper), mean square y'y/m "
                        "(the paper's tables) or the full model's residual variance (best prediction; k = 2 is "
                        "Mallows' Cp)")
    parser.add_argument("--selection", choices=("pse", "cv"), default="pse",
                        help="model size at the PSE minimum (default) or by K-fold cross-validation of the ranked "
                        "terms (noisy flight data)")
    parser.add_argument("--cv-rule", choices=("1se", "min"), default="1se",
                        help="with --selection cv: the smallest size within one standard error of the minimum "
                        "CV error (default) or the minimum")
    parser.add_argument("--folds", type=int, default=5, help="folds of --selection cv (default 5)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the shuffled folds and held-out split (default 0)")
    check = parser.add_mutually_exclusive_group()
    check.add_argument("--holdout", type=float, default=None, metavar="FRACTION",
                       help="also report the held-out RMS error of the selected and of the full candidate model, "
                       "fitted without a shuffled FRACTION of the points (e.g. 0.2); the written models use all points")
    check.add_argument("--holdout-folds", type=int, default=None, metavar="K",
                       help="the same report by K-fold cross-validation (every point held out once)")
    parser.add_argument("--ranking", choices=("oneshot", "greedy"), default="oneshot",
                        help="one-shot DERR ranking (default) or greedy forward selection")
    parser.add_argument("--coefficients", choices=("refit", "exact"), default="refit",
                        help="least squares on the selected monomials (default) or the exact orthogonal mapping")
    parser.add_argument("--include", default="", help="extra candidate terms, e.g. alpha^5,alpha^4*mach")
    parser.add_argument("--exclude", default="", help="candidate terms to drop, e.g. alpha*beta")
    parser.add_argument("--symmetry", choices=("none", "cruciform"), default="none",
                        help="restrict the candidates to the terms each coefficient may have for a vehicle "
                             "symmetric about both body planes (cruciform; see flexvehicle.symmetry)")
    parser.add_argument("--check-symmetry", choices=("cruciform",), default=None,
                        help="report the selected terms that break this symmetry (implied by --symmetry)")
    parser.add_argument("--table-rows", type=int, default=10,
                        help="rows of the printed and markdown tables (default 10)")
    parser.add_argument("--out", default="results/fit", metavar="DIR", help="output folder (default results/fit)")
    from ._options import add_json_option

    add_json_option(parser)
    parser.set_defaults(handler=run)


def _selection_text(args) -> str:
    if args.selection == "cv":
        rule = "one-standard-error rule" if args.cv_rule == "1se" else "minimum"
        return f"cv ({args.folds} shuffled folds, seed {args.seed}, {rule})"
    return "pse"


def _holdout_text(report: dict) -> str:
    how = (f"{report['fraction']:g} held out" if report["method"] == "holdout"
           else f"{report['folds']}-fold cross-validation")
    if report["ratio"] < 0.98:
        verdict = "the selection helped"
    elif report["ratio"] > 1.02:
        verdict = "the full model predicts better"
    else:
        verdict = "selection and full model predict alike (within 2 %)"
    return (f"held-out rms ({how}, seed {report['seed']}, {report['n_test']} points): selected model "
            f"{report['rms_selected']:.4g}, full candidate model ({report['n_candidates']} terms) "
            f"{report['rms_full']:.4g}, ratio {report['ratio']:.3f}: {verdict}")


def _write_holdout_csv(holdouts: dict, path) -> None:
    import csv

    with open(path, "w", newline="", encoding="utf-8") as handle:
        writer = csv.writer(handle)
        writer.writerow(["response", "method", "fraction_or_folds", "seed", "n_test", "rms_selected", "rms_full",
                         "ratio", "n_terms_selected", "n_candidates"])
        for response, report in holdouts.items():
            writer.writerow([response, report["method"], report.get("fraction", report.get("folds")), report["seed"],
                             report["n_test"], repr(report["rms_selected"]), repr(report["rms_full"]),
                             repr(report["ratio"]), " ".join(str(n) for n in report["n_terms_selected"]),
                             report["n_candidates"]])


def _check_finite(model) -> None:
    """Refuse a fit whose numbers overflowed double precision (data of 1e308): they cannot be
    written as JSON, and they are no model."""
    try:
        json.dumps(model.to_dict(), allow_nan=False)
    except ValueError:
        raise InputError("the fit overflowed double precision (non-finite coefficients "
                         "or statistics): scale the data (e.g. to values of order 1)") from None


def _file_stem(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", name)


def _aero_model_set(models: dict, inputs: list[str]):
    """The models as an AeroModel when the responses make a complete set, else None."""
    from ..aero import AeroModel

    if sorted(inputs) != ["alpha", "beta", "mach"]:
        return None
    ca_on = models.get("CA_motor_on", models.get("CA"))
    ca_off = models.get("CA_motor_off", models.get("CA"))
    keys = ("CY", "CN", "Cl", "Cm", "Cn")
    if ca_on is None or ca_off is None or any(key not in models for key in keys):
        return None
    chosen = {"CA_motor_on": ca_on, "CA_motor_off": ca_off, **{key: models[key] for key in keys}}
    return AeroModel(chosen, vehicle="fitted", description="GANAM models fitted by flexvehicle fit")


def run(args: argparse.Namespace) -> int:
    """Fit every response, write the reports atomically, print the summary or JSON."""
    import numpy as np

    from ..ganam import fit
    from ..ganam.dataio import CsvTable, fit_columns
    from ..ganam.validation import holdout_report
    from ..ganam.report import table_markdown, table_rows, write_table_csv, write_table_markdown
    from ..output import atomic_output_dir
    from ..plots.ganam import plot_pse
    from ..progress import ProgressBar

    inputs = _names(args.inputs, "--inputs")
    responses = _names(args.responses, "--responses")
    both = [name for name in responses if name in inputs]
    if both:
        raise InputError(f"--responses {args.responses}: {', '.join(both)} is also in --inputs; a response "
                         "cannot be one of its own explanatory variables")
    if args.max_order < 1:
        raise InputError(f"--max-order must be >= 1, got {args.max_order}")
    if args.table_rows < 1:
        raise InputError(f"--table-rows must be >= 1, got {args.table_rows}")
    if args.folds < 2:
        raise InputError(f"--folds must be >= 2, got {args.folds}")
    if args.seed < 0:
        raise InputError(f"--seed must be >= 0, got {args.seed}")
    if args.holdout is not None and not 0.0 < args.holdout < 1.0:
        raise InputError(f"--holdout must be a fraction between 0 and 1 (exclusive), got {args.holdout:g}")
    if args.holdout_folds is not None and args.holdout_folds < 2:
        raise InputError(f"--holdout-folds must be >= 2, got {args.holdout_folds}")
    include = [t for t in (p.strip() for p in args.include.split(",")) if t]
    exclude = [t for t in (p.strip() for p in args.exclude.split(",")) if t]
    max_degree = _max_degree(args.max_degree)
    if args.symmetry != "none":  # the candidates each coefficient may have (flexvehicle.symmetry)
        import functools

        from ..symmetry import symmetric_fit, with_symmetry
        fit = functools.partial(symmetric_fit, symmetry=args.symmetry)
        holdout_report = with_symmetry(holdout_report, args.symmetry)

    table = CsvTable(args.data)
    try:
        data, model_inputs, units = fit_columns(table, inputs, responses)
        models, holdouts = {}, {}
        options = dict(max_order=args.max_order, k=args.k, sigma=args.sigma, ranking=args.ranking,
                       coefficients=args.coefficients, include=include, exclude=exclude, max_degree=max_degree,
                       selection=args.selection, folds=args.folds, seed=args.seed, cv_rule=args.cv_rule)
        progress = ProgressBar(len(responses), label="fit", enabled=sys.stderr.isatty())
        for index, response in enumerate(responses):
            try:
                with np.errstate(all="ignore"):  # an overflow is refused below, with one line
                    models[response] = fit(data, response, model_inputs, units=units, **options)
                _check_finite(models[response])
                if args.holdout is not None or args.holdout_folds is not None:
                    holdouts[response] = holdout_report(data, response, model_inputs, fraction=args.holdout,
                                                        holdout_folds=args.holdout_folds, holdout_seed=args.seed,
                                                        **options)
            except InputError as error:
                raise InputError(f"{args.data}: {response}: {error}") from None
            progress.update(index + 1)
        progress.close()
    except MemoryError:
        table = data = None
        raise InputError(f"{args.data}: the fit of {len(responses)} response(s) does not fit in "
                         "memory; fit a subset of the rows or lower --max-order") from None

    aero = _aero_model_set(models, model_inputs)
    checked = args.check_symmetry or (args.symmetry if args.symmetry != "none" else None)
    if checked:
        from ..symmetry import check_model
        violations = {response: check_model(model, checked) for response, model in models.items()}
    from ..plots import captioned
    from ..provenance import caption, file_sha256, provenance

    record = provenance("flexvehicle fit", args, vehicle=False,
                        data={"file": str(args.data), "sha256": file_sha256(args.data)})
    written = {}
    with atomic_output_dir(args.out, replace_all=True) as stage, \
            captioned(caption(record, ("--max-order", "--ranking", "--sigma", "--symmetry")) + f" | {args.data}"):
        for response, model in models.items():
            stem = _file_stem(response)
            files = {
                "model": f"{stem}_model.json",
                "table_md": f"{stem}_table.md",
                "table_csv": f"{stem}_table.csv",
                "plot": f"{stem}_pse.png",
            }
            model.to_json(stage / files["model"])
            write_table_markdown(model, stage / files["table_md"], rows=args.table_rows)
            write_table_csv(model, stage / files["table_csv"])
            plot_pse(model, stage / files["plot"])
            written[response] = files
        if aero is not None:
            aero.to_json(stage / "aero_model.json")
        if holdouts:
            _write_holdout_csv(holdouts, stage / "holdout.csv")
        (stage / "summary.json").write_text(json.dumps({"provenance": record, "files": written}, indent=2) + "\n",
                                            encoding="utf-8")

    if args.json:
        report = {
            "data": str(args.data),
            "m": len(table),
            "inputs": model_inputs,
            "out": str(args.out),
            "aero_model": "aero_model.json" if aero is not None else None,
            "responses": {
                response: {
                    "terms": model.terms,
                    "coefficients": [float(c) for c in model.coefficients],
                    "n_selected": model.n_selected,
                    "equation": model.equation(),
                    "pse": model.statistics["pse"],
                    "r_squared": model.statistics["r_squared"],
                    "pse_model": "orthogonal-function model of the first n ranked functions",
                    "residual_mse": model.statistics["residual_mse"],
                    "holdout": holdouts.get(response),
                    "dependent": model.dependent,
                    "files": written[response],
                    "table": table_rows(model, args.table_rows),
                    **({"symmetry": {"checked": checked, "breaking_terms": [
                        {"term": v.term, "coefficient": v.coefficient, "planes": list(v.planes)}
                        for v in violations[response]]}} if checked else {}),
                }
                for response, model in models.items()
            },
        }
        print(json.dumps(report, indent=2))
        return 0

    units_text = ", ".join(f"{name} [{units[name]}]" if units.get(name) else name for name in model_inputs)
    first = next(iter(models.values()))
    print(
        f"GANAM fit of {args.data}: m = {len(table)} points; inputs {units_text}; max order {args.max_order} "
        f"({first.settings['n_candidates']} candidates); sigma0^2 {args.sigma}, k = {first.settings['k']:g}; "
        f"ranking {args.ranking}; selection {_selection_text(args)}; coefficients {args.coefficients}"
    )
    if args.symmetry != "none":
        counts = ", ".join(f"{response} {model.settings['n_candidates']}" for response, model in models.items())
        print(f"symmetry {args.symmetry}: the candidates of each coefficient restricted to its conforming terms "
              f"({counts})")
    for response, model in models.items():
        print()
        print(f"{response}: {model.n_selected} term(s) selected ({', '.join(model.terms[: model.n_selected])}), "
              f"PSE = {model.statistics['pse']:.6g} (orthogonal-function model), "
              f"refit residual rms = {model.statistics['residual_rms']:.4g}")
        print(f"  {model.equation()}")
        print(f"  R^2 = {model.statistics['r_squared']:.4f} (fit of the selected terms to the data)")
        if response in holdouts:
            print(f"  {_holdout_text(holdouts[response])}")
        if model.dependent:
            print(f"  dependent candidates skipped: {', '.join(model.dependent)}")
        if checked:
            breaking = ", ".join(f"{v.term} ({' and '.join(v.planes)})" for v in violations[response])
            kept = f" ({model.settings['n_candidates']} conforming candidates)" if args.symmetry != "none" else ""
            print(f"  {checked} symmetry{kept}: " + (f"broken by {breaking}" if breaking else "every term conforms"))
    print()
    if len(models) == 1:
        print(table_markdown(first, rows=args.table_rows))
    tail = " and aero_model.json" if aero is not None else ""
    tail += ", holdout.csv" if holdouts else ""
    print(f"Wrote model JSON, table (md, csv) and PSE plot per response{tail} to {args.out}")
    return 0
