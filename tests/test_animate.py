"""The 3-D replay (tethersim.analysis.animate, `tethersim animate`) on synthetic result files (tests/synthetic_runs.py):
what it reads from the columns, the page it writes (self-contained, its data embedded), the GIF, the
one-line errors, and (slow, headless Chromium) what the page draws."""
from __future__ import annotations

import json
import math
import re
import subprocess
from pathlib import Path

import numpy as np
import pytest
from test_cli import one_line_error as cli_one_line_error
from synthetic_runs import CURRENT, TETHER_POINT, pose_at, write_run

from tethersim.analysis import animate
from tethersim import cli
from tethersim.master.results import CsvRecorder, read_csv
from tethersim.cores.vehicle import rotation_matrix

CHROMIUM = Path("/usr/bin/chromium")
WINDOW = (1000, 700)            # [px] the screenshots' window
BAR = 44                        # [px] the control bar under the canvas (#bar in the page)
LEGEND_WIDTH = 130              # [px] the colour legend at the right edge, left out where the cable is looked for


@pytest.fixture
def run(tmp_path):
    return write_run(tmp_path / "run.csv")


def one_line_error(capsys, *argv, code=cli.EXIT_USAGE):
    """main(argv): the exit code and exactly one line on stderr, no traceback (test_cli's check); that line."""
    return cli_one_line_error(capsys, code, *argv)


def embedded(page: str) -> dict:
    return json.loads(re.search(r'<script id="replay-data" type="application/json">(.*?)</script>', page, re.S)
                      .group(1).replace("<\\/", "</"))


# -- what is read ---------------------------------------------------------------------------------------
def test_the_pose_and_tether_point_are_the_vehicles_columns(run):
    replay = animate.read_replay(run)
    header, data = read_csv(run)
    assert replay.vehicle == "vehicle" and replay.frames == len(data) == 201
    expected = np.array([pose_at(t) for t in data[:, 0]])
    assert np.allclose(replay.pose, expected, rtol=0, atol=1e-12)
    tether = np.array([p[:3] + rotation_matrix(*p[3:]) @ TETHER_POINT for p in expected])
    assert np.allclose(replay.tether, tether, rtol=0, atol=1e-12)
    assert replay.system == "Synthetic" and replay.step_size == 0.1 and replay.note is None


def test_the_vehicle_is_any_component_with_a_pose_and_vehicle_first_among_several(tmp_path):
    replay = animate.read_replay(write_run(tmp_path / "rov.csv", vehicle="rov", cable=False))
    assert replay.vehicle == "rov" and replay.cables == () and replay.tether is not None
    path = tmp_path / "two.csv"   # a second body with a pose (here a copy) does not take the vehicle's place
    header, data = read_csv(write_run(tmp_path / "base.csv", cable=False))
    extra = [c.replace("vehicle.", "buoy.") for c in header[1:]]
    recorder = CsvRecorder(path, [*extra, *header[1:]])
    for r in data:
        recorder.write((r[0], *(r[1:] + 1.0), *r[1:]))
    recorder.close()
    replay = animate.read_replay(path)
    assert replay.vehicle == "vehicle" and np.allclose(replay.pose, data[:, 1:7])


def test_the_rotation_is_fossens_zyx_as_the_vehicle_core_has_it():
    rng = np.random.default_rng(7)
    for phi, theta, psi in rng.uniform(-3, 3, size=(20, 3)):
        assert np.allclose(animate.rotation(phi, theta, psi), rotation_matrix(phi, theta, psi), atol=1e-15)
    # the box: the bow corners ahead along the heading, the keel (body z) down when level
    corners = animate.vehicle_box([1.0, 2.0, 3.0, 0.0, 0.0, math.pi / 2], (2.0, 1.0, 0.5))
    assert np.allclose(corners.mean(axis=0), [1, 2, 3])
    assert np.allclose(corners[:4, 1], 3.0) and np.allclose(corners[4:, 1], 1.0)     # bow to the east
    assert set(np.round(corners[:, 2], 12)) == {2.75, 3.25}


def test_a_cable_with_shape_columns_gives_its_points_and_tensions(run):
    replay = animate.read_replay(run)
    (cable,) = replay.cables
    header, data = read_csv(run)
    assert cable.component == "cable" and cable.shape_recorded and cable.points.shape == (201, 20, 3)
    col = {n: i for i, n in enumerate(header)}
    k = 57
    assert np.allclose(cable.points[k, 0], [data[k, col[f"cable.shape_{a}_1"]] for a in "xyz"])      # top first
    assert np.allclose(cable.points[k, -1], replay.tether[k])                                         # to the vehicle
    assert cable.tension.shape == (201, 20) and cable.tension[k, -1] == data[k, col["cable.shape_tension_20"]]
    assert np.array_equal(cable.end_tension, data[:, col["cable.end_tension"]])
    assert replay.tension_max() == pytest.approx(cable.tension.max())


def test_the_number_of_shape_points_comes_from_the_columns(tmp_path):
    (cable,) = animate.read_replay(write_run(tmp_path / "seven.csv", shape_points=7)).cables
    assert cable.points.shape[1] == 7 and cable.tension.shape[1] == 7
    (cable,) = animate.read_replay(write_run(tmp_path / "bare.csv", shape_points=5, tension=False)).cables
    assert cable.points.shape[1] == 5 and cable.tension is None
    assert cable.end_tension is not None            # the end_tension column still is
    payload = animate.replay_payload(animate.read_replay(tmp_path / "bare.csv"))
    assert any("tension along the cable was not recorded" in n for n in payload["notes"])


def test_without_shape_columns_the_cable_is_a_straight_line_from_its_top_to_the_tether_point(tmp_path):
    replay = animate.read_replay(write_run(tmp_path / "old.csv", shape_points=None))
    (cable,) = replay.cables
    assert not cable.shape_recorded and cable.points is None
    assert np.array_equal(cable.end, replay.tether)
    assert np.array_equal(cable.top, np.zeros((replay.frames, 3))) and "parameters cable.top_x" in cable.top_source
    payload = animate.replay_payload(replay)
    assert payload["cables"][0]["shape"] is None and payload["cables"][0]["top"] is not None
    assert any("shape was not recorded" in n for n in payload["notes"])
    # recorded top columns come first; without them or a JSON, the origin
    (cable,) = animate.read_replay(write_run(tmp_path / "top.csv", shape_points=None, top_columns=True)).cables
    assert cable.top_source == "the recorded cable.top_x/y/z"
    (tmp_path / "top.json").unlink()
    (tmp_path / "old.json").unlink()
    (cable,) = animate.read_replay(tmp_path / "old.csv").cables
    assert cable.top_source.startswith("the origin") and not cable.top.any()


def test_a_vehicle_only_run_has_no_cable(tmp_path):
    replay = animate.read_replay(write_run(tmp_path / "alone.csv", cable=False))
    assert replay.cables == () and replay.end_tension() is None and replay.tension_max() == 1.0
    page = (animate.write_html(tmp_path / "alone.csv")).read_text()
    assert embedded(page)["cables"] == []


def test_the_current_comes_from_the_overrides_the_parameters_or_recorded_columns(tmp_path):
    replay = animate.read_replay(write_run(tmp_path / "p.csv", current_in="parameters"))
    assert np.allclose(replay.current, np.tile(CURRENT, (replay.frames, 1)))
    path = write_run(tmp_path / "o.csv", current_in="overrides")
    meta = json.loads(path.with_suffix(".json").read_text())
    meta["parameters"]["current_x"] = 9.0           # overridden by --set current_x=0.3
    path.with_suffix(".json").write_text(json.dumps(meta))
    assert animate.read_replay(path).current[0, 0] == CURRENT[0]
    replay = animate.read_replay(write_run(tmp_path / "none.csv", current_in=None))
    assert replay.current is None and animate.replay_payload(replay)["current"] is None


# -- decimation and the embedded data ------------------------------------------------------------------
def test_decimation_keeps_every_kth_row_and_the_last():
    assert animate.decimated_rows(10, 3).tolist() == [0, 3, 6, 9]
    assert animate.decimated_rows(11, 3).tolist() == [0, 3, 6, 9, 10]
    assert animate.decimated_rows(5, 1).tolist() == [0, 1, 2, 3, 4]
    assert animate.decimated_rows(1, 4).tolist() == [0]
    for bad in (0, -2, 1.5, True, "2"):
        with pytest.raises(animate.AnimateError, match="every must be an integer >= 1"):
            animate.decimated_rows(10, bad)


def test_a_decimated_replay_has_those_rows(run):
    header, data = read_csv(run)
    replay = animate.read_replay(run, every=7)
    assert replay.rows.tolist() == list(range(0, 201, 7)) + [200]
    assert np.array_equal(replay.time, data[replay.rows, 0]) and replay.cables[0].points.shape[0] == replay.frames
    assert embedded(animate.write_html(run, every=7).read_text())["frames"] == replay.frames == 30


def test_the_channel_code_round_trips_to_its_quantum():
    rng = np.random.default_rng(3)
    values = np.column_stack([np.cumsum(rng.normal(0, 0.02, 500)), rng.uniform(-1e5, 1e5, 500), np.zeros(500)])
    encoded = animate.encode_channels(values, 1e-3)
    assert encoded["k"] == 3
    assert np.abs(animate.decode_channels(encoded, 500) - values).max() <= 0.5e-3 + 1e-9
    # a smooth channel costs about a byte a value: the reason for the code
    smooth = animate.encode_channels(values[:, :1], 1e-3)
    assert len(smooth["b64"]) < 1.4 * 500
    # NaN (a row a solve failed in) takes the last finite value before it: the page draws no gaps
    gappy = np.array([[np.nan], [1.0], [np.nan], [np.inf], [2.0]])
    assert animate.decode_channels(animate.encode_channels(gappy, 0.5), 5)[:, 0].tolist() == [1, 1, 1, 1, 2]


def test_the_page_embeds_the_run_and_loads_nothing(run):
    page = animate.write_html(run).read_text()
    assert run.with_suffix(".html").is_file()
    assert "http://" not in page and "https://" not in page
    assert not re.search(r"<script[^>]*\bsrc=|<link\b|@import|url\(|<iframe|<img", page, re.I)
    data = embedded(page)
    header, rows = read_csv(run)
    col = {n: i for i, n in enumerate(header)}
    n = data["frames"]
    pos = animate.decode_channels(data["vehicle"]["position"], n)
    assert np.abs(pos - rows[:, [col[f"vehicle.{a}"] for a in "xyz"]]).max() <= 0.5e-3 + 1e-9
    angles = animate.decode_channels(data["vehicle"]["angles"], n)
    assert np.abs(angles - rows[:, [col[f"vehicle.{a}"] for a in ("phi", "theta", "psi")]]).max() <= 0.5e-3 + 1e-9
    cable = data["cables"][0]
    shape = animate.decode_channels(cable["shape"], n).reshape(n, 20, 3)
    assert np.abs(shape[:, 4, 2] - rows[:, col["cable.shape_z_5"]]).max() <= 0.5e-2 + 1e-9
    tension = animate.decode_channels(cable["tension"], n)
    assert np.abs(tension[:, 19] - rows[:, col["cable.shape_tension_20"]]).max() <= 0.5e-2 + 1e-9
    assert data["vehicle"]["size"] == list(animate.VEHICLE_SIZE) and data["system"] == "Synthetic"
    assert np.allclose(animate.decode_channels(data["current"]["values"], n)[0], CURRENT)
    # compact: well under the CSV it comes from
    assert len(page) < 0.25 * run.stat().st_size


def test_the_page_takes_the_speed_and_the_vehicle_size(run, tmp_path):
    data = embedded(animate.write_html(run, tmp_path / "p.html", speed=3.0, vehicle_size=(1, 2, 0.5)).read_text())
    assert data["speed"] == 3.0 and 3.0 in data["speeds"] and data["vehicle"]["size"] == [1.0, 2.0, 0.5]
    with pytest.raises(animate.AnimateError, match="speed must be a number > 0"):
        animate.write_html(run, speed=0)
    with pytest.raises(animate.AnimateError, match="vehicle size must be three lengths"):
        animate.write_html(run, vehicle_size=(1, -2, 3))


def test_a_cut_run_says_so_in_the_page(run):
    meta = json.loads(run.with_suffix(".json").read_text())
    meta.update(status="failed", end_time=12.0, error="FMU 'cable' returned Error")
    run.with_suffix(".json").write_text(json.dumps(meta))
    notes = embedded(animate.write_html(run).read_text())["notes"]
    assert any("is cut" in n and "returned Error" in n for n in notes)


# -- the GIF -------------------------------------------------------------------------------------------
def vehicle_pixels(rgb: np.ndarray) -> np.ndarray:
    """(k, 2) row, column of the pixels in the vehicle's yellows (VEHICLE_COLOUR and the page's shades of
    its faces, #d9a900 to #ffe066); nothing else drawn is that yellow (the tension scale has no yellow)."""
    r, g, b = (rgb[..., k].astype(int) for k in range(3))
    return np.argwhere((r > 200) & (g > 165) & (b < 110))


def test_the_gif_has_its_frames_and_the_vehicle_moves_in_them(run):
    from PIL import Image

    gif = animate.write_gif(run)
    assert gif == run.with_suffix(".gif")
    with Image.open(gif) as im:
        assert im.size == (640, 480)
        # 201 rows, at most MAX_GIF_FRAMES: every 2nd row and the last
        assert im.n_frames == len(animate.decimated_rows(201, 2)) == 101
        frames = []
        for k in (0, im.n_frames - 1):
            im.seek(k)
            frames.append(np.asarray(im.convert("RGB")))
        assert im.info["duration"] == 100      # 10 frames a second without a speed
    first, last = (vehicle_pixels(f) for f in frames)
    assert len(first) and len(last)
    moved = np.linalg.norm(last.mean(axis=0) - first.mean(axis=0))
    assert moved > 30, moved      # 20 m north: about a third of the axes across
    for (r, c) in (first.mean(axis=0).astype(int), last.mean(axis=0).astype(int)):   # the frames differ there
        assert np.any(frames[0][r - 6:r + 7, c - 6:c + 7] != frames[1][r - 6:r + 7, c - 6:c + 7])


def test_the_gif_plays_at_the_speed_asked(run, tmp_path):
    from PIL import Image

    gif = animate.write_gif(run, tmp_path / "fast.gif", every=20, speed=4.0)
    with Image.open(gif) as im:
        assert im.n_frames == 11
        durations = []
        for k in range(im.n_frames):
            im.seek(k)
            durations.append(im.info["duration"])
    assert durations == [500] * 11      # 20 rows of 0.1 s at 4x real time


def test_a_600_s_run_gives_at_most_150_gif_frames():
    times = np.arange(12001) * 0.05
    every = animate.gif_every(times)
    assert len(animate.decimated_rows(len(times), every)) <= animate.MAX_GIF_FRAMES
    assert len(animate.decimated_rows(len(times), every - 1)) > animate.MAX_GIF_FRAMES
    # asked to play at 100x real time, 10 frames a second: a frame every 10 s of the run
    assert animate.gif_every(times, speed=100.0) == 200
    assert animate.gif_durations([0.0, 1.0, 1.5], 10.0) == [100, 50, 50]
    assert animate.gif_durations([0.0, 0.001], 10.0) == [20, 20]     # GIF_MIN_DURATION


# -- the command line ---------------------------------------------------------------------------------
def test_animate_writes_the_page_beside_the_results_and_a_gif_when_asked(run, tmp_path, capsys):
    assert cli.main(["animate", str(run)]) == cli.EXIT_OK
    assert f"replay: {run.with_suffix('.html')}" in capsys.readouterr().out
    out, gif = tmp_path / "pages" / "r.html", tmp_path / "r.gif"
    assert cli.main(["animate", str(run), "-o", str(out), "--gif", str(gif), "--every", "10", "--speed", "2",
                     "--vehicle-size", "1", "0.5", "0.25"]) == cli.EXIT_OK
    stdout = capsys.readouterr().out
    assert f"replay: {out}" in stdout and f"gif: {gif}" in stdout
    data = embedded(out.read_text())
    assert data["frames"] == 21 and data["speed"] == 2.0 and data["vehicle"]["size"] == [1.0, 0.5, 0.25]


@pytest.mark.parametrize("argv, message", [
    (["--every", "0"], "argument --every: must be >= 1, got 0"),
    (["--every", "two"], "argument --every: 'two' is not a whole number"),
    (["--speed", "-1"], "argument --speed: must be > 0"),
    (["--vehicle-size", "1", "0", "1"], "argument --vehicle-size: must be > 0"),
])
def test_bad_options_give_one_line(run, capsys, argv, message):
    assert message in one_line_error(capsys, "animate", str(run), *argv)


def test_bad_files_give_one_line(tmp_path, capsys):
    # exit 1, as every command answers a bad file (2 is a bad command line)
    assert "results file not found" in one_line_error(capsys, "animate", str(tmp_path / "nothing.csv"), code=cli.EXIT_ERROR)
    (tmp_path / "notes.csv").write_text("time,vehicle.x\n0,not a number\n")
    assert "not a results CSV" in one_line_error(capsys, "animate", str(tmp_path / "notes.csv"), code=cli.EXIT_ERROR)
    (tmp_path / "cable.csv").write_text("time,cable.end_tension,vehicle.x\n0,1,2\n0.1,1,2\n")
    line = one_line_error(capsys, "animate", str(tmp_path / "cable.csv"), code=cli.EXIT_ERROR)
    assert line.startswith("tethersim: error: ") and "no vehicle pose columns" in line
    (tmp_path / "empty.csv").write_text("time,vehicle.x\n")
    assert "no rows to replay" in one_line_error(capsys, "animate", str(tmp_path / "empty.csv"), code=cli.EXIT_ERROR)
    (tmp_path / "x.csv").write_text("t,vehicle.x\n0,1\n")
    assert "first column must be 'time'" in one_line_error(capsys, "animate", str(tmp_path / "x.csv"), code=cli.EXIT_ERROR)


# -- the page in a browser ---------------------------------------------------------------------------------
def screenshot(page: Path, t: float, png: Path) -> np.ndarray:
    """The page at #t=<t> in headless Chromium, (H, W, 3) RGB."""
    from PIL import Image

    subprocess.run([str(CHROMIUM), "--headless", "--disable-gpu", "--no-sandbox", "--hide-scrollbars",
                    f"--screenshot={png}", f"--window-size={WINDOW[0]},{WINDOW[1]}", f"{page.as_uri()}#t={t:g}"],
                   check=True, capture_output=True, timeout=120)
    with Image.open(png) as im:
        return np.asarray(im.convert("RGB"))


def tension_pixels(rgb: np.ndarray, tolerance: float = 22.0) -> int:
    """How many pixels of the canvas, left of the legend, are in the colours of the tension scale."""
    from matplotlib.colors import LinearSegmentedColormap

    cmap = LinearSegmentedColormap.from_list("tension", animate.TENSION_COLOURS)
    scale = cmap(np.linspace(0, 1, 64))[:, :3] * 255
    area = rgb[:WINDOW[1] - BAR, :WINDOW[0] - LEGEND_WIDTH].reshape(-1, 3).astype(float)
    near = np.zeros(len(area), bool)
    for colour in scale:
        near |= np.linalg.norm(area - colour, axis=1) < tolerance
    return int(near.sum())


@pytest.mark.slow
@pytest.mark.skipif(not CHROMIUM.is_file(), reason=f"no headless browser: {CHROMIUM} is not installed "
                                                   "(Debian: apt-get install chromium)")
def test_the_page_draws_the_frame_of_its_url_in_a_browser(tmp_path):
    """Opened at #t=2 and #t=18 (the vehicle 16 m further north), with no click: the vehicle's box is
    drawn and has moved to the right (north is to the right in the first view), the images differ where
    it was and where it is, and the cable is drawn in the tension colours; the same run without its shape
    shows no tension colours (the dashed line is grey)."""
    page = animate.write_html(write_run(tmp_path / "run.csv"))
    early, late = screenshot(page, 2.0, tmp_path / "t2.png"), screenshot(page, 18.0, tmp_path / "t18.png")
    assert early.shape == late.shape == (WINDOW[1], WINDOW[0], 3)
    a, b = vehicle_pixels(early[:WINDOW[1] - BAR]), vehicle_pixels(late[:WINDOW[1] - BAR])
    assert len(a) >= 10 and len(b) >= 10, (len(a), len(b))     # a real-size box: 7 px long here
    ca, cb = a.mean(axis=0), b.mean(axis=0)
    assert cb[1] - ca[1] > 100, (ca, cb)
    for r, c in (ca.astype(int), cb.astype(int)):
        assert np.any(early[r - 8:r + 9, c - 8:c + 9] != late[r - 8:r + 9, c - 8:c + 9])
    assert tension_pixels(early) > 150 and tension_pixels(late) > 150
    straight = animate.write_html(write_run(tmp_path / "old.csv", shape_points=None))
    assert tension_pixels(screenshot(straight, 2.0, tmp_path / "old.png")) < 10


def devtools_session(page: Path, script):
    """Open page in headless Chromium driven over its DevTools protocol (tornado's websocket client) and
    run `await script(evaluate, mouse, key)`: evaluate(js) -> its value, mouse(type, x, y, **kw), key(name,
    code). Returns (script's result, the page's uncaught exceptions and console errors)."""
    import asyncio
    import socket
    import time
    import urllib.request

    from tornado.websocket import websocket_connect

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    proc = subprocess.Popen([str(CHROMIUM), "--headless", "--disable-gpu", "--no-sandbox",
                             f"--remote-debugging-port={port}", f"--window-size={WINDOW[0]},{WINDOW[1]}", "about:blank"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 30
        while True:
            try:
                targets = json.loads(urllib.request.urlopen(f"http://127.0.0.1:{port}/json/list", timeout=2).read())
                url = next(t["webSocketDebuggerUrl"] for t in targets if t["type"] == "page")
                break
            except (OSError, StopIteration):
                if time.monotonic() > deadline:
                    raise
                time.sleep(0.1)

        async def session():
            ws = await websocket_connect(url, max_message_size=1 << 28)
            ids, problems = [0], []

            async def call(method, **params):
                ids[0] += 1
                ws.write_message(json.dumps({"id": ids[0], "method": method, "params": params}))
                while True:
                    msg = json.loads(await ws.read_message())
                    if msg.get("id") == ids[0]:
                        return msg.get("result", {})
                    if msg.get("method") == "Runtime.exceptionThrown" or (
                            msg.get("method") == "Runtime.consoleAPICalled" and msg["params"]["type"] == "error"):
                        problems.append(msg["params"])

            async def evaluate(js):
                return (await call("Runtime.evaluate", expression=js, returnByValue=True))["result"].get("value")

            async def mouse(kind, x, y, **kw):
                await call("Input.dispatchMouseEvent", type=kind, x=x, y=y, **kw)

            async def key(name, code):
                await call("Input.dispatchKeyEvent", type="keyDown", key=name, code=name, windowsVirtualKeyCode=code)

            await call("Runtime.enable")
            await call("Page.enable")
            await call("Page.navigate", url=page.as_uri())
            for _ in range(100):   # until the page's script has run
                if await evaluate("typeof N === 'number' && W > 0"):
                    break
                await asyncio.sleep(0.05)
            result = await script(evaluate, mouse, key)
            await evaluate("0")    # collect what the last actions logged
            ws.close()
            return result, problems

        return asyncio.run(session())
    finally:
        proc.terminate()
        proc.wait(timeout=30)


@pytest.mark.slow
@pytest.mark.skipif(not CHROMIUM.is_file(), reason=f"no headless browser: {CHROMIUM} is not installed "
                                                   "(Debian: apt-get install chromium)")
def test_the_page_plays_orbits_zooms_and_steps_in_a_browser(tmp_path):
    """The controls, driven as a user would: play advances the time at the chosen speed, pause holds it, a
    drag orbits, the wheel zooms, the arrow key steps a frame, a new #t= jumps there; no script error."""
    pytest.importorskip("tornado")
    import asyncio

    page = animate.write_html(write_run(tmp_path / "run.csv", duration=60.0))

    async def script(evaluate, mouse, key):
        seen = {"t0": await evaluate("T[frame]")}
        await evaluate("document.getElementById('play').click()")
        await asyncio.sleep(1.0)
        seen["played_1x"] = await evaluate("T[frame]")
        await evaluate("speedSelect.value = '10'; speedSelect.dispatchEvent(new Event('change'))")
        await asyncio.sleep(1.0)
        seen["played_10x"] = await evaluate("T[frame]")
        await evaluate("document.getElementById('play').click()")
        held = await evaluate("T[frame]")
        await asyncio.sleep(0.4)
        seen["paused"] = (held, await evaluate("T[frame]"), await evaluate("playButton.textContent"))
        az = await evaluate("cam.az")
        await mouse("mousePressed", 500, 300, button="left", buttons=1, clickCount=1)
        await mouse("mouseMoved", 600, 320, button="left", buttons=1)
        await mouse("mouseReleased", 600, 320, button="left", buttons=0, clickCount=1)
        seen["orbit"] = (az, await evaluate("cam.az"))
        scale = await evaluate("cam.scale")
        await mouse("mouseWheel", 500, 300, deltaX=0, deltaY=-300)
        seen["zoom"] = (scale, await evaluate("cam.scale"))
        frame = await evaluate("frame")
        await key("ArrowRight", 39)
        seen["step"] = (frame, await evaluate("frame"))
        await evaluate("location.hash = '#t=42.5'")
        await asyncio.sleep(0.3)
        seen["hash"] = await evaluate("T[frame]")
        return seen

    seen, problems = devtools_session(page, script)
    assert not problems, problems
    assert seen["t0"] == 0.0
    assert 0.5 <= seen["played_1x"] <= 2.0, seen              # about 1 s of run in 1 s
    assert 8.0 <= seen["played_10x"] - seen["played_1x"] <= 14.0, seen     # about 10 s more at 10x
    held, later, label = seen["paused"]
    assert held == later and label == "play"
    assert seen["orbit"][1] == pytest.approx(seen["orbit"][0] - 1.0)        # 100 px to the right: 1 rad
    assert seen["zoom"][1] > 1.3 * seen["zoom"][0]
    assert seen["step"][1] == seen["step"][0] + 1
    assert seen["hash"] == pytest.approx(42.5)
