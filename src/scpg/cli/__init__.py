"""The command line as a table: one :class:`Command` per subcommand (``python -m scpg`` too).

Each command is a record: its name, help line and description, the function that adds its
flags (built, for the robot and live commands, from their config records' fields: every
field has a flag), the function that runs it, and the outputs it writes, which are checked
(folders created) before any work. The parser builds only the chosen command's flags, so the
command line starts at once; the commands themselves are in :mod:`scpg.cli.commands`.
"""

from __future__ import annotations

import argparse
import os
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

from scpg import __version__
from scpg.cli import commands as c
from scpg.errors import ConfigError, Terminated

EXIT_BAD_INPUT = 2


@dataclass(frozen=True)
class Command:
    """One subcommand: ``arguments(parser)`` adds its flags, ``run(args)`` runs it (exit status), and
    ``outputs(args)`` lists ``(flag, path, "file" | "folder")`` it writes."""

    name: str
    help: str
    description: str
    arguments: Callable[[argparse.ArgumentParser], None]
    run: Callable[[argparse.Namespace], int]
    outputs: Callable[[argparse.Namespace], list]


def _out_folder(args) -> list:
    return [("--out", args.out, "folder")]


def _no_outputs(args) -> list:
    return []


def _reproduce_outputs(args) -> list:
    return [("--out", args.out or Path("out/reproduce") / args.name, "folder")]


def _calibrate_outputs(args) -> list:
    return [("--out", args.out, "file"), ("--report", args.report or args.out.parent, "folder"),
            ("--work", args.work or args.out.with_suffix(".work"), "folder")]


def _convert_outputs(args) -> list:
    return [("folder", args.folder, "folder")]


def _export_outputs(args) -> list:
    return [("--out", args.out, "file")]


COMMANDS: tuple[Command, ...] = (
    Command("run", 'simulate a network under a stimulus and write spikes, summary and figures',
            'Simulate the sCPG and write spikes.npz, summary.json, frequency.csv, raster.png, config.toml and '
            'connections.npz into --out.',
            c._add_run, c._cmd_run, _out_folder),
    Command("compare", 'run one description on several backends: spike agreement and the Ref sweep',
            'Spike-for-spike agreement on identical draws, then the CPG_AB frequency over a Ref sweep per '
            'backend, Pearson r against the first backend, the overlay figure and a table. Writes compare.json, '
            'sweep.csv, sweep.png and table.md into --out.',
            c._add_compare, c._cmd_compare, _out_folder),
    Command("reproduce", "rerun an experiment of the paper's section 3 (or all) with figures",
            "Each experiment writes table.csv, summary.csv, figures, config.json and report.json; 'all' also "
            'writes report.md. Work runs in resumable chunks on Dask.',
            c._add_reproduce, c._cmd_reproduce, _reproduce_outputs),
    Command("calibrate", "fit the paper's lost weights to the shape of its sweep, its numbers and robustness",
            "Seeded CMA-ES (two legs: the graded preset, and one that also weighs the steps' 8 Hz) of the ten "
            "inter-population weights against every 20 Hz step of the Ref sweep, the paper's numbers, every "
            "role of the topology, the SpiNNaker emulation's CPG_AB alone, the sweep under device mismatch and "
            'the fraction of healthy seeds on float, SpiNNaker and Loihi numerics; then a selection, an '
            'ablation and a validation on 200 held-out seeds (docs/model.md). Writes the result JSON, the '
            'Pareto front figure and calibration.md; resumes after a kill.',
            c._add_calibrate, c._cmd_calibrate, _calibrate_outputs),
    Command("robot", 'closed loop: the sCPG walks a MuJoCo robot, its foot force as the FSR',
            'Walk a robot under the closed-loop sCPG (docs/robots.md). Writes summary.json, traces.csv, walk.png '
            'and walk.mp4 (unless --no-video) into --out.',
            c._add_robot, c._cmd_robot, _out_folder),
    Command("robot-adapt", 'CPG frequency under payload/slope/friction, closed vs open loop',
            'For each value of a condition, walk closed-loop and open-loop (Ref fixed at the nominal closed-loop '
            'voltage). Writes adapt.csv, table.md, adapt.png, report.json; resumes after a kill.',
            c._add_robot_adapt, c._cmd_robot_adapt, _out_folder),
    Command("robot-feedback", 'reflexes and the closed loop against the best fixed voltage, over load, rough floor, slope',
            'Choose the best fixed Ref voltage (over all conditions, and per condition) on tuning seeds, then walk '
            'it, the closed loop and the closed loop with reflexes on unseen seeds; a condition with more falls '
            'is a loss. Writes feedback.csv, table.md, feedback.png, report.json; resumes after a kill.',
            c._add_robot_feedback, c._cmd_robot_feedback, _out_folder),
    Command("robot-adaptation", 'adaptation on a course: closed loop, tuned, reflexes, oracle against the best fixed voltage',
            'On --course, tune the best fixed Ref voltage (0-5 V, 0.5 V steps), the best per segment (oracle, '
            'switched by position), a conditioning of the closed loop (seeded CMA-ES over --sensor-gain, its sign, '
            'and --sensor-offset-v), the best voltage with --reflexes full and the best with --feedback spiking-legs '
            'on --tune-seeds, then walk them, the closed loop and the closed loop with reflexes on --seeds. Falls = reset-rule falls + ground-rule falls '
            'the reset rule missed + jams. Verdict against best_fixed (with reflexes also against reflexes): falls '
            'first (a win needs <= 80 % of its falls), then path CoT lower at >= 95 % of its path speed, or path '
            'speed higher at <= 105 % of its CoT; a difference counts only beyond the seeds\' sd. Writes verdict.csv, '
            'verdict.md, adaptation.png, report.json; resumes after a kill.',
            c._add_robot_adaptation, c._cmd_robot_adaptation, _out_folder),
    Command("robot-check", "check a robot's MJCF and spec: contract, joint signs, stand, time scale",
            "Check a registered robot (a plug-in too) against what the closed loop needs of its MJCF (docs/robots.md, "
            "'Adding a robot'): each broken promise is one line naming the joint or geom. Then move each driven "
            "joint and print where each foot goes (forward, up), stand the robot on its neutral stance and report "
            "the sag, and suggest the spec's hip_direction, lift_direction and a starting time_scale.",
            c._add_robot_check, c._cmd_robot_check, _no_outputs),
    Command("convert", "write a run's spikes as NWB or Neo",
            "Read a run folder written by scpg run (spikes.npz, config.toml, connections.npz) and write its "
            "spikes, stimulus, connections and provenance as NWB (spikes.nwb) or Neo (spikes.nix, NIX) into it.",
            c._add_convert, c._cmd_convert, _convert_outputs),
    Command("export", 'write the network, with the synapses drawn from --seed, as an NIR graph',
            'Export the sCPG to NIR (the neuromorphic interchange format read by snnTorch, Norse, Spyx, Lava, '
            'Rockpool and others): one LIF membrane per population with one LI synapse node per receptor '
            '(--receptors split, exact) or one CubaLIF per population (merged, one synaptic time constant), the '
            'connection lists as weight matrices, the delays as Delay nodes, Ref as the Input. What NIR cannot '
            'express is kept in metadata (docs/neuromorphic.md).',
            c._add_export, c._cmd_export, _export_outputs),
    Command("import", 'read an NIR graph back into a network and its connections',
            'Read an NIR file (one written by scpg export gives back the same network and synapses) and write '
            'config.toml and connections.npz into --out.',
            c._add_import, c._cmd_import, _out_folder),
    Command("live", 'a real FSR on a serial port drives the sCPG in real time; JSON lines out',
            'Read one FSR sample per line from a serial port (ADC counts or volts), run the sCPG in real time and '
            'stream leg phases and CPG frequency as JSON lines on stdout or UDP. Bad lines are counted and '
            'skipped; without valid samples the controller holds the last value, then falls back to the safe- '
            'state voltage (docs/robots.md).',
            c._add_live, c._cmd_live, _no_outputs),
)
BY_NAME = {cmd.name: cmd for cmd in COMMANDS}


class _HelpFormatter(argparse.HelpFormatter):
    """argparse's help, with names kept whole: ``spinnaker-emulated`` is never wrapped at its hyphen."""

    def _split_lines(self, text, width):
        import textwrap

        return textwrap.wrap(self._whitespace_matcher.sub(" ", text).strip(), width, break_on_hyphens=False)

    def _fill_text(self, text, width, indent):
        import textwrap

        return textwrap.fill(self._whitespace_matcher.sub(" ", text).strip(), width, initial_indent=indent,
                             subsequent_indent=indent, break_on_hyphens=False)


def _parser(command: str | None = None) -> argparse.ArgumentParser:
    """The parser; only ``command``'s flags are built (none for ``scpg --help``), so the CLI starts at once.

    Choices in the help and the defaults come from the registries and from the records and
    functions that define them (backends, presets, experiments, robots, gaits, ``WalkConfig``, ...).
    """
    p = argparse.ArgumentParser(prog="scpg", description="Adaptive spiking CPG (sCPG): simulate, measure, calibrate.",
                                formatter_class=_HelpFormatter)
    p.add_argument("--version", action="version", version=f"scpg {__version__}")
    sub = p.add_subparsers(dest="command", required=True)
    for cmd in COMMANDS:
        q = sub.add_parser(cmd.name, help=cmd.help, description=cmd.description, formatter_class=_HelpFormatter)
        if command == cmd.name:
            cmd.arguments(q)
    return p


def _command(argv: list[str]) -> str | None:
    """The subcommand in ``argv``: the first word that is not an option (None for ``--help``/``--version``)."""
    word = next((a for a in argv if not a.startswith("-")), None)
    return word if word in BY_NAME else None


def _check_outputs(cmd: Command, args) -> None:
    """The scheduler and every output location are checked (folders created) before any work."""
    from scpg.errors import check_output_file, check_output_folder

    if getattr(args, "scheduler", None) is not None:
        from scpg.studies import check_scheduler  # the studies' module (and logging) only for a study

        check_scheduler(args.scheduler)
    for flag, path, kind in cmd.outputs(args):
        (check_output_file if kind == "file" else check_output_folder)(flag, path)


def _terminate(signum, frame):
    raise Terminated()


def _folders(cmd: Command, args) -> list[Path]:
    """The folders ``cmd`` writes into (a file's folder for a file), each once."""
    return list(dict.fromkeys(Path(path) if kind == "folder" else Path(path).parent
                              for _, path, kind in cmd.outputs(args)))


def main(argv: list[str] | None = None) -> int:
    """Run one command. Bad input: one line and exit 2; Ctrl-C: 130; SIGTERM: 143 (one line, finished work kept)."""
    import signal
    from contextlib import ExitStack

    program = argv is None          # run as the command line (not called from Python with its own argv)
    argv = sys.argv[1:] if argv is None else list(argv)
    args = _parser(_command(argv)).parse_args(argv)
    cmd = BY_NAME[args.command]
    folders: list[Path] = []
    fresh = [f for f in _folders(cmd, args) if not f.exists()]    # made by the checks below: gone if left empty
    previous = signal.signal(signal.SIGTERM, _terminate) if _main_thread() else None
    try:
        _check_outputs(cmd, args)
        folders = _folders(cmd, args)
        with ExitStack() as locks:
            from scpg.outputs import FolderLock, file_lock

            # one writer per result: a folder is locked whole, a file by a lock of its own beside it
            for path, kind in dict.fromkeys((Path(path), kind) for _, path, kind in cmd.outputs(args)):
                locks.enter_context(file_lock(path) if kind == "file" else FolderLock(path))
            return cmd.run(args)
    except ConfigError as err:
        print(f"scpg: error: {err}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except OSError as err:
        from scpg.outputs import describe

        print(f"scpg: error: {describe(err)}", file=sys.stderr)
        return 1
    except (KeyboardInterrupt, Terminated) as err:
        kept = f"; finished work kept in {', '.join(map(str, folders))}; rerun to resume" if folders else ""
        print(f"scpg: interrupted{kept}", file=sys.stderr)
        code = 143 if isinstance(err, Terminated) else 130
        if program:
            # Locks and staging folders are released above. Python marks a KeyboardInterrupt raised while
            # C code ran Python code (an import, say) as unhandled and would end the process by SIGINT
            # (status -2) even though it was handled here: the status is set now, as the command line says.
            sys.stdout.flush()
            sys.stderr.flush()
            os._exit(code)
        return code
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)
        for folder in fresh:           # a refused command leaves no empty folder behind
            try:
                folder.rmdir()
            except OSError:
                pass


def _main_thread() -> bool:
    import threading

    return threading.current_thread() is threading.main_thread()


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
