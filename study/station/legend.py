"""The controls diagram of the participant's window: the device's keys or buttons drawn as key
caps, sticks and buttons, each with its label (``protocol.instructions.legend``), for the
instructions, the ready screen and the help overlay.

The diagram is laid out by action, with the key or button each action is bound to in the
operator's config: a rebound key shows where its action is drawn. The keyboard's slots follow the
default layout (Q W E R over A S D F for the left hand, U I O over J K L for the right), so with
the default map the diagram is a picture of the keyboard. The gamepad is drawn as an XInput pad
(SDL's button and axis numbers on Linux: A 0, B 1, X 2, Y 3, LB 4, RB 5, Back 6, Start 7, Guide 8;
axes 0/1 the left stick, 3/4 the right one, 2/5 the triggers).
"""
from __future__ import annotations

from typing import Any, Callable, Optional

from study.station import _pygame

pygame = _pygame.pygame

CAP = (58, 62, 70)
CAP_EDGE = (150, 155, 165)
CAP_TEXT = (245, 245, 245)
LABEL = (200, 210, 220)
HEAD = (250, 190, 60)

#: Keyboard slots: action -> (column, row) in key units, left cluster then right cluster.
KEY_SLOTS: dict[str, tuple[float, float]] = {
    "open": (0, 0), "y_pos": (1, 0), "close": (2, 0), "z_pos": (3, 0),
    "x_neg": (0.3, 1), "y_neg": (1.3, 1), "x_pos": (2.3, 1), "z_neg": (3.3, 1),
    "slow": (0, 2), "fast": (1.8, 2),
    "roll_neg": (5.6, 0), "pitch_pos": (6.6, 0), "roll_pos": (7.6, 0),
    "yaw_neg": (5.9, 1), "pitch_neg": (6.9, 1), "yaw_pos": (7.9, 1),
    "ready": (5.6, 2), "help": (7.9, 2),
}
#: Row 0's labels go above its keys, the other rows' below.
LABEL_ABOVE_ROWS = (0,)

#: XInput button numbers and names (SDL joystick API on Linux).
PAD_BUTTONS = {0: "A", 1: "B", 2: "X", 3: "Y", 4: "LB", 5: "RB", 6: "Back", 7: "Start",
               8: "Guide", 9: "LS", 10: "RS"}
PAD_COLOURS = {"A": (80, 190, 90), "B": (220, 80, 70), "X": (70, 130, 230), "Y": (230, 200, 60)}


def cap_name(name: str) -> str:
    """A pygame key name as a key cap shows it (``d`` -> ``D``, ``left shift`` -> ``Shift``)."""
    n = name.strip()
    if len(n) == 1:
        return n.upper()
    for side in ("left ", "right "):
        if n.startswith(side) and n[len(side):] in ("shift", "ctrl", "alt", "meta"):
            return n[len(side):].title()
    return {"return": "Enter", "escape": "Esc"}.get(n, n.title() if len(n) > 2 else n.upper())


class Legend:
    """Draws the controls diagram of ``station``'s device into a rectangle.

    Parameters
    ----------
    text : callable
        ``text(s, size, colour) -> Surface`` (the station's :meth:`Station._text`, so every
        string drawn is recorded and non-Latin text finds a font).
    labels : LegendLabels
        The labels (``protocol.instructions.legend``).
    """

    def __init__(self, text: Callable[..., Any], labels) -> None:
        self.text = text
        self.labels = labels

    def label(self, action: str) -> str:
        return str(getattr(self.labels, action, action))

    # --- sizes --------------------------------------------------------------------------------
    @staticmethod
    def size(kind: str, width: int) -> tuple[int, int]:
        """The diagram's size for ``kind`` at most ``width`` wide."""
        if kind == "gamepad":
            u = max(20, min(60, width // 10))
            return int(9.6 * u), int(5.4 * u)
        if kind == "network":
            u = max(20, min(56, width // 10))
            return int(9.2 * u), int(2.3 * u)
        u = max(22, min(56, width // 9.4))
        return int(9.3 * u), int(4.0 * u)

    def draw(self, surf, rect, kind: str, key_names: dict[str, list[str]],
             buttons: Optional[dict] = None, axes: Optional[dict] = None,
             triggers: Optional[dict] = None) -> None:
        """Draw the diagram of ``kind`` (keyboard, gamepad, network) centred in ``rect``."""
        if kind == "gamepad":
            self._gamepad(surf, rect, key_names, buttons or {}, axes or {}, triggers or {})
        elif kind == "network":
            self._network(surf, rect, key_names)
        else:
            self._keyboard(surf, rect, key_names)

    # --- pieces -------------------------------------------------------------------------------
    def _cap(self, surf, x: float, y: float, u: float, name: str, label: Optional[str],
             above: bool, colour=CAP) -> None:
        fs = max(11, int(u * 0.36))
        t = self.text(name, fs, CAP_TEXT)
        w = max(u * 0.8, t.get_width() + u * 0.3)
        h = u * 0.8
        r = pygame.Rect(int(x), int(y), int(w), int(h))
        pygame.draw.rect(surf, colour, r, border_radius=max(3, int(u * 0.12)))
        pygame.draw.rect(surf, CAP_EDGE, r, width=2, border_radius=max(3, int(u * 0.12)))
        surf.blit(t, (r.centerx - t.get_width() // 2, r.centery - t.get_height() // 2))
        if label:
            ls = self.text(label, max(10, int(u * 0.27)), LABEL)
            ly = r.top - ls.get_height() - 1 if above else r.bottom + 1
            surf.blit(ls, (r.centerx - ls.get_width() // 2, ly))

    def _keyboard(self, surf, rect, key_names: dict[str, list[str]]) -> None:
        u = min(rect.width / 9.3, rect.height / 4.0)
        w, h = 9.3 * u, 4.0 * u
        x0 = rect.x + (rect.width - w) / 2
        y0 = rect.y + (rect.height - h) / 2 + 0.75 * u
        hs = max(11, int(u * 0.3))
        for text, col in ((self.label("move"), 1.5), (self.label("wrist"), 6.9)):
            t = self.text(text, hs, HEAD)
            surf.blit(t, (x0 + col * u + 0.4 * u - t.get_width() / 2, y0 - 0.72 * u))
        for action, (c, row) in KEY_SLOTS.items():
            names = key_names.get(action) or []
            if not names:
                continue
            self._cap(surf, x0 + c * u, y0 + row * 1.05 * u, u, cap_name(names[0]),
                      self.label(action), row in LABEL_ABOVE_ROWS)

    def _network(self, surf, rect, key_names: dict[str, list[str]]) -> None:
        u = min(rect.width / 9.2, rect.height / 2.3)
        x0 = rect.x + (rect.width - 9.2 * u) / 2
        y0 = rect.y + 0.2 * u
        t = self.text(self.label("move"), max(11, int(u * 0.32)), HEAD)
        surf.blit(t, (rect.centerx - t.get_width() / 2, y0))
        for action, col in (("ready", 2.6), ("help", 5.6)):
            names = key_names.get(action) or []
            if names:
                self._cap(surf, x0 + col * u, y0 + 0.8 * u, u, cap_name(names[0]),
                          self.label(action), False)

    def _pad_label(self, surf, text: str, x: float, y: float, size: int, anchor: str) -> None:
        t = self.text(text, size, LABEL)
        if anchor == "left":
            surf.blit(t, (x, y - t.get_height() / 2))
        elif anchor == "right":
            surf.blit(t, (x - t.get_width(), y - t.get_height() / 2))
        elif anchor == "above":
            surf.blit(t, (x - t.get_width() / 2, y - t.get_height()))
        else:
            surf.blit(t, (x - t.get_width() / 2, y))

    def _axis_label(self, actions: list[str]) -> str:
        names = set(actions)
        if names and names <= {"x", "y"}:
            return self.label("move")
        if names and names <= {"pitch", "yaw"}:
            return self.label("wrist")
        words = {"x": ("x_pos", "x_neg"), "y": ("y_pos", "y_neg"), "z": ("z_pos", "z_neg"),
                 "pitch": ("pitch_pos", "pitch_neg"), "yaw": ("yaw_pos", "yaw_neg"),
                 "roll": ("roll_pos", "roll_neg"), "grip": ("open", "close")}
        return ", ".join(f"{self.label(words[a][0])}/{self.label(words[a][1])}"
                         for a in actions if a in words)

    def _gamepad(self, surf, rect, key_names, buttons: dict, axes: dict, triggers: dict) -> None:
        u = min(rect.width / 9.6, rect.height / 5.4)
        x0 = rect.x + (rect.width - 9.6 * u) / 2
        y0 = rect.y + 1.2 * u
        ls = max(10, int(u * 0.27))
        by_button: dict[str, list[str]] = {}
        for action, idx in buttons.items():
            by_button.setdefault(PAD_BUTTONS.get(int(idx), f"B{idx}"), []).append(action)
        stick_axes = {0: "LS", 1: "LS", 3: "RS", 4: "RS", 2: "LT", 5: "RT"}
        by_stick: dict[str, list[str]] = {}
        for action, spec in axes.items():
            idx = int(str(spec).strip().lstrip("+-"))
            by_stick.setdefault(stick_axes.get(idx, f"axis {idx}"), []).append(action)
        for action, idx in triggers.items():
            by_button.setdefault(stick_axes.get(int(idx), f"axis {idx}"), []).append(action)

        def blabel(name: str) -> str:
            return " / ".join(self.label(a) for a in by_button.get(name, []))

        body = pygame.Rect(int(x0 + 1.3 * u), int(y0), int(7.0 * u), int(3.4 * u))
        pygame.draw.rect(surf, (45, 48, 56), body, border_radius=int(1.2 * u))
        pygame.draw.rect(surf, CAP_EDGE, body, width=2, border_radius=int(1.2 * u))
        # shoulders: triggers and bumpers above the body
        for name, cx, side in (("LT", 2.4, "right"), ("LB", 3.4, "right"),
                               ("RB", 6.2, "left"), ("RT", 7.2, "left")):
            r = pygame.Rect(int(x0 + cx * u - 0.4 * u), int(y0 - 0.55 * u), int(0.8 * u),
                            int(0.42 * u))
            pygame.draw.rect(surf, CAP, r, border_radius=4)
            pygame.draw.rect(surf, CAP_EDGE, r, width=1, border_radius=4)
            t = self.text(name, max(10, int(u * 0.26)), CAP_TEXT)
            surf.blit(t, (r.centerx - t.get_width() // 2, r.centery - t.get_height() // 2))
            lab = blabel(name)
            if not lab:
                continue
            if name == "LT":
                self._pad_label(surf, lab, r.left - 0.1 * u, r.centery, ls, "right")
            elif name == "RT":
                self._pad_label(surf, lab, r.right + 0.1 * u, r.centery, ls, "left")
            else:
                self._pad_label(surf, lab, r.centerx, r.top - 0.05 * u, ls, "above")
        # sticks
        for name, cx, cy, anchor in (("LS", 2.9, 1.3, "below"), ("RS", 5.9, 2.4, "below")):
            c = (int(x0 + cx * u), int(y0 + cy * u))
            pygame.draw.circle(surf, (30, 32, 38), c, int(0.55 * u))
            pygame.draw.circle(surf, CAP_EDGE, c, int(0.55 * u), width=2)
            pygame.draw.circle(surf, CAP, c, int(0.32 * u))
            lab = self._axis_label(by_stick.get(name, []))
            if by_button.get(name):
                lab = (lab + "; " if lab else "") + "press: " + blabel(name)
            if lab:
                self._pad_label(surf, lab, c[0], c[1] + 0.6 * u, ls, anchor)
        # face buttons
        fx, fy = x0 + 7.2 * u, y0 + 1.3 * u
        for name, dx, dy, anchor in (("Y", 0, -0.55, "left"), ("X", -0.55, 0, "right"),
                                     ("B", 0.55, 0, "left"), ("A", 0, 0.55, "left")):
            c = (int(fx + dx * u), int(fy + dy * u))
            pygame.draw.circle(surf, PAD_COLOURS[name], c, int(0.26 * u))
            t = self.text(name, max(10, int(u * 0.28)), (20, 20, 20))
            surf.blit(t, (c[0] - t.get_width() // 2, c[1] - t.get_height() // 2))
            lab = blabel(name)
            if lab:
                if anchor == "left":
                    x = (fx + 1.45 * u) if name != "B" else c[0] + 0.32 * u
                    if name in ("Y", "A"):
                        x = fx + 1.05 * u
                    self._pad_label(surf, lab, x, c[1], ls, "left")
                else:
                    self._pad_label(surf, lab, c[0] - 0.32 * u, c[1], ls, "right")
        # centre buttons
        for name, cx, cy in (("Back", 4.0, 1.0), ("Guide", 4.8, 0.55), ("Start", 5.6, 1.0)):
            c = (int(x0 + cx * u), int(y0 + cy * u))
            rr = int(0.2 * u) if name != "Guide" else int(0.24 * u)
            pygame.draw.circle(surf, CAP, c, rr)
            pygame.draw.circle(surf, CAP_EDGE, c, rr, width=1)
            t = self.text(name, max(9, int(u * 0.22)), CAP_TEXT)
            lab = blabel(name)
            surf.blit(t, (c[0] - t.get_width() // 2, c[1] + rr + 1))
            if lab:
                lt = self.text(lab, ls, LABEL)
                y = c[1] + rr + 1 + t.get_height()
                surf.blit(lt, (c[0] - lt.get_width() // 2, y))
        # the keyboard's keys still work: say so under the pad
        extra = [f"{cap_name(key_names[a][0])}: {self.label(a)}" for a in ("ready", "help")
                 if key_names.get(a)]
        if extra:
            t = self.text("   ".join(extra), ls, LABEL)
            surf.blit(t, (rect.centerx - t.get_width() / 2, body.bottom + 0.75 * u))
