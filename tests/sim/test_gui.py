import json
import os
import shutil
import subprocess
import sys
import time

import pytest

from romannet.cli import main

RENDER = ["render", "--objects", "2", "--set", "sim.camera.width=64", "--set", "sim.camera.height=48"]


def test_gui_without_a_display_is_refused_in_one_line(tmp_path, capsys, monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.setattr(sys, "platform", "linux")
    for command in (RENDER, ["evaluate", "--task", "clutter-removal", "--policy", "random", "--runs", "1"],
                    ["show", "--task", "clutter-removal", "--policy", "random", "--out", str(tmp_path / "e.gif")],
                    ["train", "--task", "clutter-removal", "--iterations", "1"]):
        assert main([*command, "--out", str(tmp_path / "out"), "--gui"] if "--out" not in command
                    else [*command, "--gui"]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert err == ["romannet: error: --gui: no display found (DISPLAY is not set); run without --gui, or under "
                       "Xvfb"]


@pytest.mark.skipif(shutil.which("Xvfb") is None, reason="Xvfb is not installed")
def test_gui_opens_pybullets_viewer_under_xvfb(tmp_path):
    display = f":{90 + os.getpid() % 100}"
    server = subprocess.Popen(["Xvfb", display, "-screen", "0", "640x480x24", "-nolisten", "tcp"],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        time.sleep(1.5)
        assert server.poll() is None, "Xvfb did not start"
        out = tmp_path / "scene"
        environment = {**os.environ, "DISPLAY": display}
        code = ("import pybullet, sys; import romannet.sim.scene as scene; connect = pybullet.connect; "
                "modes = []; pybullet.connect = lambda mode: modes.append(mode) or connect(mode); "
                "from romannet.cli import main; status = main(sys.argv[1:]); "
                "print('modes', modes == [pybullet.GUI]); sys.exit(status)")
        done = subprocess.run([sys.executable, "-c", code, *RENDER, "--out", str(out), "--gui"], env=environment,
                              capture_output=True, text=True, timeout=120)
        assert done.returncode == 0, done.stderr[-2000:]
        assert "modes True" in done.stdout and "rendered 2 objects" in done.stdout
        assert json.loads((out / "config.json").read_text())["sim"]["physics"]["gui"] is False
    finally:
        server.terminate()
        server.wait(timeout=10)
