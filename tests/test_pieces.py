"""The record of finished pieces: reuse, outputs that changed, and records of the wrong shape."""

from __future__ import annotations

import json
import re

import pytest

from usv_mujoco.experiments.runs.pieces import Pieces


def _made(tmp_path, calls: list[str], text: str = "result"):
    """A piece writing ``out.json`` and counting its runs in ``calls``."""
    def make() -> int:
        calls.append(text)
        (tmp_path / "out.json").write_text(json.dumps(text))
        return len(calls)

    return make


def test_a_finished_piece_is_reused_by_a_new_record(tmp_path):
    calls: list[str] = []
    make = _made(tmp_path, calls)
    assert Pieces(tmp_path / "pieces.json").run("p", {"n": 1}, [tmp_path / "out.json"], make) == 1
    again = Pieces(tmp_path / "pieces.json")
    assert again.run("p", {"n": 1}, [tmp_path / "out.json"], make) == 1 and calls == ["result"]
    assert again.walls["p"][1] is True
    assert again.run("p", {"n": 2}, [tmp_path / "out.json"], make) == 2  # settings changed


@pytest.mark.parametrize(("damage", "reason"), [
    (lambda out: out.write_text('{"trunc'), "was changed or replaced since it was made"),
    (lambda out: out.write_text('"another piece\'s"'), "was changed or replaced"),
    (lambda out: out.unlink(), "is missing"),
])
def test_a_piece_whose_output_changed_is_redone_saying_so(tmp_path, capsys, damage, reason):
    calls: list[str] = []
    out = tmp_path / "out.json"
    Pieces(tmp_path / "pieces.json").run("evaluate/x", {}, [out], _made(tmp_path, calls))
    damage(out)
    pieces = Pieces(tmp_path / "pieces.json")
    assert pieces.run("evaluate/x", {}, [out], _made(tmp_path, calls)) == 2
    err = capsys.readouterr().err
    assert re.fullmatch(rf".*pieces.json: redoing piece 'evaluate/x': its output .*out.json "
                        rf"{reason}.*\n", err), err
    assert json.loads(out.read_text()) == "result" and pieces.walls["evaluate/x"][1] is False


def test_a_record_without_output_digests_is_redone(tmp_path, capsys):
    (tmp_path / "out.json").write_text("1")
    record = {"p": {"settings": {}, "wall_s": 1.0, "result": None}}
    (tmp_path / "pieces.json").write_text(json.dumps(record))
    calls: list[str] = []
    Pieces(tmp_path / "pieces.json").run("p", {}, [tmp_path / "out.json"], _made(tmp_path, calls))
    assert calls and "recorded without the digests of its outputs" in capsys.readouterr().err


@pytest.mark.parametrize(("text", "message"), [
    ("[]", r"pieces.json: expected a JSON object of finished pieces by name, got list"),
    ('{"p": 5}', r"pieces.json: piece 'p': expected a JSON object holding 'settings', got 5"),
    ('{"p": {"settings": {}}}', r"pieces.json: piece 'p': field 'wall_s' is missing"),
    ('{"p": {"settings": [], "wall_s": 1}}', r"piece 'p': field 'settings' must be a JSON obj"),
    ('{"p": {"settings": {}, "wall_s": "1"}}', r"piece 'p': field 'wall_s' must be a number"),
    ('{"p": {"settings": {}, "wall_s": 1, "outputs": [1]}}', r"field 'outputs' must be a JSON"),
    ('{"p": {"settings": {', r"pieces.json is not valid JSON \(Expecting"),
])
def test_a_record_of_the_wrong_shape_is_one_line_naming_file_and_field(tmp_path, text, message):
    (tmp_path / "pieces.json").write_text(text)
    with pytest.raises(ValueError, match=message) as info:
        Pieces(tmp_path / "pieces.json")
    assert str(tmp_path / "pieces.json") in str(info.value) and "\n" not in str(info.value)
