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
