"""The participant's texts (``protocol.instructions``): what the station's window says on its
welcome, instructions, ready, rest, questionnaire and end screens and in its controls diagram, so
that a lab can reword or translate them. Declared by the protocol (:mod:`study.protocol.schema`)
and drawn by the station (:mod:`study.station.window`), which is why they live here.
"""
from __future__ import annotations

import string
from dataclasses import dataclass, field, fields

from contracts.errors import ConfigError, require
from contracts.text import check_text

#: Length limits of the participant's texts (``protocol.instructions``), characters.
LINE_MAX = 200
TEXT_MAX = 1000
LABEL_MAX = 24
#: The placeholders a text may use (``{ready}``: the device's start key or button, ``{help}``:
#: its help key, ``{seconds}``: the rest left, as m:ss).
PLACEHOLDERS: dict[str, frozenset] = {"ready": frozenset({"ready", "help"}),
                                      "rest": frozenset({"seconds", "ready", "help"})}


@dataclass
class LegendLabels:
    """The labels of the controls diagram (the ready screen, the instructions, the help overlay),
    one per action; each at most 24 characters, one line."""

    x_pos: str = "right"
    x_neg: str = "left"
    y_pos: str = "away"
    y_neg: str = "toward"
    z_pos: str = "up"
    z_neg: str = "down"
    pitch_pos: str = "tilt +"
    pitch_neg: str = "tilt -"
    yaw_pos: str = "swing +"
    yaw_neg: str = "swing -"
    roll_pos: str = "roll +"
    roll_neg: str = "roll -"
    open: str = "open jaws"
    close: str = "close jaws"
    slow: str = "slow"
    fast: str = "fast"
    ready: str = "start"
    help: str = "help"
    #: Group headings: the tool's tip (translation), the wrist (rotation), a gamepad's sticks.
    move: str = "move the tool"
    wrist: str = "turn the wrist"


@dataclass
class InstructionsConfig:
    """What the participant's window says (``protocol.instructions``), so that a lab can change or
    translate it; the defaults describe the seed task. Titles and short texts are one line of at
    most 200 characters, the longer texts at most 1000 (line breaks allowed), no other
    control characters.
    ``{ready}`` and ``{help}`` stand for the device's start and help keys; ``{seconds}`` (rest
    only) for the rest left. Text in a script the default font lacks (CJK, ...) needs a font
    that has it: ``font`` names a font file, or the station looks for one (see
    study/station/README.md)."""

    welcome_title: str = "Welcome"
    welcome: str = ("Thank you for taking part. You will control a surgical tool seen through "
                    "a camera and move a small orange tube between pegs.")
    task_title: str = "The task"
    task: str = ("The tool starts at the centre of the view.\n"
                 "1. Grasp the tube on the left peg marked in yellow.\n"
                 "2. Place it on the right peg marked in green.\n"
                 "3. Move the tool back to the centre (the small blue dot).\n"
                 "4. Grasp the tube again and put it back on its left peg.")
    #: One line on the ready screen and in the help overlay: the task in short.
    task_short: str = ("Tube from the yellow peg to the green peg, tool back to the centre, then "
                       "the tube back to its peg.")
    familiarisation_title: str = "Practice"
    familiarisation: str = ("The first trials are for practice: take your time to learn the "
                            "controls. Press {help} at any time to see them.")
    test_title: str = "Test trials"
    test: str = ("Now the test trials begin. Do the task as quickly and as carefully as you "
                 "can. Press {help} at any time to see the controls.")
    #: Shown in the corner of the view during familiarisation trials.
    familiarisation_banner: str = "Practice trial"
    ready: str = "Press {ready} to start"
    help_hint: str = "{help}: show the controls"
    help_title: str = "Controls"
    help_close: str = "{help}: hide the controls"
    complete: str = "Trial complete"
    next: str = "Press {ready} to continue"
    paused: str = "Paused"
    paused_text: str = "Please wait"
    rest_title: str = "Rest"
    rest: str = "Please rest. The next trials start in {seconds}."
    rest_over: str = "Press {ready} when you are ready to go on"
    questionnaire_title: str = "Questionnaire"
    questionnaire: str = ("Please answer the questionnaire about the trials you have just "
                          "done. The experimenter will guide you.")
    end_title: str = "Thank you"
    end: str = "The session is over. Thank you for taking part."
    assistance_on: str = "Assistance on"
    assistance_off: str = "Assistance off"
    legend: LegendLabels = field(default_factory=LegendLabels)
    #: A font file (TTF/OTF/TTC) for these texts; empty: the station's default, with a fallback
    #: font for scripts it lacks (at most 500 characters).
    font: str = ""

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            key = f"protocol.instructions.{f.name}"
            if f.name == "legend":
                for g in fields(value):
                    check_text(f"{key}.{g.name}", getattr(value, g.name), LABEL_MAX)
                continue
            if f.name == "font":
                check_text(key, value, 500)
                continue
            multiline = f.name in ("welcome", "task", "familiarisation", "test", "rest",
                                   "questionnaire", "end")
            check_text(key, value, TEXT_MAX if multiline else LINE_MAX, multiline=multiline)
            require("\t" not in value, key, value, "no tabs (line breaks are allowed)")
            allowed = PLACEHOLDERS["rest" if f.name == "rest" else "ready"]
            try:
                names = {n for _, n, _, _ in string.Formatter().parse(value) if n is not None}
            except ValueError as exc:
                raise ConfigError(f"{key}={value!r} is invalid: {exc} (write a literal brace "
                                  f"as {{{{ or }}}})") from None
            bad = sorted(names - allowed)
            require(not bad, key, value, f"unknown placeholder {{{bad[0] if bad else ''}}}; "
                    f"allowed: {', '.join('{' + n + '}' for n in sorted(allowed))}")

    def format(self, name: str, **values: str) -> str:
        """Text ``name`` with its placeholders filled in (a missing value stays as written)."""
        text = getattr(self, name)

        class _Keep(dict):
            def __missing__(self, key):
                return "{" + key + "}"

        return string.Formatter().vformat(text, (), _Keep(values))
