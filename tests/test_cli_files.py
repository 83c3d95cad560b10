"""Every command line entry point, given a file it cannot use: one line naming the file, exit 2.

Missing files, folders instead of files (and the reverse), truncated or foreign ``.npz`` files,
YAML that does not parse or is not text, files that are not SQLite databases and databases of
another schema.
"""

from __future__ import annotations

import sqlite3

import numpy as np
import pytest

from robust_centroidal.cli import main


@pytest.fixture(scope="module")
def bad(tmp_path_factory):
    """A folder of unusable files, by name."""
    root = tmp_path_factory.mktemp("bad")
    np.savez(root / "full.npz", q=np.random.default_rng(0).random((200, 19)))
    data = (root / "full.npz").read_bytes()
    (root / "truncated.npz").write_bytes(data[: len(data) // 2])
    damaged = bytearray(data)
    damaged[len(data) // 2 : len(data) // 2 + 16] = b"0123456789abcdef"
    (root / "damaged.npz").write_bytes(bytes(damaged))
    (root / "text.npz").write_text("not an archive\n")
    np.save(root / "array.npy", np.zeros(3))
    (root / "array.npy").rename(root / "npy.npz")
    np.savez(root / "centroidal.npz", x=np.zeros(3))
    for name in ("folder.npz", "folder.yaml", "folder.sqlite"):
        (root / name).mkdir()
    (root / "broken.yaml").write_text("gait: [1, 2\n")
    (root / "binary.yaml").write_bytes(b"\xff\xfe\x00\x81binary")
    (root / "notdb.sqlite").write_text("hello, not a database\n")
    con = sqlite3.connect(root / "foreign.sqlite")
    con.execute("CREATE TABLE orders (id INTEGER, item TEXT)")
    con.commit()
    con.close()
    con = sqlite3.connect(root / "othertrials.sqlite")
    con.execute("CREATE TABLE trials (id INTEGER, score REAL)")
    con.commit()
    con.close()
    (root / "afile").write_text("x")
    return root


def _one_line_error(capsys, code: int, name: str) -> str:
    err = capsys.readouterr().err
    assert code == 2, err
    assert "Traceback" not in err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), err
    assert name in lines[0], err
    return lines[0]


@pytest.mark.parametrize(
    ("name", "message"),
    [
        ("missing.npz", "does not exist"),
        ("folder.npz", "is a folder, not a file"),
        ("truncated.npz", "is not an .npz file"),  # the zipfile.BadZipFile
        ("damaged.npz", "cannot be read"),
        ("text.npz", "is not an .npz file"),
        ("npy.npz", "is not an .npz file"),
        ("centroidal.npz", "no whole-body keys"),
    ],
)
def test_simulate_bad_plan_file(bad, capsys, name, message):
    code = main(["simulate", str(bad / name), "--out", str(bad / "t.npz")])
    assert message in _one_line_error(capsys, code, name)


@pytest.mark.parametrize(
    ("name", "message"),
    [
        ("missing.yaml", "does not exist"),
        ("folder.yaml", "is a folder, not a file"),
        ("broken.yaml", "not valid YAML"),
        ("binary.yaml", "is not a text (UTF-8 YAML) file"),
    ],
)
@pytest.mark.parametrize("command", ["plan", "campaign"])
def test_plan_and_campaign_bad_yaml(bad, capsys, command, name, message):
    if command == "plan":
        argv = ["plan", "--config", str(bad / name), "--out", str(bad / "p.npz")]
    else:
        argv = ["campaign", str(bad / name), "--out", str(bad / "c.sqlite")]
    assert message in _one_line_error(capsys, main(argv), name)


DATABASES = [
    ("missing.sqlite", "does not exist"),
    ("folder.sqlite", "is a folder, not a file"),
    ("notdb.sqlite", "cannot be used as a campaign database (SQLite: file is not a database)"),
    ("text.npz", "cannot be used as a campaign database"),
    ("foreign.sqlite", "is not a campaign database: it holds the tables orders"),
    ("othertrials.sqlite", "its table trials lacks the column(s) campaign, gait"),
]


@pytest.mark.parametrize(("name", "message"), DATABASES)
def test_campaign_status_and_report_bad_database(bad, capsys, name, message):
    code = main(["campaign", "--status", str(bad / name)])  # the sqlite3.DatabaseError
    assert message in _one_line_error(capsys, code, name)
    code = main(["report", str(bad / name), "--out", str(bad / "report")])
    assert message in _one_line_error(capsys, code, name)


@pytest.mark.parametrize(("name", "message"), [d for d in DATABASES if d[0] != "missing.sqlite"])
def test_campaign_run_into_a_bad_database(bad, capsys, name, message):
    """Nothing is written into a file that is not a campaign database."""
    before = (bad / name).read_bytes() if (bad / name).is_file() else None
    code = main(["campaign", "paper", "--out", str(bad / name), "--trials", "1"])
    assert message in _one_line_error(capsys, code, name)
    if before is not None:
        assert (bad / name).read_bytes() == before


def test_reproduce_bad_folder_and_database(bad, tmp_path, capsys):
    code = main(["reproduce", "--out", str(bad / "afile"), "--trials", "1"])
    assert "is a file, not a folder" in _one_line_error(capsys, code, "afile")
    study = tmp_path / "study"
    study.mkdir()
    (study / "results.sqlite").write_text("garbage")
    code = main(["reproduce", "--out", str(study), "--trials", "1", "--no-progress"])
    assert "file is not a database" in _one_line_error(capsys, code, "results.sqlite")


def test_outputs_that_cannot_be_written(bad, capsys):
    """Checked before any work: a folder where a file goes, a file where a folder goes."""
    code = main(["plan", "--config", "solo12_trot", "--out", str(bad / "folder.npz")])
    assert "--out" in _one_line_error(capsys, code, "folder.npz is a folder")
    code = main(["plan", "--config", "solo12_trot", "--out", str(bad / "afile" / "p.npz")])
    assert "afile is a file, not a folder" in _one_line_error(capsys, code, "p.npz")
    code = main(["report", str(bad / "notdb.sqlite"), "--out", str(bad / "afile")])
    assert "is a file, not a folder" in _one_line_error(capsys, code, "afile")
