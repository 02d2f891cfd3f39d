"""The command line: summaries, stills, stance reports, and one-line errors with exit code 2."""

import json
import os
import subprocess
import sys

import pytest

from arrl.cli.main import main


def run_cli(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_model_json(capsys):
    code, out, _ = run_cli(capsys, "model", "--json")
    summary = json.loads(out)
    assert code == 0
    assert summary["n_actuated_joints"] == 12 and len(summary["joint_names"]) == 12
    for key in ("total_mass", "joint_ranges", "torque_limits", "stick", "gamma", "a", "b", "c", "l"):
        assert key in summary
    assert summary["max_leg_length"] == pytest.approx(0.409, abs=1e-3)


def test_stand_json(capsys):
    code, out, _ = run_cli(capsys, "stand", "--mode", "quadruped", "--seconds", "2", "--seed", "3", "--json")
    result = json.loads(out)
    assert code == 0 and result["fell"] is False
    assert set(result["max_abs_tau"]) == set(result["torque_limits"])
    assert result["height"] == pytest.approx(result["target_height"], abs=0.015)  # settles near the stance
    assert max(result["max_abs_roll"], result["max_abs_pitch_error"]) < 0.02
    assert result["feet_in_contact"] == [True] * 4 and result["sticks_in_contact"] == [False, False]
    assert all(result["max_abs_tau"][j] <= result["torque_limits"][j] for j in result["torque_limits"])
    assert result["torque_within_limits"]


def test_stand_is_deterministic(capsys):
    first = run_cli(capsys, "stand", "--seconds", "1", "--seed", "5", "--json")[1]
    second = run_cli(capsys, "stand", "--seconds", "1", "--seed", "5", "--json")[1]
    assert first == second


@pytest.mark.parametrize("pose", ["quadruped", "biped"])
def test_render_writes_a_png(capsys, tmp_path, pose):
    out = tmp_path / f"{pose}.png"
    code, _, _ = run_cli(capsys, "render", "--pose", pose, "--out", str(out), "--width", "160", "--height", "120")
    assert code == 0
    import imageio.v3 as iio

    image = iio.imread(out)
    assert image.shape == (120, 160, 3) and image.std() > 10  # not a blank frame


@pytest.mark.parametrize(
    "argv",
    [
        ["render", "--pose", "tripod", "--out", "x.png"],
        ["stand", "--seconds", "-1"],
        ["stand", "--seconds", "abc"],
        ["render", "--out", "/no/such/folder/x.png"],
        ["render", "--out", "picture.jpg"],
        ["no-such-command"],
    ],
)
def test_bad_arguments_give_one_line_and_exit_2(capsys, argv):
    code, out, err = run_cli(capsys, *argv)
    assert code == 2
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert err.startswith("arrl: error:")


def test_unwritable_output_path(capsys, tmp_path):
    locked = tmp_path / "locked"
    locked.mkdir()
    locked.chmod(0o500)
    try:
        if os.access(locked, os.W_OK):  # root ignores permission bits
            pytest.skip("running as a user who can write anywhere")
        code, _, err = run_cli(capsys, "render", "--out", str(locked / "x.png"))
        assert code == 2 and "permission" in err
    finally:
        locked.chmod(0o700)


def test_console_script_is_installed():
    result = subprocess.run([sys.executable, "-m", "arrl.cli.main", "stand", "--seconds", "-2"],
                            capture_output=True, text=True)
    assert result.returncode == 2 and result.stderr.count("\n") == 1


def test_tables_print_lists_that_look_like_markup(capsys):
    from arrl.cli.common import emit

    emit({"fell": [False, True]}, as_json=False)
    assert "[false, true]" in capsys.readouterr().out
