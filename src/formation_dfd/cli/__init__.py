"""Command-line interface: a thin layer over the Python API.

One module per command (``run``, ``show``, ``first_order``, ``identify``, ``design``,
``thresholds``, ``campaign``, ``analyze``, ``paper``; ``scenario_options`` holds the options
``run`` and ``show`` share). Each parses its arguments and calls one public function, exported
from ``formation_dfd`` (``simulate`` and ``save_run``, ``identify``, ``design``,
``calibrate_thresholds``, ``run_campaign``, ``analyze_campaign``, ``reproduce_paper``, ...);
the functions are what tests and notebooks use. No other room imports this one.

Start-up is kept to what the chosen command needs: the parser imports only the module of the
command on the command line (its ``add_arguments``), and that module imports the heavy
libraries (Numba, python-control, matplotlib, xarray) inside its handler. ``formation-dfd
--help`` therefore imports none of them.

One voice: every error of every command is one line, ``formation-dfd <command>: error:
<message>``, on stderr. Handlers raise the package's
:class:`~formation_dfd.errors.FormationDFDError` and :func:`main` prints it and returns its
``exit_status``; argparse's own usage errors take the same form.
"""

from __future__ import annotations

import argparse
import gc
import importlib
import sys
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from formation_dfd.errors import FormationDFDError

if TYPE_CHECKING:
    from formation_dfd.interrupts import Interrupted

PROG = "formation-dfd"

EXIT_STATUSES = """\
exit status:
  0    success
  1    the input was accepted but the command could not finish (e.g. its folder could not be
       written; nothing was left behind)
  2    bad input: one line on stderr, 'formation-dfd COMMAND: error: ...', naming the key or
       option; nothing was written
  3    (run) the state stopped being finite; the results say which vehicle and when
  130  interrupted (Ctrl-C)"""


@dataclass(frozen=True)
class Command:
    """A subcommand: its name, the module whose ``add_arguments(parser)`` defines it, one line."""

    name: str
    module: str
    summary: str


# A new command is one more line here; its module's add_arguments sets its handler, epilog and
# options, and imports nothing heavy at module level.
COMMANDS = (
    Command("run", "formation_dfd.cli.run", "simulate a scenario (file or built-in name)"),
    Command(
        "show",
        "formation_dfd.cli.show",
        "print a scenario (with overrides) as complete, commented TOML",
    ),
    Command(
        "first-order",
        "formation_dfd.cli.first_order",
        "the first-order example of Sec. III.A (Fig. 3)",
    ),
    Command(
        "identify",
        "formation_dfd.cli.identify",
        "fit the simplified model (ω, ξ) of Eq. (1) per vehicle",
    ),
    Command(
        "design",
        "formation_dfd.cli.design",
        "design and certify the detectors' robust observers (Prop. 1)",
    ),
    Command(
        "thresholds",
        "formation_dfd.cli.thresholds",
        "calibrate the detectors' thresholds on fault-free runs over many noise seeds",
    ),
    Command(
        "campaign",
        "formation_dfd.cli.campaign",
        "run (or resume) a Monte Carlo campaign on Dask",
    ),
    Command("analyze", "formation_dfd.cli.analyze", "analyse a campaign's stored runs"),
    Command(
        "rules",
        "formation_dfd.cli.rules",
        "compare the evaluation rules (rms window, CUSUM, GLR) on the same runs",
    ),
    Command(
        "detect",
        "formation_dfd.cli.detect",
        "run the detectors on flight logs (telemetry tables) of any formation",
    ),
    Command(
        "paper",
        "formation_dfd.cli.paper",
        "reproduce the paper end to end: stages, figures, table, report.html",
    ),
)


class ArgumentParser(argparse.ArgumentParser):
    """argparse with the package's one-line error: ``<prog>: error: <message>``, exit 2.

    A command's parser (``refuse_extras``) reports the words it does not know itself, so that
    the error names the command rather than the top-level program.
    """

    def __init__(self, *args: Any, refuse_extras: bool = False, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.refuse_extras = refuse_extras

    def parse_known_args(self, args=None, namespace=None):  # type: ignore[override]
        namespace, extras = super().parse_known_args(args, namespace)
        if extras and self.refuse_extras:
            self.error(f"unrecognized arguments: {' '.join(extras)}")
        return namespace, extras

    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


class _VersionAction(argparse.Action):
    """``--version``: the installed distribution's version, read only when asked for."""

    def __init__(self, option_strings: Sequence[str], dest: str, **kwargs: object) -> None:
        super().__init__(
            option_strings, dest=argparse.SUPPRESS, default=argparse.SUPPRESS, nargs=0, **kwargs
        )

    def __call__(self, parser, namespace, values, option_string=None) -> None:
        from formation_dfd.versions import package_version

        print(f"{PROG} {package_version()}")
        parser.exit()


def build_parser(commands: Iterable[str] | None = None) -> ArgumentParser:
    """The ``formation-dfd`` parser.

    Parameters
    ----------
    commands : iterable of str, optional
        The commands whose options are defined (their modules imported); every command is
        listed either way. Default: all of them.
    """
    chosen = {c.name for c in COMMANDS} if commands is None else set(commands)
    parser = ArgumentParser(
        prog=PROG,
        description="Decentralized fault detection in leader-to-follower formations "
        "(Lechevin & Rabbath, JGCD 2007).",
        epilog="example:\n  formation-dfd run paper --out results/paper\n\n"
        "'formation-dfd COMMAND --help' gives each command's options and an example.\n\n"
        + EXIT_STATUSES,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--version", action=_VersionAction, help="print the version and exit")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for command in COMMANDS:
        command_parser = sub.add_parser(
            command.name,
            help=command.summary,
            description=command.summary[0].upper() + command.summary[1:] + ".",
            formatter_class=argparse.RawDescriptionHelpFormatter,
            refuse_extras=True,
        )
        if command.name in chosen:
            importlib.import_module(command.module).add_arguments(command_parser)
    return parser


def chosen_command(argv: Sequence[str]) -> str | None:
    """The command named on the command line (its first non-option word), if it is one."""
    names = {c.name for c in COMMANDS}
    word = next((a for a in argv if not a.startswith("-")), None)
    return word if word in names else None


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``formation-dfd`` console command; returns the exit status."""
    from formation_dfd.interrupts import Interrupted, handled, raised_signal
    from formation_dfd.results.folder import WRITTEN, release_all

    words = sys.argv[1:] if argv is None else list(argv)
    command = chosen_command(words)
    prog = PROG if command is None else f"{PROG} {command}"
    written = len(WRITTEN)
    # From the console script nothing runs after main: a late signal is then ignored rather
    # than raised in the interpreter's shutdown.
    with handled(ignore_after=argv is None):
        try:
            parser = build_parser(() if command is None else (command,))
            try:
                args = parser.parse_args(words)
            except SystemExit as exc:  # --help, --version, or a usage error argparse printed
                return exc.code if isinstance(exc.code, int) else 0
            return int(args.handler(args))
        except FormationDFDError as exc:
            if (signum := raised_signal()) is not None:  # the signal, turned into our error
                return _report_interrupted(prog, Interrupted(signum), WRITTEN[written:])
            print(f"{prog}: error: {exc}", file=sys.stderr)
            return exc.exit_status
        except Interrupted as exc:
            return _report_interrupted(prog, exc, WRITTEN[written:])
        except KeyboardInterrupt:
            print(f"{prog}: interrupted; nothing was written", file=sys.stderr)
            return 130
        except Exception:
            # Our handler raised Interrupted, and code it went through turned it into another
            # error (NumPy's import does): the signal stopped the command all the same.
            signum = raised_signal()
            if signum is None:
                raise
            return _report_interrupted(prog, Interrupted(signum), WRITTEN[written:])
        finally:
            release_all()  # an --out reserved by a command that stopped before writing it
            if argv is None:
                # The console script exits next. Its interpreter's shutdown would spend about
                # 0.5 s collecting the cycles among the objects of Numba's and SciPy's modules,
                # garbage to the OS anyway: frozen, they are left to it, and a command stopped
                # by a signal (or ended) exits at once. Reference counts still free the rest.
                gc.freeze()


def _report_interrupted(prog: str, exc: Interrupted, done: Sequence[object]) -> int:
    """The one line of a command a signal stopped (``done``: the folders written whole before
    it); the exit status, 128 + the signal's number."""
    what = (
        f"after {done[-1]} was written whole"
        if done
        else "nothing written (an earlier output folder is untouched)"
    )
    print(f"{prog}: interrupted by {exc.signal_name}; stopped, {what}", file=sys.stderr)
    return exc.exit_status


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
