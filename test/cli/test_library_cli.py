"""``spejbl-gait library``: a finished library is resumed without a cluster and reported."""

import json

import yaml

from spejbl_gait_planner.cli.main import main
from spejbl_gait_planner.errors import EXIT_BAD_INPUT, EXIT_OK
from spejbl_gait_planner.library.store import IndexWriter, write_manifest

from library_helpers import GRID, synthetic_entries, synthetic_spec


def _library(tmp_path):
    spec = synthetic_spec()
    out = tmp_path / "library"
    write_manifest(out, spec)
    writer = IndexWriter(out, [])
    for entry in synthetic_entries(spec, infeasible=("gait_vx0.30_vy+0.00_wz+0.20",)):
        writer.write(entry)
    writer.close()
    path = tmp_path / "library.yaml"
    path.write_text(yaml.safe_dump(GRID))
    return path, out


def test_a_complete_library_is_reported_with_its_figure_and_infeasible_entries(
        tmp_path, capsys):
    path, out = _library(tmp_path)
    assert main(["library", str(path), "--out", str(out), "--resume"]) == EXIT_OK
    printed = capsys.readouterr()
    assert "gaits: 8 of 9 verified feasible" in printed.out
    assert "infeasible: gait_vx0.30_vy+0.00_wz+0.20" in printed.out
    assert "nothing left to plan" in printed.err
    assert (out / "figures" / "command_region.png").is_file()
    assert "gait_vx0.30_vy+0.00_wz+0.20" in (out / "report.txt").read_text()
    assert json.loads((out / "library.json").read_text())["format"].startswith("spejbl")


def test_an_existing_library_is_not_overwritten_and_bad_input_is_refused(tmp_path, capsys):
    path, out = _library(tmp_path)
    assert main(["library", str(path), "--out", str(out)]) == EXIT_BAD_INPUT
    assert "--resume" in capsys.readouterr().err
    assert main(["library", str(path), "--out", str(out), "--workers", "0"]) == EXIT_BAD_INPUT
    assert "'--workers'" in capsys.readouterr().err
    (out / "gaits" / "gait_vx0.10_vy+0.00_wz+0.00.npz").write_bytes(b"broken")
    assert main(["library", str(path), "--out", str(out), "--resume"]) == EXIT_BAD_INPUT
    assert "'gait_vx0.10_vy+0.00_wz+0.00'" in capsys.readouterr().err
