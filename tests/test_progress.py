"""The progress bar: tqdm's, on a terminal only, and off when asked."""

import io

from interception.progress import Bar


class Terminal(io.StringIO):
    def isatty(self):
        return True


def _run(stream, **options):
    bar = Bar(3, "episodes", stream=stream, **options)
    for _ in range(3):
        bar.update()
    bar.close()
    return stream.getvalue()


def test_shown_on_a_terminal():
    text = _run(Terminal())
    assert "episodes" in text and "3/3" in text and "100%" in text


def test_off_when_not_a_terminal_or_quiet():
    assert _run(io.StringIO()) == ""
    assert _run(Terminal(), enabled=False) == ""
