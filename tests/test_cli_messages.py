"""Small output habits of the commands (issue 24)."""

from __future__ import annotations

from motionviewer.cli import main


def test_a_fully_resumed_batch_draws_no_empty_progress_bar(tmp_path, capsys):
    out = tmp_path / "r.csv"
    args = ["batch", "demo:neutral", "demo:limp-left", "--out", str(out), "-k", "4"]
    assert main(args) == 0
    assert "2/2" in capsys.readouterr().err  # the bar, while there is work
    assert main(args) == 0  # every pair done already
    err = capsys.readouterr().err
    assert "0pair" not in err, err  # tqdm drew "0pair [00:00, ?pair/s]" twice


def test_convert_counts_the_joints_as_info_does(bandai_normal, tmp_path, capsys):
    """Issue 24: convert said 20 joints where info counted the file's 24 (+5 End Sites)."""
    import re

    for src, name in (("demo:happy", "happy.bvh"), (str(bandai_normal), "normal.bvh")):
        out = tmp_path / name
        assert main(["convert", src, str(out), "--canonical"]) == 0
        said = re.search(r"in the file (\d+) joints \(\+(\d+) end sites\)", capsys.readouterr().out)
        assert main(["info", str(out)]) == 0
        counted = re.search(r"joints\s+(\d+) \(\+(\d+) end sites\)", capsys.readouterr().out)
        assert said and counted and said.groups() == counted.groups(), (said, counted)
