"""The commands of the command line: for each, the function that adds its flags and the one that runs it.

:mod:`scpg.cli` holds the table that names them. Each run function parses, then calls one
function of the package and prints what it returns.
"""

from __future__ import annotations

import math
import sys
from dataclasses import fields, replace
from pathlib import Path

from scpg.flags import LazyHelp, comma_items, comma_numbers, out_path
from scpg.records import dumps


def _field_default(cls, name: str):
    """The default of dataclass ``cls``'s field ``name`` (the one place a default is written)."""
    return next(f.default for f in fields(cls) if f.name == name)


def _names(items) -> str:
    return ", ".join(items)


def _add_run(r) -> None:
    from scpg.experiments.config import RunOptions
    from scpg.flags import add_options

    add_options(r, RunOptions)
    r.add_argument("--out", type=out_path, default=Path("out"), help="output folder (default ./out)")
    r.add_argument("--json", action="store_true", help="print the summary as JSON on stdout")
    r.add_argument("--no-plot", action="store_true", help="skip the figure")
    r.add_argument("--format", default="npz",
                   help="also write the spikes in the field's formats, beside spikes.npz: npz (only), nwb "
                        "(spikes.nwb: Units per cell, the Ref rate and sensor voltage, the connections), neo "
                        "(spikes.nix: a Neo Block as NIX, one Group per population); comma-separated for several "
                        "(needs pip install 'scpg[formats]')")
    r.add_argument("--compress-spikes", action="store_true",
                   help="write spikes.npz compressed (smaller; costs about as long as simulating)")
    r.add_argument("--connections", action="store_true",
                   help="also write connections.npz, the synapses drawn from the seed (readers that need them "
                        "draw them again from config.toml when the file is absent: the same synapses)")
    r.add_argument("--experimenter", default=None, metavar="NAMES",
                   help="who ran it, for spikes.nwb: 'Last, First', several separated by ';'")


def _add_compare(k) -> None:
    from scpg.experiments.compare import CompareOptions
    from scpg.flags import add_options

    add_options(k, CompareOptions)
    k.add_argument("--out", type=out_path, default=Path("out/compare"), help="output folder")
    k.add_argument("--json", action="store_true", help="print the result as JSON on stdout")


def _add_scheduling(p, default: str) -> None:
    from scpg.flags import add_options
    from scpg.studies import Scheduling

    add_options(p, Scheduling, defaults={"scheduler": default})


def _scheduling(args):
    """The :class:`~scpg.studies.Scheduling` the study flags ask for (checked there, once)."""
    from scpg.flags import options_of
    from scpg.studies import Scheduling

    return Scheduling(**options_of(args, Scheduling))


def _add_reproduce(e) -> None:
    from scpg.experiments.reproduce import ReproduceOptions
    from scpg.flags import add_options
    from scpg.studies import LOCAL

    add_options(e, ReproduceOptions, defaults={"scheduler": LOCAL})
    e.add_argument("--out", type=out_path, default=None, help="output folder (default out/reproduce/NAME)")


def _add_calibrate(c) -> None:
    from scpg.experiments.calibration import Settings
    from scpg.experiments.calibration.settings import FAILURE_TERMS
    from scpg.studies import INLINE

    c.add_argument("--out", type=out_path, default=Path("out/calibration.json"), help="result file")
    c.add_argument("--report", type=Path, default=None,
                   help="folder for pareto.png and calibration.md (default: beside --out)")
    c.add_argument("--work", type=Path, default=None,
                   help="folder of finished trials, for resuming (default: --out with .work)")
    c.add_argument("--trials", type=int, default=None,
                   help=f"trials of the graded CMA-ES leg, in whole generations of {_field_default(Settings, 'popsize')} "
                        f"(default {Settings().legs[0].generations * Settings().popsize}; the 8 Hz leg adds "
                        f"{Settings().legs[1].generations * Settings().popsize})")
    c.add_argument("--start", default=None, metavar="PRESET|FILE",
                   help="where the search starts: a preset (paper, paper-v3, paper-v2, paper-v1) or a calibration record "
                        "(its 'parameters'); default the documented start point (docs/model.md)")
    c.add_argument("--emulation-rates", default=None, metavar="HZ,...",
                   help="Ref rates (Hz) at which the fit scores the full network on the SpiNNaker and Loihi "
                        "emulations, a comma list or start:stop:step (default "
                        + ",".join(f"{r:g}" for r in Settings().emulation_rates_hz) + ")")
    c.add_argument("--failure-term", default=None, choices=FAILURE_TERMS,
                   help="'fraction': the worst unhealthy fraction over the fit's conditions; 'margin': the worst mean "
                        "shortfall from perfect alternation over the numerics (default "
                        f"{_field_default(Settings, 'failure_term')}; docs/model.md)")
    c.add_argument("--quick", action="store_true", help="tiny search (for tests): a few trials, seeds and seconds")
    _add_scheduling(c, INLINE)   # a generation is one batched run on the engine's threads


def _add_robot(w) -> None:
    from scpg.flags import add_options
    from scpg.robot.config import WalkConfig

    add_options(w, WalkConfig, defaults={"video": True})
    w.add_argument("--gif", action="store_true", help="write walk.gif instead of walk.mp4")
    w.add_argument("--mcap", action="store_true",
                   help="also write walk.mcap, ROS 2 schemas in robot time: /tf, /tf_static and the URDF "
                        "(/robot_description), joint states with velocity and effort, joint targets, IMU, odometry, "
                        "body pose, foot wrenches and forces, diagnostics, sensor, Ref rate, A/B phase and drives, "
                        "CPG frequency, gait and commands (Foxglove: docs/foxglove_layout.json)")
    w.add_argument("--out", type=out_path, default=Path("out/robot"), help="output folder (default out/robot)")
    w.add_argument("--json", action="store_true", help="print the summary as JSON on stdout")


def _add_sensor_conditioning(p) -> None:
    """``--sensor-gain`` and ``--sensor-offset-v``, as ``scpg robot`` and ``scpg live`` declare them."""
    from scpg.flags import add_options
    from scpg.robot.config import WalkConfig

    add_options(p, WalkConfig, only=("sensor_gain", "sensor_offset_v"))


def _add_robot_adapt(a) -> None:
    from scpg.robot.config import CONDITIONS, DEFAULT_VALUES
    from scpg.robot.specs import robot_names
    from scpg.studies import LOCAL

    units = {c: f" ({u})" if u else "" for c, (_, u) in CONDITIONS.items()}
    a.add_argument("--model", default="quadruped", help=f"robot: {_names(robot_names())} (default quadruped)")
    a.add_argument("--condition", default="payload",
                   help=f"condition: {_names(c + units[c] for c in CONDITIONS)} (default payload)")
    a.add_argument("--values", default=None,
                   help="comma-separated values (default: " + "; ".join(
                       f"{c} {','.join(f'{v:g}' for v in vals)}" for c, vals in DEFAULT_VALUES.items()) + ")")
    a.add_argument("--seeds", type=int, default=3, help="seeds per value (default 3)")
    a.add_argument("--seed", type=int, default=1, help="first seed (default 1)")
    a.add_argument("--duration-s", type=float, default=20.0, help="robot time per walk in s (default 20)")
    a.add_argument("--sensor-feet", default=None,
                   help="comma-separated legs whose FSR voltages are averaged into Ref (default: all legs)")
    _add_sensor_conditioning(a)
    a.add_argument("--open-voltages", default=None, metavar="V,...",
                   help="also walk open loop with Ref fixed at each of these voltages (a sweep: which fixed "
                        "frequency is best at each value, beside the closed loop)")
    a.add_argument("--mcap", action="store_true",
                   help="also each walk computed now as walks/<task>.mcap (ROS 2 channels; docs/robots.md)")
    a.add_argument("--out", type=out_path, default=Path("out/robot-adapt"), help="output folder")
    _add_scheduling(a, LOCAL)    # the walks in parallel, one per core (a LocalCluster)


def _add_robot_feedback(a) -> None:
    from scpg.robot.specs import robot_names
    from scpg.robot.studies.feedback import VOLTAGES
    from scpg.studies import LOCAL

    a.add_argument("--model", default="quadruped", help=f"robot: {_names(robot_names())} (default quadruped)")
    a.add_argument("--conditions", default=None,
                   help="comma-separated conditions (default all: flat, payload 1x, payload 2x, rough 1 cm, "
                        "rough 2 cm, slope +10, slope -10)")
    a.add_argument("--seeds", type=int, default=3, help="evaluation seeds (default 3)")
    a.add_argument("--seed", type=int, default=21, help="first evaluation seed (default 21)")
    a.add_argument("--tune-seeds", default="1,2", help="comma-separated seeds the voltages are chosen on (default 1,2)")
    a.add_argument("--voltages", default=",".join(f"{v:g}" for v in VOLTAGES), metavar="V,...",
                   help="the fixed voltages tried (default " + ",".join(f"{v:g}" for v in VOLTAGES) + ")")
    a.add_argument("--duration-s", type=float, default=20.0, help="robot time per walk in s (default 20)")
    a.add_argument("--out", type=out_path, default=Path("out/robot-feedback"), help="output folder")
    _add_scheduling(a, LOCAL)    # the walks in parallel, one per core (a LocalCluster)


def _add_robot_adaptation(a) -> None:
    from scpg.robot.compose import COURSES
    from scpg.robot.specs import robot_names
    from scpg.robot.studies.adaptation import CMA_BUDGET, VOLTAGES
    from scpg.studies import LOCAL

    a.add_argument("--model", default="quadruped", help=f"robot: {_names(robot_names())} (default quadruped)")
    a.add_argument("--course", default="mixed", help=f"course: {', '.join(COURSES)} (default mixed)")
    a.add_argument("--tune-seeds", default="1,2", help="comma-separated seeds the contenders are tuned on (default 1,2)")
    a.add_argument("--seeds", default="11,12", help="comma-separated evaluation seeds, none a tuning seed (default 11,12)")
    a.add_argument("--voltages", default=",".join(f"{v:g}" for v in VOLTAGES), metavar="V,...",
                   help="the fixed voltages tried (default 0-5 V in 0.5 V steps)")
    a.add_argument("--duration-s", type=float, default=None,
                   help="robot time per walk in s (default: the course's, in which every robot meets every segment)")
    a.add_argument("--cma-budget", type=int, default=CMA_BUDGET,
                   help=f"closed_tuned: CMA-ES candidates in all, each walked on every tuning seed (default {CMA_BUDGET})")
    a.add_argument("--out", type=out_path, default=Path("out/robot-adaptation"), help="output folder")
    _add_scheduling(a, LOCAL)    # the walks in parallel, one per core (a LocalCluster)


def _add_live(v) -> None:
    from scpg.flags import add_options
    from scpg.robot.hardware.live import LiveConfig

    add_options(v, LiveConfig)             # the sample format's flags from its nested record


def _add_robot_check(k) -> None:
    from scpg.robot.config import _robot_names

    k.add_argument("--model", required=True, help=LazyHelp(lambda: "the registered robot to check: "
                                                            + ", ".join(_robot_names())))
    k.add_argument("--no-stand", dest="stand", action="store_false",
                   help="skip the stand test (the contract and the joints' directions only; no network run)")
    k.add_argument("--json", action="store_true", help="print the report as JSON on stdout")


def _add_export(x) -> None:
    from scpg.model.presets import PRESETS
    from scpg.neuromorphic.exporters import available_formats, exporter
    from scpg.neuromorphic.nir_io import RECEPTOR_FORMS

    formats = "; ".join(f"{n}: {exporter(n).says}" for n in available_formats())
    x.add_argument("--format", default="nir", help=f"the file format, one registered (scpg.exporters): {formats} "
                                                  "(default nir)")
    x.add_argument("--out", type=out_path, required=True, help="output file, e.g. cpg.nir")
    source = x.add_mutually_exclusive_group()
    source.add_argument("--config", type=Path, help="TOML run configuration whose network is exported")
    source.add_argument("--preset", default=None, help=f"network preset: {_names(PRESETS)} (default paper)")
    x.add_argument("--seed", type=int, default=1, help="run seed the connection lists are drawn from (default 1)")
    x.add_argument("--receptors", default=RECEPTOR_FORMS[0],
                   help=f"{_names(RECEPTOR_FORMS)}: one LI node per receptor (exact) or one CubaLIF per population "
                        f"(default {RECEPTOR_FORMS[0]})")
    x.add_argument("--json", action="store_true", help="print what was written as JSON")


def _add_import(i) -> None:
    from scpg.neuromorphic.exporters import readable

    i.add_argument("file", type=Path, help="network file, e.g. an NIR file")
    i.add_argument("--format", default=None, help=f"its format, one registered that reads: {_names(readable())} "
                                                  "(default: by the file's suffix)")
    i.add_argument("--out", type=out_path, default=Path("out/import"), help="output folder (default out/import)")
    i.add_argument("--json", action="store_true", help="print what was read as JSON")


def _flag(name: str) -> str:
    return "--" + name.replace("_", "-")


def _cmd_run(args) -> int:
    from scpg.experiments.run import RunOptions, resolve_run, run_config, write_outputs
    from scpg.flags import options_of

    formats = tuple(f for f in comma_items("format", args.format) if f != "npz")
    people = None
    if formats or args.experimenter is not None:   # the formats' module only where a format is asked for
        from scpg.errors import check_choice
        from scpg.experiments.formats import SPIKE_FORMATS, experimenters

        for name in formats:
            check_choice("format", name, ["npz", *SPIKE_FORMATS])
        people = experimenters(args.experimenter)      # checked before the run
    options = RunOptions(**options_of(args, RunOptions))
    cfg = resolve_run(options, label=_flag)
    result = run_config(cfg)
    summary = write_outputs(cfg, result, args.out, plot=not args.no_plot, compress_spikes=args.compress_spikes,
                            formats=formats, experimenter=people, connections=args.connections)
    if result.info.get("spikes_valid") is False:
        print(f"scpg: warning: {cfg.backend} ran on a virtual SpiNNaker board: the network was built, mapped and "
              f"its data generated ({result.info.get('n_cores')} cores, {result.info.get('data_spec_bytes')} "
              "bytes), but a virtual board returns no spikes (docs/backends.md says how to use a real one)",
              file=sys.stderr)
    if args.json:
        print(dumps(summary))
    else:
        f = summary.get("frequency_hz")
        rhythm = summary.get("rhythm")
        health = ""
        if rhythm:
            health = "rhythm healthy" if rhythm["healthy"] else (
                f"rhythm NOT healthy (longest gap {rhythm['longest_gap_ms']:.0f} ms, tonic: "
                f"{', '.join(rhythm['tonic']) or 'none'}, silent: {', '.join(rhythm['silent']) or 'none'})")
            health = ", " + health
        alt = summary.get("alternation")
        # the whole run's A+B burst rate, under whatever stimulus it had: not the paper's CPG_AB-alone value
        print(f"A+B bursts per second over the whole run {f if f is None else round(f, 2)} Hz, "
              f"alternation {alt if alt is None else round(alt, 3)}"
              f"{health}; wrote {args.out}/")
        levels = _per_sensor_level(cfg, summary)
        if levels:
            print(levels)
    return 0


#: The paper's numbers for its step protocol (section 3.1.2), printed beside a run of it.
PAPER_STEPS = "the paper, section 3.1.2: about 8 Hz at 0 V and 15 Hz at 5 V"


def _per_sensor_level(cfg, summary: dict) -> str | None:
    """``0 V: 10.1 Hz, 5 V: 14.4 Hz``: the mean segment frequency at each sensor voltage of a stepped run."""
    from scpg.sensors.schedule import Unit

    segments, stim = summary.get("segments") or [], cfg.stimulus
    if stim.unit is not Unit.VOLT or len(segments) != len(stim.values) or len(set(stim.values)) < 2:
        return None
    by_level: dict[float, list[float]] = {}
    for v, s in zip(stim.values, segments):
        if s.get("frequency_hz") is not None:
            by_level.setdefault(float(v), []).append(float(s["frequency_hz"]))
    text = ", ".join(f"{v:g} V: {sum(f) / len(f):.1f} Hz" for v, f in sorted(by_level.items()))
    return f"per sensor level: {text}" + (f" ({PAPER_STEPS})" if stim.spec == "paper-steps" else "")


def _cmd_compare(args) -> int:
    from scpg.experiments.compare import CompareOptions, compare, parse_rates, sweep_table, timing_table
    from scpg.flags import options_of
    from scpg.model.presets import preset

    o = CompareOptions(**options_of(args, CompareOptions))      # checked here, once
    backends = o.backend_names
    record = compare(backends, parse_rates(o.rates), o.seed_list, o.duration_ms, args.out, o.transient_ms,
                     o.agreement_ms, network=preset(o.preset), progress=lambda m: print(m, file=sys.stderr, flush=True))
    if args.json:
        print(dumps(record, default=float))
    else:
        print(sweep_table(record["sweep"]))
        print(f"\nThe agreement run's simulation loop ({record['agreement_ms']:g} ms simulated):")
        print(timing_table(record["timings_s"], backends[0]))
        for name, a in record["agreement"].items():
            print(f"{name} vs {backends[0]}: identical until {a['identical_until_ms']:g} ms, "
                  f"{100 * a['shared_fraction']:.1f}% spikes shared within {a['tolerance_ms']:g} ms")
    return 0


def _cmd_reproduce(args) -> int:
    from scpg.experiments.reproduce import ReproduceOptions, reproduce
    from scpg.flags import options_of

    o = ReproduceOptions(**options_of(args, ReproduceOptions))       # checked here, once
    out = args.out or Path("out/reproduce") / o.name
    run = o.scheduling
    done = reproduce(o.name, out, quick=o.quick, scheduler=run.scheduler, workers=run.workers,
                     backends=o.backend_names, progress=run.progress, seed_base=o.seed, formats=o.formats)
    for name, d in done.items():
        for r in d["report"]:
            h = r.get("healthy_fraction")
            distance = "" if r["verdict"] != "no band" or r["distance"] is None else f"   ours - paper {r['distance']:+.3g}"
            print(f"{r['verdict']:7s} {name:16s} {r['quantity']:52s} paper {str(r['paper']):>22s}   ours "
                  f"{r['ours_mean']:.3g} ± {r['ours_sd']:.2g}" + ("" if h is None else f"   rhythm {100 * h:.0f} %")
                  + distance)
    print(f"wrote {out}/")
    return 0


def _cmd_calibrate(args) -> int:
    from scpg.errors import check_number
    from scpg.experiments.calibration import Settings, calibrate, plot_front, save, start_point, write_markdown

    settings = Settings.quick() if args.quick else Settings()
    if args.trials is not None:
        check_number("trials", args.trials, low=1, high=100_000, integer=True)
        first = replace(settings.legs[0], generations=math.ceil(args.trials / settings.popsize))
        settings = replace(settings, legs=(first,) + settings.legs[1:])
    if args.emulation_rates is not None:
        from scpg.experiments.compare import parse_rates

        rates = tuple(parse_rates(args.emulation_rates, "emulation_rates"))
        settings = replace(settings, emulation_rates_hz=rates)
    if args.failure_term is not None:
        settings = replace(settings, failure_term=args.failure_term)
    run = _scheduling(args)
    if args.start is not None:
        settings = replace(settings, start=start_point(args.start))
    report = args.report or args.out.parent
    work = args.work or args.out.with_suffix(".work")
    record = calibrate(settings, work, run.scheduler, run.workers, progress=run.progress,
                       say=lambda m: print(m, file=sys.stderr, flush=True))
    save(record, args.out)
    from scpg.outputs import staged

    with staged(report) as tmp:
        plot_front(record, tmp / "pareto.png")
        write_markdown(record, tmp / "calibration.md")
    print(dumps({"parameters": record["parameters"], "checks": record["checks"]}))
    return 0


def _legs(text: str | None) -> tuple[str, ...] | None:
    return tuple(f.strip() for f in text.split(",") if f.strip()) if text else None


def _cmd_robot(args) -> int:
    from scpg.flags import options_of
    from scpg.robot.config import WalkConfig

    cfg = WalkConfig(**options_of(args, WalkConfig))      # checked before MuJoCo and the rest are imported
    from scpg.robot.simulation.report import write_walk
    from scpg.robot.simulation.run import walk

    summary = write_walk(walk(cfg, progress=not args.json), args.out, "walk.gif" if args.gif else "walk.mp4",
                         mcap=args.mcap)
    if args.json:
        print(dumps(summary))
    else:
        f = summary.get("cpg_frequency_hz")
        line = (f"{cfg.model}: {summary['distance_m']:.2f} m in {summary['duration_s']:g} s "
                f"({summary['mean_speed_m_s']:.3f} m/s), CPG {f if f is None else round(f, 2)} Hz, "
                f"{summary['falls']} falls, {summary['real_time_factor']:.1f}x real time")
        if cfg.realtime:
            rt = summary["realtime"]
            line += f", {rt['missed_deadlines']} missed deadlines"
            if rt["missed_at_s"]:
                line += f" (first at {rt['missed_at_s'][0]:g} s, worst {rt['max_lateness_ms']:.0f} ms late)"
        print(line + f"; wrote {args.out}/")
    return 0


def _cmd_robot_adapt(args) -> int:
    from scpg.errors import check_choice, check_number
    from scpg.robot.config import CONDITIONS, DEFAULT_VALUES
    from scpg.robot.studies.adapt import robot_adapt

    check_choice("condition", args.condition, list(CONDITIONS))
    n = check_number("seeds", args.seeds, low=1, high=1000, integer=True)
    values = comma_numbers("values", args.values if args.values is not None
                           else ",".join(f"{v:g}" for v in DEFAULT_VALUES[args.condition]))
    run = _scheduling(args)
    report = robot_adapt(args.out, args.model, args.condition, values, tuple(range(args.seed, args.seed + n)),
                         args.duration_s, progress=run.progress, scheduler=run.scheduler,
                         workers=run.workers, sensor_feet=_legs(args.sensor_feet), sensor_gain=args.sensor_gain,
                         sensor_offset_v=args.sensor_offset_v, open_voltages=comma_numbers("open_voltages",
                                                                                        args.open_voltages),
                         mcap=args.mcap)
    print((args.out / "table.md").read_text(), end="")
    print(f"wrote {args.out}/ (slope closed {report['modes']['closed']['slope_hz_per_n']} Hz/N)")
    return 0


def _cmd_robot_feedback(args) -> int:
    from scpg.errors import check_number
    from scpg.robot.studies.feedback import robot_feedback

    n = check_number("seeds", args.seeds, low=1, high=1000, integer=True)
    run = _scheduling(args)
    names = comma_items("conditions", args.conditions)
    tune = comma_numbers("tune_seeds", args.tune_seeds, integer=True)
    report = robot_feedback(args.out, args.model, tuple(range(args.seed, args.seed + n)), tune,
                            comma_numbers("voltages", args.voltages), args.duration_s, names,
                            progress=run.progress, scheduler=run.scheduler, workers=run.workers)
    print((args.out / "table.md").read_text(), end="")
    print(f"wrote {args.out}/ (best fixed voltage {report['best_fixed_voltage_v']:g} V)")
    return 0


def _cmd_robot_adaptation(args) -> int:
    from scpg.robot.studies.adaptation import robot_adaptation

    run = _scheduling(args)
    report = robot_adaptation(args.out, args.model, args.course, comma_numbers("seeds", args.seeds, integer=True),
                              comma_numbers("tune_seeds", args.tune_seeds, integer=True),
                              comma_numbers("voltages", args.voltages), args.duration_s, args.cma_budget,
                              progress=run.progress, scheduler=run.scheduler, workers=run.workers)
    print((args.out / "verdict.md").read_text(), end="")
    print(f"wrote {args.out}/ (best fixed voltage {report['best_fixed_voltage_v']:g} V)")
    return 0


def _cmd_robot_check(args) -> int:
    from scpg.robot.specs import robot_spec

    spec = robot_spec(args.model)                  # an unknown name lists the registered ones
    from scpg.robot.simulation.contract import format_report, robot_check

    report = robot_check(spec, stand=args.stand)
    print(dumps(report) if args.json else format_report(report))
    return 0


def _cmd_live(args) -> int:
    from scpg.flags import options_of
    from scpg.robot.hardware.live import SHUTDOWN_LIMIT_S, LiveConfig, run_live

    cfg = LiveConfig(**options_of(args, LiveConfig))
    run_live(cfg, shutdown_limit_s=SHUTDOWN_LIMIT_S)
    return 0


def _add_convert(c) -> None:
    from scpg.experiments.formats import SPIKE_FORMATS

    c.add_argument("folder", type=Path, help="a run folder written by scpg run (spikes.npz, config.toml, ...)")
    c.add_argument("--to", required=True, help=f"format: {_names(SPIKE_FORMATS)} (written into the folder)")
    c.add_argument("--experimenter", default=None, metavar="NAMES",
                   help="who ran it, for NWB: 'Last, First', several separated by ';'")


def _cmd_convert(args) -> int:
    from scpg.errors import check_choice
    from scpg.experiments.formats import SPIKE_FORMATS, RunRecord, experimenters, write_format
    from scpg.outputs import check_room, staged

    check_choice("to", args.to, list(SPIKE_FORMATS))
    record = RunRecord.from_folder(args.folder)
    # Room first, as scpg run does: an NWB or Neo file holds the spikes and the synapse table, about twice their
    # arrays (HDF5's own layout); HDF5 writing into a full disk or past ulimit -f can crash the process.
    s, conn = record.spikes, record.connections
    arrays = s.times_ms.nbytes + s.senders.nbytes + (0 if conn is None else sum(
        c.pre.nbytes + c.post.nbytes + c.weight.nbytes + c.delay.nbytes for c in conn.lists))
    check_room(args.folder, 2 * arrays + 2**20)
    with staged(args.folder) as tmp:
        path = write_format(record, tmp, args.to, experimenter=experimenters(args.experimenter))
    print(f"wrote {args.folder / path.name}: {record.spikes.times_ms.size} spikes of "
          f"{sum(b - a for a, b in record.spikes.slices.values())} cells")
    return 0


def _cmd_export(args) -> int:
    from scpg.errors import check_number
    from scpg.experiments.config import load_config
    from scpg.model.presets import preset
    from scpg.neuromorphic.exporters import export_network, exporter

    fmt = exporter(args.format)
    check_number("seed", args.seed, low=0, high=2**63 - 1, integer=True)
    network = load_config(args.config).network if args.config else preset(args.preset or "paper")
    options = {"receptors": args.receptors} if "receptors" in (fmt.options or {}) else {}
    path, connections = export_network(fmt.name, args.out, network, args.seed, **options)
    info = {"file": str(path), "format": fmt.name, "network": network.name, "seed": args.seed,
            "receptors": args.receptors,
            "populations": {p.name: p.size for p in network.populations}, "synapses": connections.n_synapses}
    print(dumps(info) if args.json else
          f"wrote {path}: {network.name}, {connections.n_synapses} synapses from seed {args.seed}, "
          f"receptors {args.receptors}")
    return 0


def _cmd_import(args) -> int:
    from scpg.experiments.config import RunConfig, save_config
    from scpg.neuromorphic.exporters import exporter, format_for
    from scpg.outputs import staged

    network, connections = exporter(args.format or format_for(args.file)).read(args.file)
    with staged(args.out) as tmp:        # the earlier import stays whole until this one is written
        save_config(RunConfig(network, seed=connections.seed), tmp / "config.toml")
        connections.save(tmp / "connections.npz")
    info = {"network": network.name, "seed": connections.seed, "synapses": connections.n_synapses,
            "populations": {p.name: p.size for p in network.populations}, "out": str(args.out)}
    print(dumps(info) if args.json else
          f"read {args.file}: {network.name}, {len(network.populations)} populations, {connections.n_synapses} "
          f"synapses; wrote {args.out}/config.toml and connections.npz")
    return 0


