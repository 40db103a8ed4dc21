"""Reading G-code: a strict lexer and a modal interpreter for printers, CNC, plasma and lasers.

The result is a :class:`Toolpath`: a polyline in metres in the machine's BED frame (the frame the
file wrote, machine coordinates after G92 offsets are undone), one *working* flag, feedrate and
machine-limit set per segment, and per point the layer index, the 1-based source line that
produced it and the time the tip waits there. Everything the interpreter did not turn into motion
is listed, with line numbers, in a :class:`GcodeReport`.

Numbers. A word is a letter and a number as RS-274 writes it (NIST RS274NGC v3, T. Kramer,
F. Proctor, E. Messina, 2000, §3.3): ``[+-]?(d+[.d*] | .d+)``, a space allowed between the
letter and the number, none inside the number. RS-274 has no exponent notation, and printer
firmware does not read one either: Marlin cuts a number at ``E`` (its extruder word), so
``X1e-05`` runs as X = 1 mm plus an extrusion E−05. Such a word (a number followed directly by
``e``/``E`` and a digit) is therefore rejected, naming the line and the word: the file means one
thing and a printer would do another. (The same rule rejects compact ``X1E5`` for X1 E5; write a
space.) Every number the interpreter uses must be at most 10⁹ in magnitude (file units).

Lines. ``;`` starts a comment (outside parentheses); ``( … )`` is a comment (RS-274; nested or
unclosed parentheses are an error on a line that uses its words). A leading ``N<n>`` is a line
number (an unsigned integer below 2³¹); a trailing ``*<cs>`` is a RepRap checksum: the XOR of
the line's bytes before ``*`` (from the first non-space character), which must match, must follow
a line number, and checksummed line numbers must count up by one (``M110 N<n>`` sets the count),
as RepRap firmware requires. A leading ``/`` (block delete) is read as if the switch were off.
A T word that begins the line is a tool change (printer firmware; unsupported); elsewhere it is
a word of the command before it (``M204 T500``, ``M6 T1``). Klipper's extended commands
(``EXCLUDE_OBJECT_DEFINE NAME=…``: a first word of two or more letters, digits or underscores
that is not a letter-number word), OctoPrint's ``@`` commands and ``%`` program delimiters are
counted in :attr:`GcodeReport.unsupported` under their name. The text after M0, M1, M23, M28,
M32, M33, M117, M118 and M928 is a message or file name, not words.

A line may hold several codes (``G17 G20 G90``, ``N3 X-0.5 Y0.`` with none). Its words are
shared by its codes as in RS-274, except that words written after a code this reader does not
interpret belong to that code (``M104 S200``: S is a temperature, not a spindle speed), and
words after an unsupported G code are used only if an interpreted command on the line takes
them. At most one command per line may use axis words (a motion, G4, G28, G31/G38, G92,
M201–M205); two are an error, as in RS-274. The codes run in RS-274's order (units, feed,
spindle, dwell, plane, distance modes, homing and G92, motion, program end).

Interpreted (Marlin semantics where printer firmwares differ; marlinfw.org/meta/gcode):

===============  ==========================================================================
code             meaning here
===============  ==========================================================================
G0, G1           straight move to X Y Z (E F S). G0 is G1 (printer firmware) unless a rapid
                 rate is stated (``rapid_feedrate``): then G0 moves at it (RS-274) and an F on
                 its line only sets the modal feedrate. Axis words without a G word repeat
                 the modal motion (RS-274, grbl).
G2, G3           clockwise / counter-clockwise arc in the XY plane (viewed from +z), centre by
                 I J (offsets from the start; absolute under G90.1) or by R (R > 0: the minor
                 arc; R < 0: the major one). Z moves linearly (helix). ``P<n>`` adds n full
                 turns (0 ≤ n ≤ 1000). End == start with I J is a full circle.
G4               dwell: ``S`` seconds, or ``P``: milliseconds in printer firmware (Marlin,
                 RepRap, Klipper), seconds in RS-274 (LinuxCNC, grbl, Mach3); ``dwell_p``
                 chooses, by default milliseconds if the file extrudes or sets a temperature,
                 else seconds.
G17              XY plane (the only one arcs may use); G18, G19 are reported, arcs in them fail.
G20, G21         inches / millimetres for every length, F and the M201–M205 values.
G28              homing; see below. G31, G38.2–G38.5: probe; see below.
G53              the line's motion in machine coordinates (G92 offsets ignored).
G90, G91         absolute / relative X Y Z, and E (Marlin: G90/G91 set E too).
G90.1, G91.1     absolute / incremental arc centres I J.
G92              set the logical position of the named axes (X Y Z E) without moving; without
                 axis words it is firmware-dependent and an error.
G93, G95         inverse-time and per-revolution feed: an error. G94 (per minute): accepted.
G41, G42         cutter compensation would change the path: an error.
M3, M4, M5       spindle / beam on (clockwise, counter-clockwise), off; S on the line or
                 earlier is its speed or power (modal, 0 until set). M2, M30 turn it off.
M82, M83         absolute / relative E only.
M110             set the RepRap line number.
M201–M205        machine limits, Marlin 2 semantics: M201 X Y Z E max acceleration (mm/s²),
                 M203 X Y Z E max feedrate (mm/s), M204 P print / T travel / R retract
                 acceleration (S sets P and T), M205 X Y Z E jerk (mm/s), J junction deviation
                 (mm). Recorded per segment (:class:`MachineLimits`); the planner uses them.
===============  ==========================================================================

Everything else (M104, M140, M106, G29, T0, G54, …) is counted in :attr:`GcodeReport.unsupported`
with its line numbers and has no effect on the path.

Working moves. A segment *works* (``Toolpath.extruding``) if it extrudes — E increases during it
(ΔE > 0 in the current E mode), on any move — or if it is a feed move (G1, G2, G3) made with
the spindle or beam on (M3/M4 in effect and S > 0). A retraction (ΔE < 0), a move without E and a
rapid are travel.

Position knowledge. The tip's position is unknown when the file starts and after ``G28`` (the
home position is the firmware's, not the file's). Each axis is tracked as known or unknown; a
move that leaves any of X, Y, Z unknown is not placed in the path and its line goes to
:attr:`GcodeReport.unplaced`. ``initial_z`` states the Z of a 2-D program: Z is that value
(mm) while the file has not set Z itself. The path starts at the first fully known position.
Once the path has started, a G28 (without ``home=``) that makes an axis unknown means any later
placed move would be joined to the earlier path by a move nobody commanded: that is a
:class:`GcodeError` (pass ``home=(x, y, z)`` in mm, which makes G28 a travel to that point and
clears the G92 offset of the homed axes; with ``lenient`` the join is made, warned and listed in
``Toolpath.joins``). Moves after the last G28 that never become fully known (a printer's end
script, e.g. ``G28 X`` then a relative ``G1 Z80``) are only listed as unplaced. An extruding move
with an unknown position is an error. A ``G92`` on an axis whose position is unknown defines it.
A probe (G31, G38.x) stops where it touches, so it leaves its axes unknown; the G92 that follows
it in a probe-and-zero sequence defines them again (the contact is then known), and the next
move first adds the probe's own segment from the point before the probe to the contact. If an
absolute move makes the axes known instead, the path goes straight from the point before the
probe to that move's end (the contact is not known).

Time at a point. ``Toolpath.dwell`` holds, per point, the seconds the tip waits there: G4 dwells
and E-only moves (retractions, primes), each timed as a trapezoid over |ΔE| at F (capped by M203
E) with the retract acceleration (M204 R, else M201 E; without either, at F throughout). Waits
while the position is unknown (a start script's G4 before the first move) are summed in
:attr:`GcodeReport.unplaced_dwell`. Moves that do not move the tip or E are counted in
:attr:`GcodeReport.stationary`.

Arcs are expanded into chords whose vertices lie exactly on the circle through the start point,
with n = ⌈|Δφ| / φ_max⌉ chords, φ_max = 2 arccos(1 − s/r), so the sagitta r(1 − cos(Δφ/2n)) ≤ s
(``chord_tolerance`` s, default 1 µm), at most 10⁶ chords per arc; the last vertex is the
commanded end point. The end must lie on the circle: |r_end − r_start| ≤ ``arc_tolerance``
(default 5 µm, which absorbs a slicer's 3-decimal rounding; LinuxCNC uses a similar absolute
radius tolerance).

Layers. Marker comments on a line of their own, from any slicer: ``;LAYER_CHANGE`` (PrusaSlicer,
SuperSlicer, OrcaSlicer), ``; CHANGE_LAYER`` (Bambu Studio), ``; BEGIN_LAYER_OBJECT z=…``
(KISSlicer) and ``; layer n, Z = …`` (Simplify3D) open the next layer (the first opens layer 0);
``;LAYER:n`` (Cura, ideaMaker, MatterControl) sets the index to n (|n| ≤ 10⁶). A marker that
follows another with no working segment between them opens no new layer (a doubled marker does
not shift the numbering). Heights come from ``;Z:h``, ``; Z_HEIGHT: h`` or the marker itself.
Points before the first marker have layer −1 (the start script, purge or prime lines). A file
without any marker gets its layers from Z: each run of working segments at one height (within
1 µm) is a layer, numbered from 0 in order; travel belongs to the layer of the next working
segment (or the last layer, after it).

Errors. A malformed line — a bad number (``X1.2.3``, ``X-``, ``X1e-05``), a word without a value,
a word repeated, a wrong checksum, a subcode of G0–G3 (``G1.1``, which firmware may run as a
move), an arc whose end is off its circle, an arc without (or with two) centre specifications,
a bound exceeded (P turns, arc chords, layer index, number magnitude) — raises
:class:`GcodeError` naming the line number, the text and the cause, with lengths in the file's
units (mm or in). With ``lenient=True`` it becomes a :class:`GcodeWarning` in the report
and the line is skipped (the modal state is left as it was before the line).

Slicer time estimates found in the comments (PrusaSlicer and OrcaSlicer ``; estimated printing
time (normal mode) = 1h 6m 40s``, Bambu Studio ``total estimated time: …``, Cura ``;TIME:3485``)
are kept in :attr:`GcodeReport.estimates`, in seconds.
"""

from __future__ import annotations

import copy
import io
import math
import re
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from types import MappingProxyType
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from cyltrack import validation as v
from cyltrack.validation import FloatArray

IntArray = NDArray[np.int64]
BoolArray = NDArray[np.bool_]

MM = 1e-3  # metres per millimetre
INCH_MM = 25.4  # millimetres per inch (exact)
_FULL_CIRCLE_MM = 1e-9  # end within 1 pm of the start (I/J form) is a full circle

# resource bounds (cyltrack.validation.LIMITS, with their reasons): a file may not make the
# reader allocate without limit
MAX_NUMBER = v.LIMITS["gcode_number"].value  # |value| of any word the interpreter uses
MAX_TURNS = int(v.LIMITS["arc_turns"].value)  # G2/G3 P
MAX_ARC_CHORDS = int(v.LIMITS["arc_chords"].value)  # chords of one arc
MAX_LAYER = int(v.LIMITS["layer"].value)  # |n| of ;LAYER:n
MAX_LINE_NUMBER = int(v.LIMITS["line_number"].value)  # N
_Z_LAYER_TOL = 1e-6  # m: working moves within 1 µm of a height are at that height

_MOTION = ("G0", "G1", "G2", "G3")
_PROBE = frozenset({"G31", "G38.2", "G38.3", "G38.4", "G38.5"})
_LIMITS = frozenset({"M201", "M203", "M204", "M205"})
#: commands that use the line's axis (and other) words: at most one per line
_WORD_USERS = frozenset({*_MOTION, "G4", "G28", "G92", "M110", *_PROBE, *_LIMITS})
_INTERPRETED = frozenset({
    *_WORD_USERS, "G17", "G18", "G19", "G20", "G21", "G41", "G42", "G41.1", "G42.1", "G53",
    "G90", "G91", "G90.1", "G91.1", "G93", "G94", "G95", "M2", "M3", "M4", "M5", "M30", "M82",
    "M83"})
#: M codes whose argument is free text (a message, a file name), not words
_TEXT_ARG = frozenset({"M0", "M1", "M23", "M28", "M32", "M33", "M117", "M118", "M928"})
#: words each command may take (others are an error); None: any (unused ones are ignored)
_ALLOWED: dict[str, frozenset[str] | None] = {
    "G0": frozenset("XYZEFS"), "G1": frozenset("XYZEFS"),
    "G2": frozenset("XYZEFSIJKRP"), "G3": frozenset("XYZEFSIJKRP"),
    "G4": frozenset("PS"), "G92": frozenset("XYZE"), "M110": frozenset("N"),
    "G28": None, "M201": None, "M203": None, "M204": None, "M205": None,
    **{c: None for c in _PROBE},
}
#: words with no command: F and S are modal settings, axis words repeat the modal motion
_LINE_WORDS = frozenset("FS")
_AXIS_WORDS = frozenset("XYZEIJKR")
_AXES = "XYZ"

_NUM = re.compile(r"[+-]?(?:\d+\.?\d*|\.\d+)")
_EXPONENT = re.compile(r"[eE][+-]?(?:\d|\.\d)")
_CODE_NUM = re.compile(r"(\d{1,5})(?:\.(\d{1,3}))?(?![\d.])")
_LINE_NUMBER = re.compile(r"[Nn]\s*(\d*)([.+-]?)")
_LINE_START = re.compile(r"\s*[Nn](?=\s*[\d.+-]|\s*$)")
_CHECKSUM = re.compile(r"\*\s*(\d{1,3})\s*$")
_EXTENDED = re.compile(r"([A-Za-z_][A-Za-z_][A-Za-z0-9_]*)(?=\s|$)")
_NUMBER_TEXT = r"[+-]?(?:\d+\.?\d*|\.\d+)"
_WORD = re.compile(r"([A-Za-z])[ \t]*(" + _NUMBER_TEXT + r")")
_WORDS_ONLY = re.compile(r"\s*(?:[A-Za-z][ \t]*" + _NUMBER_TEXT + r"(?![\d.])\s*)*")
_GLUED_EXPONENT = re.compile(r"[\d.][eE][+-]?\.?\d")

# layer markers, matched on the stripped comment text
_MARK_ORDINAL = (
    re.compile(r"LAYER_CHANGE"),  # PrusaSlicer, SuperSlicer, OrcaSlicer
    re.compile(r"CHANGE_LAYER"),  # Bambu Studio
    re.compile(r"BEGIN_LAYER_OBJECT\b(?:.*?\bz\s*=\s*(" + _NUMBER_TEXT + r"))?.*",
               re.IGNORECASE),  # KISSlicer
    re.compile(r"layer\s+\d+\s*,\s*z\s*=\s*(" + _NUMBER_TEXT + r").*",
               re.IGNORECASE),  # Simplify3D
)
_MARK_EXPLICIT = re.compile(r"LAYER\s*:\s*([+-]?\d+)")  # Cura, ideaMaker, MatterControl
_MARK_Z = re.compile(r"(?:Z|Z_HEIGHT)\s*:\s*(" + _NUMBER_TEXT + r")")
_EST_PRUSA = re.compile(r"estimated printing time \(([^)]*)\)\s*=\s*(.+)")
_EST_BAMBU = re.compile(r".*total estimated time:\s*([0-9dhms ]+)")
_EST_CURA = re.compile(r"TIME:\s*(\d+(?:\.\d*)?)")
_DURATION = re.compile(r"\s*(?:(\d+)d)?\s*(?:(\d+)h)?\s*(?:(\d+)m)?\s*(?:(\d+)s)?\s*")


def _parse_duration(text: str) -> float | None:
    m = _DURATION.fullmatch(text)
    if m is None or not any(m.groups()):
        return None
    d, h, mi, s = (int(x) if x else 0 for x in m.groups())
    return float(((d * 24 + h) * 60 + mi) * 60 + s)


class GcodeError(ValueError):
    """A line of G-code that cannot be read or executed; ``.line`` is its 1-based number."""

    def __init__(self, message: str, line: int, text: str, source: str = "<string>") -> None:
        super().__init__(f"{source}: line {line}: {message}: {text.strip()!r}")
        self.line = line
        self.text = text
        self.reason = message
        self.source = source


@dataclass(frozen=True)
class GcodeWarning:
    """A line skipped (or a join made) in lenient mode: its number, its text and why."""

    line: int
    text: str
    message: str


_NAN4 = (math.nan, math.nan, math.nan, math.nan)


@dataclass(frozen=True)
class MachineLimits:
    """The machine limits a file states (M201–M205), SI units; NaN where it states none.

    ``print_accel``, ``travel_accel``, ``retract_accel`` (m/s², M204 P, T, R; S sets P and T);
    ``axis_accel`` (X, Y, Z, E) m/s² (M201); ``axis_speed`` (X, Y, Z, E) m/s (M203);
    ``jerk`` (X, Y, Z, E) m/s (M205 X Y Z E); ``junction_deviation`` m (M205 J).
    """

    print_accel: float = math.nan
    travel_accel: float = math.nan
    retract_accel: float = math.nan
    axis_accel: tuple[float, float, float, float] = _NAN4
    axis_speed: tuple[float, float, float, float] = _NAN4
    jerk: tuple[float, float, float, float] = _NAN4
    junction_deviation: float = math.nan

    def segment_accel(self, direction: FloatArray, working: bool) -> float:
        """The acceleration limit (m/s²) of a segment along unit ``direction`` (bed frame):
        M204's (P if working, else T) and M201's per axis, a ≤ A_j/|u_j| for each axis j (as
        Marlin limits a block's acceleration); inf where the file states neither."""
        a = self.print_accel if working else self.travel_accel
        out = a if math.isfinite(a) else math.inf
        for j in range(3):
            aj, uj = self.axis_accel[j], abs(float(direction[j]))
            if math.isfinite(aj) and uj > 0.0:
                out = min(out, aj / uj)
        return out

    def segment_speed(self, direction: FloatArray) -> float:
        """The speed limit (m/s) of a segment along unit ``direction``: v ≤ V_j/|u_j| for each
        axis j with an M203 limit; inf where the file states none."""
        out = math.inf
        for j in range(3):
            vj, uj = self.axis_speed[j], abs(float(direction[j]))
            if math.isfinite(vj) and uj > 0.0:
                out = min(out, vj / uj)
        return out

    @property
    def stated(self) -> bool:
        """Whether the file stated any limit at all."""
        vals = (self.print_accel, self.travel_accel, self.retract_accel, *self.axis_accel,
                *self.axis_speed, *self.jerk, self.junction_deviation)
        return any(math.isfinite(x) for x in vals)


@dataclass(frozen=True)
class GcodeReport:
    """What the interpreter did not turn into motion, with source line numbers (1-based).

    ``unsupported`` maps each code (``"M104"``, ``"G28"``, ``"EXCLUDE_OBJECT_DEFINE"``, …) to the
    lines it appears on; ``warnings`` are lines skipped under ``lenient=True``; ``unplaced`` are
    moves made while the position was unknown (before the first fully known position, or after a
    G28 at the end); ``stationary`` counts moves that moved neither the tip nor E; ``layer_z``
    maps a layer index to its height (m) where the file gives one (or, for layers from Z, the
    height found); ``layer_source`` is ``"markers"``, ``"z"`` or ``"none"`` (no working move);
    ``machine_limits`` the distinct M201–M205 states (``Toolpath.limit_set`` indexes them);
    ``unplaced_dwell`` the seconds of dwell and E-only moves while the position was unknown;
    ``estimates`` the slicer's time estimates (s) by the label it wrote; ``dwell_p`` the unit
    G4 P was read in (``"ms"`` or ``"s"``).
    """

    source: str
    n_lines: int
    unsupported: Mapping[str, tuple[int, ...]]
    warnings: tuple[GcodeWarning, ...] = ()
    unplaced: tuple[int, ...] = ()
    stationary: int = 0
    layer_z: Mapping[int, float] = field(default_factory=dict)
    layer_source: str = "markers"
    machine_limits: tuple[MachineLimits, ...] = ()
    unplaced_dwell: float = 0.0
    estimates: Mapping[str, float] = field(default_factory=dict)
    dwell_p: str = "ms"

    @property
    def unsupported_counts(self) -> dict[str, int]:
        """How many times each unsupported code appears."""
        return {code: len(lines) for code, lines in self.unsupported.items()}

    def summary(self) -> str:
        """A few human-readable lines: unsupported codes with counts and first lines, warnings."""
        out = [f"{self.source}: {self.n_lines} lines, layers from {self.layer_source}"]
        for code, lines in sorted(self.unsupported.items()):
            shown = ", ".join(str(n) for n in lines[:5]) + (", …" if len(lines) > 5 else "")
            out.append(f"  unsupported {code} ×{len(lines)} (lines {shown})")
        if self.unplaced:
            out.append(f"  {len(self.unplaced)} move(s) with unknown position, not placed "
                       f"(lines {', '.join(str(n) for n in self.unplaced[:5])}"
                       f"{', …' if len(self.unplaced) > 5 else ''})")
        out.append(f"  {self.stationary} stationary move(s)")
        if self.unplaced_dwell:
            out.append(f"  {self.unplaced_dwell:.3f} s of dwell while the position was unknown")
        for label, sec in self.estimates.items():
            out.append(f"  slicer estimate ({label}): {sec:.0f} s")
        out.extend(f"  warning line {w.line}: {w.message}: {w.text.strip()!r}"
                   for w in self.warnings)
        return "\n".join(out)


def _frozen(a: np.ndarray) -> np.ndarray:
    a = np.ascontiguousarray(a)
    a.flags.writeable = False
    return a


@dataclass(frozen=True)
class Toolpath:
    """A commanded polyline with per-segment and per-point attributes.

    ============  ========  =====================================================================
    field         shape     meaning
    ============  ========  =====================================================================
    points        (N, 3)    vertices, m, in ``frame`` ("bed": the G-code's frame; "robot": the
                            arm's base frame after :func:`cyltrack.printing.place`)
    extruding     (N-1,)    segment i (points i → i+1) works: deposits material, or cuts with
                            the spindle or beam on (module docstring)
    feedrate      (N-1,)    commanded speed of segment i, m/s
    layer         (N,)      layer index in effect when point i was reached (−1 before any marker)
    line          (N,)      1-based source line of the move that ends at point i (for point 0,
                            the line that last put the tip there before the first segment)
    report        —         :class:`GcodeReport` of the file
    joins         tuple     indices of segments that no G-code line commanded: straight travel
                            moves :meth:`select` inserted between non-adjacent selected parts,
                            or that a lenient read made after a G28 (module docstring)
    dwell         (N,)      seconds the tip waits at point i after reaching it (G4, E-only moves)
    limit_set     (N-1,)    index into ``report.machine_limits`` of the limits in effect for
                            segment i (−1: the file stated none)
    rotation      —         rad: the rotation about z :func:`~cyltrack.printing.place` applied
                            (0 in the bed frame); the planner turns directions back by it to
                            apply the machine's per-axis limits
    ============  ========  =====================================================================

    Segment i belongs to layer ``layer[i + 1]`` and line ``line[i + 1]`` (the move that makes it).
    """

    points: FloatArray
    extruding: BoolArray
    feedrate: FloatArray
    layer: IntArray
    line: IntArray
    report: GcodeReport
    frame: str = "bed"
    joins: tuple[int, ...] = ()
    dwell: FloatArray | None = None
    limit_set: IntArray | None = None
    rotation: float = 0.0

    def __post_init__(self) -> None:
        p = np.asarray(self.points, dtype=np.float64)
        if p.ndim != 2 or p.shape[1] != 3 or p.shape[0] < 1:
            raise ValueError(f"points: expected shape (N, 3) with N >= 1, got {p.shape}")
        n = p.shape[0]
        if not np.all(np.isfinite(p)):
            row = int(np.argwhere(~np.isfinite(p))[0, 0])
            raise ValueError(f"points: must be finite; point {row} is {p[row].tolist()}")
        ext = np.asarray(self.extruding, dtype=bool)
        feed = np.asarray(self.feedrate, dtype=np.float64)
        lay = np.asarray(self.layer, dtype=np.int64)
        lin = np.asarray(self.line, dtype=np.int64)
        dw = (np.zeros(n) if self.dwell is None else np.asarray(self.dwell, dtype=np.float64))
        ls = (np.full(n - 1, -1, dtype=np.int64) if self.limit_set is None
              else np.asarray(self.limit_set, dtype=np.int64))
        for name, arr, m in (("extruding", ext, n - 1), ("feedrate", feed, n - 1),
                             ("layer", lay, n), ("line", lin, n), ("dwell", dw, n),
                             ("limit_set", ls, n - 1)):
            if arr.shape != (m,):
                raise ValueError(f"{name}: expected shape ({m},) for {n} points, got {arr.shape}")
        if feed.size and not np.all(feed > 0.0):
            raise ValueError("feedrate: every segment's feedrate must be > 0 m/s")
        if not (np.all(np.isfinite(dw)) and np.all(dw >= 0.0)):
            raise ValueError("dwell: every point's dwell must be finite and >= 0 s")
        if ls.size and (ls.min() < -1 or ls.max() >= len(self.report.machine_limits)):
            raise ValueError(f"limit_set: indices must be -1 or below "
                             f"{len(self.report.machine_limits)}")
        if self.frame not in ("bed", "robot"):
            raise ValueError(f"frame: must be 'bed' or 'robot', got {self.frame!r}")
        object.__setattr__(self, "rotation", v.finite("rotation", self.rotation))
        for name, arr in (("points", p), ("extruding", ext), ("feedrate", feed), ("layer", lay),
                          ("line", lin), ("dwell", dw), ("limit_set", ls)):
            object.__setattr__(self, name, _frozen(arr))

    @property
    def n_segments(self) -> int:
        return int(self.points.shape[0] - 1)

    @property
    def segment_layer(self) -> IntArray:
        """Layer of each segment, ``layer[1:]``."""
        return self.layer[1:]

    @property
    def segment_line(self) -> IntArray:
        """Source line of each segment, ``line[1:]``."""
        return self.line[1:]

    @property
    def lengths(self) -> FloatArray:
        """Segment lengths, m."""
        return np.asarray(np.linalg.norm(np.diff(self.points, axis=0), axis=1))

    @property
    def layers(self) -> tuple[int, ...]:
        """The distinct layer indices of the segments, ascending."""
        return tuple(int(x) for x in np.unique(self.segment_layer))

    def with_points(self, points: ArrayLike, *, frame: str, rotation: float) -> Toolpath:
        """The same path with other ``points`` (a placement of these), ``frame`` and
        ``rotation``; every attribute is kept."""
        return replace(self, points=np.asarray(points, dtype=np.float64), frame=frame,
                       rotation=rotation)

    def select(self, layers: Iterable[int] | None = None,
               moves: int | slice | None = None) -> Toolpath:
        """A sub-path: the segments of ``layers`` (any iterable, e.g. ``range(3, 6)``), then of
        those the first ``moves`` segments (an int) or a ``slice`` of them.

        Runs of kept segments that do not meet are joined by one straight travel segment at the
        feedrate of the next run's first segment; their indices are in ``joins`` (nothing is
        dropped silently, and nothing is joined without being listed).
        """
        keep = np.ones(self.n_segments, dtype=bool)
        if layers is not None:
            wanted = np.array(sorted({int(x) for x in layers}), dtype=np.int64)
            if wanted.size == 0:
                raise ValueError("layers: must name at least one layer")
            keep &= np.isin(self.segment_layer, wanted)
            if not keep.any():
                raise ValueError(f"layers: none of {_short(wanted.tolist())} has a segment; "
                                 f"the path's layers are {_short(list(self.layers))}")
        idx = np.flatnonzero(keep)
        if moves is not None:
            if isinstance(moves, slice):
                idx = idx[moves]
            else:
                n = int(moves)
                if n < 1:
                    raise ValueError(f"moves: must be >= 1, got {moves}")
                idx = idx[:n]
            if idx.size == 0:
                raise ValueError(f"moves: {moves!r} selects no segment of {keep.sum()}")
        return self._from_segments(idx)

    def _from_segments(self, idx: IntArray) -> Toolpath:
        assert self.dwell is not None and self.limit_set is not None
        pts: list[FloatArray] = []
        ext: list[BoolArray] = []
        feed: list[FloatArray] = []
        lay: list[IntArray] = []
        lin: list[IntArray] = []
        dw: list[FloatArray] = []
        ls: list[IntArray] = []
        joins: list[int] = []
        breaks = np.flatnonzero(np.diff(idx) != 1) + 1
        n_seg = 0
        for run in np.split(idx, breaks):
            a, b = int(run[0]), int(run[-1]) + 1  # points a..b
            if pts:
                if np.array_equal(pts[-1][-1], self.points[a]):
                    start = a + 1  # the runs meet: do not repeat the shared point
                else:
                    start = a  # a join segment from the previous end to points[a]
                    ext.append(np.array([False]))
                    feed.append(self.feedrate[a:a + 1])
                    ls.append(self.limit_set[a:a + 1])
                    joins.append(n_seg)
                    n_seg += 1
            else:
                start = a
            pts.append(self.points[start:b + 1])
            lay.append(self.layer[start:b + 1])
            lin.append(self.line[start:b + 1])
            dw.append(self.dwell[start:b + 1])
            ext.append(self.extruding[a:b])
            feed.append(self.feedrate[a:b])
            ls.append(self.limit_set[a:b])
            n_seg += b - a
        return Toolpath(np.concatenate(pts), np.concatenate(ext), np.concatenate(feed),
                        np.concatenate(lay), np.concatenate(lin), self.report, self.frame,
                        tuple(joins), np.concatenate(dw), np.concatenate(ls), self.rotation)


def _short(values: list[int]) -> str:
    """A list of layer numbers for a message: runs written as ranges."""
    if not values:
        return "[]"
    parts: list[str] = []
    lo = prev = values[0]
    for x in [*values[1:], None]:
        if x is not None and x == prev + 1:
            prev = x
            continue
        parts.append(str(lo) if lo == prev else f"{lo}-{prev}")
        if x is not None:
            lo = prev = x
    return "[" + ", ".join(parts) + "]"


# ---------------------------------------------------------------------------------------------
# lexing


@dataclass
class _Block:
    """One lexed line: its codes in written order and its words with the code they follow."""

    codes: list[str]
    words: list[tuple[str, str, int]]  # (letter, number text, index of the code before, or -1)
    number: int | None = None  # N
    checksum: int | None = None
    comment: str = ""
    paren_error: str | None = None


def _code_name(letter: str, whole: str, frac: str | None) -> str:
    return f"{letter}{int(whole)}" + (f".{frac.rstrip('0')}" if frac and frac.rstrip("0") else "")


def _split_comment(text: str) -> tuple[str, str, str | None]:
    """(code with parenthesised comments blanked, ``;`` comment, parenthesis error or None)."""
    if "(" not in text and ")" not in text:
        code, _, comment = text.partition(";")
        return code, comment.strip(), None
    out: list[str] = []
    depth_err: str | None = None
    i, n = 0, len(text)
    while i < n:
        c = text[i]
        if c == ";":
            return "".join(out), text[i + 1:].strip(), depth_err
        if c == "(":
            j = i + 1
            while j < n and text[j] not in "()":
                j += 1
            if j >= n:
                depth_err = depth_err or "unclosed parenthesis"
                return "".join(out), "", depth_err
            if text[j] == "(":
                depth_err = depth_err or "nested parenthesis"
            out.append(" ")
            i = j + 1 if text[j] == ")" else j + 1
            continue
        if c == ")":
            depth_err = depth_err or "unbalanced parenthesis"
            out.append(" ")
            i += 1
            continue
        out.append(c)
        i += 1
    return "".join(out), "", depth_err


def _lex_line(raw: str) -> _Block | str:
    """The block of one line, or an error message."""
    text = raw.rstrip("\r\n")
    code, comment, paren_err = _split_comment(text)
    checksum: int | None = None
    star = code.rfind("*")
    m = _CHECKSUM.match(code, star) if star >= 0 else None
    if star >= 0 and m is None and _LINE_START.match(code):
        return "malformed checksum (expected '*' and a number 0-255 at the end)"
    if m is not None:
        checksum = int(m.group(1))
        if checksum > 255:
            return f"checksum *{checksum} is above 255"
        body = code[:star].lstrip(" ")
        xor = 0
        for byte in body.encode("utf-8", errors="replace"):
            xor ^= byte
        if xor != checksum:
            return (f"checksum *{checksum} does not match the XOR of the bytes before '*' "
                    f"({xor})")
        code = code[:star]
    s = code.lstrip()
    number: int | None = None
    if _LINE_START.match(s):
        m = _LINE_NUMBER.match(s)
        assert m is not None
        if not m.group(1) or m.group(2):
            return "line number N must be an unsigned integer"
        if len(m.group(1)) > 10 or int(m.group(1)) > MAX_LINE_NUMBER:
            return f"line number N{m.group(1)} exceeds the limit {MAX_LINE_NUMBER}"
        number = int(m.group(1))
        s = s[m.end():].lstrip()
    if checksum is not None and number is None:
        return "a checksum needs a line number N at the start of the line (RepRap)"
    if s.startswith("/"):
        s = s[1:].lstrip()  # block delete, read as if the switch were off
    block = _Block([], [], number, checksum, comment, paren_err)
    if not s.strip():
        return block
    head = s.strip()
    if head == "%":
        block.codes.append("%")
        return block
    if head.startswith("@"):
        block.codes.append(head.split()[0])
        return block
    ext = _EXTENDED.match(s)
    if ext is not None:
        block.codes.append(ext.group(1).upper())
        return block
    fast = _lex_words(s, block)
    if fast:
        return block
    i, n = 0, len(s)
    owner = -1  # index of the code the next words follow
    owner_free = False  # words after an unsupported code may be free text
    while True:
        while i < n and s[i].isspace():
            i += 1
        if i >= n:
            break
        c = s[i]
        if not ("A" <= c <= "Z" or "a" <= c <= "z"):
            if owner_free:
                break  # the argument text of an unsupported command
            return f"malformed word: unexpected character {c!r} at column {i + 1}"
        letter = c.upper()
        j = i + 1
        while j < n and s[j] in " \t":
            j += 1
        tool = letter == "T" and not block.codes and not block.words
        if letter in "GM" or tool:
            m = _CODE_NUM.match(s, j)
            if m is None:
                if tool:  # a tool command of another form (Prusa's MMU "T?", "Tc")
                    block.codes.append(s[i:].split()[0])
                    break
                if owner_free:
                    break
                return (f"malformed code: {letter} needs an unsigned number of at most 5 digits "
                        f"(e.g. {letter}1)")
            name = _code_name(letter, m.group(1), m.group(2))
            block.codes.append(name)
            owner = len(block.codes) - 1
            owner_free = name not in _INTERPRETED
            i = m.end()
            if name in _TEXT_ARG:
                break
            continue
        m = _NUM.match(s, j)
        if m is None:
            if owner_free:
                break
            if owner >= 0 and block.codes[owner] == "G28":
                block.words.append((letter, "", owner))  # G28 X: home X (no value)
                i = j
                continue
            return f"malformed word: {letter} without a number"
        k = m.end()
        if not owner_free and _EXPONENT.match(s, k):
            token = s[i:].split()[0] if s[i:].split() else s[i:]
            return (f"{token}: exponent notation; RS-274 numbers have none, and firmware "
                    f"would read {letter}{m.group()} then an E word (write the number in full)")
        if not owner_free and k < n and (s[k] == "." or s[k].isdigit()):
            return f"malformed number after {letter}"
        block.words.append((letter, m.group(), owner))
        i = k
    return block


def _lex_words(s: str, block: _Block) -> bool:
    """The common case, a line of well-formed letter-number words without exponents or message
    text: fill ``block`` and return True; otherwise leave it and return False (the full lexer
    then reads the line and words its error)."""
    if _WORDS_ONLY.fullmatch(s) is None or _GLUED_EXPONENT.search(s):
        return False
    owner = -1
    for letter, num in _WORD.findall(s):
        up = letter.upper()
        if up in "GM" or (up == "T" and not block.codes and not block.words):
            m = _CODE_NUM.fullmatch(num)
            if m is None:
                block.codes.clear()
                block.words.clear()
                return False
            name = _code_name(up, m.group(1), m.group(2))
            if name in _TEXT_ARG:
                block.codes.clear()
                block.words.clear()
                return False
            block.codes.append(name)
            owner = len(block.codes) - 1
        else:
            block.words.append((up, num, owner))
    return True


# ---------------------------------------------------------------------------------------------
# arcs


def arc_chords(radius: float, sweep: float, chord_tolerance: float) -> int:
    """n = max(1, ⌈|sweep| / φ_max⌉), φ_max = 2 arccos(1 − s/r): the chords an arc of
    ``radius`` r sweeping ``sweep`` rad needs so no chord's sagitta exceeds s."""
    phi_max = 2.0 * math.acos(max(1.0 - chord_tolerance / radius, -1.0))
    if phi_max <= 0.0:
        return MAX_ARC_CHORDS + 1
    n = abs(sweep) / phi_max - 1e-12
    if not math.isfinite(n) or n > MAX_ARC_CHORDS:
        return MAX_ARC_CHORDS + 1
    return max(1, math.ceil(n))


def arc_points(start: ArrayLike, end: ArrayLike, centre: ArrayLike, *,
               clockwise: bool, turns: int = 0, chord_tolerance: float = 1e-3,
               full_circle: bool = False) -> FloatArray:
    """Chord vertices of an XY arc (helix in z) after ``start``, ending exactly at ``end``.

    Vertices k = 1 … n−1 are at angle φ0 + kΔφ/n on the circle of radius r = |start − centre|
    (z linear in k); Δφ is negative for ``clockwise``; ``full_circle`` makes |Δφ| = 2π (plus
    ``turns`` extra turns); n = :func:`arc_chords` (at most 10⁶, else ``ValueError``), so no
    chord's sagitta exceeds ``chord_tolerance`` (same unit as the points). Returns shape (n, 3).
    """
    p0 = np.asarray(start, dtype=np.float64)
    p1 = np.asarray(end, dtype=np.float64)
    c = np.asarray(centre, dtype=np.float64)
    r = math.hypot(p0[0] - c[0], p0[1] - c[1])
    if r == 0.0:
        raise ValueError("centre: the arc's centre coincides with its start (radius 0)")
    a0 = math.atan2(p0[1] - c[1], p0[0] - c[0])
    a1 = math.atan2(p1[1] - c[1], p1[0] - c[0])
    tau = 2.0 * math.pi
    sweep = (a0 - a1) % tau if clockwise else (a1 - a0) % tau
    if full_circle:
        sweep = tau
    sweep += tau * turns
    if clockwise:
        sweep = -sweep
    n = arc_chords(r, sweep, chord_tolerance)
    if n > MAX_ARC_CHORDS:
        raise ValueError(f"the arc needs more than {MAX_ARC_CHORDS} chords at chord tolerance "
                         f"{chord_tolerance:g} (the limit per arc)")
    k = np.arange(1, n + 1, dtype=np.float64)
    ang = a0 + sweep * k / n
    out = np.column_stack((c[0] + r * np.cos(ang), c[1] + r * np.sin(ang),
                           p0[2] + (p1[2] - p0[2]) * k / n))
    out[-1] = p1
    return out


def arc_centre_from_radius(start: ArrayLike, end: ArrayLike, radius: float, *,
                           clockwise: bool, tolerance: float = 0.0) -> FloatArray:
    """Centre (x, y) of the R-form arc from ``start`` to ``end`` (XY), RS-274 convention.

    With chord d = end − start, |d| = ℓ, left normal n = (−d_y, d_x)/ℓ and h = √(R² − ℓ²/4), the
    centre is ½(start + end) + σ h n with σ = sign(R) for counter-clockwise, −sign(R) for
    clockwise: R > 0 gives the arc of at most half a turn, R < 0 the larger one. ℓ > 2|R| by at
    most ``tolerance`` is treated as a half circle; more is an error.
    """
    p0 = np.asarray(start, dtype=np.float64)[:2]
    p1 = np.asarray(end, dtype=np.float64)[:2]
    d = p1 - p0
    ell = math.hypot(d[0], d[1])
    if ell == 0.0:
        raise ValueError("R: an R-form arc needs an end point different from its start")
    if radius == 0.0:
        raise ValueError("R: must be nonzero")
    excess = ell - 2.0 * abs(radius)
    if excess > tolerance:
        raise ValueError(f"R: |R| = {abs(radius):.6g} is too small for a chord of "
                         f"{ell:.6g} (needs |R| >= {ell / 2:.6g})")
    h = math.sqrt(max(radius * radius - 0.25 * ell * ell, 0.0))
    n = np.array([-d[1], d[0]]) / ell
    sigma = math.copysign(1.0, radius) * (-1.0 if clockwise else 1.0)
    return np.asarray(0.5 * (p0 + p1) + sigma * h * n)


# ---------------------------------------------------------------------------------------------
# the interpreter


def _unknown(p: FloatArray) -> bool:
    x, y, z = p.tolist()
    return math.isnan(x) or math.isnan(y) or math.isnan(z)


def _same(p: FloatArray, q: FloatArray) -> bool:
    return bool(p.tolist() == q.tolist())


def _trapezoid_time(distance: float, speed: float, accel: float) -> float:
    """Time to cover ``distance`` from rest to rest at peak ``speed`` and ``accel`` (inf or
    NaN accel: at ``speed`` throughout)."""
    if distance <= 0.0:
        return 0.0
    if not (math.isfinite(accel) and accel > 0.0):
        return distance / speed
    if distance >= speed * speed / accel:
        return distance / speed + speed / accel
    return 2.0 * math.sqrt(distance / accel)


class _LineError(Exception):
    """Internal: a line error (raised as GcodeError, or a warning in lenient mode)."""


@dataclass
class _State:
    pos: FloatArray  # machine (bed-frame) position, mm; NaN = unknown
    off: FloatArray  # machine = logical + off, mm
    e: float = 0.0  # logical E
    absolute: bool = True
    e_absolute: bool = True
    ij_absolute: bool = False
    inches: bool = False
    plane: int = 17
    feed: float | None = None  # mm/min
    motion: str | None = None  # modal G0..G3
    spindle: bool = False  # M3/M4 in effect
    s: float = 0.0  # spindle speed / beam power, modal
    layer: int = -1
    layer_work: bool = False  # the current layer has a working segment
    started: bool = False
    lost_at: int | None = None  # line of the G28 that lost the position after the path began
    here_line: int = 0  # the line that last put the tip where it is
    here_layer: int = -1  # the layer in effect then
    z_stated: bool = False  # the file has set Z (a 2-D program never does)
    limits: MachineLimits = field(default_factory=MachineLimits)
    limit_id: int = -1
    last_n: int | None = None  # the last checksummed line number
    probe_line: int | None = None  # a probe lost axes after the path began, at this line

    def copy(self) -> _State:
        new = copy.copy(self)
        new.pos, new.off = self.pos.copy(), self.off.copy()
        return new


class _Interpreter:
    def __init__(self, *, source: str, lenient: bool, home: Sequence[float] | None,
                 chord_tolerance: float, arc_tolerance: float,
                 default_feedrate: float | None, rapid_feedrate: float | None,
                 initial_z: float | None, dwell_p: str) -> None:
        self.source = source
        self.lenient = lenient
        self.home = None if home is None else v.vector("home", home, 3)
        self.chord_tol = v.positive("chord_tolerance", chord_tolerance)
        self.arc_tol = v.nonnegative("arc_tolerance", arc_tolerance)
        self.default_feed = (None if default_feedrate is None
                             else v.positive("default_feedrate", default_feedrate))
        self.rapid = (None if rapid_feedrate is None
                      else v.positive("rapid_feedrate", rapid_feedrate))
        self.initial_z = None if initial_z is None else v.finite("initial_z", initial_z)
        if dwell_p not in ("auto", "ms", "s"):
            raise ValueError(f"dwell_p: must be 'auto', 'ms' or 's', got {dwell_p!r}")
        self.dwell_p = dwell_p
        self.st = _State(np.full(3, np.nan), np.zeros(3))
        if self.initial_z is not None:
            self.st.pos[2] = self.initial_z
        self.points: list[FloatArray] = []  # blocks of points, mm
        self.n_points = 0
        self.ext: list[bool] = []
        self.feed: list[float] = []  # mm/min per segment
        self.limit_ids: list[int] = []
        self.layers: list[int] = []
        self.lines: list[int] = []
        self.dwell: list[float] = []  # s per point
        self.dwell_p_events: list[tuple[int, float]] = []  # (point or -1, G4 P value)
        self.joins: list[int] = []
        self.unsupported: list[tuple[str, int]] = []
        self.warnings: list[GcodeWarning] = []
        self.unplaced: list[int] = []
        self.unplaced_dwell = 0.0
        self.stationary = 0
        self.layer_z: dict[int, float] = {}
        self.markers = False
        self.printer_signs = False  # E words or temperatures: G4 P in ms (auto)
        self.limit_table: dict[MachineLimits, int] = {}
        self.estimates: dict[str, float] = {}
        self.last: FloatArray | None = None

    # -- bookkeeping
    def _unsupported(self, code: str, line: int) -> None:
        self.unsupported.append((code, line))

    def _add_dwell(self, seconds: float) -> None:
        if self.st.started and not _unknown(self.st.pos):
            self.dwell[-1] += seconds
        else:
            self.unplaced_dwell += seconds

    def _emit(self, pts: FloatArray, working: bool, line: int, feed: float | None, *,
              rapid: bool, start: FloatArray | None = None) -> None:
        """Append vertices (k, 3) mm reached by one move (the segments leading to them); before
        the path has started, ``start`` (the known position the move leaves) becomes point 0,
        or without one the move's end does."""
        st = self.st
        if not st.started:
            st.started = True
            if start is None:
                self._point_block(pts[-1:].copy(), line)
                self.last = pts[-1].copy()
                return
            self._point_block(start[None, :].copy(), st.here_line, st.here_layer)
        if feed is None:
            if self.default_feed is not None:
                feed = self.default_feed
            elif rapid:
                raise _LineError("G0 with no feedrate in effect: state the rapid rate "
                                 "(rapid_feedrate=, cyltrack print --rapid) or an F")
            else:
                raise _LineError("no feedrate F set before this move (pass default_feedrate=)")
        k = pts.shape[0]
        self._point_block(pts.copy(), line)
        self.ext.extend([working] * k)
        self.feed.extend([feed] * k)
        self.limit_ids.extend([st.limit_id] * k)
        if working:
            st.layer_work = True
        self.last = pts[-1].copy()

    def _point_block(self, pts: FloatArray, line: int, layer: int | None = None) -> None:
        k = pts.shape[0]
        self.points.append(pts)
        self.n_points += k
        self.layers.extend([self.st.layer if layer is None else layer] * k)
        self.lines.extend([line] * k)
        self.dwell.extend([0.0] * k)

    # -- comments: layer markers and estimates
    def comment(self, text: str, line: int) -> None:
        st = self.st
        m = _MARK_EXPLICIT.fullmatch(text)
        if m:
            digits = m.group(1).lstrip("+-")
            if len(digits) > 7 or int(m.group(1)) > MAX_LAYER or int(m.group(1)) < -MAX_LAYER:
                raise _LineError(f"layer number {m.group(1)} exceeds the limit |n| <= "
                                 f"{MAX_LAYER}")
            self.markers = True
            st.layer = int(m.group(1))
            st.layer_work = False
            return
        for pat in _MARK_ORDINAL:
            m = pat.fullmatch(text)
            if m:
                if st.layer < 0 or not self.markers:
                    st.layer = max(st.layer + 1, 0)
                elif st.layer_work:
                    st.layer += 1
                if st.layer > MAX_LAYER:
                    raise _LineError(f"layer {st.layer} exceeds the limit {MAX_LAYER}")
                self.markers = True
                st.layer_work = False
                if m.groups() and m.group(1) is not None:
                    self._layer_height(m.group(1))
                return
        m = _MARK_Z.fullmatch(text)
        if m:
            self._layer_height(m.group(1))
            return
        m = _EST_PRUSA.fullmatch(text)
        if m:
            sec = _parse_duration(m.group(2))
            if sec is not None:
                self.estimates[f"estimated printing time ({m.group(1)})"] = sec
            return
        m = _EST_BAMBU.fullmatch(text)
        if m:
            sec = _parse_duration(m.group(1))
            if sec is not None:
                self.estimates["total estimated time"] = sec
            return
        m = _EST_CURA.fullmatch(text)
        if m and float(m.group(1)) <= MAX_NUMBER:
            self.estimates["TIME"] = float(m.group(1))

    def _layer_height(self, number: str) -> None:
        h = float(number)
        if abs(h) <= MAX_NUMBER and self.st.layer >= 0:
            self.layer_z[self.st.layer] = h * MM

    # -- per line
    def block(self, blk: _Block, line: int) -> None:
        st = self.st
        codes = blk.codes
        if blk.checksum is not None:
            assert blk.number is not None
            if st.last_n is not None and blk.number != st.last_n + 1:
                raise _LineError(f"line number N{blk.number} does not follow N{st.last_n} "
                                 "(checksummed RepRap lines count up by one; M110 resets)")
            st.last_n = blk.number
        interp = [c for c in codes if c in _INTERPRETED]
        for c in codes:
            if c not in _INTERPRETED:
                if c[0] == "G" and c.split(".")[0] in _MOTION:
                    raise _LineError(f"{c}: a subcode of {c.split('.')[0]} is not a motion this "
                                     "reader knows (firmware may run it as a move)")
                self._unsupported(c, line)
        users = [c for c in interp if c in _WORD_USERS]
        if len(users) > 1:
            raise _LineError(f"{users[0]} and {users[1]} on one line both use its words")
        if blk.paren_error and (interp or any(o < 0 for _, _, o in blk.words)):
            raise _LineError(blk.paren_error)
        # the line's words: those before any code, after interpreted codes, and after
        # unsupported G codes when an interpreted command takes them
        words: dict[str, float] = {}
        for letter, num, owner in blk.words:
            oc = codes[owner] if owner >= 0 else None
            if oc is not None and oc not in _INTERPRETED and not (oc[0] == "G" and users):
                continue
            if letter in words:
                raise _LineError(f"word {letter} given twice")
            val = float(num) if num else 0.0
            if abs(val) > MAX_NUMBER:
                raise _LineError(f"|{letter}| = {num} exceeds the limit {MAX_NUMBER:g}")
            words[letter] = val
        if "E" in words and (users and users[0] in _MOTION or not users):
            self.printer_signs = True
        user = users[0] if users else None
        foreign_g = any(c[0] == "G" and c not in _INTERPRETED for c in codes)
        if user is None and _AXIS_WORDS & words.keys() and not foreign_g:
            if st.motion is None:
                raise _LineError("axis words with no motion mode in effect (no G0-G3 yet)")
            user = st.motion
        if user is not None:
            allowed = _ALLOWED.get(user, frozenset())
            if allowed is not None:
                bad = sorted(set(words) - allowed)
                if bad:
                    if set(bad) & set("ABCUVW"):
                        raise _LineError(f"axis {bad[0]} is not supported (X, Y, Z and E are)")
                    raise _LineError(f"word {bad[0]} is not used by {user}")
        else:
            bad = sorted(set(words) - _LINE_WORDS) if not foreign_g else []
            if bad:
                raise _LineError(f"word {bad[0]} without a command that uses it")
        # RS-274 order: feed mode, units, F and S, spindle, dwell, plane, distance modes,
        # homing/offsets/limits, motion, program end
        has = set(interp)
        if "G93" in has or "G95" in has:
            raise _LineError("inverse-time (G93) and per-revolution (G95) feed are not "
                             "supported; use G94 (per minute)")
        if "G20" in has and "G21" in has:
            raise _LineError("G20 and G21 on one line")
        if "G20" in has:
            st.inches = True
        elif "G21" in has:
            st.inches = False
        scale = INCH_MM if st.inches else 1.0
        takes_fs = user is None or user in _MOTION or user in _PROBE
        if "F" in words and takes_fs:
            if words["F"] <= 0.0:
                raise _LineError(f"feedrate F must be > 0, got {words['F']:g}")
            st.feed = words["F"] * scale
        if "S" in words and takes_fs:
            if words["S"] < 0.0:
                raise _LineError(f"spindle speed S must be >= 0, got {words['S']:g}")
            st.s = words["S"]
        for c in interp:
            if c in ("M3", "M4"):
                st.spindle = True
            elif c == "M5":
                st.spindle = False
        if user == "G4":
            self._dwell(words)
        for c in interp:
            if c in ("G17", "G18", "G19"):
                st.plane = int(c[1:])
                if c != "G17":
                    self._unsupported(c, line)
            elif c in ("G41", "G42", "G41.1", "G42.1"):
                raise _LineError(f"cutter radius compensation ({c}) would change the path; "
                                 "it is not supported")
        for c in interp:
            if c == "G90":
                st.absolute = st.e_absolute = True
            elif c == "G91":
                st.absolute = st.e_absolute = False
            elif c == "M82":
                st.e_absolute = True
            elif c == "M83":
                st.e_absolute = False
            elif c == "G90.1":
                st.ij_absolute = True
            elif c == "G91.1":
                st.ij_absolute = False
        if user == "G92":
            self._set_position(words, scale, line)
        elif user == "G28":
            self._home(words, line)
        elif user in _PROBE:
            self._probe(words, line)
        elif user in _LIMITS:
            self._limits(user, words, scale)
        elif user == "M110":
            if blk.number is not None or "N" in words:
                n = int(words["N"]) if "N" in words else blk.number
                st.last_n = n
        elif user in _MOTION:
            st.motion = user
            self._move(user, words, scale, line, machine="G53" in has)
        if "M2" in has or "M30" in has:
            st.spindle = False

    def _dwell(self, p: dict[str, float]) -> None:
        if "S" in p and "P" in p:
            raise _LineError("G4 with both P and S")
        if "S" in p:
            if p["S"] < 0.0:
                raise _LineError(f"G4 S must be >= 0 s, got {p['S']:g}")
            self._add_dwell(p["S"])
        elif "P" in p:
            if p["P"] < 0.0:
                raise _LineError(f"G4 P must be >= 0, got {p['P']:g}")
            at = len(self.dwell) - 1 if self.st.started and not _unknown(self.st.pos) else -1
            self.dwell_p_events.append((at, p["P"]))

    def _set_position(self, p: dict[str, float], scale: float, line: int) -> None:
        st = self.st
        if not any(a in p for a in "XYZE"):
            raise _LineError("G92 without axis words is firmware-dependent; name the axes")
        was_unknown = _unknown(st.pos)
        for k, ax in enumerate(_AXES):
            if ax in p:
                val = p[ax] * scale
                if math.isnan(st.pos[k]):
                    st.pos[k], st.off[k] = val, 0.0  # defines the frame on that axis
                else:
                    st.off[k] = st.pos[k] - val
        if "Z" in p:
            st.z_stated = True
        if "E" in p:
            st.e = p["E"] * scale
        if was_unknown and not _unknown(st.pos):
            st.here_line, st.here_layer = line, st.layer

    def _lose(self, axes: list[int]) -> None:
        st = self.st
        for k in axes:
            st.pos[k] = np.nan
        if self.initial_z is not None and not st.z_stated and 2 in axes:
            st.pos[2] = self.initial_z

    def _home(self, p: dict[str, float], line: int) -> None:
        st = self.st
        axes = [k for k, ax in enumerate(_AXES) if ax in p] or [0, 1, 2]
        if self.home is None:
            self._unsupported("G28", line)
            if st.started and st.lost_at is None:
                st.lost_at = line
            self._lose(axes)
            for k in axes:
                st.off[k] = 0.0
            return
        target = st.pos.copy()
        for k in axes:
            target[k] = self.home[k]
            st.off[k] = 0.0
        start = None if _unknown(st.pos) else st.pos.copy()
        self._place(target, working=False, line=line, start=start, rapid=True,
                    feed=self.rapid if self.rapid is not None else st.feed)
        st.pos = target
        if not _unknown(target):
            st.here_line, st.here_layer = line, st.layer

    def _probe(self, p: dict[str, float], line: int) -> None:
        axes = [k for k, ax in enumerate(_AXES) if ax in p]
        if not axes:
            raise _LineError("a probe move needs the axis words it probes along")
        if self.st.started:
            self.st.probe_line = line
        self._lose(axes)

    def _limits(self, code: str, p: dict[str, float], scale: float) -> None:
        st = self.st
        lim = st.limits

        def val(letter: str, *, zero_ok: bool = False) -> float:
            x = p[letter] * scale * MM
            if x < 0.0 or (x == 0.0 and not zero_ok):
                raise _LineError(f"{code} {letter} must be {'>=' if zero_ok else '>'} 0, got "
                                 f"{p[letter]:g}")
            return x

        def axes4(old: tuple[float, float, float, float], *, zero_ok: bool = False,
                  ) -> tuple[float, float, float, float]:
            new = list(old)
            for j, ax in enumerate("XYZE"):
                if ax in p:
                    new[j] = val(ax, zero_ok=zero_ok)
            return (new[0], new[1], new[2], new[3])

        if code == "M201":
            lim = replace(lim, axis_accel=axes4(lim.axis_accel))
        elif code == "M203":
            lim = replace(lim, axis_speed=axes4(lim.axis_speed))
        elif code == "M204":
            if "S" in p:
                lim = replace(lim, print_accel=val("S"), travel_accel=val("S"))
            if "P" in p:
                lim = replace(lim, print_accel=val("P"))
            if "T" in p:
                lim = replace(lim, travel_accel=val("T"))
            if "R" in p:
                lim = replace(lim, retract_accel=val("R"))
        else:  # M205
            lim = replace(lim, jerk=axes4(lim.jerk, zero_ok=True))
            if "J" in p:
                lim = replace(lim, junction_deviation=val("J"))
        if lim != st.limits:
            st.limits = lim
            st.limit_id = self.limit_table.setdefault(lim, len(self.limit_table))

    def _place(self, target: FloatArray, *, working: bool, line: int, feed: float | None,
               start: FloatArray | None, rapid: bool, arc: FloatArray | None = None) -> None:
        st = self.st
        if _unknown(target):
            if working:
                raise _LineError("working move with an unknown position (home the axes, G92, "
                                 "or state initial_z for a 2-D program)")
            self.unplaced.append(line)
            return
        join = False
        if st.lost_at is not None:
            msg = (f"position unknown since G28 at line {st.lost_at}: placing this move would "
                   "join it to the earlier path by a move the file never commanded; state the "
                   "home position (home=, cyltrack print --home) or read leniently")
            if not self.lenient:
                raise _LineError(msg)
            self.warnings.append(GcodeWarning(line, "", msg + " (joined by a travel, listed "
                                              "in Toolpath.joins)"))
            st.lost_at = None
            join = True
        pts = arc if arc is not None else target[None, :]
        if not st.started:
            if arc is None and start is not None and _same(target, start):
                self.stationary += 1
                return
            self._emit(pts, working, line, feed, rapid=rapid, start=start)
            st.probe_line = None
            return
        assert self.last is not None
        if start is not None and not _same(start, self.last):
            # the tip is not where the path left it: it touched a probe's contact (the probe
            # move, commanded) or was homed (a join, listed)
            if join:
                self.joins.append(len(self.ext))
            seg_line = st.probe_line if st.probe_line is not None and not join else line
            self._emit(start[None, :], False, seg_line, feed, rapid=rapid)
            join = False
        st.probe_line = None
        if arc is None and _same(target, self.last):
            self.stationary += 1
            return
        if join:
            self.joins.append(len(self.ext))
        self._emit(pts, working, line, feed, rapid=rapid)

    def _move(self, code: str, p: dict[str, float], scale: float, line: int, *,
              machine: bool) -> None:
        st = self.st
        rapid = code == "G0"
        feed = self.rapid if rapid and self.rapid is not None else st.feed
        target = st.pos.copy()
        moved = False
        for k, ax in enumerate(_AXES):
            if ax in p:
                moved = True
                val = p[ax] * scale
                if machine:
                    target[k] = val
                elif st.absolute:
                    target[k] = val + st.off[k]
                else:
                    target[k] = st.pos[k] + val
                if k == 2:
                    st.z_stated = True
        de = 0.0
        e_new = st.e
        if "E" in p:
            val = p["E"] * scale
            de = val - st.e if st.e_absolute else val
            e_new = val if st.e_absolute else st.e + val
        working = de > 0.0 or (not rapid and st.spindle and st.s > 0.0)
        start = None if _unknown(st.pos) else st.pos.copy()
        arc = None
        if code in ("G2", "G3"):
            arc = self._arc(code, p, scale, target)
            moved = True
        if not moved:
            if de != 0.0:
                self._e_only(abs(de))
            else:
                self.stationary += 1
        else:
            self._place(target, working=working, line=line, feed=feed, start=start,
                        rapid=rapid, arc=arc)
            if not _unknown(target):
                st.here_line, st.here_layer = line, st.layer
        st.pos = target
        st.e = e_new

    def _e_only(self, de_mm: float) -> None:
        """An E-only move: the tip waits while E moves |ΔE| (module docstring)."""
        st = self.st
        if st.feed is None:
            self.stationary += 1
            return
        lim = st.limits
        speed = st.feed * MM / 60.0
        if math.isfinite(lim.axis_speed[3]):
            speed = min(speed, lim.axis_speed[3])
        acc = lim.retract_accel if math.isfinite(lim.retract_accel) else lim.axis_accel[3]
        self._add_dwell(_trapezoid_time(de_mm * MM, speed, acc))

    def _arc(self, code: str, p: dict[str, float], scale: float, target: FloatArray) -> FloatArray:
        st = self.st
        unit = "in" if st.inches else "mm"
        if st.plane != 17:
            raise _LineError(f"arc in plane G{st.plane}: only G17 (XY) arcs are supported")
        start = st.pos
        if _unknown(start) or _unknown(target):
            raise _LineError("arc from or to an unknown position")
        clockwise = code == "G2"
        has_ij = "I" in p or "J" in p
        if has_ij and "R" in p:
            raise _LineError("arc gives both I/J and R")
        if "K" in p:
            raise _LineError("K offset is not valid for an XY (G17) arc")
        turns_f = p.get("P", 0.0)
        if turns_f < 0 or turns_f != int(turns_f):
            raise _LineError(f"P (extra turns) must be a nonnegative integer, got {turns_f:g}")
        if turns_f > MAX_TURNS:
            raise _LineError(f"P = {turns_f:g} extra turns exceeds the limit {MAX_TURNS}")
        turns = int(turns_f)
        if has_ij:
            ij = np.array([p.get("I", 0.0), p.get("J", 0.0)]) * scale
            centre = ij + st.off[:2] if st.ij_absolute else start[:2] + ij
            full = math.hypot(*(target[:2] - start[:2])) <= _FULL_CIRCLE_MM
            r0 = math.hypot(*(start[:2] - centre))
            r1 = math.hypot(*(target[:2] - centre))
            if r0 == 0.0:
                raise _LineError("the arc's centre coincides with its start (radius 0)")
            if abs(r1 - r0) > self.arc_tol:
                raise _LineError(f"arc end is off its circle: radius {r1 / scale:.6g} {unit} "
                                 f"at the end vs {r0 / scale:.6g} {unit} at the start "
                                 f"(tolerance {self.arc_tol / scale:.3g} {unit})")
        elif "R" in p:
            r = p["R"] * scale
            ell = math.hypot(*(target[:2] - start[:2]))
            if ell == 0.0:
                raise _LineError("an R-form arc needs an end point different from its start")
            if r == 0.0:
                raise _LineError("R must be nonzero")
            if ell - 2.0 * abs(r) > self.arc_tol:
                raise _LineError(f"R: |R| = {abs(p['R']):.6g} {unit} is too small for a chord "
                                 f"of {ell / scale:.6g} {unit} (needs |R| >= "
                                 f"{ell / 2 / scale:.6g} {unit})")
            centre = arc_centre_from_radius(start, target, r, clockwise=clockwise,
                                            tolerance=self.arc_tol)
            full = False
        else:
            raise _LineError("arc without a centre: give I/J or R")
        try:
            return arc_points(start, target, centre, clockwise=clockwise, turns=turns,
                              chord_tolerance=self.chord_tol, full_circle=full)
        except ValueError as exc:
            raise _LineError(str(exc)) from exc

    # -- the run
    def _mark(self) -> tuple[object, ...]:
        return (self.st.copy(), len(self.points), self.n_points, len(self.ext), self.last,
                self.dwell[-1] if self.dwell else 0.0, len(self.dwell_p_events),
                len(self.joins), len(self.unplaced), self.stationary, self.unplaced_dwell,
                len(self.unsupported), self.printer_signs)

    def _rollback(self, mark: tuple[object, ...]) -> None:
        st, n_blocks, n_pts, n_seg, last, dw, n_dp, n_joins, n_unpl, stat, udw, uns, signs = mark
        assert isinstance(st, _State) and isinstance(n_blocks, int) and isinstance(n_pts, int)
        assert isinstance(n_seg, int) and isinstance(n_dp, int) and isinstance(n_joins, int)
        assert isinstance(n_unpl, int) and isinstance(stat, int) and isinstance(udw, float)
        assert isinstance(uns, int) and isinstance(dw, float) and isinstance(signs, bool)
        self.st = st
        del self.points[n_blocks:]
        self.n_points = n_pts
        for lst in (self.layers, self.lines, self.dwell):
            del lst[n_pts:]
        if self.dwell:
            self.dwell[-1] = dw
        for seg_list in (self.ext, self.feed, self.limit_ids):
            del seg_list[n_seg:]
        self.last = last if last is None else np.asarray(last)
        del self.dwell_p_events[n_dp:]
        del self.joins[n_joins:]
        del self.unplaced[n_unpl:]
        self.stationary = stat
        self.unplaced_dwell = udw
        del self.unsupported[uns:]
        self.printer_signs = signs

    def run(self, lines: Iterable[str]) -> Toolpath:
        n = 0
        for n, raw in enumerate(lines, start=1):
            blk = _lex_line(raw)
            mark = self._mark()
            try:
                if isinstance(blk, str):
                    raise _LineError(blk)
                if not blk.codes and not blk.words:
                    if blk.comment:
                        self.comment(blk.comment, n)
                    if blk.checksum is not None:
                        self.block(blk, n)
                    continue
                self.block(blk, n)
                if any(c in ("M82", "M83", "M104", "M109", "M140", "M190") for c in blk.codes):
                    self.printer_signs = True
            except _LineError as exc:
                self._rollback(mark)  # a skipped line leaves no trace
                if not self.lenient:
                    raise GcodeError(str(exc), n, raw, self.source) from None
                self.warnings.append(GcodeWarning(n, raw, str(exc)))
        if not self.points and not _unknown(self.st.pos):
            # the position was known, but no move left it: a path of one point
            self._point_block(self.st.pos[None, :].copy(), self.st.here_line,
                              self.st.here_layer)
        if not self.points:
            raise ValueError(f"{self.source}: no move with a fully known position "
                             f"(X, Y and Z all set) in {n} lines"
                             + ("" if self.st.z_stated or self.initial_z is not None else
                                "; a 2-D program that never sets Z needs initial_z= "
                                "(cyltrack print --initial-z)"))
        return self._toolpath(n)

    def _toolpath(self, n_lines: int) -> Toolpath:
        unit = self.dwell_p
        if unit == "auto":
            unit = "ms" if self.printer_signs else "s"
        dwell = np.array(self.dwell, dtype=np.float64)
        udw = self.unplaced_dwell
        for at, pval in self.dwell_p_events:
            sec = pval * (1e-3 if unit == "ms" else 1.0)
            if at >= 0:
                dwell[at] += sec
            else:
                udw += sec
        pts = np.concatenate(self.points) * MM
        ext = np.array(self.ext, dtype=bool)
        layers = np.array(self.layers, dtype=np.int64)
        layer_z = dict(self.layer_z)
        source = "markers"
        if not self.markers:
            layers, layer_z, source = _layers_from_z(pts, ext)
        table = tuple(sorted(self.limit_table, key=self.limit_table.__getitem__))
        unsupported: dict[str, list[int]] = {}
        for code, ln in self.unsupported:
            unsupported.setdefault(code, []).append(ln)
        report = GcodeReport(
            source=self.source, n_lines=n_lines,
            unsupported=MappingProxyType({k: tuple(x) for k, x in unsupported.items()}),
            warnings=tuple(self.warnings), unplaced=tuple(self.unplaced),
            stationary=self.stationary, layer_z=MappingProxyType(layer_z),
            layer_source=source, machine_limits=table, unplaced_dwell=udw,
            estimates=MappingProxyType(dict(self.estimates)), dwell_p=unit)
        return Toolpath(pts, ext, np.array(self.feed, dtype=np.float64) * (MM / 60.0),
                        layers, np.array(self.lines, dtype=np.int64), report,
                        joins=tuple(self.joins), dwell=dwell,
                        limit_set=np.array(self.limit_ids, dtype=np.int64))


def _layers_from_z(points: FloatArray, working: BoolArray,
                   ) -> tuple[IntArray, dict[int, float], str]:
    """Layers of a file without markers (module docstring): per point, heights, source."""
    n_seg = working.size
    seg = np.full(n_seg, -1, dtype=np.int64)
    heights: dict[int, float] = {}
    cur, cur_z = -1, math.nan
    z_end = points[1:, 2]
    for i in np.flatnonzero(working).tolist():
        z = float(z_end[i])
        if cur < 0 or abs(z - cur_z) > _Z_LAYER_TOL:
            cur += 1
            cur_z = z
            heights[cur] = z
        seg[i] = cur
    if cur < 0:
        return np.full(points.shape[0], -1, dtype=np.int64), {}, "none"
    # travel: the layer of the next working segment, or the last layer after it
    nxt = cur
    for j in range(n_seg - 1, -1, -1):
        if seg[j] >= 0:
            nxt = int(seg[j])
        else:
            seg[j] = nxt
    layer = np.concatenate(([seg[0]] if n_seg else [-1], seg)).astype(np.int64)
    return layer, heights, "z"


def parse_gcode(text: str, *, source: str = "<string>", lenient: bool = False,
                home: Sequence[float] | None = None, chord_tolerance: float = 1e-3,
                arc_tolerance: float = 5e-3, default_feedrate: float | None = None,
                rapid_feedrate: float | None = None, initial_z: float | None = None,
                dwell_p: Literal["auto", "ms", "s"] = "auto") -> Toolpath:
    """Interpret G-code text into a :class:`Toolpath` (bed frame, metres).

    ``home`` (mm, bed frame) is where G28 takes the tip; None (default) makes G28 leave the homed
    axes unknown (module docstring). ``chord_tolerance`` (mm) bounds the arc chords' sagitta;
    ``arc_tolerance`` (mm) bounds an arc end's distance off its circle; ``default_feedrate``
    (mm/min) is used for a move before any F (None: such a move is an error);
    ``rapid_feedrate`` (mm/min) is the rate of G0 (None: G0 moves at the modal F, as printer
    firmware does); ``initial_z`` (mm) is Z while a 2-D program has not set it; ``dwell_p``
    the unit of G4 P ("ms", "s" or "auto"). ``lenient`` turns line errors into warnings and
    skips the line.
    """
    if not isinstance(text, str):
        raise ValueError(f"text: expected a str of G-code, got {type(text).__name__}")
    interp = _Interpreter(source=source, lenient=lenient, home=home,
                          chord_tolerance=chord_tolerance, arc_tolerance=arc_tolerance,
                          default_feedrate=default_feedrate, rapid_feedrate=rapid_feedrate,
                          initial_z=initial_z, dwell_p=dwell_p)
    return interp.run(io.StringIO(text))


def read_gcode(path: str | Path, **options: object) -> Toolpath:
    """Read a G-code file: :func:`parse_gcode` of its text, ``source`` = the file name."""
    p = Path(path)
    if not p.is_file():
        raise ValueError(f"path: no G-code file at {str(p)!r}")
    text = p.read_text(encoding="utf-8", errors="replace")
    return parse_gcode(text, source=p.name, **options)  # type: ignore[arg-type]
