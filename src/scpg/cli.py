"""Command line: ``scpg run|compare|reproduce|calibrate|robot|robot-adapt|export|import|live`` (``python -m scpg`` too)."""

from __future__ import annotations

import argparse
import inspect
import json
import math
import sys
from dataclasses import fields, replace
from pathlib import Path

from scpg import __version__
from scpg.errors import ConfigError

EXIT_BAD_INPUT = 2


def _field_default(cls, name: str):
    """The default of dataclass ``cls``'s field ``name`` (the one place a default is written)."""
    return next(f.default for f in fields(cls) if f.name == name)


def _param_default(func, name: str):
    """The default of ``func``'s parameter ``name``."""
    return inspect.signature(func).parameters[name].default


def _names(items) -> str:
    return ", ".join(items)


#: Command -> (help line, description).
COMMAND_HELP = {
    "run": ("simulate a network under a stimulus and write spikes, summary and figures",
            "Simulate the sCPG and write spikes.npz, summary.json, frequency.csv, raster.png, config.toml and "
            "connections.npz into --out."),
    "compare": ("run one description on several backends: spike agreement and the Ref sweep",
                "Spike-for-spike agreement on identical draws, then the CPG_AB frequency over a Ref sweep per "
                "backend, Pearson r against the first backend, the overlay figure and a table. Writes "
                "compare.json, sweep.csv, sweep.png and table.md into --out."),
    "reproduce": ("rerun an experiment of the paper's section 3 (or all) with figures",
                  "Each experiment writes table.csv, summary.csv, figures, config.json and report.json; 'all' "
                  "also writes report.md. Work runs in resumable chunks on Dask."),
    "calibrate": ("fit the paper's lost weights to the shape of its sweep, its numbers and robustness",
                  "Seeded CMA-ES (two legs: the graded preset, and one that also weighs the steps' 8 Hz) of the "
                  "nine inter-population weights against every 20 Hz step of the Ref sweep, the paper's numbers, "
                  "the roles of P1 and P2 and the fraction of healthy seeds, a generation as batched native runs; "
                  "then a selection, an ablation and a validation on 200 held-out seeds (docs/model.md). Writes "
                  "the result JSON, the Pareto front figure and calibration.md; resumes after a kill."),
    "robot": ("closed loop: the sCPG walks a MuJoCo robot, its foot force as the FSR",
              "Walk a robot under the closed-loop sCPG (docs/robots.md). Writes summary.json, traces.csv, "
              "walk.png and walk.mp4 (unless --no-video) into --out."),
    "robot-adapt": ("CPG frequency under payload/slope/friction, closed vs open loop",
                    "For each value of a condition, walk closed-loop and open-loop (Ref fixed at the nominal "
                    "closed-loop voltage). Writes adapt.csv, table.md, adapt.png, report.json; resumes after a "
                    "kill."),
    "export": ("write the network, with the synapses drawn from --seed, as an NIR graph",
               "Export the sCPG to NIR (the neuromorphic interchange format read by snnTorch, Norse, Spyx, Lava, "
               "Rockpool and others): one LIF membrane per population with one LI synapse node per receptor "
               "(--receptors split, exact) or one CubaLIF per population (merged, one synaptic time constant), "
               "the connection lists as weight matrices, the delays as Delay nodes, Ref as the Input. What NIR "
               "cannot express is kept in metadata (docs/neuromorphic.md)."),
    "import": ("read an NIR graph back into a network and its connections",
               "Read an NIR file (one written by scpg export gives back the same network and synapses) and write "
               "config.toml and connections.npz into --out."),
    "live": ("a real FSR on a serial port drives the sCPG in real time; JSON lines out",
             "Read one FSR sample per line from a serial port (ADC counts or volts), run the sCPG in real time "
             "and stream leg phases and CPG frequency as JSON lines on stdout or UDP. Bad lines are counted and "
             "skipped; without valid samples the controller holds the last value, then falls back to the "
             "safe-state voltage (docs/robots.md)."),
}


def _add_run(r) -> None:
    from scpg.backends.registry import available_backends
    from scpg.experiments.config import RunConfig
    from scpg.model.presets import PRESETS
    from scpg.sensors.mapping import MappingKind

    r.add_argument("--config", type=Path, help="TOML run configuration (see docs/model.md)")
    r.add_argument("--preset", default=None, help=f"network preset: {_names(PRESETS)} (default paper)")
    r.add_argument("--backend", default=None, help=f"simulator backend: {_names(available_backends())} "
                                                    f"(default {_field_default(RunConfig, 'backend')})")
    r.add_argument("--duration-ms", type=float, default=None,
                   help=f"simulated time in ms (default {_field_default(RunConfig, 'duration_ms'):g})")
    r.add_argument("--seed", type=int, default=None, help="run seed: connectivity, initial V, Poisson input "
                                                           f"(default {_field_default(RunConfig, 'seed')})")
    stim = r.add_mutually_exclusive_group()
    stim.add_argument("--sensor-voltage", type=float, metavar="V", help="constant FSR voltage, 0-5 V")
    stim.add_argument("--ref-rate", type=float, metavar="HZ", help="constant Ref rate in Hz")
    stim.add_argument("--stimulus", metavar="SPEC-or-FILE",
                      help="schedule: paper-steps (default), paper-random, paper-ramp, constant:5V, "
                           "steps:0V@0,5V@1000, random:..., ramp:..., or a CSV file (time_ms,voltage_v | "
                           "time_ms,rate_hz)")
    r.add_argument("--sensor-mapping", default=None,
                   help=f"voltage-to-rate map: {_names(k.value for k in MappingKind)} "
                        "(default linear 0 V -> 0 Hz, 5 V -> 171 Hz)")
    r.add_argument("--isolate-ab", action="store_true",
                   help="simulate CPG_AB alone (the paper's section 3.1.1): the same as --preset cpg-ab")
    r.add_argument("--i-st", type=float, metavar="NA", help="bias current of A and B in nA (paper: 2.2)")
    r.add_argument("--population-size", type=int, metavar="N", help="cells per population A, B, P1, P2")
    r.add_argument("--out", type=Path, default=Path("out"), help="output folder (default ./out)")
    r.add_argument("--json", action="store_true", help="print the summary as JSON on stdout")
    r.add_argument("--no-plot", action="store_true", help="skip the figure")
    r.add_argument("--compress-spikes", action="store_true",
                   help="write spikes.npz compressed (smaller; costs about as long as simulating)")


def _add_compare(k) -> None:
    from scpg.backends.registry import available_backends
    from scpg.experiments.compare import compare
    from scpg.model.presets import PRESETS

    k.add_argument("--backends", default="native,brian2",
                   help="comma-separated, the first is the reference (default native,brian2); "
                        f"known: {_names(available_backends())}")
    k.add_argument("--rates", default="0:180:20", help="Ref rates in Hz: start:stop:step or a list (default 0:180:20)")
    k.add_argument("--seeds", type=int, default=4, help="seeds per rate (default 4)")
    k.add_argument("--seed", type=int, default=1, help="first seed (default 1)")
    k.add_argument("--duration-ms", type=float, default=3000.0, help="simulated time per run (default 3000)")
    transient, agreement = _param_default(compare, "transient_ms"), _param_default(compare, "agreement_ms")
    k.add_argument("--transient-ms", type=float, default=transient,
                   help=f"excluded from the frequency (default {transient:g})")
    k.add_argument("--agreement-ms", type=float, default=agreement,
                   help=f"length of the spike agreement run (default {agreement:g})")
    k.add_argument("--preset", default="paper", help=f"network preset: {_names(PRESETS)} (default paper)")
    k.add_argument("--out", type=Path, default=Path("out/compare"), help="output folder")
    k.add_argument("--json", action="store_true", help="print the result as JSON on stdout")


def _add_scheduling(p, default: str) -> None:
    p.add_argument("--scheduler", default=default,
                   help=f"'local' (embedded Dask LocalCluster), 'inline' (this process, no Dask) or a scheduler "
                        f"address (default {default})")
    p.add_argument("--workers", type=int, default=None, help="LocalCluster workers (default: min(2, CPUs))")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")


def _add_reproduce(e) -> None:
    from scpg.experiments.reproduce import EXPERIMENTS, reproduce
    from scpg.studies import LOCAL

    e.add_argument("name", help=f"experiment: {_names(EXPERIMENTS)}, or all")
    e.add_argument("--quick", action="store_true", help="test-size run (seconds instead of minutes)")
    e.add_argument("--out", type=Path, default=None, help="output folder (default out/reproduce/NAME)")
    _add_scheduling(e, LOCAL)
    e.add_argument("--backends", default=None, help="sweep/compare: comma-separated backends (first = reference)")
    seed = _param_default(reproduce, "seed_base")
    e.add_argument("--seed", type=int, default=seed,
                   help=f"first run seed: every experiment uses consecutive seeds from it (default {seed})")


def _add_calibrate(c) -> None:
    from scpg.experiments.calibration import Settings
    from scpg.studies import INLINE

    c.add_argument("--out", type=Path, default=Path("out/calibration.json"), help="result file")
    c.add_argument("--report", type=Path, default=None,
                   help="folder for pareto.png and calibration.md (default: beside --out)")
    c.add_argument("--work", type=Path, default=None,
                   help="folder of finished trials, for resuming (default: --out with .work)")
    c.add_argument("--trials", type=int, default=None,
                   help=f"trials of the graded CMA-ES leg, in whole generations of {_field_default(Settings, 'popsize')} "
                        f"(default {Settings().legs[0].generations * Settings().popsize}; the 8 Hz leg adds "
                        f"{Settings().legs[1].generations * Settings().popsize})")
    c.add_argument("--start", default=None, metavar="PRESET|FILE",
                   help="where the search starts: a preset (paper, paper-v2, paper-v1) or a calibration record "
                        "(its 'parameters'); default the documented start point (docs/model.md)")
    c.add_argument("--quick", action="store_true", help="tiny search (for tests): a few trials, seeds and seconds")
    _add_scheduling(c, INLINE)   # a generation is one batched run on the engine's threads


def _add_robot(w) -> None:
    from scpg.backends.registry import backends_with
    from scpg.robot.config import LOCK_GUARDS, WalkConfig
    from scpg.robot.specs import robot_names

    d = {f.name: f.default for f in fields(WalkConfig)}
    w.add_argument("--model", default=d["model"], help=f"robot: {_names(robot_names())} (default {d['model']}; "
                                                         "ant is Gymnasium's Ant-v5)")
    w.add_argument("--duration-s", type=float, default=d["duration_s"],
                   help=f"robot time in s (default {d['duration_s']:g})")
    w.add_argument("--seed", type=int, default=d["seed"], help=f"network and reset-noise seed (default {d['seed']})")
    w.add_argument("--payload-kg", type=float, default=d["payload_kg"], help="mass added to the body, kg")
    w.add_argument("--slope-deg", type=float, default=d["slope_deg"],
                   help="uphill (+) or downhill (-) slope along +x, degrees")
    w.add_argument("--friction", type=float, default=d["friction"], help="floor sliding friction coefficient")
    w.add_argument("--roughness-m", type=float, default=d["roughness_m"],
                   help="rough floor: RMS height in m of a random height field drawn from --seed")
    w.add_argument("--open-loop-voltage", type=float, default=d["open_loop_voltage_v"], metavar="V",
                   help="ignore the feet and drive Ref at this sensor voltage (open loop)")
    w.add_argument("--time-scale", type=float, default=d["time_scale"],
                   help="robot s per network s (default per robot: quadruped 1.5, hexapod 2.5, biped 3, ant 2; "
                        "docs/robots.md)")
    w.add_argument("--sensor-rate-hz", type=float, default=d["sensor_rate_hz"],
                   help=f"FSR sample rate in Hz (default {d['sensor_rate_hz']:g})")
    w.add_argument("--sensor-feet", default=None,
                   help="comma-separated legs whose FSR voltages are averaged into Ref (default: all legs)")
    _add_sensor_conditioning(w)
    w.add_argument("--backend", default=d["backend"],
                   help=f"network simulator, one that streams: {_names(backends_with(streams=True))} "
                        f"(default {d['backend']})")
    from scpg.robot.config import NETWORK_PRESETS

    w.add_argument("--preset", default=d["preset"],
                   help=f"network preset: {_names(NETWORK_PRESETS)} (default {d['preset']}; docs/model.md)")
    w.add_argument("--lock-guard", default=d["lock_guard"],
                   help=f"when the rhythm is lost (no A/B switch for 500 ms): {_names(LOCK_GUARDS)} "
                        f"(default {d['lock_guard']}; docs/robots.md)")
    from scpg.robot.pattern import DRIVE_MAX
    from scpg.robot.specs import robot_spec

    w.add_argument("--gait", default=None, help="gait: " + "; ".join(
        f"{r} {', '.join(robot_spec(r).gait_names)}" for r in robot_names()) + " (default: the first of the robot's)")
    w.add_argument("--mapping", default=None,
                   help="gait mapping: phase (any gait, switchable) or drive (two anti-phase groups); default per "
                        "robot: ant drive, the others phase (docs/robots.md)")
    w.add_argument("--speed", type=float, default=d["speed"],
                   help=f"stride scale, -{DRIVE_MAX:g} to {DRIVE_MAX:g}: 1 nominal, 0 stand, < 0 backwards "
                        f"(default {d['speed']:g})")
    w.add_argument("--turn", type=float, default=d["turn"],
                   help="-1 to 1: > 0 turns left (counter-clockwise), by shorter left and longer right strides "
                        f"(default {d['turn']:g})")
    w.add_argument("--heading-deg", type=float, default=d["heading_deg"],
                   help="hold this world heading (deg, 0 = +x) by steering, instead of --turn")
    w.add_argument("--commands", default=d["commands"], metavar="SCHEDULE",
                   help="commands during the walk, 'T:key=value,...;...' at robot times T (s); keys speed, turn, "
                        "heading (deg or none), gait, stop; e.g. '4:turn=0.5;8:turn=-0.5;12:stop;14:speed=1,gait=walk'")
    w.add_argument("--realtime", action="store_true", help="pace against the wall clock; report missed deadlines")
    w.add_argument("--no-video", action="store_true", help="skip the video (fastest)")
    w.add_argument("--gif", action="store_true", help="write walk.gif instead of walk.mp4")
    w.add_argument("--video-fps", type=float, default=d["video_fps"],
                   help=f"video frames per s of robot time (default {d['video_fps']:g})")
    w.add_argument("--width", type=int, default=d["width"], help=f"video width in pixels (default {d['width']})")
    w.add_argument("--height", type=int, default=d["height"], help=f"video height in pixels (default {d['height']})")
    w.add_argument("--out", type=Path, default=Path("out/robot"), help="output folder (default out/robot)")
    w.add_argument("--json", action="store_true", help="print the summary as JSON on stdout")


def _add_sensor_conditioning(p) -> None:
    p.add_argument("--sensor-gain", type=float, default=1.0,
                   help="conditioning of the FSR reading before Ref: V = offset + gain x FSR, clipped to 0-5 V "
                        "(default 1: the paper's direct reading; < 0: load lowers the frequency; docs/robots.md)")
    p.add_argument("--sensor-offset-v", type=float, default=0.0, metavar="V",
                   help="the conditioning's offset in V (default 0)")


def _add_robot_adapt(a) -> None:
    from scpg.robot.config import CONDITIONS, DEFAULT_VALUES
    from scpg.robot.specs import robot_names
    from scpg.studies import INLINE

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
    a.add_argument("--out", type=Path, default=Path("out/robot-adapt"), help="output folder")
    _add_scheduling(a, INLINE)


def _add_live(v) -> None:
    from scpg.robot.live import SAFE_STATES, LiveConfig, SampleFormat
    from scpg.robot.pattern import GAIT_PATTERNS
    from scpg.robot.specs import robot_names

    d = {f.name: f.default for f in fields(LiveConfig)}
    fmt = {f.name: f.default for f in fields(SampleFormat)}
    v.add_argument("--serial", required=True, metavar="PORT", help="serial device, e.g. /dev/ttyACM0")
    v.add_argument("--baud", type=int, default=d["baud"], help=f"baud rate (default {d['baud']})")
    v.add_argument("--format", default=fmt["kind"],
                   help=f"counts: ADC counts in [0, --adc-full-scale]; volts: 0-5 V (default {fmt['kind']})")
    v.add_argument("--adc-full-scale", type=int, default=fmt["adc_full_scale"],
                   help=f"ADC count at --adc-ref-v (default {fmt['adc_full_scale']})")
    v.add_argument("--adc-ref-v", type=float, default=fmt["adc_ref_v"],
                   help=f"ADC reference voltage in V (default {fmt['adc_ref_v']:g})")
    v.add_argument("--channels", type=int, default=fmt["channels"],
                   help=f"comma-separated FSR values per line, one per foot; Ref takes their mean "
                        f"(default {fmt['channels']})")
    v.add_argument("--model", default=None,
                   help=f"emit this robot's joint targets through the simulation's gait mapping: {_names(robot_names())}")
    v.add_argument("--gait", default=None,
                   help=f"gait: {_names(GAIT_PATTERNS)} (default: the model's, or trot)")
    v.add_argument("--speed", type=float, default=d["speed"], help=f"stride scale, 0 stand (default {d['speed']:g})")
    v.add_argument("--turn", type=float, default=d["turn"], help=f"-1 to 1, > 0 turns left (default {d['turn']:g})")
    v.add_argument("--commands", default=None, choices=["stdin"],
                   help="read commands from stdin, one per line: speed=0.5,turn=-0.2 | gait=walk | stop")
    v.add_argument("--safe-state", default=d["safe_state"],
                   help=f"legs while no valid sample drives Ref: {_names(SAFE_STATES)} (default {d['safe_state']})")
    v.add_argument("--seed", type=int, default=d["seed"], help=f"network seed (default {d['seed']})")
    v.add_argument("--time-scale", type=float, default=None,
                   help="wall s per network s (default: the model's, or 1: real time)")
    v.add_argument("--period-ms", type=float, default=d["period_ms"],
                   help=f"control period in ms of wall time (default {d['period_ms']:g})")
    v.add_argument("--output-rate-hz", type=float, default=d["output_rate_hz"],
                   help=f"JSON lines per s (default {d['output_rate_hz']:g})")
    v.add_argument("--timeout-s", type=float, default=d["timeout_s"],
                   help=f"no valid sample for this long: hold (default {d['timeout_s']:g})")
    v.add_argument("--hold-s", type=float, default=d["hold_s"],
                   help=f"hold the last value this long, then fall back (default {d['hold_s']:g})")
    v.add_argument("--fallback-v", type=float, default=d["fallback_v"],
                   help=f"safe-state sensor voltage in V (default {d['fallback_v']:g})")
    v.add_argument("--duration-s", type=float, default=None, help="stop after this many s (default: until Ctrl-C)")
    v.add_argument("--udp", default=None, metavar="HOST:PORT", help="send the JSON lines as UDP datagrams instead")
    v.add_argument("--lock-guard", default=d["lock_guard"],
                   help=f"when the rhythm is lost: reset, clamp or off (default {d['lock_guard']}; docs/robots.md)")


def _add_export(x) -> None:
    from scpg.model.presets import PRESETS
    from scpg.neuromorphic.exporters import available_formats, exporter
    from scpg.neuromorphic.nir_io import RECEPTOR_FORMS

    formats = "; ".join(f"{n}: {exporter(n).says}" for n in available_formats())
    x.add_argument("--format", default="nir", help=f"the file format, one registered (scpg.exporters): {formats} "
                                                  "(default nir)")
    x.add_argument("--out", type=Path, required=True, help="output file, e.g. cpg.nir")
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
    i.add_argument("--out", type=Path, default=Path("out/import"), help="output folder (default out/import)")
    i.add_argument("--json", action="store_true", help="print what was read as JSON")


ARGUMENTS = {"export": _add_export, "import": _add_import, "run": _add_run, "compare": _add_compare, "reproduce": _add_reproduce, "calibrate": _add_calibrate,
             "robot": _add_robot, "robot-adapt": _add_robot_adapt, "live": _add_live}


def _parser(command: str | None = None) -> argparse.ArgumentParser:
    """The parser; only ``command``'s options are built (none for ``scpg --help``), so the CLI starts at once.

    Choices in the help and the defaults come from the registries and from the functions and
    records that define them (backends, presets, experiments, robots, gaits, ``WalkConfig``, ...).
    """
    p = argparse.ArgumentParser(prog="scpg", description="Adaptive spiking CPG (sCPG): simulate, measure, calibrate.")
    p.add_argument("--version", action="version", version=f"scpg {__version__}")
    sub = p.add_subparsers(dest="command", required=True)
    for name, (short, description) in COMMAND_HELP.items():
        q = sub.add_parser(name, help=short, description=description)
        if command == name:
            ARGUMENTS[name](q)
    return p


def _command(argv: list[str]) -> str | None:
    """The subcommand in ``argv``: the first word that is not an option (None for ``--help``/``--version``)."""
    word = next((a for a in argv if not a.startswith("-")), None)
    return word if word in COMMAND_HELP else None


def _flag(name: str) -> str:
    return "--" + name.replace("_", "-")


def _cmd_run(args) -> int:
    from scpg.experiments.run import RunOptions, resolve_run, run_config, write_outputs

    options = RunOptions(**{f.name: getattr(args, f.name) for f in fields(RunOptions)})
    cfg = resolve_run(options, label=_flag)
    result = run_config(cfg)
    summary = write_outputs(cfg, result, args.out, plot=not args.no_plot, compress_spikes=args.compress_spikes)
    if result.info.get("spikes_valid") is False:
        print(f"scpg: warning: {cfg.backend} ran on a virtual SpiNNaker board: the network was built, mapped and "
              f"its data generated ({result.info.get('n_cores')} cores, {result.info.get('data_spec_bytes')} "
              "bytes), but a virtual board returns no spikes (docs/backends.md says how to use a real one)",
              file=sys.stderr)
    if args.json:
        print(json.dumps(summary))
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
        print(f"CPG_AB frequency {f if f is None else round(f, 2)} Hz, alternation {alt if alt is None else round(alt, 3)}"
              f"{health}; wrote {args.out}/")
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
    check_number("seed", args.seed, low=0, high=2**31 - 1_000_000, integer=True)
    done = reproduce(args.name, out, quick=args.quick, scheduler=args.scheduler, workers=args.workers,
                     backends=backends, progress=not args.no_progress, seed_base=args.seed)
    for name, d in done.items():
        for r in d["report"]:
            mark = {True: "ok  ", False: "MISS", None: "    "}[r["within"]]
            h = r.get("healthy_fraction")
            print(f"{mark} {name:16s} {r['quantity']:52s} paper {str(r['paper']):>22s}   ours "
                  f"{r['ours_mean']:.3g} ± {r['ours_sd']:.2g}" + ("" if h is None else f"   rhythm {100 * h:.0f} %"))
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
    if args.workers is not None:
        check_number("workers", args.workers, low=1, high=1024, integer=True)
    if args.start is not None:
        settings = replace(settings, start=start_point(args.start))
    report = args.report or args.out.parent
    work = args.work or args.out.with_suffix(".work")
    record = calibrate(settings, work, args.scheduler, args.workers, progress=not args.no_progress,
                       say=lambda m: print(m, file=sys.stderr, flush=True))
    save(record, args.out)
    report.mkdir(parents=True, exist_ok=True)
    plot_front(record, report / "pareto.png")
    write_markdown(record, report / "calibration.md")
    print(json.dumps({"parameters": record["parameters"], "checks": record["checks"]}))
    return 0


def _legs(text: str | None) -> tuple[str, ...] | None:
    return tuple(f.strip() for f in text.split(",") if f.strip()) if text else None


def _cmd_robot(args) -> int:
    from scpg.robot.run import WalkConfig, walk, write_walk

    cfg = WalkConfig(model=args.model, duration_s=args.duration_s, seed=args.seed, payload_kg=args.payload_kg,
                     friction=args.friction, slope_deg=args.slope_deg, roughness_m=args.roughness_m,
                     open_loop_voltage_v=args.open_loop_voltage,
                     time_scale=args.time_scale, sensor_rate_hz=args.sensor_rate_hz, video=not args.no_video,
                     video_fps=args.video_fps, width=args.width, height=args.height, realtime=args.realtime,
                     backend=args.backend, sensor_feet=_legs(args.sensor_feet), lock_guard=args.lock_guard,
                     gait=args.gait, speed=args.speed, turn=args.turn, heading_deg=args.heading_deg,
                     commands=args.commands, mapping=args.mapping, sensor_gain=args.sensor_gain,
                     sensor_offset_v=args.sensor_offset_v, preset=args.preset)
    summary = write_walk(walk(cfg, progress=not args.json), args.out, "walk.gif" if args.gif else "walk.mp4")
    if args.json:
        print(json.dumps(summary))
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


def _numbers(field: str, text: str | None) -> tuple[float, ...] | None:
    """A comma-separated list of numbers (``None`` stays ``None``), or a one-line error naming ``field``."""
    if text is None:
        return None
    try:
        values = tuple(float(x) for x in text.split(",") if x.strip())
    except ValueError:
        raise ConfigError(f"{field} = {text!r} is not a comma-separated list of numbers") from None
    if not values:
        raise ConfigError(f"{field} = {text!r} is empty; allowed: at least one number")
    return values


def _cmd_robot_adapt(args) -> int:
    from scpg.errors import check_choice, check_number
    from scpg.robot.adapt import robot_adapt
    from scpg.robot.config import CONDITIONS, DEFAULT_VALUES

    check_choice("condition", args.condition, list(CONDITIONS))
    n = check_number("seeds", args.seeds, low=1, high=1000, integer=True)
    values = _numbers("values", args.values or ",".join(f"{v:g}" for v in DEFAULT_VALUES[args.condition]))
    if args.workers is not None:
        check_number("workers", args.workers, low=1, high=1024, integer=True)
    report = robot_adapt(args.out, args.model, args.condition, values, tuple(range(args.seed, args.seed + n)),
                         args.duration_s, progress=not args.no_progress, scheduler=args.scheduler,
                         workers=args.workers, sensor_feet=_legs(args.sensor_feet), sensor_gain=args.sensor_gain,
                         sensor_offset_v=args.sensor_offset_v, open_voltages=_numbers("open_voltages",
                                                                                        args.open_voltages))
    print((args.out / "table.md").read_text(), end="")
    print(f"wrote {args.out}/ (slope closed {report['modes']['closed']['slope_hz_per_n']} Hz/N)")
    return 0


def _cmd_live(args) -> int:
    from scpg.robot.live import LiveConfig, SampleFormat, run_live

    fmt = SampleFormat(args.format, args.adc_full_scale, args.adc_ref_v, args.channels)
    cfg = LiveConfig(port=args.serial, baud=args.baud, sample_format=fmt, gait=args.gait, seed=args.seed,
                     time_scale=args.time_scale, period_ms=args.period_ms, output_rate_hz=args.output_rate_hz,
                     timeout_s=args.timeout_s, hold_s=args.hold_s, fallback_v=args.fallback_v,
                     duration_s=args.duration_s, udp=args.udp, lock_guard=args.lock_guard, model=args.model,
                     safe_state=args.safe_state, speed=args.speed, turn=args.turn, commands=args.commands)
    run_live(cfg)
    return 0


def _cmd_export(args) -> int:
    from scpg.errors import check_number
    from scpg.experiments.config import load_config
    from scpg.instantiation import RunSeeds, build_connections
    from scpg.model.presets import preset
    from scpg.neuromorphic.exporters import exporter

    fmt = exporter(args.format)
    check_number("seed", args.seed, low=0, high=2**63 - 1, integer=True)
    network = load_config(args.config).network if args.config else preset(args.preset or "paper")
    connections = build_connections(network, RunSeeds.from_seed(args.seed).connectivity)
    options = {"receptors": args.receptors} if "receptors" in (fmt.options or {}) else {}
    path = fmt.write(args.out, network, connections, **options)
    info = {"file": str(path), "format": fmt.name, "network": network.name, "seed": args.seed,
            "receptors": args.receptors,
            "populations": {p.name: p.size for p in network.populations}, "synapses": connections.n_synapses}
    print(json.dumps(info) if args.json else
          f"wrote {path}: {network.name}, {connections.n_synapses} synapses from seed {args.seed}, "
          f"receptors {args.receptors}")
    return 0


def _cmd_import(args) -> int:
    from scpg.experiments.config import RunConfig, save_config
    from scpg.neuromorphic.exporters import exporter, format_for

    network, connections = exporter(args.format or format_for(args.file)).read(args.file)
    args.out.mkdir(parents=True, exist_ok=True)
    save_config(RunConfig(network, seed=connections.seed), args.out / "config.toml")
    connections.save(args.out / "connections.npz")
    info = {"network": network.name, "seed": connections.seed, "synapses": connections.n_synapses,
            "populations": {p.name: p.size for p in network.populations}, "out": str(args.out)}
    print(json.dumps(info) if args.json else
          f"read {args.file}: {network.name}, {len(network.populations)} populations, {connections.n_synapses} "
          f"synapses; wrote {args.out}/config.toml and connections.npz")
    return 0


COMMANDS = {"export": _cmd_export, "import": _cmd_import, "run": _cmd_run, "compare": _cmd_compare, "reproduce": _cmd_reproduce, "calibrate": _cmd_calibrate,
            "robot": _cmd_robot, "robot-adapt": _cmd_robot_adapt, "live": _cmd_live}


def _check_outputs(args) -> None:
    """The scheduler and every output location are checked (folders created) before any work."""
    from scpg.errors import check_output_file, check_output_folder
    from scpg.studies import check_scheduler

    if getattr(args, "scheduler", None) is not None:
        check_scheduler(args.scheduler)
    if args.command == "calibrate":
        check_output_file("--out", args.out)
        check_output_folder("--report", args.report or args.out.parent)
        check_output_folder("--work", args.work or args.out.with_suffix(".work"))
    elif args.command == "reproduce":
        check_output_folder("--out", args.out or Path("out/reproduce") / args.name)
    elif args.command == "export":
        check_output_file("--out", args.out)
    elif getattr(args, "out", None) is not None:
        check_output_folder("--out", args.out)


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    args = _parser(_command(argv)).parse_args(argv)
    try:
        _check_outputs(args)
        return COMMANDS[args.command](args)
    except ConfigError as err:
        print(f"scpg: error: {err}", file=sys.stderr)
        return EXIT_BAD_INPUT
    return 1  # pragma: no cover - argparse requires a command


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
