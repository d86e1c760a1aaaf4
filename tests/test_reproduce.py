"""`pegtube reproduce --quick` runs end to end and reports the paper's numbers beside pegtube's."""

import subprocess
import sys


def test_reproduce_quick(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "pegtube.cli", "reproduce", "--quick", "--out",
                           str(tmp_path)], capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0, proc.stderr
    md = (tmp_path / "reproduce.md").read_text()
    for fig in ("fig5.png", "fig6.png", "fig7.png"):
        assert (tmp_path / fig).stat().st_size > 20_000
        assert f"]({fig})" in md
    # the paper's own numbers stand beside the recomputed ones
    assert "0.526 / 0.507 / 0.504 mm" in md and "6° / 5.90° / 5.85°" in md
    assert "Paper: 95 % success" in md and "22.5 s" in md
    assert "| 2 |" in md and "| yes |" in md  # the remembered hole is used for the next pegs
