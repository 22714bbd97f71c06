"""The ``study`` console script: ``study VERB key=value ...``.

The first word is a verb; the rest are Hydra overrides and Hydra's flags (``--multirun``,
``--cfg job|hydra|all``, ``--info``, ``--shell-completion``, ...). Hydra's ``--multirun`` needs
``@hydra.main``, so the dispatcher strips the verb from ``sys.argv`` and hands the rest to that
verb's Hydra entry, whose primary config is ``protocols/<verb>.yaml`` found through the installed
``protocols`` package (``pkg://protocols``).

Before anything runs, the dispatcher composes the config itself (every job of a ``--multirun``
sweep, each key and value once) so a bad key or value is one line naming it and what is allowed,
exit status 2. A closed pipe (``study status | head -1``) ends the process quietly (status 141);
Ctrl-C is one line, ``study VERB: interrupted``, status 130.

``study --help`` lists the verbs; ``study VERB --help`` shows the verb's purpose, its config
groups and their options, and each top-level key with type, default and description;
``study VERB --cfg job`` prints the composed config; ``study --version`` the package's version.

This module imports nothing heavy at start-up: the verb's module and Hydra come when the verb
needs them, and no verb that only reads or writes records imports a model or the simulator.
"""
from __future__ import annotations

import os
import sys

from study.verb_registry import VERBS

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("PYOPENGL_PLATFORM", os.environ["MUJOCO_GL"])

#: Exit statuses: a user's error, a closed output pipe (128 + SIGPIPE), Ctrl-C (128 + SIGINT).
EXIT_USAGE, EXIT_PIPE, EXIT_INTERRUPTED = 2, 141, 130
#: The shells whose completion Hydra provides.
SHELLS = ("bash", "zsh", "fish")
#: The process's file-mode creation mask: everything the tool writes (study folders, trial
#: files, exports, reports, Hydra's multirun folders) is readable by its owner only, folders
#: 0700 and files 0600.
UMASK = 0o077


def owner_only() -> None:
    """Set :data:`UMASK`; called at the console script's entry and again in every Hydra job (a
    ``--multirun`` launcher's workers run the job, not :func:`main`)."""
    os.umask(UMASK)


class _PipeClosed(BaseException):
    """stdout's reader went away inside a Hydra job (Hydra reports any ``Exception`` of a job
    with a traceback; this passes through it to :func:`main`)."""


class _GuardedStdout:
    """stdout for Hydra's own printing (``--cfg``, ``--info``, completion), which reports any
    ``Exception`` with a traceback: a closed pipe becomes :class:`_PipeClosed` instead."""

    def __init__(self, stream):
        self._stream = stream

    def write(self, text):
        try:
            return self._stream.write(text)
        except BrokenPipeError:
            raise _PipeClosed() from None

    def flush(self):
        try:
            return self._stream.flush()
        except BrokenPipeError:
            raise _PipeClosed() from None

    def __getattr__(self, name):
        return getattr(self._stream, name)


def _hydra_printing(app) -> None:
    """Run a Hydra app that only prints, its stdout guarded."""
    real = sys.stdout
    sys.stdout = _GuardedStdout(real)
    try:
        app()
    finally:
        sys.stdout = real


def _usage() -> str:
    width = max(len(v) for v in VERBS)
    lines = ["usage: study VERB [key=value ...] [--multirun] [--cfg job|hydra|all]", "",
             "verbs:"]
    lines += [f"  {name:<{width}}  {verb.summary}" for name, verb in VERBS.items()]
    lines += ["", "study VERB --help describes that verb's config groups and keys; overrides "
              "are Hydra's syntax.",
              "study --version prints the version; eval \"$(study --shell-completion "
              "install=bash)\" completes verbs and keys."]
    return "\n".join(lines)


def version() -> str:
    """``assistance-study X.Y.Z``, the installed package's version."""
    from importlib.metadata import PackageNotFoundError
    from importlib.metadata import version as dist_version

    try:
        return f"assistance-study {dist_version('assistance-study')}"
    except PackageNotFoundError:
        return "assistance-study (version unknown: the package is not installed)"


def _fail(verb: str, message: str) -> "NoReturn":  # noqa: F821
    from contracts.text import printable

    prefix = f"study {verb}" if verb else "study"
    # a message may quote stored free text: its control characters are shown, not run
    print(f"{prefix}: error: {printable(message)}", file=sys.stderr)
    raise SystemExit(EXIT_USAGE)


def main(argv: list[str] | None = None) -> None:
    """The console script: :func:`dispatch` with Ctrl-C and a closed stdout made quiet."""
    owner_only()  # before anything is written
    args = list(sys.argv[1:] if argv is None else argv)
    verb = args[0] if args and args[0] in VERBS else ""
    _quiet_sigint_in_forked_workers()
    try:
        dispatch(args)
        sys.stdout.flush()  # a closed pipe fails here, inside the handler, not at exit
    except KeyboardInterrupt:
        try:
            print(f"study{' ' + verb if verb else ''}: interrupted", file=sys.stderr)
        except (OSError, ValueError):
            pass
        raise SystemExit(EXIT_INTERRUPTED) from None
    except (BrokenPipeError, _PipeClosed):
        # Python's recipe (library/signal.html, "Note on SIGPIPE"): point stdout at devnull so
        # the interpreter's final flush cannot fail again.
        try:
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, sys.stdout.fileno())
        except (OSError, ValueError):
            pass
        raise SystemExit(EXIT_PIPE) from None


def _quiet_sigint_in_forked_workers() -> None:
    """Ctrl-C reaches every process of the terminal's foreground group. The main process turns it
    into KeyboardInterrupt as usual; a worker forked from it (``workers=N``'s process pools)
    leaves at once without a traceback of its own, so the one line comes from the main
    process. Left alone where SIGINT is ignored (a background job)."""
    import signal

    if signal.getsignal(signal.SIGINT) is not signal.default_int_handler:
        return
    main_pid = os.getpid()

    def on_sigint(signum, frame):
        if os.getpid() != main_pid:
            os._exit(128 + signum)
        raise KeyboardInterrupt

    signal.signal(signal.SIGINT, on_sigint)


def dispatch(argv: list[str]) -> None:
    if not argv or argv[0] in ("-h", "--help", "help"):
        print(_usage())
        return
    if "--version" in argv:
        print(version())
        return
    if argv[0] in ("-sc", "--shell-completion"):
        _shell_completion("", argv[1:])
        return
    name, rest = argv[0], argv[1:]
    if name not in VERBS:
        if name.startswith("-"):
            _fail("", f"{name} goes after the verb (study VERB {name} ...); verbs: "
                      f"{', '.join(VERBS)}")
        _fail(name, f"unknown verb {name!r}; verbs: {', '.join(VERBS)}")

    import importlib

    from study import cli_overrides as co

    try:
        args = co.parse_args(rest)
    except co.UsageError as exc:
        _fail(name, str(exc))
    flags = args.flags
    modes = [m for m, on in (("--run", flags.run), ("--multirun", flags.multirun),
                             ("--cfg", flags.cfg), ("--info", flags.info),
                             ("--shell-completion", flags.shell_completion)) if on]
    if len(modes) > 1:
        _fail(name, f"{' and '.join(modes)} together: only one of --run, --multirun, --cfg, "
                    "--info and --shell-completion at a time")
    if flags.shell_completion:
        _shell_completion(name, args.overrides)
        return
    if flags.config_name or flags.config_path:
        _fail(name, f"study {name} composes protocols/{name}.yaml: --config-name and "
                    "--config-path do not apply; --config-dir DIR adds configs (DIR/GROUP/"
                    "OPTION.yaml)")
    module = importlib.import_module(VERBS[name].module)
    args.overrides = co.remember_protocol(name, co.rewrite_overrides(name, args.overrides))

    if flags.help:
        print(_verb_help(name, module, args.overrides, flags.config_dir))
        return
    if not (flags.hydra_help or flags.experimental_rerun):
        cfg = _check(name, args.overrides, flags.config_dir,
                     values=not (flags.cfg or flags.info), multirun=flags.multirun)
        if cfg is not None and not (flags.cfg or flags.info or flags.multirun):
            _preflight(name, cfg)
    _run_hydra(name, module, args)


def _check(verb: str, overrides: list[str], config_dir, *, values: bool, multirun: bool):
    """Compose the verb's config (each job's, for ``--multirun``) before anything runs, so a bad
    key or value is one line naming it; ``values`` runs the schemas' value checks too. Returns
    the checked config object of a plain run (None otherwise)."""
    from study import cli_overrides as co
    from study.config import ConfigError, to_object

    checked = None
    with co.composer(config_dir) as compose:
        try:
            jobs = co.job_override_lists(overrides) if multirun else [overrides]
        except Exception as exc:  # an override Hydra cannot parse
            if co.is_composition_error(exc):
                _fail(verb, co.composition_message(verb, exc, overrides=overrides))
            raise
        for job in jobs:
            try:
                cfg = compose(verb, job)
                if values:
                    checked = to_object(cfg, verb)
            except ConfigError as exc:
                _fail(verb, str(exc))
            except Exception as exc:
                if co.is_composition_error(exc):
                    _fail(verb, co.composition_message(
                        verb, exc, co.allowed_keys_finder(verb, job, compose), job))
                raise
    return checked if values and not multirun else None


def _preflight(verb: str, cfg) -> None:
    """What a plain run of the verb can be refused for, checked from its config before the
    verb's heavy imports (torch, the simulator, pandas: seconds on a loaded machine), so the
    one-line error comes at once; the verb checks the same again where it runs. ``study fit``
    also says what it does first, before torch is imported."""
    from study.errors import UserError

    try:
        if verb == "run":
            _preflight_run(cfg)
        elif verb in ("fit", "evaluate"):
            from study.demodata import trial_files

            files = trial_files(cfg.demos)
            if verb == "fit":
                from study.verbs.fit import model_file

                path = model_file(cfg)
                if path.exists() and not cfg.overwrite:
                    raise UserError(f"{path} exists; pass overwrite=true to replace the "
                                    "study's model")
                print(f"fit: loading {len(files)} demonstration file(s) from {cfg.demos} "
                      "(then torch and the segmenter start) ...", flush=True)
    except UserError as exc:
        _fail(verb, str(exc))


def _preflight_run(cfg) -> None:
    """A person's session needs a screen, and assisted conditions the study's segmenter model:
    both are known before the station (pygame, mujoco) or torch is imported. The runner checks
    both again (:func:`study.station.require_display` also tries to open the display)."""
    from pathlib import Path

    from contracts.files import DB_NAME
    from study.display_probe import no_screen_reason
    from study.errors import UserError
    from study.session.conditions import needs_segmenter
    from study.session.runner import model_path

    reason = None if cfg.synthetic else no_screen_reason()
    if reason is not None:
        raise UserError(f"operator={cfg.operator.kind} needs a screen for the participant's "
                        f"window, and none could be opened ({reason}): run it in the station's "
                        "desktop session, or under a virtual X server (xvfb-run)")
    if (Path(cfg.storage.root) / cfg.study / DB_NAME).exists():
        return   # a study under way: its stored protocol is checked first, then the model
    conditions = sorted({b.condition for b in cfg.protocol.blocks})
    if needs_segmenter(conditions) and not model_path(cfg).exists():
        raise UserError(f"no segmenter model at {model_path(cfg)}: assisted trials need one; "
                        "train it with 'study fit study=NAME demos=DIR' (demonstrations from "
                        "'study demos'), or deploy an evaluated one with 'study evaluate ... "
                        "deploy=true'")


def _verb_help(name: str, module, overrides: list[str], config_dir) -> str:
    from study import cli_help
    from study import cli_overrides as co

    with co.composer(config_dir) as compose:
        try:
            cfg = compose(name, overrides, hydra_config=True)
        except Exception as exc:
            if co.is_composition_error(exc):
                _fail(name, co.composition_message(
                    name, exc, co.allowed_keys_finder(name, overrides, compose), overrides))
            raise
    return cli_help.render(name, VERBS[name].summary, module.__doc__ or "", cfg,
                           config_dir=config_dir)


def _run_hydra(name: str, module, args) -> None:
    import hydra

    from study.config import register_schemas, to_object
    from study.errors import EXIT_ENVIRONMENT, USER_ERRORS, environment_error

    register_schemas()

    def task(cfg):
        owner_only()
        try:
            return module.run(to_object(cfg, name))
        except USER_ERRORS as exc:
            _fail(name, str(exc))
        except BrokenPipeError:
            raise _PipeClosed() from None
        except Exception as exc:  # the machine's errors are one line; a bug keeps its trace
            line = environment_error(exc)
            if line is None:
                raise
            from contracts.text import printable

            print(f"study {name}: error: {printable(line)}", file=sys.stderr)
            raise SystemExit(EXIT_ENVIRONMENT) from None

    sys.argv = args.hydra_argv(f"study {name}")
    app = hydra.main(config_path="pkg://protocols", config_name=name, version_base="1.3")(task)
    flags = args.flags
    if flags.cfg or flags.info or flags.hydra_help:
        _hydra_printing(app)
    else:
        app()


def _shell_completion(verb: str, words: list[str]) -> None:
    """Hydra's shell completion for all of ``study``: ``eval "$(study --shell-completion
    install=bash)"`` (zsh the same; fish: ``study -sc install=fish | source``). The installed
    function asks ``study -sc query=SHELL`` with the line in ``COMP_LINE``: the verb is
    completed here, the rest by Hydra against that verb's config."""
    import re

    commands = ("install", "uninstall", "query")
    how = (f"--shell-completion takes one of {', '.join(c + '=SHELL' for c in commands)} "
           f"(shells: {', '.join(SHELLS)}), e.g. eval \"$(study --shell-completion "
           "install=bash)\"")
    pairs = [w.partition("=") for w in words]
    if len(pairs) != 1 or not pairs[0][1] or pairs[0][0] not in commands:
        _fail(verb, how)
    command, _, shell = pairs[0]
    if shell not in SHELLS:
        _fail(verb, f"no shell completion for {shell!r}; shells: {', '.join(SHELLS)}")
    config = verb or "status"
    if command == "query":
        line = os.environ.get("COMP_LINE", "")
        m = re.match(r"^\s*\S+\s+(\S+)(?=\s)", line)
        if m is None:  # still on the verb
            word = line.split()[1] if len(line.split()) > 1 else ""
            sep = "\n" if shell == "fish" else " "
            print(sep.join(v for v in VERBS if v.startswith(word)))
            return
        if m.group(1) not in VERBS:
            return
        config = m.group(1)
        os.environ["COMP_LINE"] = "study" + line[m.end():]
    import hydra

    from study.config import register_schemas

    register_schemas()
    sys.argv = ["study", "--shell-completion", f"{command}={shell}"]
    app = hydra.main(config_path="pkg://protocols", config_name=config,
                     version_base="1.3")(lambda cfg: None)
    if command != "query":
        _hydra_printing(app)
        return
    import contextlib
    import io

    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        app()
    # the schemas' base_* entries are no options of their group
    words = [w for w in buf.getvalue().split() if not re.search(r"=base_\w*$", w)]
    print(("\n" if shell == "fish" else " ").join(words))


if __name__ == "__main__":
    main()
