"""Progress of long work: a line per 10% without a terminal, silence with progress=false."""

from __future__ import annotations

import re

from nlos_render.progress import Progress


def test_a_line_every_tenth_and_silence_when_disabled(capsys):
    with Progress(95, "job: steps", unit="step", min_seconds=0) as p:
        for _ in range(95):
            p.update(1, loss=0.5)
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 10
    assert (
        lines[-1].startswith("job: steps: 95/95 (100%)")
        and "step/s, ETA 0 s, loss 0.5" in lines[-1]
    )
    pct = [int(re.search(r"\((\d+)%\)", line).group(1)) for line in lines]
    assert pct == sorted(pct) and all(b - a <= 11 for a, b in zip(pct, pct[1:], strict=False))
    with Progress(95, "quiet", enabled=False) as p:
        for _ in range(95):
            p.update(1)
    assert capsys.readouterr().err == ""


def test_fewer_steps_than_ten_print_each_step(capsys):
    p = Progress(3, "x", min_seconds=0)
    for _ in range(3):
        p.update(1)
    lines = capsys.readouterr().err.splitlines()
    assert [line.split(" (")[0] for line in lines] == ["x: 1/3", "x: 2/3", "x: 3/3"]


def test_short_work_stays_quiet_and_configure_silences(capsys):
    from nlos_render import progress

    with Progress(50, "fast") as p:  # done well under min_seconds=1
        for _ in range(50):
            p.update(1)
    progress.configure(False)
    try:
        with Progress(5, "off", min_seconds=0) as p:
            for _ in range(5):
                p.update(1)
    finally:
        progress.configure(True)
    assert capsys.readouterr().err == ""
