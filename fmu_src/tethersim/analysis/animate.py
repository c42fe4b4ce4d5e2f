"""Replay a run in 3-D from its result file: one self-contained HTML page, or a GIF.

    tethersim animate results/Hovering.csv                 # results/Hovering.html beside it
    tethersim animate results/Hovering.csv --gif results/Hovering.gif     # and a GIF

    from tethersim.analysis.animate import write_html, write_gif
    write_html("results/Hovering.csv", "results/Hovering.html")

What is read (read_replay), from the master's CSV (tethersim.master.results) and the JSON beside it:
- the vehicle: the component with all of x y z phi theta psi [m, rad; NED, Fossen's zyx Euler angles]
  (VEHICLE_PREFERRED when several have them), and its tether point tether_x/y/z when recorded;
- the cables: every component with shape_x_<i> shape_y_<i> shape_z_<i> [m, NED] for i = 1..N, top first
  (N counted from the columns), with shape_tension_<i> [N] when recorded. A component that reports a cable
  force (CABLE_MARKERS) but no shape is a cable whose shape was not recorded: it is drawn as a straight,
  dashed line from its top (its top_x/y/z columns, else the top_x/y/z parameters of the JSON, else the
  origin) to its end (its end_x/y/z columns, else the vehicle's tether point), and the page says so;
- the current [m/s, NED]: recorded current_x/y/z columns of the vehicle (or a cable) when there are, else
  the system's current_x/y/z from the JSON ("overrides" over "parameters" over "effective_parameters").

The HTML page opens offline (no network access: plain JavaScript, canvas 2-D and its own orthographic
projection, no library, no font to load) and draws the frame of the URL's `#t=<seconds>` at once, so a
headless browser can screenshot any instant. The data are embedded compactly (encode_channels): each
channel quantised (QUANTA), delta-coded along time, zigzag varints in base64, about 1.3 characters per
number on a smooth run against about 6 as rounded JSON, which matters because a 600 s run at 0.05 s with
a 20-point cable is a million numbers.

The GIF is drawn with matplotlib's 3-D axes (Agg) and written frame by frame with Pillow; by default it
has at most MAX_GIF_FRAMES frames.

Layer: studies and interop (reads results through tethersim.master.results; never the FMU side or the
cable core, so a replay does not depend on how the run was computed).
"""
from __future__ import annotations

import base64
import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..master.results import cut_note, read_csv_rows

#: the vehicle pose columns (component.<name>)
POSE = ("x", "y", "z", "phi", "theta", "psi")
TETHER = ("tether_x", "tether_y", "tether_z")
#: the component preferred when several have the pose columns
VEHICLE_PREFERRED = "vehicle"
#: columns that make a component a cable even without the shape columns (its shape was not recorded)
CABLE_MARKERS = ("top_force_x", "end_tension")
#: the number of shape points the cable FMUs report (the contract; read_replay counts the columns anyway)
DEFAULT_SHAPE_POINTS = 20
#: [m] BlueROV2 frame length, width, height (body x forward, y starboard, z down)
VEHICLE_SIZE = (0.457, 0.575, 0.254)
#: [m] the smallest half-width of the scene: a vehicle hovering alone still fills a readable view
MIN_SCENE_HALF = 2.0
#: resolution of the embedded data: [m] vehicle pose (the close-up motion), [m] cable points, [rad], [N], [s]
QUANTA = {"pose": 1e-3, "shape": 1e-2, "angle": 1e-3, "tension": 1e-2, "time": 1e-3, "current": 1e-3}
#: playback speeds offered by the page (multiples of real time)
SPEEDS = (0.1, 0.25, 0.5, 1.0, 2.0, 5.0, 10.0, 20.0, 50.0, 100.0)
#: the GIF: at most this many frames by default (a 600 s run at 0.05 s: every 81st row), at this frame
#: rate when no speed is given, and no frame shorter than GIF_MIN_DURATION (browsers slow down shorter ones)
MAX_GIF_FRAMES = 150
GIF_FPS = 10.0
GIF_MIN_DURATION = 0.02
GIF_SIZE = (6.4, 4.8)   # [in] at GIF_DPI: 640 x 480 px
GIF_DPI = 100
#: tension colour scale, 0 to the run's highest tension (no yellow, which is the vehicle's colour; every
#: stop reads on the page's light background)
TENSION_COLOURS = ("#3b4cc0", "#2a9fd6", "#2ca25f", "#f08c1c", "#c0262d")
VEHICLE_COLOUR = "#ffcc00"
BOW_COLOUR = "#7a2e0e"


class AnimateError(ValueError):
    """A result file that cannot be replayed (missing, not a results CSV, no vehicle pose); one line."""


@dataclass(frozen=True)
class CableTrack:
    """One cable over the kept rows. points (n, N, 3) [m, NED] top first and tension (n, N) [N] (None when
    not recorded); when the shape was not recorded (points None): top (n, 3) and end (n, 3), the straight
    line drawn instead; end_tension (n,) [N] (the end_tension column, else the last point's tension)."""

    component: str
    points: np.ndarray | None
    tension: np.ndarray | None
    top: np.ndarray | None
    end: np.ndarray | None
    end_tension: np.ndarray | None
    top_source: str | None = None     # where the straight line's top comes from (a column, a parameter, origin)

    @property
    def shape_recorded(self) -> bool:
        return self.points is not None


@dataclass(frozen=True)
class Replay:
    """What a replay shows, at the kept rows (`rows` of the file's total_rows: every `every`-th and the last).

    time (n,) [s]; pose (n, 6) x y z [m] phi theta psi [rad] of `vehicle`; tether (n, 3) or None; cables;
    current (n, 3) [m/s, NED] or None (unknown), current_source says from where; note: the cut-run note of
    master.results.cut_note (None for a completed run)."""

    source: Path
    time: np.ndarray
    rows: np.ndarray
    vehicle: str
    pose: np.ndarray
    tether: np.ndarray | None
    cables: tuple
    current: np.ndarray | None
    current_source: str | None
    system: str | None
    step_size: float | None
    note: str | None
    total_rows: int
    every: int = 1

    @property
    def frames(self) -> int:
        return len(self.time)

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """(lo, hi) (3,) NED [m] of everything drawn over the run."""
        pts = [self.pose[:, :3]]
        if self.tether is not None:
            pts.append(self.tether)
        for c in self.cables:
            if c.points is not None:
                pts.append(c.points.reshape(-1, 3))
            else:
                pts += [c.top, c.end]
        allp = np.concatenate(pts)
        allp = allp[np.all(np.isfinite(allp), axis=1)]
        if not len(allp):
            return np.zeros(3), np.zeros(3)
        return allp.min(axis=0), allp.max(axis=0)

    def scene(self) -> tuple[np.ndarray, float]:
        """(centre (3,), half-width [m]) of a cube around everything drawn, at least MIN_SCENE_HALF."""
        lo, hi = self.bounds()
        return 0.5 * (lo + hi), max(0.5 * float(np.max(hi - lo)), MIN_SCENE_HALF) * 1.05

    def tension_max(self) -> float:
        """[N] the top of the colour scale: the highest tension along any recorded shape (1 without)."""
        values = [c.tension[np.isfinite(c.tension)] for c in self.cables if c.tension is not None]
        top = max((float(v.max()) for v in values if v.size), default=0.0)
        return top if top > 0 else 1.0

    def end_tension(self) -> np.ndarray | None:
        """(n,) [N] the end tension of the first cable that has one (shown as text), None without."""
        return next((c.end_tension for c in self.cables if c.end_tension is not None), None)


# -- reading -------------------------------------------------------------------------------------------
def _components(header) -> dict[str, dict[str, int]]:
    """{component: {variable: column index}} of a results header (time left out)."""
    out: dict[str, dict[str, int]] = {}
    for i, name in enumerate(header):
        comp, dot, var = name.partition(".")
        if dot and var:
            out.setdefault(comp, {})[var] = i
    return out


def _shape_count(variables: dict) -> int:
    """N: the shape points 1..N that have all of shape_x/y/z (0: none)."""
    n = 0
    while all(f"shape_{a}_{n + 1}" in variables for a in "xyz"):
        n += 1
    return n


def _metadata(csv_path: Path) -> dict:
    try:
        meta = json.loads(csv_path.with_suffix(".json").read_text())
    except (OSError, ValueError):
        return {}
    return meta if isinstance(meta, dict) else {}


def _parameter(meta: dict, name: str):
    """A value of the run's parameters: overrides over parameters over effective_parameters (None if absent)."""
    for key in ("overrides", "parameters", "effective_parameters"):
        values = meta.get(key)
        if isinstance(values, dict) and name in values:
            try:
                return float(values[name])
            except (TypeError, ValueError):
                return None
    return None


def decimated_rows(n: int, every: int) -> np.ndarray:
    """Indices of every `every`-th row of n, the first and the last always kept (the replay ends where the
    run ends)."""
    if not isinstance(every, (int, np.integer)) or isinstance(every, bool) or every < 1:
        raise AnimateError(f"every must be an integer >= 1, got {every!r}")
    rows = np.arange(0, n, int(every))
    if n and rows[-1] != n - 1:
        rows = np.append(rows, n - 1)
    return rows


@dataclass(frozen=True)
class Results:
    """A results CSV as read once (for several replays of it: the page and the GIF): header, data (rows,
    columns), cut (the last row was cut short), meta (the JSON beside it, {} without one)."""

    path: Path
    header: list
    data: np.ndarray
    cut: bool
    meta: dict


def load_results(results_csv) -> Results:
    """Read a results CSV and the JSON beside it. Raises AnimateError (missing, not a results CSV, no rows)."""
    path = Path(results_csv)
    if not path.is_file():
        raise AnimateError(f"results file not found: {path}")
    try:
        header, data, cut = read_csv_rows(path)
    except (ValueError, UnicodeDecodeError) as e:
        raise AnimateError(f"{path}: not a results CSV ({' '.join(str(e).split())})") from None
    if not header or header[0] != "time":
        raise AnimateError(f"{path}: not a results CSV (its first column must be 'time')")
    if data.shape[0] == 0:
        raise AnimateError(f"{path}: no rows to replay")
    return Results(path, header, data, cut, _metadata(path))


def read_replay(results, every: int = 1) -> Replay:
    """The replay (module docstring) of a results CSV (its path, or what load_results read), every
    `every`-th row and the last. Raises AnimateError."""
    table = results if isinstance(results, Results) else load_results(results)
    path, header, data, cut, meta = table.path, table.header, table.data, table.cut, table.meta
    rows = decimated_rows(data.shape[0], every)
    d = data[rows]
    comps = _components(header)
    with_pose = [c for c, v in comps.items() if all(p in v for p in POSE)]
    if not with_pose:
        raise AnimateError(f"{path}: no vehicle pose columns (a component with {', '.join(POSE)}, "
                           f"e.g. vehicle.x)")
    vehicle = VEHICLE_PREFERRED if VEHICLE_PREFERRED in with_pose else with_pose[0]
    vcols = comps[vehicle]
    pose = d[:, [vcols[p] for p in POSE]]
    tether = d[:, [vcols[t] for t in TETHER]] if all(t in vcols for t in TETHER) else None

    cables = []
    for comp, cols in comps.items():
        if comp == vehicle:
            continue
        n_points = _shape_count(cols)
        end_tension = d[:, cols["end_tension"]] if "end_tension" in cols else None
        if n_points:
            idx = [[cols[f"shape_{a}_{i}"] for a in "xyz"] for i in range(1, n_points + 1)]
            points = d[:, np.array(idx)]          # (n, N, 3)
            names = [f"shape_tension_{i}" for i in range(1, n_points + 1)]
            tension = d[:, [cols[t] for t in names]] if all(t in cols for t in names) else None
            if end_tension is None and tension is not None:
                end_tension = tension[:, -1]
            cables.append(CableTrack(comp, points, tension, None, None, end_tension))
        elif any(m in cols for m in CABLE_MARKERS):
            top, top_source = _top_of(comp, cols, d, meta)
            if all(f"end_{a}" in cols for a in "xyz"):
                end = d[:, [cols[f"end_{a}"] for a in "xyz"]]
            else:
                end = tether if tether is not None else pose[:, :3]
            cables.append(CableTrack(comp, None, None, top, end, end_tension, top_source))

    current, current_source = _current(comps, vehicle, cables, d, meta, len(rows))
    step = meta.get("step_size")
    return Replay(source=path, time=d[:, 0], rows=rows, vehicle=vehicle, pose=pose, tether=tether,
                  cables=tuple(cables), current=current, current_source=current_source,
                  system=meta.get("system"), step_size=float(step) if isinstance(step, (int, float)) else None,
                  note=cut_note(path, data, cut), total_rows=int(data.shape[0]), every=int(every))


def _top_of(comp, cols, d, meta):
    """(n, 3) top end of a cable without a recorded shape, and where it comes from."""
    n = d.shape[0]
    if all(f"top_{a}" in cols for a in "xyz"):
        return d[:, [cols[f"top_{a}"] for a in "xyz"]], f"the recorded {comp}.top_x/y/z"
    values = [_parameter(meta, f"{comp}.top_{a}") for a in "xyz"]
    if all(v is not None for v in values):
        return np.tile(values, (n, 1)), f"the run's parameters {comp}.top_x/y/z"
    return np.zeros((n, 3)), "the origin (the top was not recorded)"


def _current(comps, vehicle, cables, d, meta, n):
    """((n, 3) current [m/s NED] or None, where from)."""
    for comp in [vehicle] + [c.component for c in cables]:
        cols = comps.get(comp, {})
        if all(f"current_{a}" in cols for a in "xyz"):
            return d[:, [cols[f"current_{a}"] for a in "xyz"]], f"recorded {comp}.current_x/y/z"
    values = [_parameter(meta, f"current_{a}") for a in "xyz"]
    if any(v is not None for v in values):
        vec = [0.0 if v is None else v for v in values]
        return np.tile(vec, (n, 1)), "the run's current_x/y/z"
    values = [_parameter(meta, f"{vehicle}.current_{a}") for a in "xyz"]
    if any(v is not None for v in values):
        vec = [0.0 if v is None else v for v in values]
        return np.tile(vec, (n, 1)), f"the run's {vehicle}.current_x/y/z"
    return None, None


# -- the embedded data ---------------------------------------------------------------------------------
def _filled(values: np.ndarray) -> np.ndarray:
    """values (n, k) with each NaN or infinite entry replaced by the last finite one of its channel before
    it (the first finite after it at the start, 0 for a channel with none): the page has no gaps to draw."""
    a = np.array(values, dtype=float, copy=True)
    bad = ~np.isfinite(a)
    if not bad.any():
        return a
    for j in np.nonzero(bad.any(axis=0))[0]:
        col, ok = a[:, j], ~bad[:, j]
        if not ok.any():
            col[:] = 0.0
            continue
        idx = np.where(ok, np.arange(len(col)), 0)
        np.maximum.accumulate(idx, out=idx)
        first = int(np.argmax(ok))
        idx[:first] = first
        a[:, j] = col[idx]
    return a


def encode_channels(values: np.ndarray, quantum: float) -> dict:
    """{"q": quantum, "k": channels, "b64": ...}: values (n, k) rounded to multiples of quantum, each
    channel (column) in turn as its first value and then the differences from one row to the next, each
    integer zigzag-coded (0, -1, 1, -2 ... -> 0, 1, 2, 3 ...) and written as a little-endian base-128
    varint (7 bits a byte, the high bit set on every byte but the last). decode_channels reverses it; the
    page's JavaScript decoder does the same."""
    a = np.asarray(values, dtype=float)
    a = _filled(a[:, None] if a.ndim == 1 else a)
    ints = np.rint(a / quantum).astype(np.int64)
    deltas = np.diff(ints, axis=0, prepend=np.zeros((1, ints.shape[1]), np.int64)).T.ravel()
    zig = np.where(deltas >= 0, deltas * 2, -deltas * 2 - 1).astype(np.uint64)
    nbytes = np.ones(zig.shape, np.int64)
    for k in range(1, 10):
        nbytes += zig >= np.uint64(1 << (7 * k))
    out = np.zeros(int(nbytes.sum()), np.uint8)
    start = np.cumsum(nbytes) - nbytes
    for k in range(int(nbytes.max(initial=1))):
        more = nbytes > k
        byte = (zig[more] >> np.uint64(7 * k)) & np.uint64(0x7F)
        byte |= np.where(nbytes[more] > k + 1, np.uint64(0x80), np.uint64(0))
        out[start[more] + k] = byte.astype(np.uint8)
    return {"q": quantum, "k": int(ints.shape[1]), "b64": base64.b64encode(out.tobytes()).decode("ascii")}


def decode_channels(encoded: dict, n: int) -> np.ndarray:
    """(n, k) values of encode_channels (the reference for the page's decoder)."""
    raw = base64.b64decode(encoded["b64"])
    k = encoded["k"]
    ints, z, shift = [], 0, 0
    for byte in raw:
        z |= (byte & 0x7F) << shift
        shift += 7
        if not byte & 0x80:
            ints.append(z >> 1 if not z & 1 else -((z + 1) >> 1))
            z, shift = 0, 0
    deltas = np.array(ints, dtype=np.int64).reshape(k, n).T
    return np.cumsum(deltas, axis=0) * encoded["q"]


def replay_payload(replay: Replay, vehicle_size=VEHICLE_SIZE, speed: float = 1.0) -> dict:
    """The data the page embeds (JSON): names, notes, bounds and the encoded channels."""
    q = QUANTA
    n = replay.frames
    cables = []
    for c in replay.cables:
        item = {"name": c.component, "points": 0 if c.points is None else int(c.points.shape[1]),
                "shape": None, "tension": None, "top": None, "end": None, "end_tension": None,
                "top_source": c.top_source}
        if c.points is not None:
            item["shape"] = encode_channels(c.points.reshape(n, -1), q["shape"])
            if c.tension is not None:
                item["tension"] = encode_channels(c.tension, q["tension"])
        else:
            item["top"] = encode_channels(c.top, q["shape"])
            item["end"] = encode_channels(c.end, q["shape"])
        if c.end_tension is not None:
            item["end_tension"] = encode_channels(c.end_tension[:, None], q["tension"])
        cables.append(item)
    centre, half = replay.scene()
    current = None
    if replay.current is not None:
        cur = _filled(replay.current)
        current = {"source": replay.current_source, "max": float(np.max(np.linalg.norm(cur, axis=1))),
                   "values": encode_channels(cur, q["current"])}
    notes = []
    for c in replay.cables:
        if not c.shape_recorded:
            notes.append(f"{c.component}: the cable shape was not recorded; dashed: a straight line from its top "
                         f"({c.top_source}) to its end")
        elif c.tension is None:
            notes.append(f"{c.component}: the tension along the cable was not recorded (drawn in one colour)")
    if replay.note:
        notes.append(replay.note)
    if replay.frames < replay.total_rows:
        notes.append(f"{replay.frames} of the {replay.total_rows} rows shown: one in {replay.every}, and the last")
    return {
        "format": 1,
        "source": replay.source.name,
        "system": replay.system,
        "frames": n,
        "step_size": replay.step_size,
        "time": encode_channels(replay.time[:, None], q["time"]),
        "vehicle": {"name": replay.vehicle, "size": [float(v) for v in vehicle_size],
                    "position": encode_channels(replay.pose[:, :3], q["pose"]),
                    "angles": encode_channels(replay.pose[:, 3:], q["angle"]),
                    "tether": None if replay.tether is None else encode_channels(replay.tether, q["pose"])},
        "cables": cables,
        "current": current,
        "tension_max": replay.tension_max(),
        "tension_colours": list(TENSION_COLOURS),
        "vehicle_colour": VEHICLE_COLOUR,
        "bow_colour": BOW_COLOUR,
        "centre": [float(v) for v in centre],
        "half": float(half),
        "speed": float(speed),
        "speeds": sorted(set(SPEEDS) | {float(speed)}),
        "notes": notes,
    }


def _check_size(vehicle_size) -> tuple[float, float, float]:
    try:
        size = tuple(float(v) for v in vehicle_size)
    except (TypeError, ValueError):
        raise AnimateError(f"vehicle size must be three numbers L W H [m], got {vehicle_size!r}") from None
    if len(size) != 3 or not all(math.isfinite(v) and v > 0 for v in size):
        raise AnimateError(f"vehicle size must be three lengths L W H > 0 [m], got {vehicle_size!r}")
    return size


def _check_speed(speed) -> float:
    if not (isinstance(speed, (int, float)) and math.isfinite(speed) and speed > 0):
        raise AnimateError(f"speed must be a number > 0, got {speed!r}")
    return float(speed)


def write_html(results_csv, out_html=None, every: int = 1, speed: float = 1.0,
               vehicle_size=VEHICLE_SIZE) -> Path:
    """Write the replay page of results_csv (its path, or what load_results read; default output: beside
    it, .html); every: keep every every-th row (and the last); speed: the page's initial playback speed
    (multiple of real time); vehicle_size: L W H [m] of the box drawn. Returns the page's path. Raises
    AnimateError."""
    size = _check_size(vehicle_size)
    speed = _check_speed(speed)
    replay = read_replay(results_csv, every)
    out = Path(out_html) if out_html is not None else replay.source.with_suffix(".html")
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(html_page(replay, size, speed), encoding="utf-8")
    return out


def html_page(replay: Replay, vehicle_size=VEHICLE_SIZE, speed: float = 1.0) -> str:
    """The page's text: the data of replay_payload embedded as JSON in _PAGE with _SCRIPT."""
    payload = json.dumps(replay_payload(replay, vehicle_size, speed), separators=(",", ":"), allow_nan=False)
    title = f"{replay.system or replay.source.stem}: 3-D replay of {replay.source.name}"
    return (_PAGE.replace("@TITLE@", _escape(title))
            .replace("@DATA@", payload.replace("</", "<\\/"))
            .replace("@SCRIPT@", _SCRIPT))


def _escape(text: str) -> str:
    return text.replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;")


# -- the GIF -------------------------------------------------------------------------------------------
def rotation(phi: float, theta: float, psi: float) -> np.ndarray:
    """R (3, 3) from body to NED, Fossen's zyx convention R = Rz(psi) Ry(theta) Rx(phi) (the page's drawVehicle
    computes the same)."""
    cf, sf, ct, st, cp, sp = (math.cos(phi), math.sin(phi), math.cos(theta), math.sin(theta),
                              math.cos(psi), math.sin(psi))
    return np.array([[cp * ct, -sp * cf + cp * st * sf, sp * sf + cp * cf * st],
                     [sp * ct, cp * cf + sf * st * sp, -cp * sf + st * sp * cf],
                     [-st, ct * sf, ct * cf]])


#: the box's corners in body axes (multiples of L/2, W/2, H/2) and its faces (corner indices); face 0 is the
#: bow (+x)
_CORNERS = np.array([[sx, sy, sz] for sx in (1, -1) for sy in (1, -1) for sz in (1, -1)], float)
_FACES = ((0, 1, 3, 2), (4, 5, 7, 6), (0, 1, 5, 4), (2, 3, 7, 6), (0, 2, 6, 4), (1, 3, 7, 5))


def vehicle_box(pose, size=VEHICLE_SIZE) -> np.ndarray:
    """(8, 3) NED [m] corners of the vehicle's box at pose (x, y z, phi, theta, psi)."""
    half = 0.5 * np.asarray(size, float)
    return np.asarray(pose[:3], float) + (_CORNERS * half) @ rotation(*pose[3:6]).T


def gif_every(times, speed: float | None = None, fps: float = GIF_FPS) -> int:
    """The default row step of a GIF of rows at `times` [s]: the smallest that keeps at most MAX_GIF_FRAMES
    frames and, with a speed, one that plays at about fps frames a second at that speed (not more frames
    than the eye or a browser's GIF decoder use)."""
    n = len(times)
    every = max(1, math.ceil((n - 1) / (MAX_GIF_FRAMES - 1)))
    if speed is not None and n > 1:
        dt = float(np.median(np.diff(times)))
        if dt > 0:
            every = max(every, int(round(speed / (fps * dt))))
    return every


def gif_durations(times, speed: float | None, fps: float = GIF_FPS) -> list[int]:
    """[ms] how long each frame at `times` [s] is shown: the time to the next frame / speed (the last as
    long as the one before it), at least GIF_MIN_DURATION; speed None: 1 / fps each."""
    times = np.asarray(times, float)
    if speed is None or len(times) < 2:
        return [int(round(1000.0 / fps))] * len(times)
    gaps = np.diff(times)
    gaps = np.append(gaps, gaps[-1])
    return [int(round(1000.0 * max(GIF_MIN_DURATION, float(g) / speed))) for g in gaps]


def write_gif(results_csv, out_gif=None, every: int | None = None, speed: float | None = None,
              fps: float = GIF_FPS, vehicle_size=VEHICLE_SIZE) -> Path:
    """Write the replay as a GIF (results_csv: its path, or what load_results read; default output: beside
    it, .gif). every: keep every every-th row and the last (None: gif_every); speed: the multiple of real
    time the GIF plays at (gif_durations; None: fps frames a second whatever time they span). Returns the
    GIF's path. Raises AnimateError."""
    from PIL import Image

    size = _check_size(vehicle_size)
    if speed is not None:
        speed = _check_speed(speed)
    if not (isinstance(fps, (int, float)) and math.isfinite(fps) and fps > 0):
        raise AnimateError(f"fps must be a number > 0, got {fps!r}")
    table = results_csv if isinstance(results_csv, Results) else load_results(results_csv)
    if every is None:
        every = gif_every(table.data[:, 0], speed, fps)
    replay = read_replay(table, every)
    out = Path(out_gif) if out_gif is not None else replay.source.with_suffix(".gif")
    n = replay.frames
    # one palette for every frame, from the first, middle and last: Pillow then stores only the part of each
    # frame that changed (a tenth of the file per-frame palettes give), and no dithering noise differs
    rendered = _render_frames(replay, size, [0, n // 2, n - 1, *range(n)])
    keys = [next(rendered) for _ in range(3)]
    keys = np.concatenate(keys + [_swatches(keys[0].shape[1])], axis=0)
    palette = Image.fromarray(keys).quantize(colors=255, method=Image.Quantize.MEDIANCUT, dither=Image.Dither.NONE)
    images = [Image.fromarray(f).quantize(palette=palette, dither=Image.Dither.NONE) for f in rendered]
    out.parent.mkdir(parents=True, exist_ok=True)
    images[0].save(out, save_all=True, append_images=images[1:], duration=gif_durations(replay.time, speed, fps),
                   loop=0)
    return out


def _swatches(width: int) -> np.ndarray:
    """RGB rows (h, width, 3) of the colours that must survive the palette: the vehicle's (a few pixels
    of a frame, which the median cut would merge away) and the tension scale's."""
    from matplotlib.colors import LinearSegmentedColormap, to_rgb

    scale = LinearSegmentedColormap.from_list("tension", TENSION_COLOURS)(np.linspace(0, 1, 32))[:, :3]
    colours = np.array([to_rgb(VEHICLE_COLOUR), to_rgb(BOW_COLOUR), *scale]) * 255
    row = np.repeat(colours, -(-width // len(colours)), axis=0)[:width]
    return np.repeat(row[None].round().astype(np.uint8), 48, axis=0)


def _render_frames(replay: Replay, size, indices):
    """RGB frames (H, W, 3) of the replay at the frame indices, drawn with matplotlib's 3-D axes (x east,
    y north, z depth pointing down: the study's trajectories_3d convention). The axes, the whole path and
    the current are drawn once; each frame restores that background and draws only what moves (blitting:
    4x faster than redrawing the 3-D axes every frame, 20 against 87 ms)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import LinearSegmentedColormap, Normalize
    from mpl_toolkits.mplot3d.art3d import Line3DCollection, Poly3DCollection

    cmap = LinearSegmentedColormap.from_list("tension", TENSION_COLOURS)
    norm = Normalize(0.0, replay.tension_max())
    centre, half = replay.scene()
    fig = plt.figure(figsize=GIF_SIZE, dpi=GIF_DPI)
    ax = fig.add_subplot(projection="3d")
    ax.set_xlim(centre[1] - half, centre[1] + half)
    ax.set_ylim(centre[0] - half, centre[0] + half)
    ax.set_zlim(centre[2] + half, centre[2] - half)       # depth down
    ax.set_box_aspect((1, 1, 1))
    ax.set_proj_type("ortho")                             # as the page: equal scales everywhere in the view
    ax.view_init(elev=20, azim=-60)                       # north to the right, east towards the viewer
    ax.set_xlabel("east y [m]", fontsize=8)
    ax.set_ylabel("north x [m]", fontsize=8)
    ax.set_zlabel("depth z [m]", fontsize=8)
    ax.tick_params(labelsize=7)
    p = replay.pose
    ax.plot(p[:, 1], p[:, 0], p[:, 2], color="#c9d1d9", lw=0.8)
    moving = []
    trail, = ax.plot([], [], [], color="#5b6b7c", lw=1.3, animated=True)
    moving.append(trail)
    shapes, straights = [], []
    for c in replay.cables:
        if c.points is not None:
            lc = Line3DCollection([], cmap=cmap, norm=norm, linewidths=2.0, animated=True)
            if c.tension is None:
                lc.set_color(TENSION_COLOURS[0])
            ax.add_collection3d(lc, autolim=False)
            shapes.append((c, lc))
            moving.append(lc)
        else:
            line, = ax.plot([], [], [], ls="--", color="0.35", lw=1.4, animated=True)
            straights.append((c, line))
            moving.append(line)
    box = Poly3DCollection([], facecolors=[BOW_COLOUR] + [VEHICLE_COLOUR] * 5, edgecolors="#222", linewidths=0.4,
                           animated=True)
    ax.add_collection3d(box, autolim=False)
    dot, = ax.plot([], [], [], "o", ms=4, color=VEHICLE_COLOUR, mec="#222", animated=True)
    moving += [box, dot]
    if any(c.tension is not None for c, _ in shapes):
        sm = plt.cm.ScalarMappable(norm=norm, cmap=cmap)
        fig.colorbar(sm, ax=ax, shrink=0.6, pad=0.1, label="tension [N]")
    if replay.current is not None:
        v = replay.current[0]
        speed = float(np.linalg.norm(v))
        if speed > 0:
            start = centre - half * 0.9 * np.array([1.0, 1.0, 1.0])
            vec = 0.3 * half * v / speed
            ax.quiver(start[1], start[0], start[2], vec[1], vec[0], vec[2], color="#1d3557", arrow_length_ratio=0.3)
            tip = start + vec
            ax.text(tip[1], tip[0], tip[2], f"  current {speed:.2f} m/s", fontsize=7, color="#1d3557")
    title = fig.suptitle("", fontsize=9, animated=True)
    notes = [f"{c.component}: shape not recorded (dashed: straight line)" for c, _ in straights]
    if notes:
        fig.text(0.01, 0.01, "; ".join(notes), fontsize=7, color=BOW_COLOUR)
    end_tension = replay.end_tension()
    name = replay.system or replay.source.stem
    fig.canvas.draw()
    background = fig.canvas.copy_from_bbox(fig.bbox)
    for k in indices:
        fig.canvas.restore_region(background)
        trail.set_data_3d(p[:k + 1, 1], p[:k + 1, 0], p[:k + 1, 2])
        dot.set_data_3d([p[k, 1]], [p[k, 0]], [p[k, 2]])
        corners = vehicle_box(p[k], size)[:, [1, 0, 2]]
        box.set_verts([corners[list(f)] for f in _FACES])
        for c, lc in shapes:
            pts = c.points[k][:, [1, 0, 2]]
            lc.set_segments(np.stack([pts[:-1], pts[1:]], axis=1))
            if c.tension is not None:
                lc.set_array(0.5 * (c.tension[k, :-1] + c.tension[k, 1:]))
        for c, line in straights:
            line.set_data_3d([c.top[k, 1], c.end[k, 1]], [c.top[k, 0], c.end[k, 0]], [c.top[k, 2], c.end[k, 2]])
        text = f"{name}   t = {replay.time[k]:.1f} s"
        if end_tension is not None and math.isfinite(end_tension[k]):
            text += f"   end tension {end_tension[k]:.1f} N"
        title.set_text(text)
        for artist in moving:
            if hasattr(artist, "do_3d_projection"):   # collections project in the axes' draw, not their own
                artist.do_3d_projection()
            ax.draw_artist(artist)
        fig.draw_artist(title)
        yield np.asarray(fig.canvas.buffer_rgba())[..., :3].copy()
    plt.close(fig)


# -- the page ------------------------------------------------------------------------------------------
_PAGE = """<!DOCTYPE html>
<html lang="en">
<head>
<meta charset="utf-8">
<meta name="viewport" content="width=device-width, initial-scale=1">
<title>@TITLE@</title>
<style>
  html, body { margin: 0; height: 100%; background: #f7f7f4; color: #222;
               font: 13px/1.35 system-ui, -apple-system, "Segoe UI", sans-serif; overflow: hidden; }
  #view { position: absolute; left: 0; top: 0; right: 0; bottom: 44px; }
  canvas { display: block; width: 100%; height: 100%; cursor: grab; }
  #info { position: absolute; left: 10px; top: 8px; pointer-events: none; max-width: 62%; }
  #info .big { font-size: 15px; font-weight: 600; }
  #info .note { color: #7a2e0e; }
  #bar { position: absolute; left: 0; right: 0; bottom: 0; height: 44px; display: flex; align-items: center;
         gap: 10px; padding: 0 10px; background: #e9e9e4; border-top: 1px solid #cfcfc8; box-sizing: border-box; }
  #slider { flex: 1; }
  #clock { min-width: 10em; font-variant-numeric: tabular-nums; }
  button { min-width: 4.5em; }
  .hint { color: #666; font-size: 12px; }
</style>
</head>
<body>
<div id="view"><canvas id="canvas"></canvas>
  <div id="info"><div class="big" id="title"></div><div id="readout"></div><div id="notes"></div></div>
</div>
<div id="bar">
  <button id="play" title="play / pause (space)">play</button>
  <input id="slider" type="range" min="0" max="0" value="0" step="1" title="time (arrow keys: one frame)">
  <span id="clock"></span>
  <label>speed <select id="speed"></select></label>
  <label><input id="follow" type="checkbox"> follow vehicle</label>
  <button id="reset" title="the initial view">reset view</button>
  <span class="hint">drag: orbit, shift-drag: pan, wheel: zoom</span>
</div>
<script id="replay-data" type="application/json">@DATA@</script>
<script>
@SCRIPT@
</script>
</body>
</html>
"""

_SCRIPT = r"""
"use strict";
// The replay of one run: the data embedded above (tethersim.analysis.animate.replay_payload), drawn with an
// orthographic projection of NED (x north, y east, z down) onto the canvas, depth downward on screen.
const D = JSON.parse(document.getElementById("replay-data").textContent);
const N = D.frames;

// encode_channels in reverse: base64 -> varints -> zigzag -> running sums -> times the quantum
function decode(enc) {
  if (!enc) return null;
  const bin = atob(enc.b64), out = [];
  let pos = 0;
  for (let c = 0; c < enc.k; c++) {
    const a = new Float64Array(N);
    let acc = 0;
    for (let i = 0; i < N; i++) {
      let z = 0, mul = 1, b;
      do { b = bin.charCodeAt(pos++); z += (b & 127) * mul; mul *= 128; } while (b & 128);
      acc += (z % 2 === 0) ? z / 2 : -(z + 1) / 2;
      a[i] = acc * enc.q;
    }
    out.push(a);
  }
  return out;
}

const T = decode(D.time)[0];
const POS = decode(D.vehicle.position), ANG = decode(D.vehicle.angles), TETHER = decode(D.vehicle.tether);
const SIZE = D.vehicle.size;
const CABLES = D.cables.map(c => ({name: c.name, n: c.points, shape: decode(c.shape), tension: decode(c.tension),
                                   top: decode(c.top), end: decode(c.end),
                                   endTension: c.end_tension ? decode(c.end_tension)[0] : null}));
const CURRENT = D.current ? decode(D.current.values) : null;
const TMAX = D.tension_max;
const COLOURS = D.tension_colours.map(h => [parseInt(h.slice(1, 3), 16), parseInt(h.slice(3, 5), 16),
                                            parseInt(h.slice(5, 7), 16)]);

const canvas = document.getElementById("canvas"), ctx = canvas.getContext("2d");
const slider = document.getElementById("slider"), playButton = document.getElementById("play");
const speedSelect = document.getElementById("speed"), follow = document.getElementById("follow");
const clock = document.getElementById("clock"), readout = document.getElementById("readout");
const DEG = Math.PI / 180;
const VIEW0 = {az: -60 * DEG, el: 22 * DEG};
let cam = null, W = 0, H = 0, frame = 0;

function resetView() {
  cam = {az: VIEW0.az, el: VIEW0.el, scale: 0.42 * Math.min(W, H) / D.half, panX: 0, panY: 0};
}

function centre() {
  return follow.checked ? [POS[0][frame], POS[1][frame], POS[2][frame]] : D.centre;
}

// NED point -> [screen x, screen y, depth away from the viewer]
function project(n, e, d, c) {
  const X = e - c[1], Y = n - c[0], Z = c[2] - d;     // east, north, up about the view's centre
  const ca = Math.cos(cam.az), sa = Math.sin(cam.az), ce = Math.cos(cam.el), se = Math.sin(cam.el);
  const u = X * ca - Y * sa, w = X * sa + Y * ca;
  return [W / 2 + cam.panX + cam.scale * u, H / 2 + cam.panY - cam.scale * (Z * ce + w * se), w * ce - Z * se];
}

function tensionColour(t) {
  const f = Math.min(Math.max(t / TMAX, 0), 1) * (COLOURS.length - 1);
  const i = Math.min(Math.floor(f), COLOURS.length - 2), r = f - i, a = COLOURS[i], b = COLOURS[i + 1];
  return "rgb(" + [0, 1, 2].map(k => Math.round(a[k] + r * (b[k] - a[k]))).join(",") + ")";
}

function niceLength(x) {
  const p = Math.pow(10, Math.floor(Math.log10(x))), m = x / p;
  return (m < 1.5 ? 1 : m < 3.5 ? 2 : m < 7.5 ? 5 : 10) * p;
}

// a polyline through count NED points, point(i) -> [n, e, d]
function polyline(count, point, c) {
  ctx.beginPath();
  for (let i = 0; i < count; i++) {
    const p = point(i), s = project(p[0], p[1], p[2], c);
    if (i) ctx.lineTo(s[0], s[1]); else ctx.moveTo(s[0], s[1]);
  }
  ctx.stroke();
}

function line(points, c) { polyline(points.length, i => points[i], c); }

// A grid on the scene's floor (its deepest plane) for scale and depth, and a cross at the origin
function drawFloor(c) {
  const half = D.half, len = niceLength(0.4 * half), lo = D.centre.map(v => v - half), hi = D.centre.map(v => v + half);
  ctx.strokeStyle = "#deded8"; ctx.lineWidth = 1;
  const g0n = Math.ceil(lo[0] / len) * len, g0e = Math.ceil(lo[1] / len) * len;
  for (let n = g0n; n <= hi[0]; n += len) line([[n, lo[1], hi[2]], [n, hi[1], hi[2]]], c);
  for (let e = g0e; e <= hi[1]; e += len) line([[lo[0], e, hi[2]], [hi[0], e, hi[2]]], c);
  if ([0, 1, 2].every(k => 0 >= lo[k] && 0 <= hi[k])) {
    const s = project(0, 0, 0, c);
    ctx.strokeStyle = "#888"; ctx.beginPath();
    ctx.moveTo(s[0] - 5, s[1]); ctx.lineTo(s[0] + 5, s[1]); ctx.moveTo(s[0], s[1] - 5); ctx.lineTo(s[0], s[1] + 5);
    ctx.stroke();
  }
  return len;
}

// a NED direction on screen (the view's rotation only): [dx, dy] per unit
function direction(v) {
  const ca = Math.cos(cam.az), sa = Math.sin(cam.az), ce = Math.cos(cam.el), se = Math.sin(cam.el);
  const X = v[1], Y = v[0], Z = -v[2], w = X * sa + Y * ca;
  return [X * ca - Y * sa, -(Z * ce + w * se)];
}

function screenArrow(x, y, d, label) {
  const bx = x + d[0], by = y + d[1];
  ctx.beginPath(); ctx.moveTo(x, y); ctx.lineTo(bx, by); ctx.stroke();
  if (Math.hypot(d[0], d[1]) > 4) {
    const ang = Math.atan2(d[1], d[0]), h = 7;
    ctx.beginPath(); ctx.moveTo(bx, by);
    ctx.lineTo(bx - h * Math.cos(ang - 0.4), by - h * Math.sin(ang - 0.4));
    ctx.lineTo(bx - h * Math.cos(ang + 0.4), by - h * Math.sin(ang + 0.4));
    ctx.closePath(); ctx.fill();
  }
  if (label) ctx.fillText(label, bx + (d[0] >= 0 ? 4 : -4 - ctx.measureText(label).width), by + (d[1] >= 0 ? 12 : -3));
}

// The NED axes (x north, y east, z down: depth points down the screen) in the lower left corner, turning
// with the view, the grid's spacing, and the current beside them, its length proportional to its speed
function drawAxes(grid) {
  const x = 70, y = H - 90, L = 45;
  ctx.strokeStyle = ctx.fillStyle = "#444"; ctx.lineWidth = 1.5; ctx.font = "12px system-ui, sans-serif";
  screenArrow(x, y, direction([1, 0, 0]).map(v => v * L), "N (x)");
  screenArrow(x, y, direction([0, 1, 0]).map(v => v * L), "E (y)");
  screenArrow(x, y, direction([0, 0, 1]).map(v => v * L), "D (z)");
  ctx.fillText("NED, floor grid " + grid + " m", x - 55, H - 12);
  if (!CURRENT) return;
  const v = [CURRENT[0][frame], CURRENT[1][frame], CURRENT[2][frame]], sp = Math.hypot(v[0], v[1], v[2]);
  const cx = x + 150;
  ctx.strokeStyle = ctx.fillStyle = "#1d3557"; ctx.lineWidth = 2.5;
  if (sp > 0) {
    const len = 60 * sp / Math.max(D.current.max, 1e-12);
    screenArrow(cx, y, direction(v.map(q => q / sp)).map(q => q * len), "");
  }
  ctx.fillText("current " + sp.toFixed(2) + " m/s", cx - 40, H - 12);
}

function drawTrail(c) {
  const at = i => [POS[0][i], POS[1][i], POS[2][i]];
  ctx.lineWidth = 1; ctx.strokeStyle = "#d3d8de";
  polyline(N, at, c);
  ctx.lineWidth = 1.6; ctx.strokeStyle = "#5b6b7c";
  polyline(frame + 1, at, c);
}

function drawCables(c) {
  for (const cb of CABLES) {
    if (cb.shape) {
      ctx.lineWidth = 3; ctx.lineCap = "round"; ctx.setLineDash([]);
      let prev = null;
      for (let i = 0; i < cb.n; i++) {
        const s = project(cb.shape[3 * i][frame], cb.shape[3 * i + 1][frame], cb.shape[3 * i + 2][frame], c);
        if (prev) {
          ctx.strokeStyle = cb.tension ? tensionColour(0.5 * (cb.tension[i - 1][frame] + cb.tension[i][frame]))
                                       : D.tension_colours[0];
          ctx.beginPath(); ctx.moveTo(prev[0], prev[1]); ctx.lineTo(s[0], s[1]); ctx.stroke();
        }
        prev = s;
      }
      const t = project(cb.shape[0][frame], cb.shape[1][frame], cb.shape[2][frame], c);
      marker(t, "top of " + cb.name);
    } else {
      const a = [cb.top[0][frame], cb.top[1][frame], cb.top[2][frame]];
      const b = [cb.end[0][frame], cb.end[1][frame], cb.end[2][frame]];
      ctx.lineWidth = 2; ctx.strokeStyle = "#666"; ctx.setLineDash([8, 6]);
      line([a, b], c);
      ctx.setLineDash([]);
      marker(project(a[0], a[1], a[2], c), "top of " + cb.name);
    }
  }
  ctx.lineCap = "butt";
}

function marker(s, label) {
  ctx.fillStyle = "#333";
  ctx.beginPath(); ctx.moveTo(s[0], s[1] + 1); ctx.lineTo(s[0] - 6, s[1] - 9); ctx.lineTo(s[0] + 6, s[1] - 9);
  ctx.closePath(); ctx.fill();
  ctx.font = "11px system-ui, sans-serif"; ctx.textAlign = "right"; ctx.fillText(label, s[0] - 10, s[1] - 12);
  ctx.textAlign = "left";
}

// The box of the vehicle's real size, R = Rz(psi) Ry(theta) Rx(phi) from body (x forward, y starboard,
// z down) to NED; the bow face dark. Faces drawn farthest first (a convex box needs no more).
function drawVehicle(c) {
  const ph = ANG[0][frame], th = ANG[1][frame], ps = ANG[2][frame];
  const cf = Math.cos(ph), sf = Math.sin(ph), ct = Math.cos(th), st = Math.sin(th);
  const cp = Math.cos(ps), sp = Math.sin(ps);
  const R = [[cp * ct, -sp * cf + cp * st * sf, sp * sf + cp * cf * st],
             [sp * ct, cp * cf + sf * st * sp, -cp * sf + st * sp * cf],
             [-st, ct * sf, ct * cf]];
  const p = [POS[0][frame], POS[1][frame], POS[2][frame]], h = SIZE.map(v => v / 2);
  const corners = [];
  for (const sx of [1, -1]) for (const sy of [1, -1]) for (const sz of [1, -1]) {
    const b = [sx * h[0], sy * h[1], sz * h[2]];
    corners.push(project(...[0, 1, 2].map(r => p[r] + R[r][0] * b[0] + R[r][1] * b[1] + R[r][2] * b[2]), c));
  }
  const faces = [[0, 1, 3, 2], [4, 5, 7, 6], [0, 1, 5, 4], [2, 3, 7, 6], [0, 2, 6, 4], [1, 3, 7, 5]];
  const shade = [D.bow_colour, "#d9a900", "#ffdd44", "#e6b800", "#f2c200", "#ffe066"];
  const order = faces.map((f, i) => [i, f.reduce((s, k) => s + corners[k][2], 0)]).sort((a, b) => b[1] - a[1]);
  ctx.lineWidth = 0.8; ctx.strokeStyle = "#222";
  for (const [i] of order) {
    ctx.fillStyle = i === 0 ? D.bow_colour : (shade[i] || D.vehicle_colour);
    ctx.beginPath();
    faces[i].forEach((k, j) => { const q = corners[k]; if (j) ctx.lineTo(q[0], q[1]); else ctx.moveTo(q[0], q[1]); });
    ctx.closePath(); ctx.fill(); ctx.stroke();
  }
  const xs = corners.map(q => q[0]), ys = corners.map(q => q[1]);
  const extent = Math.max(Math.max(...xs) - Math.min(...xs), Math.max(...ys) - Math.min(...ys));
  if (extent < 14) {   // a real-size box is a few pixels in a 60 m scene: ring it so it can be found
    const s = project(p[0], p[1], p[2], c);
    ctx.strokeStyle = "#222"; ctx.lineWidth = 1.2;
    ctx.beginPath(); ctx.arc(s[0], s[1], 10, 0, 2 * Math.PI); ctx.stroke();
  }
  if (TETHER) {
    const s = project(TETHER[0][frame], TETHER[1][frame], TETHER[2][frame], c);
    ctx.fillStyle = "#222"; ctx.beginPath(); ctx.arc(s[0], s[1], 2, 0, 2 * Math.PI); ctx.fill();
  }
}

function drawLegend() {
  if (!CABLES.some(cb => cb.tension)) return;
  const x = W - 70, y = 40, h = Math.min(200, H - 90), w = 16;
  for (let k = 0; k < h; k++) { ctx.fillStyle = tensionColour(TMAX * (1 - k / h)); ctx.fillRect(x, y + k, w, 1.5); }
  ctx.strokeStyle = "#444"; ctx.lineWidth = 1; ctx.strokeRect(x, y, w, h);
  ctx.fillStyle = "#222"; ctx.font = "12px system-ui, sans-serif";
  ctx.fillText("tension [N]", x - 30, y - 10);
  for (let k = 0; k <= 4; k++) {
    const v = TMAX * (1 - k / 4);
    ctx.fillText(v >= 100 ? v.toFixed(0) : v.toFixed(1), x + w + 5, y + k * h / 4 + 4);
  }
}

function draw() {
  const c = centre();
  ctx.setTransform(window.devicePixelRatio || 1, 0, 0, window.devicePixelRatio || 1, 0, 0);
  ctx.clearRect(0, 0, W, H);
  const grid = drawFloor(c);
  drawTrail(c);
  drawCables(c);
  drawVehicle(c);
  drawAxes(grid);
  drawLegend();
  const t = T[frame];
  clock.textContent = "t = " + t.toFixed(2) + " s / " + T[N - 1].toFixed(2) + " s";
  const parts = ["t = " + t.toFixed(2) + " s"];
  for (const cb of CABLES) {
    if (cb.endTension) parts.push(cb.name + " end tension " + cb.endTension[frame].toFixed(2) + " N");
  }
  parts.push("vehicle at (" + [0, 1, 2].map(k => POS[k][frame].toFixed(2)).join(", ") + ") m, heading " +
             (((ANG[2][frame] / DEG) % 360 + 360) % 360).toFixed(1) + " deg");
  readout.textContent = parts.join(" \u00b7 ");
  slider.value = frame;
}

function resize() {
  const r = canvas.getBoundingClientRect(), dpr = window.devicePixelRatio || 1;
  const first = W === 0;
  W = r.width; H = r.height;
  canvas.width = Math.round(W * dpr); canvas.height = Math.round(H * dpr);
  if (first) resetView();
  draw();
}

function frameAt(t) {   // the last frame at or before t (the first one before the start)
  let lo = 0, hi = N - 1;
  if (t >= T[hi]) return hi;
  while (lo < hi) { const mid = (lo + hi + 1) >> 1; if (T[mid] <= t + 1e-9) lo = mid; else hi = mid - 1; }
  return lo;
}

function fromHash() {
  const m = /(?:^#|&)t=([-+0-9.eE]+)/.exec(location.hash);
  if (m && isFinite(parseFloat(m[1]))) { frame = frameAt(parseFloat(m[1])); return true; }
  return false;
}

// playback: simulated time advances at the selected speed from where it was started
let playing = false, wall0 = 0, sim0 = 0;
function tick(now) {
  if (!playing) return;
  const t = sim0 + (now - wall0) / 1000 * parseFloat(speedSelect.value);
  frame = frameAt(t);
  draw();
  if (t >= T[N - 1]) { setPlaying(false); return; }
  requestAnimationFrame(tick);
}
function setPlaying(on) {
  playing = on;
  playButton.textContent = on ? "pause" : "play";
  if (on) {
    if (frame >= N - 1) frame = 0;
    wall0 = performance.now(); sim0 = T[frame];
    requestAnimationFrame(tick);
  }
}

document.getElementById("title").textContent = (D.system ? D.system + ": " : "") + D.source +
  "  (" + N + " frames, vehicle " + SIZE.map(v => v.toFixed(3)).join(" x ") + " m)";
const notes = D.notes.slice();
if (!D.current) notes.push("current: not recorded");
else notes.push("current from " + D.current.source);
if (!CABLES.length) notes.push("no cable in this run: the vehicle alone");
document.getElementById("notes").innerHTML = notes.map(t => "<div class='note'>" +
  t.replace(/&/g, "&amp;").replace(/</g, "&lt;") + "</div>").join("");
for (const s of D.speeds) {
  const o = document.createElement("option"); o.value = s; o.textContent = s + "x";
  if (s === D.speed) o.selected = true;
  speedSelect.appendChild(o);
}
slider.max = N - 1;
slider.addEventListener("input", () => { frame = parseInt(slider.value, 10); if (playing) setPlaying(true); draw(); });
playButton.addEventListener("click", () => setPlaying(!playing));
speedSelect.addEventListener("change", () => { if (playing) setPlaying(true); });
follow.addEventListener("change", () => { cam.panX = cam.panY = 0; draw(); });
document.getElementById("reset").addEventListener("click", () => { resetView(); draw(); });
window.addEventListener("hashchange", () => { if (fromHash()) draw(); });
window.addEventListener("resize", resize);
window.addEventListener("keydown", e => {
  if (e.target.tagName === "SELECT") return;
  if (e.key === " ") { setPlaying(!playing); e.preventDefault(); }
  else if (e.key === "ArrowRight") { frame = Math.min(frame + 1, N - 1); draw(); e.preventDefault(); }
  else if (e.key === "ArrowLeft") { frame = Math.max(frame - 1, 0); draw(); e.preventDefault(); }
});
let drag = null;
canvas.addEventListener("pointerdown", e => { drag = {x: e.clientX, y: e.clientY, pan: e.shiftKey || e.button !== 0};
                                              canvas.setPointerCapture(e.pointerId); });
canvas.addEventListener("pointermove", e => {
  if (!drag) return;
  const dx = e.clientX - drag.x, dy = e.clientY - drag.y;
  drag.x = e.clientX; drag.y = e.clientY;
  if (drag.pan) { cam.panX += dx; cam.panY += dy; }
  else { cam.az -= dx * 0.01; cam.el = Math.max(-89 * DEG, Math.min(89 * DEG, cam.el + dy * 0.01)); }
  draw();
});
canvas.addEventListener("pointerup", () => { drag = null; });
canvas.addEventListener("contextmenu", e => e.preventDefault());
canvas.addEventListener("wheel", e => {   // zoom about the pointer: the point under it stays put
  e.preventDefault();
  const r = canvas.getBoundingClientRect(), k = Math.exp(-e.deltaY * 0.0015);
  const mx = e.clientX - r.left - W / 2 - cam.panX, my = e.clientY - r.top - H / 2 - cam.panY;
  cam.scale *= k; cam.panX -= mx * (k - 1); cam.panY -= my * (k - 1);
  draw();
}, {passive: false});
fromHash();
resize();
"""
