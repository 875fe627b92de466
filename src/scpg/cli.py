"""Command line: ``scpg run``, ``scpg compare`` and ``scpg calibrate`` (``python -m scpg`` is the same)."""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING

from scpg import __version__
from scpg.errors import ConfigError

if TYPE_CHECKING:
    from scpg.model.io import RunConfig

EXIT_BAD_INPUT = 2


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="scpg", description="Adaptive spiking CPG (sCPG): simulate, measure, calibrate.")
    p.add_argument("--version", action="version", version=f"scpg {__version__}")
    sub = p.add_subparsers(dest="command", required=True)

    r = sub.add_parser("run", help="simulate a network under a stimulus and write spikes, summary and figures",
                       description="Simulate the sCPG and write spikes.npz, summary.json, frequency.csv, "
                                   "raster.png, config.toml and connections.npz into --out.")
    r.add_argument("--config", type=Path, help="TOML run configuration (see docs/model.md)")
    r.add_argument("--preset", default=None, help="network preset: paper (default) or cpg-ab")
    r.add_argument("--backend", default=None, help="simulator backend (default: native, the built-in engine)")
    r.add_argument("--duration-ms", type=float, default=None, help="simulated time in ms (default 5000)")
    r.add_argument("--seed", type=int, default=None, help="run seed: connectivity, initial V, Poisson input")
    stim = r.add_mutually_exclusive_group()
    stim.add_argument("--sensor-voltage", type=float, metavar="V", help="constant FSR voltage, 0-5 V")
    stim.add_argument("--ref-rate", type=float, metavar="HZ", help="constant Ref rate in Hz")
    stim.add_argument("--stimulus", metavar="SPEC-or-FILE",
                      help="schedule: paper-steps, paper-random, paper-ramp, constant:5V, steps:0V@0,5V@1000, "
                           "random:..., ramp:..., or a CSV file (time_ms,voltage_v | time_ms,rate_hz)")
    r.add_argument("--sensor-mapping", choices=["linear", "paper-eq4"], default=None,
                   help="voltage-to-rate map (default linear 0 V -> 0 Hz, 5 V -> 171 Hz)")
    r.add_argument("--isolate-ab", action="store_true", help="simulate CPG_AB alone (the paper's section 3.1.1)")
    r.add_argument("--i-st", type=float, metavar="NA", help="bias current of A and B in nA (paper: 2.2)")
    r.add_argument("--population-size", type=int, metavar="N", help="cells per population A, B, P1, P2")
    r.add_argument("--out", type=Path, default=Path("out"), help="output folder (default ./out)")
    r.add_argument("--json", action="store_true", help="print the summary as JSON on stdout")
    r.add_argument("--no-plot", action="store_true", help="skip the figure")

    k = sub.add_parser("compare", help="run one description on several backends: spike agreement and the Ref sweep",
                       description="Spike-for-spike agreement on identical draws, then the CPG_AB frequency over a "
                                   "Ref sweep per backend, Pearson r against the first backend, the overlay figure "
                                   "and a table. Writes compare.json, sweep.csv, sweep.png and table.md into --out.")
    k.add_argument("--backends", default="native,brian2",
                   help="comma-separated, the first is the reference (default native,brian2); "
                        "known: native, brian2, brian2-cython, brian2-standalone, nest, neuron, spinnaker")
    k.add_argument("--rates", default="0:180:20", help="Ref rates in Hz: start:stop:step or a list (default 0:180:20)")
    k.add_argument("--seeds", type=int, default=4, help="seeds per rate (default 4)")
    k.add_argument("--seed", type=int, default=1, help="first seed (default 1)")
    k.add_argument("--duration-ms", type=float, default=3000.0, help="simulated time per run (default 3000)")
    k.add_argument("--transient-ms", type=float, default=300.0, help="excluded from the frequency (default 300)")
    k.add_argument("--agreement-ms", type=float, default=1000.0, help="length of the spike agreement run (default 1000)")
    k.add_argument("--preset", default="paper", help="network preset (default paper)")
    k.add_argument("--out", type=Path, default=Path("out/compare"), help="output folder")
    k.add_argument("--json", action="store_true", help="print the result as JSON on stdout")

    e = sub.add_parser("reproduce", help="rerun an experiment of the paper's section 3 (or all) with figures",
                       description="Experiments: cpg-ab, population-size, steps, random, ramp, sweep, compare, all. "
                                   "Each writes table.csv, summary.csv, figures, config.json and report.json; "
                                   "'all' also writes report.md. Work runs in resumable chunks on Dask.")
    e.add_argument("name", help="experiment name, or all")
    e.add_argument("--quick", action="store_true", help="test-size run (seconds instead of minutes)")
    e.add_argument("--out", type=Path, default=None, help="output folder (default out/reproduce/NAME)")
    e.add_argument("--scheduler", default="local",
                   help="'local' (embedded Dask LocalCluster, default), 'inline' (no Dask), or a scheduler address")
    e.add_argument("--workers", type=int, default=None, help="LocalCluster workers (default: min(2, CPUs))")
    e.add_argument("--backends", default=None, help="sweep/compare: comma-separated backends (first = reference)")
    e.add_argument("--no-progress", action="store_true", help="no progress bar")

    c = sub.add_parser("calibrate", help="fit the paper's lost weights to its Brian 2 numbers",
                       description="Two-stage seeded search (docs/model.md); writes the result JSON.")
    c.add_argument("--out", type=Path, default=Path("out/calibration.json"), help="result file")
    c.add_argument("--quick", action="store_true", help="tiny search (for tests): 2 seeds, 1.5 s, few candidates")
    return p


def _resolve_run(args) -> RunConfig:
    from scpg.model.io import RunConfig, load_config
    from scpg.model.presets import preset
    from scpg.sensors.mapping import SensorMapping
    from scpg.sensors.schedule import constant, parse_stimulus

    if args.config is not None:
        cfg = load_config(args.config)
        if args.preset is not None:
            raise ConfigError("--preset and --config are exclusive; the config file names its network")
    else:
        cfg = RunConfig(preset(args.preset or "paper"))
    net = cfg.network
    if args.i_st is not None:
        for name in ("A", "B"):
            net.population(name)
        net = net.with_parameters(("A", "B"), i_offset=args.i_st)
    if args.population_size is not None:
        net = net.with_population_size(args.population_size, tuple(n for n in ("A", "B", "P1", "P2")
                                                                   if n in net.population_names))
    if args.isolate_ab:
        net = net.isolated(("A", "B"))
    mapping = SensorMapping(kind=args.sensor_mapping) if args.sensor_mapping else cfg.stimulus.mapping
    stimulus = cfg.stimulus
    if args.sensor_voltage is not None:
        stimulus = constant(args.sensor_voltage, "V", mapping)
    elif args.ref_rate is not None:
        stimulus = constant(args.ref_rate, "Hz", mapping)
    elif args.stimulus is not None:
        stimulus = parse_stimulus(args.stimulus, mapping)
    elif args.sensor_mapping:
        stimulus = replace(stimulus, mapping=mapping)
    changes = {"network": net, "stimulus": stimulus}
    for key in ("duration_ms", "seed", "backend"):
        if getattr(args, key) is not None:
            changes[key] = getattr(args, key)
    return replace(cfg, **changes)


def _cmd_run(args) -> int:
    from scpg.experiments.run import run_config, write_outputs

    cfg = _resolve_run(args)
    result = run_config(cfg)
    summary = write_outputs(cfg, result, args.out, plot=not args.no_plot)
    if result.extra.get("spikes_valid") is False:
        print(f"scpg: warning: {cfg.backend} ran on a virtual SpiNNaker board: the network was built, mapped and "
              f"its data generated ({result.extra.get('n_cores')} cores, {result.extra.get('data_spec_bytes')} "
              "bytes), but a virtual board returns no spikes (docs/backends.md says how to use a real one)",
              file=sys.stderr)
    if args.json:
        print(json.dumps(summary))
    else:
        f = summary.get("frequency_hz")
        print(f"CPG_AB frequency {f if f is None else round(f, 2)} Hz, alternation {summary.get('alternation')}; "
              f"wrote {args.out}/")
    return 0


def _cmd_compare(args) -> int:
    from scpg.errors import check_number
    from scpg.experiments.compare import compare, parse_rates, sweep_table
    from scpg.model.presets import preset

    backends = [b.strip() for b in args.backends.split(",") if b.strip()]
    n = check_number("seeds", args.seeds, low=1, high=10_000, integer=True)
    seed0 = check_number("seed", args.seed, low=0, high=2**63, integer=True)
    record = compare(backends, parse_rates(args.rates), list(range(seed0, seed0 + n)), args.duration_ms, args.out,
                     args.transient_ms, args.agreement_ms, network=preset(args.preset),
                     progress=lambda m: print(m, file=sys.stderr, flush=True))
    if args.json:
        print(json.dumps(record, default=float))
    else:
        print(sweep_table(record["sweep"]))
        for name, a in record["agreement"].items():
            print(f"{name} vs {backends[0]}: identical until {a['identical_until_ms']:g} ms, "
                  f"{100 * a['shared_fraction']:.1f}% spikes shared within {a['tolerance_ms']:g} ms")
    return 0


def _cmd_reproduce(args) -> int:
    from scpg.errors import check_number
    from scpg.experiments.reproduce import reproduce

    if args.workers is not None:
        check_number("workers", args.workers, low=1, high=1024, integer=True)
    backends = tuple(b.strip() for b in args.backends.split(",") if b.strip()) if args.backends else None
    out = args.out or Path("out/reproduce") / args.name
    done = reproduce(args.name, out, quick=args.quick, scheduler=args.scheduler, workers=args.workers,
                     backends=backends, progress=not args.no_progress)
    for name, d in done.items():
        for r in d["report"]:
            mark = {True: "ok  ", False: "MISS", None: "    "}[r["within"]]
            print(f"{mark} {name:16s} {r['quantity']:52s} paper {str(r['paper']):>22s}   ours "
                  f"{r['ours_mean']:.3g} ± {r['ours_sd']:.2g}")
    print(f"wrote {out}/")
    return 0


def _cmd_calibrate(args) -> int:
    from scpg.experiments.calibration import Settings, calibrate, save

    settings = Settings()
    if args.quick:
        settings = replace(settings, seeds=(101, 102), duration_ms=1500.0, w_cross_grid=(0.5, 1.0),
                           tau_refrac_grid=(2.0,), shortlist=1, de_maxiter=1, de_popsize=2)
    record = calibrate(settings, progress=lambda m: print(m, file=sys.stderr, flush=True))
    save(record, args.out)
    print(json.dumps({"parameters": record["parameters"], "stage2_best": record["stage2_best"]}))
    return 0


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    try:
        if args.command == "run":
            return _cmd_run(args)
        if args.command == "calibrate":
            return _cmd_calibrate(args)
        if args.command == "compare":
            return _cmd_compare(args)
        if args.command == "reproduce":
            return _cmd_reproduce(args)
    except ConfigError as err:
        print(f"scpg: error: {err}", file=sys.stderr)
        return EXIT_BAD_INPUT
    return 1  # pragma: no cover - argparse requires a command


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
