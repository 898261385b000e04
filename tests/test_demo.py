"""The demos run in quick mode and write valid pictures."""

import pytest
from PIL import Image

from sim.__main__ import main
from sim.demo import DEMOS, run


def check_image(path, animated=False):
    assert path.exists() and path.stat().st_size > 0
    with Image.open(path) as picture:
        picture.verify()
    with Image.open(path) as picture:
        assert picture.size[0] >= 200 and picture.size[1] >= 100
        frames = getattr(picture, "n_frames", 1)
        if animated:
            assert frames > 1
        # Not a blank picture: several distinct colours.
        colours = picture.convert("RGB").getcolors(maxcolors=1 << 20)
        assert colours is None or len(colours) > 20


@pytest.mark.parametrize("name", sorted(DEMOS))
def test_demo_quick(name, tmp_path):
    written = run([name], tmp_path, quick=True, quiet=True)
    assert written and all(path.parent == tmp_path for path in written)
    for path in written:
        check_image(path, animated=path.suffix == ".gif")
    if name == "terrain":
        assert {p.suffix for p in written} == {".gif", ".png"}


def test_command_line(tmp_path, capsys):
    assert main(["demo", "stability", "--out", str(tmp_path), "--quick", "--quiet"]) == 0
    assert (tmp_path / "stability.png").exists()
    assert "stability.png" in capsys.readouterr().out
    with pytest.raises(SystemExit):
        main(["demo", "nonsense", "--out", str(tmp_path)])
    with pytest.raises(ValueError, match="unknown demo"):
        run(["nonsense"], tmp_path)
