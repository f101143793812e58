"""``arthroplan hip forces``: its flags, outputs, usage errors (exit status 2)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from engine.cli import main
from engine.hip.readers import read_frames_csv


def test_forces_with_measured_grf_writes_frames_and_json(gait_dir, tmp_path, capsys):
    frames, out_json = tmp_path / "frames.csv", tmp_path / "run.json"
    status = main([
        "hip", "forces", "--motion", str(gait_dir / "subject01_walk1_ik.mot"),
        "--grf", str(gait_dir / "subject01_walk1_grf.mot"), "--grf-setup", str(gait_dir / "subject01_walk1_grf.xml"),
        "--model", str(gait_dir / "subject01_simbody.osim"), "--side", "right",
        "--frames", str(frames), "--json", str(out_json), "--mot", str(tmp_path / "t.mot"), "--osim", str(tmp_path / "m.osim"),
    ])  # fmt: skip
    assert status == 0
    motion = read_frames_csv(frames)
    assert motion.n_frames == 121  # 0.5–2.5 s: where the force plates have data
    assert json.loads(out_json.read_text())["grf_source"] == "measured"
    assert (tmp_path / "m.osim").read_text().startswith("<?xml")
    assert "peak hip force" in capsys.readouterr().out


def test_forces_without_force_plates_on_a_scaled_model(gait_dir, tmp_path):
    frames = tmp_path / "frames.csv"
    status = main(["hip", "forces", "--motion", str(gait_dir / "subject01_walk1_ik.mot"), "--height", "1.80",
                   "--mass", "72.6", "--frames", str(frames)])  # fmt: skip
    assert status == 0
    motion = read_frames_csv(frames)
    assert np.isfinite(motion.force_on_head_femur_N).all()
    assert motion.body_weight_N == pytest.approx(72.6 * 9.80665, rel=1e-6)


@pytest.mark.parametrize(
    "extra, message",
    [
        ([], "--height and --mass"),
        (["--height", "180", "--mass", "70"], "--height must be within"),
        (["--height", "1.8", "--mass", "70", "--grf", "x.mot"], "--grf and --grf-setup"),
    ],
)
def test_usage_errors_exit_2(gait_dir, tmp_path, capsys, extra, message):
    argv = [
        "hip",
        "forces",
        "--motion",
        str(gait_dir / "subject01_walk1_ik.mot"),
        "--frames",
        str(tmp_path / "f.csv"),
    ]
    assert main(argv + extra) == 2
    assert message in capsys.readouterr().err


def test_unmappable_motion_exits_2_naming_coordinates(tmp_path, capsys):
    path = tmp_path / "partial.mot"
    path.write_text(
        "x\nversion=1\ninDegrees=yes\nendheader\ntime\thip_flexion_r\n0\t10\n0.01\t11\n0.02\t12\n"
    )
    status = main(
        [
            "hip",
            "forces",
            "--motion",
            str(path),
            "--height",
            "1.7",
            "--mass",
            "70",
            "--frames",
            str(tmp_path / "f.csv"),
        ]
    )
    assert status == 2
    assert "pelvis_tilt" in capsys.readouterr().err


def test_balance_flag_selects_the_static_optimisation(gait_dir, tmp_path):
    """--balance hip: thesis eq. 3.14 (the 23 hip units of recorded motions: the thesis's 21 with glmax as
    its three bundles); default: hip + knee + ankle (38 muscles)."""
    runs = {}
    for balance in ("hip", "leg"):
        out = tmp_path / f"{balance}.json"
        status = main([
            "hip", "forces", "--motion", str(gait_dir / "subject01_walk1_ik.mot"),
            "--grf", str(gait_dir / "subject01_walk1_grf.mot"), "--grf-setup", str(gait_dir / "subject01_walk1_grf.xml"),
            "--model", str(gait_dir / "subject01_simbody.osim"), "--balance", balance,
            "--frames", str(tmp_path / f"{balance}.csv"), "--json", str(out),
        ])  # fmt: skip
        assert status == 0
        runs[balance] = json.loads(out.read_text())
    assert runs["hip"]["static_optimisation_balance"] == "hip" and len(runs["hip"]["muscle_names"]) == 23
    assert runs["leg"]["static_optimisation_balance"] == "leg" and len(runs["leg"]["muscle_names"]) == 38
    assert "vaslat" in runs["leg"]["muscle_names"]


def _runs_with(gait_dir, tmp_path, flag: str, values: tuple[str, ...]) -> dict[str, dict]:
    """The walk through ``arthroplan hip forces --model ...`` once per value of ``flag``: JSON outputs."""
    runs = {}
    for value in values:
        out = tmp_path / f"{value}.json"
        status = main([
            "hip", "forces", "--motion", str(gait_dir / "subject01_walk1_ik.mot"),
            "--model", str(gait_dir / "subject01_simbody.osim"), flag, value,
            "--frames", str(tmp_path / f"{value}.csv"), "--json", str(out),
        ])  # fmt: skip
        assert status == 0
        runs[value] = json.loads(out.read_text())
    return runs


def test_strengths_flag_selects_the_muscle_strengths(gait_dir, tmp_path):
    """Default: F_max from --model's muscles (gait2392 here); --strengths generic: Rajagopal's."""
    runs = _runs_with(gait_dir, tmp_path, "--strengths", ("model", "generic"))
    assert runs["model"]["static_optimisation_strengths"] == "model"
    assert runs["generic"]["static_optimisation_strengths"] == "generic"
    assert runs["model"]["hip_force_on_head_femur_N"] != runs["generic"]["hip_force_on_head_femur_N"]


def test_muscle_paths_flag_selects_the_geometry(gait_dir, tmp_path):
    """Default: --model's own via-point paths (gait2392); --muscle-paths fit: the engine's fit."""
    runs = _runs_with(gait_dir, tmp_path, "--muscle-paths", ("model", "fit"))
    assert runs["model"]["muscle_geometry"] == "model" and runs["fit"]["muscle_geometry"] == "fit"
    assert any("muscle paths from the model" in n for n in runs["model"]["notes"])
    assert runs["model"]["hip_force_on_head_femur_N"] != runs["fit"]["hip_force_on_head_femur_N"]
